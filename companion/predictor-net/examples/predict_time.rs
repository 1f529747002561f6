//! Median time of one learned prediction on one thread (features + network), on synthetic inputs
//! with a full obstacle cloud: `cargo run --release -p fafp-predictor-net --example predict_time`.
use fafp_types::predictor::{Predictor, PredictorInput};
use fafp_types::vehicle::UavState;
use fafp_types::Vec3;
use fafp_predictor_net::features::extract;
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let p = fafp_predictor_net::load_default()?;
    let cfg = p.meta().config.clone();
    let mut s = fafp_predictor_net::synthetic::samples(1, 5, cfg.history, cfg.horizon, cfg.dt).remove(0);
    s.obstacles = (0..cfg.max_points).map(|i| Vec3::new((i % 16) as f32 - 8.0, (i / 16) as f32 - 8.0, 1.0)).collect();
    let input = PredictorInput { target_history: &s.history, obstacles: &s.obstacles, uav: UavState::default(), dt: cfg.dt, horizon: cfg.horizon, k: cfg.k };
    let (canon, feats) = extract(&s.history, &s.obstacles, &s.uav_vel, &s.uav_acc, cfg.history, cfg.dt, cfg.max_points)?;
    let time = |f: &mut dyn FnMut()| median((0..300).map(|_| { let t = Instant::now(); f(); t.elapsed().as_secs_f64() * 1e6 }).collect());
    let full = time(&mut || { let _ = p.predict(&input); });
    let net = time(&mut || { let _ = p.forward_fast(&canon, &feats); });
    let feat = time(&mut || { let _ = extract(&s.history, &s.obstacles, &s.uav_vel, &s.uav_acc, cfg.history, cfg.dt, cfg.max_points); });
    let candle = if std::env::var_os("FAST_ONLY").is_some() { for _ in 0..3000 { let _ = p.forward_fast(&canon, &feats); } 0.0 } else { time(&mut || { let _ = p.forward_candle(&canon, &feats); }) };
    println!("median µs over 300 calls, one thread: predict {full:.0}, network (fast path) {net:.0}, features {feat:.0}, candle network {candle:.0}");
    Ok(())
}
