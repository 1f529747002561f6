//! Synthetic predictor records (constant-turn-rate targets) for smoke tests; no files needed.
use crate::data::Sample;
use fafp_types::rng::Rng;
use fafp_types::Vec3;

pub fn samples(n: usize, seed: u64, history: usize, horizon: usize, dt: f32) -> Vec<Sample> {
    let mut rng = Rng::new(seed);
    (0..n)
        .map(|i| {
            let speed = rng.uniform_f32(0.8, 2.5);
            let omega = rng.uniform_f32(-0.4, 0.4);
            let mut th = rng.uniform_f32(-3.1, 3.1);
            let mut p = Vec3::new(rng.uniform_f32(2.0, 8.0), rng.uniform_f32(-2.0, 2.0), 0.0);
            let mut track = Vec::with_capacity(history + horizon);
            for _ in 0..history + horizon {
                track.push(p);
                th += omega * dt;
                p += Vec3::new(th.cos(), th.sin(), 0.0) * speed * dt;
            }
            let obstacles = (0..24).map(|_| Vec3::new(rng.uniform_f32(-10.0, 10.0), rng.uniform_f32(-10.0, 10.0), rng.uniform_f32(0.0, 3.0))).collect();
            Sample {
                scene_id: format!("synthetic-{seed}"),
                replan: i,
                history: track[..history].to_vec(),
                future: track[history..].to_vec(),
                obstacles,
                uav_vel: Vec3::new(rng.uniform_f32(-1.0, 1.0), rng.uniform_f32(-1.0, 1.0), 0.0),
                uav_acc: Vec3::zeros(),
                dt,
            }
        })
        .collect()
}
