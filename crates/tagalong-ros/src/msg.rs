//! The ROS 2 messages tagalong speaks, as plain structs whose field order and types are the
//! `.msg` definitions' (Jazzy): serde gives their CDR encoding (XCDR1, the one ROS 2's rmw
//! layers use), [`RosMessage`] their DDS type name and their `ros2msg` schema for MCAP.
//!
//! Only the adapter sees these types; the stack speaks its own (`tagalong-core`).

use serde::de::{self, SeqAccess, Visitor};
use serde::ser::SerializeTuple;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt;

/// A `.msg` definition: its name (`pkg/Name`), its fields as `.msg` text, and the types its
/// fields use (for the `ros2msg` schema, which lists every dependency once).
#[derive(Debug)]
pub struct MsgDef {
    /// `pkg/msg/Name`.
    pub name: &'static str,
    pub fields: &'static str,
    pub deps: &'static [&'static MsgDef],
}

impl MsgDef {
    /// The DDS type name ROS 2 registers: `pkg::msg::dds_::Name_`.
    pub fn dds_type(&self) -> String {
        let mut parts = self.name.split('/');
        let (pkg, kind, name) = (
            parts.next().unwrap_or(""),
            parts.next().unwrap_or("msg"),
            parts.next().unwrap_or(""),
        );
        format!("{pkg}::{kind}::dds_::{name}_")
    }

    /// The `ros2msg` schema: this definition, then each dependency once after a separator line
    /// and `MSG: pkg/Name` (the layout rosbag2 writes and mcap-ros2-support parses).
    pub fn ros2msg_schema(&self) -> String {
        let mut out = String::from(self.fields);
        let mut seen: Vec<&'static str> = Vec::new();
        let mut stack: Vec<&'static MsgDef> = self.deps.iter().rev().copied().collect();
        while let Some(d) = stack.pop() {
            if seen.contains(&d.name) {
                continue;
            }
            seen.push(d.name);
            out.push_str(
                "\n================================================================================\nMSG: ",
            );
            out.push_str(&d.name.replace("/msg/", "/"));
            out.push('\n');
            out.push_str(d.fields);
            stack.extend(d.deps.iter().rev().copied());
        }
        out
    }
}

/// A ROS 2 message type.
pub trait RosMessage:
    Serialize + for<'de> Deserialize<'de> + Clone + Send + fmt::Debug + 'static
{
    const DEF: &'static MsgDef;
}

macro_rules! ros_message {
    ($ty:ident, $def:ident) => {
        impl RosMessage for $ty {
            const DEF: &'static MsgDef = &$def;
        }
    };
}

/// A fixed-size `float64[N]` (CDR: N values, no length).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fixed<const N: usize>(pub [f64; N]);

impl<const N: usize> Default for Fixed<N> {
    fn default() -> Self {
        Self([0.0; N])
    }
}

impl<const N: usize> Serialize for Fixed<N> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut t = s.serialize_tuple(N)?;
        for x in &self.0 {
            t.serialize_element(x)?;
        }
        t.end()
    }
}

impl<'de, const N: usize> Deserialize<'de> for Fixed<N> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V<const N: usize>;
        impl<'de, const N: usize> Visitor<'de> for V<N> {
            type Value = Fixed<N>;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                write!(f, "{N} float64 values")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Fixed<N>, A::Error> {
                let mut out = [0.0; N];
                for (i, x) in out.iter_mut().enumerate() {
                    *x = seq
                        .next_element()?
                        .ok_or_else(|| de::Error::invalid_length(i, &self))?;
                }
                Ok(Fixed(out))
            }
        }
        d.deserialize_tuple(N, V::<N>)
    }
}

// ---- builtin_interfaces, std_msgs, rosgraph_msgs ----

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Default, Serialize, Deserialize)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}
pub static TIME: MsgDef = MsgDef {
    name: "builtin_interfaces/msg/Time",
    fields: "int32 sec\nuint32 nanosec\n",
    deps: &[],
};
ros_message!(Time, TIME);

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Duration {
    pub sec: i32,
    pub nanosec: u32,
}
pub static DURATION: MsgDef = MsgDef {
    name: "builtin_interfaces/msg/Duration",
    fields: "int32 sec\nuint32 nanosec\n",
    deps: &[],
};

#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}
pub static HEADER: MsgDef = MsgDef {
    name: "std_msgs/msg/Header",
    fields: "builtin_interfaces/Time stamp\nstring frame_id\n",
    deps: &[&TIME],
};

impl Header {
    pub fn new(stamp: Time, frame_id: &str) -> Self {
        Self {
            stamp,
            frame_id: frame_id.to_string(),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct StringMsg {
    pub data: String,
}
pub static STRING: MsgDef = MsgDef {
    name: "std_msgs/msg/String",
    fields: "string data\n",
    deps: &[],
};
ros_message!(StringMsg, STRING);

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Int32 {
    pub data: i32,
}
pub static INT32: MsgDef = MsgDef {
    name: "std_msgs/msg/Int32",
    fields: "int32 data\n",
    deps: &[],
};
ros_message!(Int32, INT32);

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ColorRgba {
    pub r: f32,
    pub g: f32,
    pub b: f32,
    pub a: f32,
}
pub static COLOR_RGBA: MsgDef = MsgDef {
    name: "std_msgs/msg/ColorRGBA",
    fields: "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n",
    deps: &[],
};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Clock {
    pub clock: Time,
}
pub static CLOCK: MsgDef = MsgDef {
    name: "rosgraph_msgs/msg/Clock",
    fields: "builtin_interfaces/Time clock\n",
    deps: &[&TIME],
};
ros_message!(Clock, CLOCK);

// ---- geometry_msgs ----

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}
pub static VECTOR3: MsgDef = MsgDef {
    name: "geometry_msgs/msg/Vector3",
    fields: "float64 x\nfloat64 y\nfloat64 z\n",
    deps: &[],
};

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Point {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}
pub static POINT: MsgDef = MsgDef {
    name: "geometry_msgs/msg/Point",
    fields: "float64 x\nfloat64 y\nfloat64 z\n",
    deps: &[],
};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}
impl Default for Quaternion {
    fn default() -> Self {
        Self {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}
pub static QUATERNION: MsgDef = MsgDef {
    name: "geometry_msgs/msg/Quaternion",
    fields: "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
    deps: &[],
};

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose {
    pub position: Point,
    pub orientation: Quaternion,
}
pub static POSE: MsgDef = MsgDef {
    name: "geometry_msgs/msg/Pose",
    fields: "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n",
    deps: &[&POINT, &QUATERNION],
};

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PoseWithCovariance {
    pub pose: Pose,
    pub covariance: Fixed<36>,
}
pub static POSE_WITH_COVARIANCE: MsgDef = MsgDef {
    name: "geometry_msgs/msg/PoseWithCovariance",
    fields: "geometry_msgs/Pose pose\nfloat64[36] covariance\n",
    deps: &[&POSE],
};

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TwistMsg {
    pub linear: Vector3,
    pub angular: Vector3,
}
pub static TWIST: MsgDef = MsgDef {
    name: "geometry_msgs/msg/Twist",
    fields: "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n",
    deps: &[&VECTOR3],
};
ros_message!(TwistMsg, TWIST);

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TwistWithCovariance {
    pub twist: TwistMsg,
    pub covariance: Fixed<36>,
}
pub static TWIST_WITH_COVARIANCE: MsgDef = MsgDef {
    name: "geometry_msgs/msg/TwistWithCovariance",
    fields: "geometry_msgs/Twist twist\nfloat64[36] covariance\n",
    deps: &[&TWIST],
};

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct PointStamped {
    pub header: Header,
    pub point: Point,
}
pub static POINT_STAMPED: MsgDef = MsgDef {
    name: "geometry_msgs/msg/PointStamped",
    fields: "std_msgs/Header header\ngeometry_msgs/Point point\n",
    deps: &[&HEADER, &POINT],
};
ros_message!(PointStamped, POINT_STAMPED);

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct PoseStamped {
    pub header: Header,
    pub pose: Pose,
}
pub static POSE_STAMPED: MsgDef = MsgDef {
    name: "geometry_msgs/msg/PoseStamped",
    fields: "std_msgs/Header header\ngeometry_msgs/Pose pose\n",
    deps: &[&HEADER, &POSE],
};
ros_message!(PoseStamped, POSE_STAMPED);

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct PoseWithCovarianceStamped {
    pub header: Header,
    pub pose: PoseWithCovariance,
}
pub static POSE_WITH_COVARIANCE_STAMPED: MsgDef = MsgDef {
    name: "geometry_msgs/msg/PoseWithCovarianceStamped",
    fields: "std_msgs/Header header\ngeometry_msgs/PoseWithCovariance pose\n",
    deps: &[&HEADER, &POSE_WITH_COVARIANCE],
};
ros_message!(PoseWithCovarianceStamped, POSE_WITH_COVARIANCE_STAMPED);

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Transform {
    pub translation: Vector3,
    pub rotation: Quaternion,
}
pub static TRANSFORM: MsgDef = MsgDef {
    name: "geometry_msgs/msg/Transform",
    fields: "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n",
    deps: &[&VECTOR3, &QUATERNION],
};

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TransformStamped {
    pub header: Header,
    pub child_frame_id: String,
    pub transform: Transform,
}
pub static TRANSFORM_STAMPED: MsgDef = MsgDef {
    name: "geometry_msgs/msg/TransformStamped",
    fields: "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n",
    deps: &[&HEADER, &TRANSFORM],
};

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TfMessage {
    pub transforms: Vec<TransformStamped>,
}
pub static TF_MESSAGE: MsgDef = MsgDef {
    name: "tf2_msgs/msg/TFMessage",
    fields: "geometry_msgs/TransformStamped[] transforms\n",
    deps: &[&TRANSFORM_STAMPED],
};
ros_message!(TfMessage, TF_MESSAGE);

// ---- sensor_msgs ----

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct LaserScanMsg {
    pub header: Header,
    pub angle_min: f32,
    pub angle_max: f32,
    pub angle_increment: f32,
    pub time_increment: f32,
    pub scan_time: f32,
    pub range_min: f32,
    pub range_max: f32,
    pub ranges: Vec<f32>,
    pub intensities: Vec<f32>,
}
pub static LASER_SCAN: MsgDef = MsgDef {
    name: "sensor_msgs/msg/LaserScan",
    fields: "std_msgs/Header header\nfloat32 angle_min\nfloat32 angle_max\nfloat32 angle_increment\nfloat32 time_increment\nfloat32 scan_time\nfloat32 range_min\nfloat32 range_max\nfloat32[] ranges\nfloat32[] intensities\n",
    deps: &[&HEADER],
};
ros_message!(LaserScanMsg, LASER_SCAN);

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct PointField {
    pub name: String,
    pub offset: u32,
    pub datatype: u8,
    pub count: u32,
}
pub static POINT_FIELD: MsgDef = MsgDef {
    name: "sensor_msgs/msg/PointField",
    fields: "uint8 INT8=1\nuint8 UINT8=2\nuint8 INT16=3\nuint8 UINT16=4\nuint8 INT32=5\nuint8 UINT32=6\nuint8 FLOAT32=7\nuint8 FLOAT64=8\nstring name\nuint32 offset\nuint8 datatype\nuint32 count\n",
    deps: &[],
};
/// `sensor_msgs/PointField` datatype of a 32-bit float.
pub const POINT_FIELD_FLOAT32: u8 = 7;
/// `sensor_msgs/PointField` datatype of a 64-bit float.
pub const POINT_FIELD_FLOAT64: u8 = 8;

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct PointCloud2 {
    pub header: Header,
    pub height: u32,
    pub width: u32,
    pub fields: Vec<PointField>,
    pub is_bigendian: bool,
    pub point_step: u32,
    pub row_step: u32,
    pub data: Vec<u8>,
    pub is_dense: bool,
}
pub static POINT_CLOUD2: MsgDef = MsgDef {
    name: "sensor_msgs/msg/PointCloud2",
    fields: "std_msgs/Header header\nuint32 height\nuint32 width\nsensor_msgs/PointField[] fields\nbool is_bigendian\nuint32 point_step\nuint32 row_step\nuint8[] data\nbool is_dense\n",
    deps: &[&HEADER, &POINT_FIELD],
};
ros_message!(PointCloud2, POINT_CLOUD2);

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Imu {
    pub header: Header,
    pub orientation: Quaternion,
    pub orientation_covariance: Fixed<9>,
    pub angular_velocity: Vector3,
    pub angular_velocity_covariance: Fixed<9>,
    pub linear_acceleration: Vector3,
    pub linear_acceleration_covariance: Fixed<9>,
}
pub static IMU: MsgDef = MsgDef {
    name: "sensor_msgs/msg/Imu",
    fields: "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\ngeometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\ngeometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance\n",
    deps: &[&HEADER, &QUATERNION, &VECTOR3],
};
ros_message!(Imu, IMU);

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct RegionOfInterest {
    pub x_offset: u32,
    pub y_offset: u32,
    pub height: u32,
    pub width: u32,
    pub do_rectify: bool,
}
pub static REGION_OF_INTEREST: MsgDef = MsgDef {
    name: "sensor_msgs/msg/RegionOfInterest",
    fields: "uint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify\n",
    deps: &[],
};

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct CameraInfo {
    pub header: Header,
    pub height: u32,
    pub width: u32,
    pub distortion_model: String,
    pub d: Vec<f64>,
    pub k: Fixed<9>,
    pub r: Fixed<9>,
    pub p: Fixed<12>,
    pub binning_x: u32,
    pub binning_y: u32,
    pub roi: RegionOfInterest,
}
pub static CAMERA_INFO: MsgDef = MsgDef {
    name: "sensor_msgs/msg/CameraInfo",
    fields: "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\nfloat64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\nuint32 binning_y\nsensor_msgs/RegionOfInterest roi\n",
    deps: &[&HEADER, &REGION_OF_INTEREST],
};
ros_message!(CameraInfo, CAMERA_INFO);

/// An uncompressed camera frame (`/camera/image_raw`): `height` rows of `step` bytes each.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Image {
    pub header: Header,
    pub height: u32,
    pub width: u32,
    /// `rgb8`, `bgr8`, `mono8`, … (sensor_msgs/image_encodings).
    pub encoding: String,
    pub is_bigendian: u8,
    /// Bytes per row (at least `width` × bytes per pixel).
    pub step: u32,
    pub data: Vec<u8>,
}
pub static IMAGE: MsgDef = MsgDef {
    name: "sensor_msgs/msg/Image",
    fields: "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data\n",
    deps: &[&HEADER],
};
ros_message!(Image, IMAGE);

// ---- nav_msgs ----

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Odometry {
    pub header: Header,
    pub child_frame_id: String,
    pub pose: PoseWithCovariance,
    pub twist: TwistWithCovariance,
}
pub static ODOMETRY: MsgDef = MsgDef {
    name: "nav_msgs/msg/Odometry",
    fields: "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n",
    deps: &[&HEADER, &POSE_WITH_COVARIANCE, &TWIST_WITH_COVARIANCE],
};
ros_message!(Odometry, ODOMETRY);

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct MapMetaData {
    pub map_load_time: Time,
    pub resolution: f32,
    pub width: u32,
    pub height: u32,
    pub origin: Pose,
}
pub static MAP_META_DATA: MsgDef = MsgDef {
    name: "nav_msgs/msg/MapMetaData",
    fields: "builtin_interfaces/Time map_load_time\nfloat32 resolution\nuint32 width\nuint32 height\ngeometry_msgs/Pose origin\n",
    deps: &[&TIME, &POSE],
};

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct OccupancyGridMsg {
    pub header: Header,
    pub info: MapMetaData,
    pub data: Vec<i8>,
}
pub static OCCUPANCY_GRID: MsgDef = MsgDef {
    name: "nav_msgs/msg/OccupancyGrid",
    fields: "std_msgs/Header header\nnav_msgs/MapMetaData info\nint8[] data\n",
    deps: &[&HEADER, &MAP_META_DATA],
};
ros_message!(OccupancyGridMsg, OCCUPANCY_GRID);

// ---- vision_msgs (4.x) ----

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct VisionPoint2D {
    pub x: f64,
    pub y: f64,
}
pub static VISION_POINT2D: MsgDef = MsgDef {
    name: "vision_msgs/msg/Point2D",
    fields: "float64 x\nfloat64 y\n",
    deps: &[],
};

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct VisionPose2D {
    pub position: VisionPoint2D,
    pub theta: f64,
}
pub static VISION_POSE2D: MsgDef = MsgDef {
    name: "vision_msgs/msg/Pose2D",
    fields: "vision_msgs/Point2D position\nfloat64 theta\n",
    deps: &[&VISION_POINT2D],
};

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct BoundingBox2D {
    pub center: VisionPose2D,
    pub size_x: f64,
    pub size_y: f64,
}
pub static BOUNDING_BOX2D: MsgDef = MsgDef {
    name: "vision_msgs/msg/BoundingBox2D",
    fields: "vision_msgs/Pose2D center\nfloat64 size_x\nfloat64 size_y\n",
    deps: &[&VISION_POSE2D],
};

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ObjectHypothesis {
    pub class_id: String,
    pub score: f64,
}
pub static OBJECT_HYPOTHESIS: MsgDef = MsgDef {
    name: "vision_msgs/msg/ObjectHypothesis",
    fields: "string class_id\nfloat64 score\n",
    deps: &[],
};

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ObjectHypothesisWithPose {
    pub hypothesis: ObjectHypothesis,
    pub pose: PoseWithCovariance,
}
pub static OBJECT_HYPOTHESIS_WITH_POSE: MsgDef = MsgDef {
    name: "vision_msgs/msg/ObjectHypothesisWithPose",
    fields: "vision_msgs/ObjectHypothesis hypothesis\ngeometry_msgs/PoseWithCovariance pose\n",
    deps: &[&OBJECT_HYPOTHESIS, &POSE_WITH_COVARIANCE],
};

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Detection2D {
    pub header: Header,
    pub results: Vec<ObjectHypothesisWithPose>,
    pub bbox: BoundingBox2D,
    pub id: String,
}
pub static DETECTION2D: MsgDef = MsgDef {
    name: "vision_msgs/msg/Detection2D",
    fields: "std_msgs/Header header\nvision_msgs/ObjectHypothesisWithPose[] results\nvision_msgs/BoundingBox2D bbox\nstring id\n",
    deps: &[&HEADER, &OBJECT_HYPOTHESIS_WITH_POSE, &BOUNDING_BOX2D],
};

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Detection2DArray {
    pub header: Header,
    pub detections: Vec<Detection2D>,
}
pub static DETECTION2D_ARRAY: MsgDef = MsgDef {
    name: "vision_msgs/msg/Detection2DArray",
    fields: "std_msgs/Header header\nvision_msgs/Detection2D[] detections\n",
    deps: &[&HEADER, &DETECTION2D],
};
ros_message!(Detection2DArray, DETECTION2D_ARRAY);

// ---- visualization_msgs (Jazzy's Marker) ----

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct UvCoordinate {
    pub u: f32,
    pub v: f32,
}
pub static UV_COORDINATE: MsgDef = MsgDef {
    name: "visualization_msgs/msg/UVCoordinate",
    fields: "float32 u\nfloat32 v\n",
    deps: &[],
};

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct CompressedImage {
    pub header: Header,
    pub format: String,
    pub data: Vec<u8>,
}
pub static COMPRESSED_IMAGE: MsgDef = MsgDef {
    name: "sensor_msgs/msg/CompressedImage",
    fields: "std_msgs/Header header\nstring format\nuint8[] data\n",
    deps: &[&HEADER],
};

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct MeshFile {
    pub filename: String,
    pub data: Vec<u8>,
}
pub static MESH_FILE: MsgDef = MsgDef {
    name: "visualization_msgs/msg/MeshFile",
    fields: "string filename\nuint8[] data\n",
    deps: &[],
};

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Marker {
    pub header: Header,
    pub ns: String,
    pub id: i32,
    #[serde(rename = "type")]
    pub kind: i32,
    pub action: i32,
    pub pose: Pose,
    pub scale: Vector3,
    pub color: ColorRgba,
    pub lifetime: Duration,
    pub frame_locked: bool,
    pub points: Vec<Point>,
    pub colors: Vec<ColorRgba>,
    pub texture_resource: String,
    pub texture: CompressedImage,
    pub uv_coordinates: Vec<UvCoordinate>,
    pub text: String,
    pub mesh_resource: String,
    pub mesh_file: MeshFile,
    pub mesh_use_embedded_materials: bool,
}
pub static MARKER: MsgDef = MsgDef {
    name: "visualization_msgs/msg/Marker",
    fields: "int32 ARROW=0\nint32 CUBE=1\nint32 SPHERE=2\nint32 CYLINDER=3\nint32 LINE_STRIP=4\nint32 LINE_LIST=5\nint32 CUBE_LIST=6\nint32 SPHERE_LIST=7\nint32 POINTS=8\nint32 TEXT_VIEW_FACING=9\nint32 MESH_RESOURCE=10\nint32 TRIANGLE_LIST=11\nint32 ADD=0\nint32 MODIFY=0\nint32 DELETE=2\nint32 DELETEALL=3\nstd_msgs/Header header\nstring ns\nint32 id\nint32 type\nint32 action\ngeometry_msgs/Pose pose\ngeometry_msgs/Vector3 scale\nstd_msgs/ColorRGBA color\nbuiltin_interfaces/Duration lifetime\nbool frame_locked\ngeometry_msgs/Point[] points\nstd_msgs/ColorRGBA[] colors\nstring texture_resource\nsensor_msgs/CompressedImage texture\nvisualization_msgs/UVCoordinate[] uv_coordinates\nstring text\nstring mesh_resource\nvisualization_msgs/MeshFile mesh_file\nbool mesh_use_embedded_materials\n",
    deps: &[
        &HEADER,
        &POSE,
        &VECTOR3,
        &COLOR_RGBA,
        &DURATION,
        &POINT,
        &COMPRESSED_IMAGE,
        &UV_COORDINATE,
        &MESH_FILE,
    ],
};

/// `visualization_msgs/Marker` types and actions used here.
pub mod marker {
    pub const ARROW: i32 = 0;
    pub const SPHERE: i32 = 2;
    pub const CYLINDER: i32 = 3;
    pub const LINE_STRIP: i32 = 4;
    pub const TEXT_VIEW_FACING: i32 = 9;
    pub const ADD: i32 = 0;
    pub const DELETEALL: i32 = 3;
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct MarkerArray {
    pub markers: Vec<Marker>,
}
pub static MARKER_ARRAY: MsgDef = MsgDef {
    name: "visualization_msgs/msg/MarkerArray",
    fields: "visualization_msgs/Marker[] markers\n",
    deps: &[&MARKER],
};
ros_message!(MarkerArray, MARKER_ARRAY);

// ---- tagalong_msgs: person detections with appearance embeddings ----

/// One person box with its appearance embedding (vision_msgs has no field for one).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct PersonDetection {
    pub x_min: f64,
    pub y_min: f64,
    pub x_max: f64,
    pub y_max: f64,
    pub score: f64,
    pub class_id: u32,
    /// Empty when the detector has no embedder.
    pub embedding: Vec<f32>,
}
pub static PERSON_DETECTION: MsgDef = MsgDef {
    name: "tagalong_msgs/msg/PersonDetection",
    fields: "float64 x_min\nfloat64 y_min\nfloat64 x_max\nfloat64 y_max\nfloat64 score\nuint32 class_id\nfloat32[] embedding\n",
    deps: &[],
};

/// One camera frame's person detections with embeddings and the image size: what the
/// in-process detector and embedder produce, on the wire (`/tagalong/detections`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct PersonDetections {
    pub header: Header,
    pub image_width: u32,
    pub image_height: u32,
    pub detections: Vec<PersonDetection>,
}
pub static PERSON_DETECTIONS: MsgDef = MsgDef {
    name: "tagalong_msgs/msg/PersonDetections",
    fields: "std_msgs/Header header\nuint32 image_width\nuint32 image_height\ntagalong_msgs/PersonDetection[] detections\n",
    deps: &[&HEADER, &PERSON_DETECTION],
};
ros_message!(PersonDetections, PERSON_DETECTIONS);

/// One operator input the node applied (from its dashboard), recorded on
/// `/tagalong/operator` so that a replay applies it at the same place among the inputs.
/// `kind` says which fields count: `id` for the two track tags, (`x`, `y`) for a pixel
/// (u, v) or a map point (map frame, m).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct OperatorInput {
    pub header: Header,
    pub kind: u8,
    pub id: u64,
    pub x: f64,
    pub y: f64,
}
impl OperatorInput {
    pub const TAG_PERSON: u8 = 0;
    pub const TAG_IMAGE_TRACK: u8 = 1;
    pub const TAG_PIXEL: u8 = 2;
    pub const TAG_MAP: u8 = 3;
    pub const STOP: u8 = 4;
    pub const RESUME: u8 = 5;
}
pub static OPERATOR_INPUT: MsgDef = MsgDef {
    name: "tagalong_msgs/msg/OperatorInput",
    fields: "uint8 TAG_PERSON=0\nuint8 TAG_IMAGE_TRACK=1\nuint8 TAG_PIXEL=2\nuint8 TAG_MAP=3\nuint8 STOP=4\nuint8 RESUME=5\nstd_msgs/Header header\nuint8 kind\nuint64 id\nfloat64 x\nfloat64 y\n",
    deps: &[&HEADER],
};
ros_message!(OperatorInput, OPERATOR_INPUT);

/// Why bytes did not decode as a message.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CdrError {
    #[error("CDR payload shorter than its 4-byte encapsulation header")]
    Short,
    #[error("unsupported CDR encapsulation {0:#06x} (XCDR1 little- or big-endian only)")]
    Encapsulation(u16),
    #[error("CDR decode: {0}")]
    Decode(String),
}

/// The message as a CDR payload with its encapsulation header (little-endian XCDR1, as ROS 2
/// writes it and MCAP's `cdr` encoding stores it).
pub fn to_cdr<M: RosMessage>(m: &M) -> Vec<u8> {
    let mut out = vec![0x00, 0x01, 0x00, 0x00];
    // Serialising these plain structs cannot fail (no maps, no unsized sequences).
    if let Ok(body) = rustdds::cdr_encoding::to_vec::<M, byteorder::LittleEndian>(m) {
        out.extend_from_slice(&body);
    }
    out
}

/// Decode a CDR payload with its encapsulation header.
pub fn from_cdr<M: RosMessage>(bytes: &[u8]) -> Result<M, CdrError> {
    if bytes.len() < 4 {
        return Err(CdrError::Short);
    }
    let kind = u16::from_be_bytes([bytes[0], bytes[1]]);
    let body = &bytes[4..];
    let r = match kind {
        0x0001 => rustdds::cdr_encoding::from_bytes::<M, byteorder::LittleEndian>(body),
        0x0000 => rustdds::cdr_encoding::from_bytes::<M, byteorder::BigEndian>(body),
        k => return Err(CdrError::Encapsulation(k)),
    };
    r.map(|(m, _)| m)
        .map_err(|e| CdrError::Decode(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dds_type_names_follow_the_ros2_convention() {
        assert_eq!(LASER_SCAN.dds_type(), "sensor_msgs::msg::dds_::LaserScan_");
        assert_eq!(TWIST.dds_type(), "geometry_msgs::msg::dds_::Twist_");
    }

    #[test]
    fn the_schema_lists_each_dependency_once_after_the_definition() {
        let s = ODOMETRY.ros2msg_schema();
        assert!(s.starts_with("std_msgs/Header header\n"));
        assert_eq!(s.matches("MSG: geometry_msgs/Pose\n").count(), 1);
        assert_eq!(s.matches("MSG: builtin_interfaces/Time\n").count(), 1);
        assert_eq!(s.matches("MSG: geometry_msgs/Twist\n").count(), 1);
        assert_eq!(s.matches("MSG: geometry_msgs/Vector3\n").count(), 1);
    }

    #[test]
    fn twist_encodes_as_six_aligned_doubles() {
        let t = TwistMsg {
            linear: Vector3 {
                x: 0.5,
                y: 0.0,
                z: 0.0,
            },
            angular: Vector3 {
                x: 0.0,
                y: 0.0,
                z: -1.25,
            },
        };
        let b = to_cdr(&t);
        assert_eq!(b.len(), 4 + 48);
        assert_eq!(&b[..4], &[0, 1, 0, 0]);
        assert_eq!(f64::from_le_bytes(b[4..12].try_into().unwrap()), 0.5);
        assert_eq!(f64::from_le_bytes(b[44..52].try_into().unwrap()), -1.25);
        assert_eq!(from_cdr::<TwistMsg>(&b).unwrap(), t);
    }

    #[test]
    fn a_header_pads_its_string_before_a_double() {
        // Header: sec (4) nanosec (4) frame_id len (4) "map\0" (4) → 16 bytes; the double
        // of PointStamped.point then starts at 16 (already 8-aligned).
        let m = PointStamped {
            header: Header::new(Time { sec: 3, nanosec: 7 }, "map"),
            point: Point {
                x: 1.0,
                y: 2.0,
                z: 0.0,
            },
        };
        let b = to_cdr(&m);
        assert_eq!(&b[4 + 8..4 + 16], &[4, 0, 0, 0, b'm', b'a', b'p', 0]);
        assert_eq!(f64::from_le_bytes(b[20..28].try_into().unwrap()), 1.0);
        assert_eq!(from_cdr::<PointStamped>(&b).unwrap(), m);
        // A frame id "odom" (5 bytes with NUL) ends the header at 17: 7 bytes of padding
        // bring the first double to 24.
        let m2 = PointStamped {
            header: Header::new(Time::default(), "odom"),
            ..m
        };
        let b2 = to_cdr(&m2);
        assert_eq!(b2.len(), 4 + 8 + 4 + 5 + 7 + 24);
        assert_eq!(from_cdr::<PointStamped>(&b2).unwrap(), m2);
    }

    #[test]
    fn every_message_round_trips_and_truncation_is_an_error() {
        let scan = LaserScanMsg {
            header: Header::new(Time { sec: 1, nanosec: 2 }, "laser"),
            angle_min: -1.0,
            angle_max: 1.0,
            angle_increment: 0.5,
            ranges: vec![1.0, f32::NAN, 3.0, f32::INFINITY, 2.0],
            ..Default::default()
        };
        let b = to_cdr(&scan);
        let back: LaserScanMsg = from_cdr(&b).unwrap();
        assert_eq!(back.ranges.len(), 5);
        assert!(back.ranges[1].is_nan());
        for n in [0, 3, 10, b.len() - 1] {
            assert!(from_cdr::<LaserScanMsg>(&b[..n]).is_err(), "cut at {n}");
        }
        let odom = Odometry {
            header: Header::new(Time { sec: 1, nanosec: 2 }, "odom"),
            child_frame_id: "base_link".into(),
            ..Default::default()
        };
        assert_eq!(from_cdr::<Odometry>(&to_cdr(&odom)).unwrap(), odom);
        let markers = MarkerArray {
            markers: vec![Marker {
                ns: "people".into(),
                points: vec![Point::default(); 3],
                ..Default::default()
            }],
        };
        assert_eq!(from_cdr::<MarkerArray>(&to_cdr(&markers)).unwrap(), markers);
        let grid = OccupancyGridMsg {
            data: vec![-1, 0, 100],
            ..Default::default()
        };
        assert_eq!(from_cdr::<OccupancyGridMsg>(&to_cdr(&grid)).unwrap(), grid);
        assert_eq!(
            from_cdr::<TwistMsg>(&[0x00, 0x07, 0, 0]),
            Err(CdrError::Encapsulation(7))
        );
    }
}
