//! The whole stack on arbitrary message sequences: the fuzz bytes decode into scans (random,
//! NaN and inf ranges and headers), 3-D sweeps, wheel odometry and IMU samples (stamps that
//! jump and go backwards), detection frames (random boxes, scores and embeddings), operator
//! inputs (tags by image track, person, pixel and map point; stop and resume) and initial
//! poses, interleaved with `tick(now)` calls, fed to a fresh `Stack` on a 5 m × 2 m corridor
//! (small: the stack builds three distance fields over it per run). No input may panic, every
//! command must be finite and within the robot's velocity limits, the robot must stand still
//! while the operator holds it stopped, and a tick long after the last input must stop it.
//!
//! Cheaper per input than the defaults, so that a campaign reaches 10⁶ inputs on a shared
//! machine: at most [`MAX_TICKS`] ticks per input, 100–200 AMCL particles (not 500–2000)
//! and a 6 × 6 velocity grid (not 20 × 20). Every stage, and every code path a message can
//! take, still runs; only the sizes of the loops over particles and candidates shrink (they
//! are bounded by `StackConfig::validate` and covered by the crates' own tests at full size).
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::sync::OnceLock;
use tagalong_core::{
    CellIndex, Detection, DetectionFrame, ImuSample, LaserScan, OccupancyGrid, OccupancyState,
    PixelBox, Pose2, Stamp, Twist, WheelOdometry,
};
use tagalong_maps::World;
use tagalong_runtime::{Input, Stack, StackConfig};

/// The world, built once (every run gets its own stack on a copy): the simulator's 5 m × 2 m
/// corridor and its lanes, on a 0.1 m grid with 0.3 m walls (1 456 cells, not the
/// simulator's 7 200 at 0.05 m): each `Stack::new` computes several distance fields over the
/// grid, which is most of an input's cost under the fuzzer's instrumentation.
fn world() -> &'static World {
    static WORLD: OnceLock<World> = OnceLock::new();
    WORLD.get_or_init(|| {
        let (length, width, res, wall) = (5.0, 2.0, 0.1, 0.3);
        let sim = tagalong_sim::corridor_world(length, width).expect("corridor");
        let w = ((length + 2.0 * wall) / res).round() as usize;
        let h = ((width + 2.0 * wall) / res).round() as usize;
        let origin = Pose2::new(-wall, -0.5 * width - wall, 0.0);
        let mut grid = OccupancyGrid::new(w, h, res, origin, OccupancyState::Occupied);
        for iy in 0..h {
            for ix in 0..w {
                let c = CellIndex { ix, iy };
                let p = grid.cell_center(c);
                if p.x > 0.0 && p.x < length && p.y.abs() < 0.5 * width {
                    grid.set(c, OccupancyState::Free);
                }
            }
        }
        World { grid, ..sim }
    })
}

/// Reads the fuzz bytes; past the end every read is 0.
struct Bytes<'a> {
    data: &'a [u8],
    at: usize,
}

impl Bytes<'_> {
    fn done(&self) -> bool {
        self.at >= self.data.len()
    }

    fn u8(&mut self) -> u8 {
        let b = self.data.get(self.at).copied().unwrap_or(0);
        self.at += 1;
        b
    }

    fn u16(&mut self) -> u16 {
        u16::from(self.u8()) | (u16::from(self.u8()) << 8)
    }

    /// A value in [lo, hi] most of the time; one in eight is hostile (NaN, ±inf, ±1e300,
    /// the smallest subnormal, or the raw bits of the next eight bytes).
    fn f64_in(&mut self, lo: f64, hi: f64) -> f64 {
        let tag = self.u8();
        if tag < 32 {
            return match tag % 8 {
                0 => f64::NAN,
                1 => f64::INFINITY,
                2 => f64::NEG_INFINITY,
                3 => 1e300,
                4 => -1e300,
                5 => f64::from_bits(1),
                6 => 0.0,
                _ => {
                    let mut bits = 0u64;
                    for _ in 0..8 {
                        bits = (bits << 8) | u64::from(self.u8());
                    }
                    f64::from_bits(bits)
                }
            };
        }
        lo + (hi - lo) * f64::from(self.u16()) / f64::from(u16::MAX)
    }

    fn f32_in(&mut self, lo: f32, hi: f32) -> f32 {
        self.f64_in(f64::from(lo), f64::from(hi)) as f32
    }

    fn pose(&mut self) -> Pose2 {
        Pose2::new(
            self.f64_in(-1.0, 6.0),
            self.f64_in(-3.0, 3.0),
            self.f64_in(-7.0, 7.0),
        )
    }

    /// The next stamp: the running clock moved by −1 s … +2 s (or a hostile jump). The clock
    /// follows finite stamps; `newest` is the latest finite stamp given.
    fn stamp(&mut self, t: &mut f64, newest: &mut f64) -> Stamp {
        let s = *t + self.f64_in(-1.0, 2.0);
        if s.is_finite() {
            *t = s;
            *newest = newest.max(s);
        }
        Stamp(s)
    }

    fn scan(&mut self, t: &mut f64, newest: &mut f64) -> LaserScan {
        let beams = match self.u8() % 4 {
            0 => 0,
            1 => usize::from(self.u8()),
            _ => 360,
        };
        let stamp = self.stamp(t, newest);
        let angle_min = self.f64_in(-4.0, 0.0);
        let angle_increment = self.f64_in(0.0, 0.05);
        let range_min = self.f64_in(0.0, 0.5);
        let range_max = self.f64_in(0.5, 30.0);
        let ranges = (0..beams).map(|_| self.f32_in(0.0, 12.0)).collect();
        LaserScan {
            stamp,
            angle_min,
            angle_increment,
            range_min,
            range_max,
            ranges,
        }
    }

    fn detections(&mut self, t: &mut f64, newest: &mut f64) -> DetectionFrame {
        let stamp = self.stamp(t, newest);
        let (image_width, image_height) = match self.u8() % 4 {
            0 => (0, 0),
            1 => (u32::from(self.u16()), u32::from(self.u16())),
            _ => (1280, 720),
        };
        let n = self.u8() % 8;
        let detections = (0..n)
            .map(|_| {
                let x = self.f64_in(-200.0, 1400.0);
                let y = self.f64_in(-100.0, 800.0);
                let w = self.f64_in(-10.0, 600.0);
                let h = self.f64_in(-10.0, 700.0);
                let score = self.f64_in(0.0, 1.0);
                let class_id = u32::from(self.u8() % 3);
                let embedding = match self.u8() % 4 {
                    0 => None,
                    1 => Some(
                        (0..usize::from(self.u8() % 16))
                            .map(|_| self.f32_in(-1.0, 1.0))
                            .collect(),
                    ),
                    _ => Some((0..128).map(|_| self.f32_in(-1.0, 1.0)).collect()),
                };
                Detection {
                    bbox: PixelBox::new(x, y, x + w, y + h),
                    score,
                    class_id,
                    embedding,
                }
            })
            .collect();
        DetectionFrame {
            stamp,
            image_width,
            image_height,
            detections,
        }
    }
}

/// Ticks per input at most (each runs the planner over every candidate).
const MAX_TICKS: usize = 64;

/// The stack's configuration for fuzzing: the defaults with small particle and candidate
/// counts (see the module comment).
fn config() -> StackConfig {
    let mut cfg = StackConfig::default();
    cfg.amcl.min_particles = 100;
    cfg.amcl.max_particles = 200;
    cfg.planner.v_samples = 6;
    cfg.planner.w_samples = 6;
    cfg
}

fuzz_target!(|data: &[u8]| {
    let world = world();
    let cfg = config();
    let limits = cfg.robot.limits;
    let mut stack = Stack::new(
        cfg,
        world.grid.clone(),
        world.topo.clone(),
        Pose2::new(1.0, 0.0, 0.0),
    );
    let mut bytes = Bytes { data, at: 0 };
    let mut t = 0.0f64;
    let mut newest = 0.0f64;
    let mut ticks = 0usize;
    while !bytes.done() && ticks < MAX_TICKS {
        let input = match bytes.u8() % 12 {
            0 | 1 => Input::Scan(bytes.scan(&mut t, &mut newest)),
            2 => {
                let stamp = bytes.stamp(&mut t, &mut newest);
                let n = usize::from(bytes.u8());
                let points = (0..n)
                    .map(|_| {
                        [
                            bytes.f32_in(-15.0, 15.0),
                            bytes.f32_in(-15.0, 15.0),
                            bytes.f32_in(-1.0, 2.0),
                        ]
                    })
                    .collect();
                Input::PointCloud { stamp, points }
            }
            3 => {
                let stamp = bytes.stamp(&mut t, &mut newest);
                Input::Odometry(WheelOdometry {
                    stamp,
                    odom_from_base: bytes.pose(),
                    v: bytes.f64_in(-2.0, 2.0),
                    omega: bytes.f64_in(-3.0, 3.0),
                })
            }
            4 => {
                let stamp = bytes.stamp(&mut t, &mut newest);
                Input::Imu(ImuSample {
                    stamp,
                    yaw_rate: bytes.f64_in(-3.0, 3.0),
                    accel_x: bytes.f64_in(-5.0, 5.0),
                })
            }
            5 | 6 => Input::Detections(bytes.detections(&mut t, &mut newest)),
            // Operator inputs, one selector between them so the others keep their share.
            7 => match bytes.u8() % 6 {
                0 | 1 => Input::TagImageTrack(u64::from(bytes.u8() % 8)),
                2 => Input::TagPerson(u64::from(bytes.u8() % 16)),
                3 => Input::TagAtMap {
                    x: bytes.f64_in(-1.0, 6.0),
                    y: bytes.f64_in(-1.0, 3.0),
                },
                4 => Input::OperatorStop,
                _ => Input::OperatorResume,
            },
            8 => Input::TagAtPixel {
                u: bytes.f64_in(-100.0, 1400.0),
                v: bytes.f64_in(-100.0, 800.0),
            },
            9 => Input::InitialPose {
                map_from_base: bytes.pose(),
            },
            _ => {
                let now = bytes.stamp(&mut t, &mut newest);
                let out = stack.tick(now);
                ticks += 1;
                assert!(
                    limits.admits(out.command),
                    "command {:?} at {now:?}",
                    out.command
                );
                // The operator's stop holds whatever else arrives, until a resume.
                if stack.operator_stopped() {
                    assert_eq!(out.command, Twist::STOP, "moving while operator-stopped");
                }
                continue;
            }
        };
        let _ = stack.on_input(input);
    }
    // Long after every input: everything is stale, so the robot must stop (checked where
    // 10⁴ s past the newest stamp is still a different f64).
    let end = newest + 1e4;
    let out = stack.tick(Stamp(end));
    assert!(
        limits.admits(out.command),
        "final command {:?}",
        out.command
    );
    if end > newest {
        assert_eq!(
            out.command,
            Twist::STOP,
            "final tick at {end} must stop the robot"
        );
    }
});
