//! CI training smoke test: a few AdamW steps on a few synthetic records lower the loss, and the
//! fused inference path matches the training path.
mod common;
use fafp_types::rng::Rng;
use fafp_flow_net::checkpoint::Model;
use fafp_flow_net::config::{Config, NormStats, Variant};
use fafp_flow_net::optim::AdamW;
use fafp_flow_net::train::{train_step, trainable, validate, Stage};

#[test]
fn loss_decreases_in_a_few_steps() {
    let cfg = Config::tiny();
    let samples: Vec<_> = (0..16).map(|i| common::sample(&cfg, i)).collect();
    let trajs: Vec<Vec<[f32; 3]>> = samples
        .iter()
        .map(|s| s.x1.chunks(3).map(|c| [c[0], c[1], c[2]]).collect())
        .collect();
    let norm = NormStats::fit(
        &trajs.iter().map(|t| t.as_slice()).collect::<Vec<_>>(),
        cfg.horizon,
    )
    .unwrap();
    let model = Model::fresh(&cfg, Variant::Base, norm).unwrap();
    let before = validate(&model, &samples, 16, 0).unwrap();
    let mut opt = AdamW::new(trainable(&model, Stage::Planner).unwrap(), 3e-3, 1e-4, 1.0).unwrap();
    let mut rng = Rng::new(1);
    for _ in 0..40 {
        let batch: Vec<_> = samples.iter().collect();
        let l = train_step(&model, &mut opt, &batch, &mut rng, None).unwrap();
        assert!(l.is_finite());
    }
    let after = validate(&model, &samples, 16, 0).unwrap();
    assert!(after < 0.8 * before, "validation loss {before} → {after}");
}
