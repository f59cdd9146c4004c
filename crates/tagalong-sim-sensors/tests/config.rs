use tagalong_sim_sensors::{CameraConfig, LidarConfig, SensorsConfig};

#[test]
fn empty_config_is_the_documented_defaults() {
    let cfg: SensorsConfig = serde_json::from_str("{}").unwrap();
    assert_eq!(cfg, SensorsConfig::default());
    let l = &cfg.lidar;
    assert_eq!(
        (l.rate_hz, l.beams, l.range_min, l.range_max),
        (10.0, 720, 0.1, 30.0)
    );
    assert_eq!(
        (l.range_noise_std, l.dropout_prob, l.mount_x),
        (0.01, 0.005, 0.0)
    );
    assert_eq!(l.angle_min, -std::f64::consts::PI);
    let c = &cfg.camera;
    assert_eq!(
        (
            c.rate_hz,
            c.latency_s,
            c.max_range_m,
            c.min_visible_fraction
        ),
        (16.2, 0.06, 12.0, 0.35)
    );
    assert_eq!(
        (c.box_jitter_px, c.miss_prob_near, c.miss_prob_far),
        (4.0, 0.03, 0.25)
    );
    assert_eq!((c.false_positives_per_frame, c.person_class_id), (0.05, 0));
    assert_eq!(
        (
            c.embedding.dim,
            c.embedding.same_person_cos,
            c.embedding.different_person_cos
        ),
        (128, 0.83, 0.72)
    );
    assert_eq!(
        (cfg.odometry.rate_hz, cfg.odometry.scale_error_std),
        (50.0, 0.01)
    );
    assert_eq!(cfg.imu.rate_hz, 100.0);
}

#[test]
fn config_overrides_only_what_it_names_and_rejects_unknown_fields() {
    let cfg: SensorsConfig =
        serde_json::from_str(r#"{"lidar": {"beams": 360}, "camera": {"embedding": {"dim": 64}}}"#)
            .unwrap();
    assert_eq!(
        cfg.lidar,
        LidarConfig {
            beams: 360,
            ..LidarConfig::default()
        }
    );
    assert_eq!(cfg.camera.embedding.dim, 64);
    assert_eq!(cfg.camera.rate_hz, CameraConfig::default().rate_hz);
    assert!(serde_json::from_str::<SensorsConfig>(r#"{"lidar": {"beam": 360}}"#).is_err());
    assert!(serde_json::from_str::<SensorsConfig>(r#"{"sonar": {}}"#).is_err());
    let back: SensorsConfig = serde_json::from_str(&serde_json::to_string(&cfg).unwrap()).unwrap();
    assert_eq!(back, cfg);
}
