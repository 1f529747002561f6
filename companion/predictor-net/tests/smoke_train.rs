//! CI does not retrain: a few steps on synthetic records must lower the loss and write a loadable
//! checkpoint.
mod common;
use fafp_types::predictor::{Predictor, PredictorInput};
use fafp_types::vehicle::UavState;
use fafp_predictor_net::data::prepare_all;
use fafp_predictor_net::train::{train, TrainEvent, TrainOptions};
use fafp_predictor_net::{synthetic, Config, LearnedPredictor};

#[test]
fn a_few_steps_lower_the_loss() {
    let cfg = Config::tiny();
    let tr = prepare_all(&synthetic::samples(64, 2, cfg.history, cfg.horizon, cfg.dt), &cfg).unwrap();
    let va = prepare_all(&synthetic::samples(16, 3, cfg.history, cfg.horizon, cfg.dt), &cfg).unwrap();
    let stem = common::tmp("smoke").join("p");
    let opts = TrainOptions { epochs: 6, epoch_steps: 4, batch: 16, lr: 3e-3, ..Default::default() };
    let mut losses = vec![];
    let rep = train(&cfg, &tr, &va, &opts, &stem, &mut |e| {
        if let TrainEvent::Step { loss, .. } = e {
            losses.push(loss)
        }
    })
    .unwrap();
    assert_eq!(rep.steps, 24);
    // (Validation after epoch 1 is not a baseline: with multi-threaded float reductions epoch 1 is
    // sometimes already the best of six, so the check is on the training loss.)
    assert!(rep.epochs.iter().all(|e| e.val.loss.is_finite()));
    let head: f64 = losses[..4].iter().sum::<f64>() / 4.0;
    let tail: f64 = losses[losses.len() - 4..].iter().sum::<f64>() / 4.0;
    assert!(tail < head, "train loss did not decrease: {head} -> {tail}");
    // The best checkpoint loads and predicts.
    let p = LearnedPredictor::load(&stem).unwrap();
    let s = &synthetic::samples(1, 9, cfg.history, cfg.horizon, cfg.dt)[0];
    let f = p.predict(&PredictorInput { target_history: &s.history, obstacles: &s.obstacles, uav: UavState::default(), dt: cfg.dt, horizon: cfg.horizon, k: cfg.k }).unwrap();
    assert!(f.is_finite());
    assert_eq!((f.hypotheses.len(), f.hypotheses[0].len()), (cfg.k, cfg.horizon));
    // The fast inference path computes what the candle network computes.
    common::assert_fast_matches_candle(&p, &synthetic::samples(4, 11, cfg.history, cfg.horizon, cfg.dt));
}
