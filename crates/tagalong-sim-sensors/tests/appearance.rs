use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use tagalong_sim_sensors::appearance::cosine;
use tagalong_sim_sensors::{AppearanceModel, EmbeddingConfig};

fn mean_std(x: &[f64]) -> (f64, f64) {
    let m = x.iter().sum::<f64>() / x.len() as f64;
    (
        m,
        (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / x.len() as f64).sqrt(),
    )
}

fn percentile(x: &[f64], q: f64) -> f64 {
    let mut s = x.to_vec();
    s.sort_by(f64::total_cmp);
    s[((s.len() - 1) as f64 * q) as usize]
}

struct Pairs {
    same: Vec<f64>,
    different: Vec<f64>,
    lookalike: Vec<f64>,
}

fn sample_pairs(model: &AppearanceModel, n: usize, seed: u64) -> Pairs {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut p = Pairs {
        same: vec![],
        different: vec![],
        lookalike: vec![],
    };
    for _ in 0..n {
        let a = model.sample_identity(&mut rng);
        let b = model.sample_identity(&mut rng);
        let l = model.sample_lookalike(&a, &mut rng);
        let (a1, a2) = (
            model.observe(&a, 1.0, &mut rng),
            model.observe(&a, 1.0, &mut rng),
        );
        let b1 = model.observe(&b, 1.0, &mut rng);
        let l1 = model.observe(&l, 1.0, &mut rng);
        p.same.push(cosine(&a1, &a2));
        p.different.push(cosine(&a1, &b1));
        p.lookalike.push(cosine(&a2, &l1));
    }
    p
}

#[test]
fn embedding_calibration_matches_the_target_cosines_with_overlap() {
    let cfg = EmbeddingConfig::default();
    let model = AppearanceModel::new(cfg.clone());
    let p = sample_pairs(&model, 4000, 1);
    let (ms, ss) = mean_std(&p.same);
    let (md, sd) = mean_std(&p.different);
    let (ml, sl) = mean_std(&p.lookalike);
    println!("sigma0 {:.4}", model.sigma0());
    println!("same {ms:.4}±{ss:.4} different {md:.4}±{sd:.4} lookalike {ml:.4}±{sl:.4}");
    assert!((ms - cfg.same_person_cos).abs() < 0.02, "same {ms}");
    assert!(
        (md - cfg.different_person_cos).abs() < 0.02,
        "different {md}"
    );
    assert!((ml - cfg.lookalike_cos).abs() < 0.02, "lookalike {ml}");
    // The two distributions overlap as a real embedder's do: a fixed threshold cannot
    // separate them.
    let same_p5 = percentile(&p.same, 0.05);
    let diff_p95 = percentile(&p.different, 0.95);
    println!("same p5 {same_p5:.4} different p95 {diff_p95:.4}");
    assert!(diff_p95 > same_p5, "no overlap");
    // ...but the embedding still carries identity.
    assert!(ms - md > sd.max(ss));
}

#[test]
fn calibration_follows_the_config() {
    let cfg = EmbeddingConfig {
        dim: 64,
        same_person_cos: 0.9,
        different_person_cos: 0.5,
        lookalike_cos: 0.85,
        ..EmbeddingConfig::default()
    };
    let model = AppearanceModel::new(cfg.clone());
    let p = sample_pairs(&model, 2000, 2);
    let (ms, _) = mean_std(&p.same);
    let (md, _) = mean_std(&p.different);
    let (ml, _) = mean_std(&p.lookalike);
    assert!(
        (ms - 0.9).abs() < 0.02 && (md - 0.5).abs() < 0.02 && (ml - 0.85).abs() < 0.02,
        "{ms} {md} {ml}"
    );
}

#[test]
fn occlusion_makes_observations_noisier() {
    let model = AppearanceModel::new(EmbeddingConfig::default());
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let (mut full, mut half) = (vec![], vec![]);
    for _ in 0..1000 {
        let t = model.sample_identity(&mut rng);
        let a = model.observe(&t, 1.0, &mut rng);
        full.push(cosine(&a, &model.observe(&t, 1.0, &mut rng)));
        half.push(cosine(&a, &model.observe(&t, 0.4, &mut rng)));
    }
    let (mf, _) = mean_std(&full);
    let (mh, _) = mean_std(&half);
    assert!(mf - mh > 0.05, "full {mf} partial {mh}");
}

#[test]
fn every_vector_is_unit_norm_even_from_malformed_truth() {
    let model = AppearanceModel::new(EmbeddingConfig::default());
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let unit = |v: &[f32]| {
        v.len() == 128
            && v.iter().all(|x| x.is_finite())
            && ((v.iter().map(|&x| (x as f64).powi(2)).sum::<f64>()).sqrt() - 1.0).abs() < 1e-4
    };
    let id = model.sample_identity(&mut rng);
    assert!(unit(&id));
    assert!(unit(&model.sample_lookalike(&id, &mut rng)));
    for bad in [
        vec![],
        vec![f32::NAN; 128],
        vec![0.0; 128],
        vec![f32::INFINITY, 1.0],
        vec![1.0; 300],
    ] {
        assert!(unit(&model.observe(&bad, 1.0, &mut rng)));
        assert!(unit(&model.observe(&bad, f64::NAN, &mut rng)));
        assert!(unit(&model.sample_lookalike(&bad, &mut rng)));
    }
    // A hostile config still builds a working model.
    let odd = AppearanceModel::new(EmbeddingConfig {
        dim: 0,
        same_person_cos: f64::NAN,
        different_person_cos: 2.0,
        lookalike_cos: -1.0,
        identity_spread: f64::INFINITY,
        observation_noise_spread: f64::NAN,
        occlusion_noise_gain: -3.0,
    });
    let v = odd.observe(&odd.sample_identity(&mut rng), 0.5, &mut rng);
    assert!(v.iter().all(|x| x.is_finite()) && !v.is_empty());
}

#[test]
fn same_seed_gives_the_same_embeddings() {
    let model = AppearanceModel::new(EmbeddingConfig::default());
    let run = |seed| {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let t = model.sample_identity(&mut rng);
        (
            model.observe(&t, 0.7, &mut rng),
            model.sample_lookalike(&t, &mut rng),
        )
    };
    assert_eq!(run(5), run(5));
    assert_ne!(run(5), run(6));
}
