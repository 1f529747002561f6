//! The shipped weights (weights/predictor.*) load and give finite, deterministic predictions.
use fafp_plan::predictor::ConstantVelocityPredictor;
use fafp_types::predictor::{Predictor, PredictorInput};
use fafp_types::vehicle::UavState;
use fafp_types::Vec3;
use fafp_predictor_net::{load_default, synthetic};
mod common;

#[test]
fn shipped_weights_load_and_predict_deterministically() {
    let p = load_default().expect("weights/predictor.safetensors + .json must be shipped");
    let cfg = p.meta().config.clone();
    assert_eq!((cfg.history, cfg.horizon, cfg.k), (16, 64, 4));
    let pred: &dyn Predictor = &p;
    let mut err_learned = 0.0;
    let mut err_cv = 0.0;
    for s in synthetic::samples(20, 5, 16, 64, 0.2) {
        let input = PredictorInput { target_history: &s.history, obstacles: &s.obstacles, uav: UavState { position: Vec3::zeros(), velocity: s.uav_vel, acceleration: s.uav_acc }, dt: 0.2, horizon: 64, k: 4 };
        let a = pred.predict(&input).unwrap();
        let b = pred.predict(&input).unwrap();
        assert_eq!(a, b, "prediction is not deterministic");
        assert!(a.is_finite());
        assert_eq!((a.hypotheses.len(), a.hypotheses[0].len(), a.logits.len()), (4, 64, 4));
        // Sorted most confident first.
        assert_eq!(a.best(), 0);
        let ade = |h: &[Vec3]| h.iter().zip(&s.future).map(|(x, y)| (x - y).norm()).sum::<f32>() / 64.0;
        err_learned += ade(&a.hypotheses[0]);
        let c = ConstantVelocityPredictor::default().predict(&input).unwrap();
        err_cv += ade(&c.hypotheses[0]);
    }
    // Sanity, not a benchmark: on clean constant-turn tracks the learned model is in CV's ballpark.
    assert!(err_learned < 3.0 * err_cv + 20.0, "learned {err_learned} vs CV {err_cv}");
    // Fewer hypotheses and shorter horizons are served by truncation; wrong history length is an error.
    let s = &synthetic::samples(1, 6, 16, 64, 0.2)[0];
    let f = pred.predict(&PredictorInput { target_history: &s.history, obstacles: &[], uav: UavState::default(), dt: 0.2, horizon: 32, k: 2 }).unwrap();
    assert_eq!((f.hypotheses.len(), f.hypotheses[0].len()), (2, 32));
    assert!(pred.predict(&PredictorInput { target_history: &s.history[..8], obstacles: &[], uav: UavState::default(), dt: 0.2, horizon: 64, k: 4 }).is_err());
}

/// Closed loop puts the UAV above/below the target (ego z ≠ 0) although the expert data never does;
/// features constant in training are fed as 0, so predictions must stay sane (regression test).
#[test]
fn unseen_vertical_offsets_do_not_blow_up_the_prediction() {
    let p = load_default().expect("shipped weights");
    for s in synthetic::samples(10, 7, 16, 64, 0.2) {
        let h: Vec<Vec3> = s.history.iter().map(|q| q + Vec3::new(0.0, 0.0, 1.5)).collect();
        let input = PredictorInput { target_history: &h, obstacles: &s.obstacles, uav: UavState { position: Vec3::zeros(), velocity: Vec3::new(3.0, 1.0, 0.8), acceleration: Vec3::new(0.0, 0.0, -1.0) }, dt: 0.2, horizon: 64, k: 4 };
        let f = p.predict(&input).unwrap();
        let c = ConstantVelocityPredictor::default().predict(&input).unwrap();
        let end = f.hypotheses[0][63];
        assert!((end - c.hypotheses[0][63]).norm() < 40.0, "learned end {end:?} vs CV {:?}", c.hypotheses[0][63]);
        assert!((end.z - 1.5).abs() < 3.0, "z drifted: {end:?}");
    }
}

/// The fast path (fixed-order matmuls, polynomial exp / ln_1p) computes what the candle network
/// computes with the shipped weights, with a full obstacle cloud.
#[test]
fn fast_path_matches_the_candle_network_on_the_shipped_weights() {
    let p = load_default().expect("shipped weights");
    let cfg = p.meta().config.clone();
    let mut samples = synthetic::samples(6, 13, cfg.history, cfg.horizon, cfg.dt);
    for (i, s) in samples.iter_mut().enumerate() {
        s.obstacles = (0..cfg.max_points).map(|j| Vec3::new((j % 16) as f32 - 8.0 + 0.1 * i as f32, (j / 16) as f32 - 8.0, 1.0)).collect();
    }
    common::assert_fast_matches_candle(&p, &samples);
}
