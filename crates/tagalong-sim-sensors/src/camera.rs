//! The camera + person detector + embedder, at detection level (paper §III-A: YOLOv8 boxes and
//! DeepSORT features): people are upright cylinders projected through the true pinhole model.

use crate::appearance::{AppearanceModel, EmbeddingConfig};
use crate::sanitize::nonneg;
use crate::trace::WallTracer;
use crate::truth::{PersonTruth, RobotTruth};
use rand::Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};
use tagalong_core::{
    CameraIntrinsics, Detection, DetectionFrame, DistanceField, OccupancyGrid, PixelBox, Point2,
    Pose2, Stamp,
};

/// Parameters of the camera/detector model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraConfig {
    /// The true calibration and mounting (the stack may be given a different one).
    pub intrinsics: CameraIntrinsics,
    /// Detector output rate, Hz. Default 16.2 (paper §IV-C).
    pub rate_hz: f64,
    /// Capture-to-output latency, s: the simulator delivers a frame this long after its stamp.
    /// Default 0.06.
    pub latency_s: f64,
    /// People farther than this (m, from the camera) are never detected. Default 12.
    pub max_range_m: f64,
    /// Below this visible fraction a person is never detected. Default 0.35.
    pub min_visible_fraction: f64,
    /// Std of the Gaussian jitter on each box edge, px. Default 4.
    pub box_jitter_px: f64,
    /// Miss probability of a fully visible person at `near_range_m`. Default 0.03.
    pub miss_prob_near: f64,
    /// Miss probability of a fully visible person at `max_range_m`. Default 0.25.
    pub miss_prob_far: f64,
    /// Range up to which the miss probability is `miss_prob_near`, m. Default 2.
    pub near_range_m: f64,
    /// Detection probability factor at exactly `min_visible_fraction`, rising linearly to 1
    /// at full visibility. Default 0.6.
    pub occluded_detect_factor: f64,
    /// Mean number of false-positive boxes per frame (Poisson). Default 0.05.
    pub false_positives_per_frame: f64,
    /// Class id the detector gives people. Default 0 (COCO "person").
    pub person_class_id: u32,
    /// The embedder's model.
    pub embedding: EmbeddingConfig,
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self {
            intrinsics: CameraIntrinsics::default(),
            rate_hz: 16.2,
            latency_s: 0.06,
            max_range_m: 12.0,
            min_visible_fraction: 0.35,
            box_jitter_px: 4.0,
            miss_prob_near: 0.03,
            miss_prob_far: 0.25,
            near_range_m: 2.0,
            occluded_detect_factor: 0.6,
            false_positives_per_frame: 0.05,
            person_class_id: 0,
            embedding: EmbeddingConfig::default(),
        }
    }
}

/// How the camera saw each person, for evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PersonView {
    pub id: u32,
    /// Whether the person's box overlaps the image.
    pub in_fov: bool,
    /// Fraction of the body visible in the image, in [0, 1] (see [`visible_fraction`]).
    pub visible_fraction: f64,
    /// Whether a detection of this person is in the frame.
    pub detected: bool,
    /// The noise-free box clipped to the image; `None` when not in the image.
    pub true_box: Option<PixelBox>,
}

/// Ground truth of one frame.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct CameraTruth {
    /// Per detection (same order as the frame's), the person it came from; `None` = false
    /// positive.
    pub detection_person: Vec<Option<u32>>,
    /// Every person passed in, in input order.
    pub people: Vec<PersonView>,
}

/// The camera model over one static map.
#[derive(Debug, Clone)]
pub struct CameraSim {
    cfg: CameraConfig,
    walls: WallTracer,
    appearance: AppearanceModel,
}

impl CameraSim {
    pub fn new(cfg: CameraConfig, grid: &OccupancyGrid) -> Self {
        Self::with_distance_field(cfg, grid, &grid.distance_field())
    }

    /// [`CameraSim::new`] with `grid`'s distance field already built (`grid.distance_field()`,
    /// shared with the other models of one world); a field that does not
    /// [fit](DistanceField::fits) `grid` is not used.
    pub fn with_distance_field(
        cfg: CameraConfig,
        grid: &OccupancyGrid,
        df: &DistanceField,
    ) -> Self {
        let appearance = AppearanceModel::new(cfg.embedding.clone());
        Self {
            cfg,
            walls: WallTracer::with_distance_field(grid, df),
            appearance,
        }
    }

    pub fn config(&self) -> &CameraConfig {
        &self.cfg
    }

    /// The embedder's model (the simulator samples identities with it).
    pub fn appearance(&self) -> &AppearanceModel {
        &self.appearance
    }

    /// [`visible_fraction`] with this camera's true intrinsics and its precomputed wall tracer:
    /// the same number, a few times faster (for per-step ground truth).
    pub fn visible_fraction(
        &self,
        robot: &RobotTruth,
        people: &[PersonTruth],
        person_index: usize,
    ) -> f64 {
        match CameraPose::new(&self.cfg.intrinsics, robot) {
            Some(cp) if person_index < people.len() => {
                visible_fraction_at(&cp, people, person_index, |a, b| {
                    self.walls.line_of_sight(a, b)
                })
            }
            _ => 0.0,
        }
    }

    /// One frame captured at `stamp` (the frame's stamp is the capture time; the simulator
    /// delivers it `latency_s` later). Each person in the image is detected with a probability
    /// that falls with range and occlusion; boxes are jittered and truncated at the image
    /// edges; false positives are added; the order of detections is shuffled (a detector's
    /// output order means nothing). Non-finite inputs yield no detection of that person.
    pub fn capture(
        &self,
        stamp: Stamp,
        robot: &RobotTruth,
        people: &[PersonTruth],
        rng: &mut impl Rng,
    ) -> (DetectionFrame, CameraTruth) {
        let cfg = &self.cfg;
        let cam = &cfg.intrinsics;
        let (w, h) = (cam.width as f64, cam.height as f64);
        let pose = CameraPose::new(cam, robot);
        let mut detections = Vec::new();
        let mut detection_person = Vec::new();
        let mut views = Vec::with_capacity(people.len());
        for (k, p) in people.iter().enumerate() {
            let raw_box = pose.as_ref().and_then(|cp| person_box(cp, p));
            let true_box = raw_box.and_then(|b| clip_box(b, w, h));
            let vf = match (&pose, true_box) {
                (Some(cp), Some(_)) => {
                    visible_fraction_at(cp, people, k, |a, b| self.walls.line_of_sight(a, b))
                }
                _ => 0.0,
            };
            let range = pose
                .as_ref()
                .map_or(f64::INFINITY, |cp| cp.range_to(p.position));
            let p_detect = self.detect_probability(range, vf);
            // Always draw the same numbers per person so one person's fate never shifts
            // another's.
            let u: f64 = rng.gen();
            let jitter: [f64; 5] = std::array::from_fn(|_| rng.sample(StandardNormal));
            let mut detected = false;
            if let (Some(b), true) = (raw_box, u < p_detect) {
                let j = nonneg(cfg.box_jitter_px);
                let (x0, x1) = ordered(b.x_min + j * jitter[0], b.x_max + j * jitter[1]);
                let (y0, y1) = ordered(b.y_min + j * jitter[2], b.y_max + j * jitter[3]);
                if let Some(bbox) = clip_box(PixelBox::new(x0, y0, x1, y1), w, h) {
                    let closeness = 1.0 - 0.5 * (range / cfg.max_range_m).clamp(0.0, 1.0);
                    let score = (0.35 + 0.6 * vf * closeness + 0.05 * jitter[4]).clamp(0.05, 0.99);
                    detections.push(Detection {
                        bbox,
                        score,
                        class_id: cfg.person_class_id,
                        embedding: Some(self.appearance.observe(&p.appearance, vf, rng)),
                    });
                    detection_person.push(Some(p.id));
                    detected = true;
                }
            }
            views.push(PersonView {
                id: p.id,
                in_fov: true_box.is_some(),
                visible_fraction: vf,
                detected,
                true_box,
            });
        }
        for _ in 0..poisson(cfg.false_positives_per_frame, rng) {
            detections.push(self.false_positive(w, h, rng));
            detection_person.push(None);
        }
        // Fisher–Yates shuffle of detections and their truth together.
        for i in (1..detections.len()).rev() {
            let j = rng.gen_range(0..=i);
            detections.swap(i, j);
            detection_person.swap(i, j);
        }
        let frame = DetectionFrame {
            stamp,
            image_width: cam.width,
            image_height: cam.height,
            detections,
        };
        (
            frame,
            CameraTruth {
                detection_person,
                people: views,
            },
        )
    }

    /// Probability of detecting a person at `range` m with visible fraction `vf`.
    fn detect_probability(&self, range: f64, vf: f64) -> f64 {
        let cfg = &self.cfg;
        let min_vf = if cfg.min_visible_fraction.is_finite() {
            cfg.min_visible_fraction.clamp(0.0, 1.0)
        } else {
            0.35
        };
        if !(range.is_finite() && range <= cfg.max_range_m) || vf <= 0.0 || vf < min_vf {
            return 0.0;
        }
        let span = (cfg.max_range_m - cfg.near_range_m).max(1e-6);
        let s = ((range - cfg.near_range_m) / span).clamp(0.0, 1.0);
        let miss =
            (cfg.miss_prob_near + s * (cfg.miss_prob_far - cfg.miss_prob_near)).clamp(0.0, 1.0);
        let f = cfg.occluded_detect_factor.clamp(0.0, 1.0);
        let occ = if min_vf < 1.0 {
            f + (1.0 - f) * (vf - min_vf) / (1.0 - min_vf)
        } else {
            1.0
        };
        let p = (1.0 - miss) * occ.clamp(0.0, 1.0);
        if p.is_finite() {
            p
        } else {
            0.0
        }
    }

    /// A random person-shaped box somewhere on the floor part of the image, with a random
    /// identity's embedding.
    fn false_positive(&self, w: f64, h: f64, rng: &mut impl Rng) -> Detection {
        let bh = rng.gen_range(40.0..(0.6 * h).max(41.0));
        let bw = bh * rng.gen_range(0.3..0.5);
        let u = rng.gen_range(0.0..w.max(1.0));
        let v = rng.gen_range(0.5 * h..h.max(1.0));
        let raw = PixelBox::new(u - 0.5 * bw, v - bh, u + 0.5 * bw, v);
        let bbox = clip_box(raw, w, h).unwrap_or(PixelBox::new(0.0, 0.0, 1.0, 1.0));
        let identity = self.appearance.sample_identity(rng);
        let vis = rng.gen_range(0.3..1.0);
        Detection {
            bbox,
            score: rng.gen_range(0.3..0.7),
            class_id: self.cfg.person_class_id,
            embedding: Some(self.appearance.observe(&identity, vis, rng)),
        }
    }
}

/// Fraction of person `person_index`'s body that the camera sees: the share of sample points
/// on the body's near surface (12 vertical lines across the width × 3 heights) that project
/// inside the image and are hidden neither by walls (`grid.line_of_sight`) nor by other
/// people's cylinders. In [0, 1]; 0 for a bad index or non-finite inputs. This is the ground
/// truth of "observable" as well as the camera's detection input.
pub fn visible_fraction(
    cam: &CameraIntrinsics,
    grid: &OccupancyGrid,
    robot: &RobotTruth,
    people: &[PersonTruth],
    person_index: usize,
) -> f64 {
    match CameraPose::new(cam, robot) {
        Some(cp) if person_index < people.len() => {
            visible_fraction_at(&cp, people, person_index, |a, b| grid.line_of_sight(a, b))
        }
        _ => 0.0,
    }
}

/// Points closer than this along the optical axis are not imaged, m.
const NEAR_PLANE_M: f64 = 0.05;
/// Vertical sample lines across a body's width.
const VIS_LINES: usize = 12;
/// Share of the body's samples that must be in the image for image truncation alone not to
/// lower the visible fraction (about the torso).
const TORSO_SHARE: f64 = 0.3;
/// Sample heights as fractions of the body height.
const VIS_HEIGHTS: [f64; 3] = [0.15, 0.5, 0.85];
/// Points around each of the cylinder's top and bottom circles when projecting its box.
const BOX_SAMPLES: usize = 24;

/// The camera's true pose in the map and its pinhole model.
struct CameraPose {
    /// Planar pose of the optical centre (heading along the optical axis's floor projection).
    map_from_cam: Pose2,
    cam_from_map: Pose2,
    height: f64,
    sin_pitch: f64,
    cos_pitch: f64,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    width: f64,
    image_height: f64,
}

impl CameraPose {
    fn new(cam: &CameraIntrinsics, robot: &RobotTruth) -> Option<Self> {
        let map_from_cam = robot.map_from_base * cam.base_from_camera_planar();
        let finite = map_from_cam.is_finite()
            && [cam.mount_height, cam.pitch, cam.fx, cam.fy, cam.cx, cam.cy]
                .iter()
                .all(|x| x.is_finite());
        if !finite || cam.fx <= 0.0 || cam.fy <= 0.0 {
            return None;
        }
        let (sin_pitch, cos_pitch) = cam.pitch.sin_cos();
        Some(Self {
            map_from_cam,
            cam_from_map: map_from_cam.inverse(),
            height: cam.mount_height,
            sin_pitch,
            cos_pitch,
            fx: cam.fx,
            fy: cam.fy,
            cx: cam.cx,
            cy: cam.cy,
            width: cam.width as f64,
            image_height: cam.height as f64,
        })
    }

    fn position(&self) -> Point2 {
        self.map_from_cam.translation()
    }

    fn range_to(&self, p: Point2) -> f64 {
        let r = self.position().distance(p);
        if r.is_finite() {
            r
        } else {
            f64::INFINITY
        }
    }

    /// Pixel of the map point `p` at height `z` (m above the floor), or `None` behind the near
    /// plane. Optical frame: z forward (pitched down by `pitch`), x right, y down.
    fn project(&self, p: Point2, z: f64) -> Option<(f64, f64)> {
        let q = self.cam_from_map * p; // x forward, y left
        let up = z - self.height;
        let zc = q.x * self.cos_pitch - up * self.sin_pitch;
        let yc = -q.x * self.sin_pitch - up * self.cos_pitch;
        let xc = -q.y;
        if zc.is_nan() || zc < NEAR_PLANE_M {
            return None;
        }
        Some((self.cx + self.fx * xc / zc, self.cy + self.fy * yc / zc))
    }

    fn in_image(&self, (u, v): (f64, f64)) -> bool {
        (0.0..=self.width).contains(&u) && (0.0..=self.image_height).contains(&v)
    }
}

/// The unclipped box of a person's cylinder, or `None` if any part is behind the near plane
/// or the person is malformed.
fn person_box(cp: &CameraPose, p: &PersonTruth) -> Option<PixelBox> {
    if !well_formed(p) {
        return None;
    }
    let mut b = PixelBox::new(
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    );
    for k in 0..BOX_SAMPLES {
        let a = std::f64::consts::TAU * k as f64 / BOX_SAMPLES as f64;
        let rim = p.position + Point2::from_angle(a) * p.radius;
        for z in [0.0, p.height] {
            let (u, v) = cp.project(rim, z)?;
            b = PixelBox::new(
                b.x_min.min(u),
                b.y_min.min(v),
                b.x_max.max(u),
                b.y_max.max(v),
            );
        }
    }
    b.is_finite().then_some(b)
}

/// Whether a person's body is a usable cylinder (finite position, positive finite size).
fn well_formed(p: &PersonTruth) -> bool {
    p.position.is_finite()
        && p.radius.is_finite()
        && p.radius > 0.0
        && p.height.is_finite()
        && p.height > 0.0
}

/// `b` intersected with the image, or `None` if nothing is left.
fn clip_box(b: PixelBox, w: f64, h: f64) -> Option<PixelBox> {
    let c = PixelBox::new(
        b.x_min.max(0.0),
        b.y_min.max(0.0),
        b.x_max.min(w),
        b.y_max.min(h),
    );
    (c.is_finite() && c.width() > 0.0 && c.height() > 0.0).then_some(c)
}

/// [`visible_fraction`] with the wall test `line_of_sight` passed in (the camera uses its
/// precomputed tracer; the free function the plain grid query: same answers).
fn visible_fraction_at(
    cp: &CameraPose,
    people: &[PersonTruth],
    idx: usize,
    line_of_sight: impl Fn(Point2, Point2) -> bool,
) -> f64 {
    let p = &people[idx];
    if !well_formed(p) {
        return 0.0;
    }
    let cam = cp.position();
    let Some(dir) = (p.position - cam).normalized() else {
        return 0.0;
    };
    if cam.distance(p.position) <= p.radius {
        return 0.0;
    }
    let perp = dir.perp_left();
    let mut visible = 0usize;
    let mut imaged = 0usize;
    for line in 0..VIS_LINES {
        let s = p.radius * (2.0 * (line as f64 + 0.5) / VIS_LINES as f64 - 1.0);
        let depth = (p.radius * p.radius - s * s).max(0.0).sqrt();
        let surface = p.position - dir * depth + perp * s;
        let in_image: Vec<f64> = VIS_HEIGHTS
            .iter()
            .map(|f| f * p.height)
            .filter(|&z| cp.project(surface, z).is_some_and(|px| cp.in_image(px)))
            .collect();
        imaged += in_image.len();
        if in_image.is_empty() || !line_of_sight(cam, surface) {
            continue;
        }
        visible += in_image
            .iter()
            .filter(|&&z| {
                !people
                    .iter()
                    .enumerate()
                    .any(|(j, o)| j != idx && blocks(cp, cam, surface, z, o))
            })
            .count();
    }
    // A detector finds a person cut by the image border (a torso at close range) as well as a
    // whole one, but not one hidden behind something: the fraction is the unoccluded share of
    // what is imaged, scaled down only when less than `TORSO_SHARE` of the body is in the image.
    let total = (VIS_LINES * VIS_HEIGHTS.len()) as f64;
    if imaged == 0 {
        return 0.0;
    }
    let in_image_share = imaged as f64 / total;
    let f = (visible as f64 / imaged as f64) * (in_image_share / TORSO_SHARE).min(1.0);
    debug_assert!((0.0..=1.0).contains(&f));
    f
}

/// Whether person `o`'s cylinder cuts the sight line from the camera to `target` at height `z`.
fn blocks(cp: &CameraPose, cam: Point2, target: Point2, z: f64, o: &PersonTruth) -> bool {
    if !(o.position.is_finite() && o.radius.is_finite() && o.radius > 0.0 && o.height.is_finite()) {
        return false;
    }
    let d = target - cam;
    let f = cam - o.position;
    let a = d.norm_squared();
    if a < 1e-12 {
        return false;
    }
    let b = f.dot(d);
    let c = f.norm_squared() - o.radius * o.radius;
    let disc = b * b - a * c;
    if disc < 0.0 {
        return false;
    }
    let sq = disc.sqrt();
    let (t_in, t_out) = ((-b - sq) / a, (-b + sq) / a);
    let (t0, t1) = (t_in.max(0.0), t_out.min(1.0));
    if t0 >= t1 {
        return false;
    }
    // The sight line's height is linear in t; it is blocked where it dips below the head.
    let height_at = |t: f64| cp.height + t * (z - cp.height);
    height_at(t0).min(height_at(t1)) <= o.height
}

/// A Poisson draw by Knuth's product method (λ clamped to [0, 30]).
fn poisson(lambda: f64, rng: &mut impl Rng) -> usize {
    if !(lambda.is_finite() && lambda > 0.0) {
        return 0;
    }
    let limit = (-lambda.min(30.0)).exp();
    let mut k = 0;
    let mut prod: f64 = rng.gen();
    while prod > limit {
        k += 1;
        prod *= rng.gen::<f64>();
    }
    k
}

fn ordered(a: f64, b: f64) -> (f64, f64) {
    if a <= b {
        (a, b)
    } else {
        (b, a)
    }
}
