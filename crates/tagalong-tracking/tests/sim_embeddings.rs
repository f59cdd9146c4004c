//! Calibration of the appearance gates against the simulator's own embedding model
//! (`tagalong-sim-sensors::appearance`, defaults: same-person cos 0.83, different 0.72,
//! look-alike 0.80, noise spreads on). Prints the measured distributions; asserts the
//! defaults separate the same person from others (look-alikes are meant to pass appearance
//! and be refused on position).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use tagalong_sim_sensors::appearance::{AppearanceModel, EmbeddingConfig};
use tagalong_tracking::deepsort::{gallery_distance, AppearanceMetric, DeepSortConfig};
use tagalong_tracking::target::{appearance_score, TargetConfig};

fn pct(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q) as usize]
}

#[test]
fn default_gates_separate_the_simulators_people() {
    let model = AppearanceModel::new(EmbeddingConfig::default());
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let people: Vec<Vec<f32>> = (0..10).map(|_| model.sample_identity(&mut rng)).collect();
    let lookalike = model.sample_lookalike(&people[0], &mut rng);
    let gallery: Vec<Vec<f32>> = (0..100)
        .map(|_| model.observe(&people[0], 1.0, &mut rng))
        .collect();
    let g = || gallery.iter().map(|v| v.as_slice());
    let cfg = DeepSortConfig::default();
    let tcfg = TargetConfig::default();
    let (mut same_d, mut other_d, mut look_d) = (Vec::new(), Vec::new(), Vec::new());
    let (mut same_s, mut other_s, mut look_s) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..200 {
        let obs = |t: &[f32], rng: &mut ChaCha8Rng| -> Vec<Vec<f32>> {
            (0..5).map(|_| model.observe(t, 1.0, rng)).collect()
        };
        for (truth, d, s) in [
            (&people[0], &mut same_d, &mut same_s),
            (&people[1 + (i % 9)], &mut other_d, &mut other_s),
            (&lookalike, &mut look_d, &mut look_s),
        ] {
            let f = obs(truth, &mut rng);
            let refs: Vec<&[f32]> = f.iter().map(|v| v.as_slice()).collect();
            d.push(gallery_distance(AppearanceMetric::Centroid, g(), &f[0]).unwrap());
            s.push(appearance_score(&refs, g(), tcfg.top_k).unwrap());
        }
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    println!(
        "centroid distance: same mean {:.3} p99 {:.3} | other mean {:.3} p1 {:.3} | look-alike mean {:.3}",
        mean(&same_d), pct(&mut same_d, 0.99), mean(&other_d), pct(&mut other_d, 0.01), mean(&look_d)
    );
    println!(
        "top-{} score: same mean {:.3} p1 {:.3} | other mean {:.3} p99 {:.3} | look-alike mean {:.3}",
        tcfg.top_k, mean(&same_s), pct(&mut same_s, 0.01), mean(&other_s), pct(&mut other_s, 0.99), mean(&look_s)
    );
    for q in [0.01, 0.05, 0.1, 0.5, 0.9, 0.95, 0.99] {
        println!(
            "q{q:.2}: dist same {:.3} other {:.3} look {:.3} | score same {:.3} other {:.3} look {:.3}",
            pct(&mut same_d, q), pct(&mut other_d, q), pct(&mut look_d, q),
            pct(&mut same_s, q), pct(&mut other_s, q), pct(&mut look_s, q)
        );
    }
    let frac = |v: &[f64], f: &dyn Fn(f64) -> bool| {
        v.iter().filter(|&&x| f(x)).count() as f64 / v.len() as f64
    };
    let gate = cfg.max_cosine_distance;
    let (same_rej, other_acc) = (frac(&same_d, &|d| d > gate), frac(&other_d, &|d| d <= gate));
    println!("DeepSORT gate {gate}: same rejected {same_rej:.3}, others accepted {other_acc:.3}");
    assert!(same_rej < 0.15 && other_acc < 0.15);
    let th = tcfg.min_appearance;
    let (same_rej, other_acc) = (frac(&same_s, &|s| s < th), frac(&other_s, &|s| s >= th));
    println!("re-acquisition threshold {th}: same rejected {same_rej:.3}, others accepted {other_acc:.3}");
    assert!(same_rej < 0.02 && other_acc < 0.05);
}
