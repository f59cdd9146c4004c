//! Sensor messages as the core sees them. They mirror the ROS 2 messages the real robot
//! publishes (`sensor_msgs/LaserScan`, `nav_msgs/Odometry`, `sensor_msgs/Imu`, a detector's
//! boxes) so the simulator, a replayed MCAP log and the ROS 2 adapter all feed the same code.
//! Conversions from middleware messages live in the adapters, never here.

use crate::geometry::{Point2, Pose2};
use crate::time::Stamp;
use serde::{Deserialize, Serialize};

/// A planar laser scan in the LiDAR frame (which we take to coincide with the base frame
/// unless a `base_from_laser` transform says otherwise), like `sensor_msgs/LaserScan`.
///
/// Beam `i` points at `angle_min + i * angle_increment` (rad). Ranges are metres; as with real
/// drivers, a beam with no return is `+inf` (or NaN for an invalid reading), and readings
/// outside `[range_min, range_max]` are to be ignored by consumers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LaserScan {
    pub stamp: Stamp,
    /// rad
    pub angle_min: f64,
    /// rad, > 0
    pub angle_increment: f64,
    /// m
    pub range_min: f64,
    /// m
    pub range_max: f64,
    /// m, one per beam; `inf` = no return, NaN = invalid
    pub ranges: Vec<f32>,
}

impl LaserScan {
    /// Angle of beam `i`, rad.
    pub fn beam_angle(&self, i: usize) -> f64 {
        self.angle_min + i as f64 * self.angle_increment
    }

    /// Whether beam `i` holds a usable return (finite, within the valid range).
    pub fn is_valid(&self, i: usize) -> bool {
        match self.ranges.get(i) {
            Some(&r) => {
                let r = r as f64;
                r.is_finite() && r >= self.range_min && r <= self.range_max
            }
            None => false,
        }
    }

    /// Iterate over the valid returns as `(beam index, point in the laser frame)`.
    pub fn points(&self) -> impl Iterator<Item = (usize, Point2)> + '_ {
        (0..self.ranges.len())
            .filter(|&i| self.is_valid(i))
            .map(move |i| {
                let r = self.ranges[i] as f64;
                let a = self.beam_angle(i);
                (i, Point2::new(r * a.cos(), r * a.sin()))
            })
    }

    /// Whether the header is sane enough to use at all (finite stamp, positive increment,
    /// ordered range limits). Consumers skip scans that fail this instead of panicking.
    pub fn header_is_sane(&self) -> bool {
        self.stamp.is_finite()
            && self.angle_min.is_finite()
            && self.angle_increment.is_finite()
            && self.angle_increment > 0.0
            && self.range_min.is_finite()
            && self.range_max.is_finite()
            && self.range_min >= 0.0
            && self.range_max > self.range_min
    }
}

/// An axis-aligned box in image pixels (origin top-left, x right, y down).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PixelBox {
    pub x_min: f64,
    pub y_min: f64,
    pub x_max: f64,
    pub y_max: f64,
}

impl PixelBox {
    pub fn new(x_min: f64, y_min: f64, x_max: f64, y_max: f64) -> Self {
        Self {
            x_min,
            y_min,
            x_max,
            y_max,
        }
    }

    /// From MOTChallenge-style top-left corner and size.
    pub fn from_tlwh(x: f64, y: f64, w: f64, h: f64) -> Self {
        Self::new(x, y, x + w, y + h)
    }

    pub fn width(&self) -> f64 {
        self.x_max - self.x_min
    }

    pub fn height(&self) -> f64 {
        self.y_max - self.y_min
    }

    pub fn area(&self) -> f64 {
        self.width().max(0.0) * self.height().max(0.0)
    }

    pub fn center(&self) -> (f64, f64) {
        (
            0.5 * (self.x_min + self.x_max),
            0.5 * (self.y_min + self.y_max),
        )
    }

    /// Bottom centre: where the person's feet touch the ground (the homography's input).
    pub fn bottom_center(&self) -> (f64, f64) {
        (0.5 * (self.x_min + self.x_max), self.y_max)
    }

    pub fn contains(&self, u: f64, v: f64) -> bool {
        u >= self.x_min && u <= self.x_max && v >= self.y_min && v <= self.y_max
    }

    /// Intersection over union with another box (0 when either is empty).
    pub fn iou(&self, other: &PixelBox) -> f64 {
        let ix = (self.x_max.min(other.x_max) - self.x_min.max(other.x_min)).max(0.0);
        let iy = (self.y_max.min(other.y_max) - self.y_min.max(other.y_min)).max(0.0);
        let inter = ix * iy;
        let union = self.area() + other.area() - inter;
        if union > 0.0 {
            inter / union
        } else {
            0.0
        }
    }

    pub fn is_finite(&self) -> bool {
        self.x_min.is_finite()
            && self.y_min.is_finite()
            && self.x_max.is_finite()
            && self.y_max.is_finite()
    }
}

/// One person detection in an image: a box, a confidence, a class and, when an appearance
/// embedder ran, its unit-length feature vector.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Detection {
    pub bbox: PixelBox,
    /// Detector confidence in [0, 1].
    pub score: f64,
    /// Class index in the detector's label set (the config decides which classes are people).
    pub class_id: u32,
    /// L2-normalised appearance embedding, if any.
    pub embedding: Option<Vec<f32>>,
}

/// All detections of one camera frame. `stamp` is the capture time of the image, not the time
/// the detector finished (the detector's latency is the difference).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DetectionFrame {
    pub stamp: Stamp,
    /// Image size, px.
    pub image_width: u32,
    pub image_height: u32,
    pub detections: Vec<Detection>,
}

/// Wheel odometry, like `nav_msgs/Odometry`: the integrated pose in the odometry frame and the
/// measured body velocity.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WheelOdometry {
    pub stamp: Stamp,
    /// Dead-reckoned pose of the base in the odom frame.
    pub odom_from_base: Pose2,
    /// Forward speed from the encoders, m/s.
    pub v: f64,
    /// Yaw rate from the encoders, rad/s.
    pub omega: f64,
}

/// An IMU sample reduced to what a planar robot uses (`sensor_msgs/Imu`'s `angular_velocity.z`
/// and `linear_acceleration.x`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ImuSample {
    pub stamp: Stamp,
    /// Yaw rate about the base z axis, rad/s.
    pub yaw_rate: f64,
    /// Forward acceleration, m/s².
    pub accel_x: f64,
}

/// Pinhole intrinsics of the camera (`sensor_msgs/CameraInfo`'s K without distortion), and its
/// mounting on the robot. The camera frame follows the optical convention: z forward, x right,
/// y down.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraIntrinsics {
    /// Image width, px. Default 1280 (RealSense at 1280×720, paper §IV-D).
    pub width: u32,
    /// Image height, px. Default 720.
    pub height: u32,
    /// Focal length, px. Default gives ≈70° horizontal field of view at 1280 px.
    pub fx: f64,
    pub fy: f64,
    /// Principal point, px.
    pub cx: f64,
    pub cy: f64,
    /// Optical centre above the floor, m. Default 1.0.
    pub mount_height: f64,
    /// Camera position in the base frame (forward, left), m. Default (0.2, 0).
    pub mount_x: f64,
    pub mount_y: f64,
    /// Downward pitch of the optical axis, rad (positive looks down). Default 0.1.
    pub pitch: f64,
}

impl Default for CameraIntrinsics {
    fn default() -> Self {
        let width = 1280u32;
        let hfov = 70f64.to_radians();
        let fx = 0.5 * width as f64 / (0.5 * hfov).tan();
        Self {
            width,
            height: 720,
            fx,
            fy: fx,
            cx: 640.0,
            cy: 360.0,
            mount_height: 1.0,
            mount_x: 0.2,
            mount_y: 0.0,
            pitch: 0.1,
        }
    }
}

impl CameraIntrinsics {
    /// Horizontal field of view, rad.
    pub fn hfov(&self) -> f64 {
        2.0 * (0.5 * self.width as f64 / self.fx).atan()
    }

    /// The camera's planar pose in the base frame (heading along base +x).
    pub fn base_from_camera_planar(&self) -> Pose2 {
        Pose2::new(self.mount_x, self.mount_y, 0.0)
    }
}
