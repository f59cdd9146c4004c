//! A synthetic corridor world (people as cylinders, a pinhole camera, a 720-beam LiDAR) for
//! tests and benches. Not a simulator: just enough to exercise the whole pipeline.

use crate::clustering::synthetic::{corridor, scan};
use crate::deepsort::synthetic::{appearances, observe, SplitMix};
use tagalong_core::{
    CameraIntrinsics, Detection, DetectionFrame, LaserScan, OccupancyGrid, PixelBox, Point2, Pose2,
    Stamp,
};

#[derive(Clone)]
pub struct Walker {
    pub start: Point2,
    pub velocity: Point2,
    pub radius: f64,
    pub height: f64,
    pub appearance: Vec<f64>,
}

impl Walker {
    pub fn at(&self, t: f64) -> Point2 {
        self.start + self.velocity * t
    }
}

pub struct World {
    pub grid: OccupancyGrid,
    pub camera: CameraIntrinsics,
    pub walkers: Vec<Walker>,
    pub rng: SplitMix,
}

/// Pixel of a 3D point (base frame x fwd, y left, z up) through `cam`; `None` behind.
pub fn project(cam: &CameraIntrinsics, p: Point2, z: f64) -> Option<(f64, f64)> {
    let (dx, dy, dz) = (p.x - cam.mount_x, p.y - cam.mount_y, z - cam.mount_height);
    let (s, c) = cam.pitch.sin_cos();
    let zc = c * dx - s * dz;
    let xc = -dy;
    let yc = -s * dx - c * dz;
    (zc > 0.1).then(|| (cam.fx * xc / zc + cam.cx, cam.fy * yc / zc + cam.cy))
}

impl World {
    /// A 30 m × 4 m corridor with `n` walkers (walker 0 walks ahead of the robot).
    pub fn corridor(n: usize, seed: u64) -> Self {
        let mut rng = SplitMix(seed);
        let apps = appearances(&mut rng, n);
        let walkers = apps
            .into_iter()
            .enumerate()
            .map(|(i, appearance)| {
                let lane = if i % 2 == 0 { 0.8 } else { -0.8 };
                let (x0, vx) = if i == 0 {
                    (3.0, 0.8)
                } else if i % 2 == 0 {
                    (4.0 + 2.0 * i as f64, 0.7)
                } else {
                    (20.0 - i as f64, -1.0)
                };
                Walker {
                    start: Point2::new(x0, lane - 0.2 * (i % 3) as f64),
                    velocity: Point2::new(vx, 0.0),
                    radius: 0.22,
                    height: 1.75,
                    appearance,
                }
            })
            .collect();
        Self {
            grid: corridor(30.0, 4.0),
            camera: CameraIntrinsics::default(),
            walkers,
            rng,
        }
    }

    /// The camera frame at `t` from `map_from_base`; walkers in `hidden` are not detected.
    /// Detection order is shuffled by the walker index parity (not by id).
    pub fn frame(
        &mut self,
        t: f64,
        map_from_base: Pose2,
        hidden: &[usize],
    ) -> (DetectionFrame, Vec<usize>) {
        let base_from_map = map_from_base.inverse();
        let mut dets = Vec::new();
        let mut who = Vec::new();
        for (i, w) in self.walkers.iter().enumerate() {
            if hidden.contains(&i) {
                continue;
            }
            let p = base_from_map * w.at(t);
            let (Some(feet), Some(head)) = (
                project(&self.camera, p, 0.0),
                project(&self.camera, p, w.height),
            ) else {
                continue;
            };
            let depth = p.x - self.camera.mount_x;
            let half_w = 0.5 * self.camera.fx * 0.5 / depth;
            let b = PixelBox::new(feet.0 - half_w, head.1, feet.0 + half_w, feet.1);
            if b.x_max < 0.0
                || b.x_min > self.camera.width as f64
                || b.y_min > self.camera.height as f64
            {
                continue;
            }
            let jitter = 2.0 * (self.rng.uniform() - 0.5);
            let b = PixelBox::new(
                b.x_min + jitter,
                b.y_min + jitter,
                b.x_max + jitter,
                b.y_max + jitter,
            );
            let emb = observe(&mut self.rng, &w.appearance);
            dets.push(Detection {
                bbox: b,
                score: 0.9,
                class_id: 0,
                embedding: Some(emb),
            });
            who.push(i);
        }
        (
            DetectionFrame {
                stamp: Stamp(t),
                image_width: 1280,
                image_height: 720,
                detections: dets,
            },
            who,
        )
    }

    /// The 720-beam scan at `t`; walkers in `hidden` are not in it.
    pub fn scan(&mut self, t: f64, map_from_base: Pose2, hidden: &[usize]) -> LaserScan {
        let people: Vec<(Point2, f64)> = self
            .walkers
            .iter()
            .enumerate()
            .filter(|(i, _)| !hidden.contains(i))
            .map(|(_, w)| (w.at(t), w.radius))
            .collect();
        let rng = &mut self.rng;
        let mut s = scan(&self.grid, map_from_base, &people, 720, |_| {
            0.01 * rng.normal()
        });
        s.stamp = Stamp(t);
        s
    }
}
