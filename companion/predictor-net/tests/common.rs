#![allow(dead_code)]
use fafp_predictor_net::features::extract;
use fafp_predictor_net::data::Sample;
use fafp_predictor_net::LearnedPredictor;
use std::path::PathBuf;

pub fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fafp-predictor-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

/// The fast inference path computes what the candle network computes, on each sample.
pub fn assert_fast_matches_candle(p: &LearnedPredictor, samples: &[Sample]) {
    let cfg = &p.meta().config;
    for s in samples {
        let (canon, feats) = extract(&s.history, &s.obstacles, &s.uav_vel, &s.uav_acc, cfg.history, cfg.dt, cfg.max_points).unwrap();
        let (fa, la) = p.forward_candle(&canon, &feats).unwrap();
        let (fb, lb) = p.forward_fast(&canon, &feats);
        for (x, y) in la.iter().zip(&lb) {
            assert!((x - y).abs() < 1e-3, "logit {x} vs {y}");
        }
        for (x, y) in fa.iter().flatten().flatten().zip(fb.iter().flatten().flatten()) {
            assert!((x - y).abs() < 1e-3 * (1.0 + x.abs()), "future {x} vs {y}");
        }
    }
}
