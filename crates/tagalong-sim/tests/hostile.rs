//! Hostile scenario files: every sensor and robot field is range-checked where the file is
//! loaded (NaN, ±inf, negatives, sizes that would exhaust memory), a device named as a file
//! is refused, and the `[[faults]]` entries are validated and act on the sensor delivery as
//! documented (dropout, freeze, nan, time_jump).

use tagalong_core::Twist;
use tagalong_sim::{FaultKind, FaultSensor, FaultSpec, Scenario, SensorPayload, Simulator};

fn err(text: &str) -> String {
    Scenario::from_toml_str(text, "h.toml")
        .unwrap_err()
        .to_string()
}

#[test]
fn sensor_fields_out_of_range_name_the_field() {
    // The case: `fx = nan` used to mean the target was never seen, exit 0.
    assert_eq!(
        err("[sensors.camera.intrinsics]\nfx = nan\n"),
        "h.toml: sensors.camera.intrinsics.fx: must be a number in (0, 100000], got NaN"
    );
    assert!(err("[sensors.camera.intrinsics]\nfy = -inf\n")
        .starts_with("h.toml: sensors.camera.intrinsics.fy"));
    assert!(err("[sensors.lidar]\nbeams = 1000000000000\n")
        .starts_with("h.toml: sensors.lidar.beams: must be a whole number in [1, 10000]"));
    assert!(err("[sensors.lidar]\nbeams = 0\n").starts_with("h.toml: sensors.lidar.beams"));
    assert!(err("[sensors.camera.embedding]\ndim = 4000000000\n")
        .starts_with("h.toml: sensors.camera.embedding.dim: must be a whole number in [1, 4096]"));
    assert!(err("[sensors.lidar]\nrange_noise_std = -0.5\n")
        .starts_with("h.toml: sensors.lidar.range_noise_std"));
    assert!(err("[sensors.lidar]\ndropout_prob = 1.5\n")
        .starts_with("h.toml: sensors.lidar.dropout_prob"));
    assert!(err("[sensors.odometry]\nslip_noise_std = inf\n")
        .starts_with("h.toml: sensors.odometry.slip_noise_std"));
    assert!(err("[sensors.imu]\ngyro_noise_std = nan\n")
        .starts_with("h.toml: sensors.imu.gyro_noise_std"));
    assert!(err("[sensors.camera]\nmax_range_m = 0\n")
        .starts_with("h.toml: sensors.camera.max_range_m"));
    assert!(err("[sensors.camera]\nfalse_positives_per_frame = 1e12\n")
        .starts_with("h.toml: sensors.camera.false_positives_per_frame"));
}

#[test]
fn robot_limits_and_durations_are_bounded() {
    // The case: `robot.limits` accepted 1e300.
    assert_eq!(
        err("[robot.limits]\nv_max = 1e300\n"),
        "h.toml: robot.limits.v_max: must be in [0.001, 5], got 1e300"
    );
    assert!(err("[robot.limits]\nomega_max = nan\n").contains("robot.limits.omega_max"));
    assert!(
        err("[robot.limits]\naccel_v = -1\n").contains("robot.limits.accel_v: must be positive")
    );
    assert!(err("duration_s = 1e9\n").starts_with("h.toml: duration_s: must be in"));
    assert!(err("duration_s = nan\n").starts_with("h.toml: duration_s"));
    assert!(err("[crowd]\nrespawn_radius_m = 1e300\n")
        .contains("crowd.respawn_radius_m: must be at most 1000000"));
    assert!(
        err("[robot.start]\nkind = \"pose\"\nx = 1e300\ny = 0\ntheta = 0\n")
            .contains("robot.start.x")
    );
}

#[test]
fn a_device_named_as_a_scenario_file_is_refused() {
    let e = Scenario::load(std::path::Path::new("/dev/zero"))
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("/dev/zero: cannot read scenario: not a regular file"),
        "{e}"
    );
}

#[test]
fn faults_are_validated_like_the_rest() {
    let f = |body: &str| format!("duration_s = 60.0\n[[faults]]\n{body}\n");
    let ok = Scenario::from_toml_str(
        &f("kind = \"time_jump\"\nsensor = \"imu\"\nstart_s = 5\nduration_s = 1\njump_s = -2"),
        "f.toml",
    )
    .unwrap();
    assert_eq!(
        ok.faults,
        vec![FaultSpec {
            kind: FaultKind::TimeJump,
            sensor: FaultSensor::Imu,
            start_s: 5.0,
            duration_s: 1.0,
            jump_s: -2.0
        }]
    );
    let back = Scenario::from_toml_str(&ok.to_toml_string(), "again.toml").unwrap();
    assert_eq!(back, ok);
    assert!(err(&f(
        "kind = \"melt\"\nsensor = \"imu\"\nstart_s = 5\nduration_s = 1"
    ))
    .contains("faults"));
    assert!(err(&f(
        "kind = \"dropout\"\nsensor = \"radar\"\nstart_s = 5\nduration_s = 1"
    ))
    .contains("faults"));
    assert_eq!(
        err(&f(
            "kind = \"dropout\"\nsensor = \"lidar\"\nstart_s = 61\nduration_s = 1"
        )),
        "h.toml: faults[0].start_s: must be in [0, 60], got 61"
    );
    assert!(err(&f(
        "kind = \"dropout\"\nsensor = \"lidar\"\nstart_s = 1\nduration_s = nan"
    ))
    .starts_with("h.toml: faults[0].duration_s"));
    assert!(err(&f(
        "kind = \"dropout\"\nsensor = \"lidar\"\nstart_s = 1\nduration_s = 0"
    ))
    .starts_with("h.toml: faults[0].duration_s"));
    assert_eq!(
        err(&f(
            "kind = \"nan\"\nsensor = \"camera\"\nstart_s = 1\nduration_s = 2\njump_s = 1"
        )),
        "h.toml: faults[0].jump_s: only a time_jump fault takes jump_s"
    );
    assert!(err(&f(
        "kind = \"time_jump\"\nsensor = \"camera\"\nstart_s = 1\nduration_s = 2"
    ))
    .starts_with("h.toml: faults[0].jump_s: a time_jump needs a non-zero jump_s"));
    assert!(err(&f(
        "kind = \"dropout\"\nsensor = \"lidar\"\nstart_s = 1\nduration_s = 2\nextra = 1"
    ))
    .contains("unknown field"));
}

/// Every message a run of `secs` s delivers, with its capture time.
fn run(faults: Vec<FaultSpec>, secs: f64) -> Vec<(f64, SensorPayload)> {
    let s = Scenario {
        duration_s: secs,
        faults,
        ..Scenario::builtin("follow-visible").unwrap()
    };
    s.validate("t").unwrap();
    let world = s.resolve_world().unwrap();
    let mut sim = Simulator::new(&s, world, 3).unwrap();
    let mut out = Vec::new();
    while !sim.is_done() {
        let now = sim.now().secs() + sim.dt();
        for m in sim.step(Twist::STOP) {
            out.push((now, m.payload));
        }
    }
    out
}

fn fault(kind: FaultKind, sensor: FaultSensor, jump_s: f64) -> FaultSpec {
    FaultSpec {
        kind,
        sensor,
        start_s: 1.0,
        duration_s: 1.0,
        jump_s,
    }
}

fn in_window(t: f64) -> bool {
    (1.0..2.0).contains(&t)
}

#[test]
fn faults_act_on_the_named_sensor_in_their_window_only() {
    let clean = run(Vec::new(), 3.0);
    // Dropout: no scans in the window, everything else unchanged.
    let dropped = run(
        vec![fault(FaultKind::Dropout, FaultSensor::Lidar, 0.0)],
        3.0,
    );
    let scans = |m: &[(f64, SensorPayload)], window: bool| {
        m.iter()
            .filter(|(t, p)| matches!(p, SensorPayload::Scan(_)) && in_window(*t) == window)
            .count()
    };
    assert!(scans(&clean, true) >= 9, "{}", scans(&clean, true));
    assert_eq!(scans(&dropped, true), 0);
    assert_eq!(scans(&dropped, false), scans(&clean, false));
    let others = |m: &[(f64, SensorPayload)]| {
        m.iter()
            .filter(|(_, p)| !matches!(p, SensorPayload::Scan(_)))
            .cloned()
            .collect::<Vec<_>>()
    };
    assert_eq!(others(&dropped), others(&clean));

    // Freeze: odometry repeats the last message from before the window.
    let frozen = run(
        vec![fault(FaultKind::Freeze, FaultSensor::Odometry, 0.0)],
        3.0,
    );
    let odom: Vec<_> = frozen
        .iter()
        .filter_map(|(t, p)| match p {
            SensorPayload::Odometry(o) => Some((*t, *o)),
            _ => None,
        })
        .collect();
    let before = odom.iter().rev().find(|(t, _)| *t < 1.0).unwrap().1;
    let during: Vec<_> = odom.iter().filter(|(t, _)| in_window(*t)).collect();
    assert!(during.len() >= 40);
    assert!(during.iter().all(|(_, o)| *o == before));
    assert!(odom.iter().any(|(t, o)| *t >= 2.0 && o.stamp.secs() >= 2.0));

    // NaN: every IMU number in the window is NaN, and only there.
    let poisoned = run(vec![fault(FaultKind::Nan, FaultSensor::Imu, 0.0)], 3.0);
    for (t, p) in &poisoned {
        if let SensorPayload::Imu(m) = p {
            assert_eq!(
                in_window(*t),
                m.yaw_rate.is_nan() && m.accel_x.is_nan(),
                "{t}"
            );
        }
    }
    let nan_scans = run(vec![fault(FaultKind::Nan, FaultSensor::Lidar, 0.0)], 3.0);
    assert!(nan_scans
        .iter()
        .any(|(t, p)| matches!(p, SensorPayload::Scan(s)
        if in_window(*t) && s.ranges.iter().all(|r| r.is_nan()))));

    // Time jump: camera stamps in the window run 5 s behind; delivery order is unchanged.
    let jumped = run(
        vec![fault(FaultKind::TimeJump, FaultSensor::Camera, -5.0)],
        3.0,
    );
    let frames: Vec<_> = jumped
        .iter()
        .filter_map(|(_, p)| match p {
            SensorPayload::Detections(f, _) => Some(f.stamp.secs()),
            _ => None,
        })
        .collect();
    let clean_frames: Vec<_> = clean
        .iter()
        .filter_map(|(_, p)| match p {
            SensorPayload::Detections(f, _) => Some(f.stamp.secs()),
            _ => None,
        })
        .collect();
    assert_eq!(frames.len(), clean_frames.len());
    let mut shifted = 0;
    for (a, b) in frames.iter().zip(&clean_frames) {
        if in_window(*b) {
            assert!((a - (b - 5.0)).abs() < 1e-9);
            shifted += 1;
        } else {
            assert_eq!(a, b);
        }
    }
    assert!(shifted >= 14, "{shifted}");
}

mod random_faults {
    use super::*;
    use proptest::prelude::*;

    fn kind() -> impl Strategy<Value = FaultKind> {
        prop::sample::select(vec![
            FaultKind::Dropout,
            FaultKind::Freeze,
            FaultKind::Nan,
            FaultKind::TimeJump,
        ])
    }

    fn sensor() -> impl Strategy<Value = FaultSensor> {
        prop::sample::select(vec![
            FaultSensor::Lidar,
            FaultSensor::Camera,
            FaultSensor::Odometry,
            FaultSensor::Imu,
        ])
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

        /// Any valid mix of overlapping faults runs to the end without a panic, delivers in
        /// time order, and never touches the ground truth.
        #[test]
        fn any_valid_faults_run_and_leave_the_truth_alone(
            faults in prop::collection::vec(
                (kind(), sensor(), 0.0f64..2.0, 0.01f64..2.0, -3600.0f64..3600.0), 0..6),
        ) {
            let faults: Vec<FaultSpec> = faults
                .into_iter()
                .map(|(kind, sensor, start_s, duration_s, j)| FaultSpec {
                    kind,
                    sensor,
                    start_s,
                    duration_s,
                    jump_s: if kind == FaultKind::TimeJump { if j == 0.0 { 1.0 } else { j } } else { 0.0 },
                })
                .collect();
            let s = Scenario { duration_s: 2.0, faults, ..Scenario::builtin("follow-visible").unwrap() };
            prop_assert!(s.validate("p").is_ok());
            let clean = Scenario { faults: Vec::new(), ..s.clone() };
            let mut a = Simulator::new(&s, s.resolve_world().unwrap(), 5).unwrap();
            let mut b = Simulator::new(&clean, clean.resolve_world().unwrap(), 5).unwrap();
            let mut last = f64::NEG_INFINITY;
            while !a.is_done() {
                for m in a.step(Twist::STOP) {
                    prop_assert!(m.deliver_at.secs() >= last);
                    last = m.deliver_at.secs();
                }
                b.step(Twist::STOP);
                prop_assert_eq!(a.truth(), b.truth());
            }
        }
    }
}
