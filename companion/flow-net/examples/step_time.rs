//! Time one training step / forward of a preset on synthetic inputs.
//! `cargo run --release -p fafp-flow-net --example step_time -- compact 32`
use candle_core::{Device, Tensor};
use fafp_flow_net::checkpoint::Model;
use fafp_flow_net::config::{Config, NormStats, Variant};
use fafp_flow_net::features::{aux_dim, fut_dim, hist_dim};
use fafp_flow_net::model::CondBatch;
use fafp_flow_net::optim::AdamW;
use fafp_flow_net::train::{trainable, Stage};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a: Vec<String> = std::env::args().collect();
    let cfg = Config::preset(a.get(1).map(String::as_str).unwrap_or("compact"))?;
    let b: usize = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(32);
    let m = Model::fresh(&cfg, Variant::Base, NormStats::identity(cfg.horizon))?;
    let d = &Device::Cpu;
    let cb = CondBatch {
        obs: Tensor::randn(0f32, 1.0, (b, cfg.obs_points, 4), d)?,
        uav: Tensor::randn(0f32, 1.0, (b, 12), d)?,
        hist: Tensor::randn(0f32, 1.0, (b, cfg.history_tokens(), hist_dim(&cfg)), d)?,
        fut: Tensor::randn(
            0f32,
            1.0,
            (b, cfg.futures, cfg.traj_tokens, fut_dim(&cfg)),
            d,
        )?,
        aux: Tensor::randn(0f32, 1.0, (b, cfg.traj_tokens, aux_dim(&cfg)), d)?,
        reference: Tensor::randn(
            0f32,
            1.0,
            (b, cfg.traj_tokens, 3 * cfg.waypoints_per_token()),
            d,
        )?,
    };
    let x1 = Tensor::randn(
        0f32,
        1.0,
        (b, cfg.traj_tokens, 3 * cfg.waypoints_per_token()),
        d,
    )?;
    let x0 = x1.randn_like(0.0, 1.0)?;
    let lam = Tensor::rand(0f32, 1.0, b, d)?;
    let mut opt = AdamW::new(trainable(&m, Stage::Planner)?, 2e-4, 1e-4, 1.0)?;
    println!(
        "{} params, threads {}",
        m.param_count(),
        candle_core::utils::get_num_threads()
    );
    for i in 0..4 {
        let t0 = std::time::Instant::now();
        let loss = m.net.loss(&cb, &x1, &x0, &lam, None)?;
        let t1 = t0.elapsed();
        let g = loss.backward()?;
        let t2 = t0.elapsed();
        opt.step(&g)?;
        println!(
            "step {i}: fwd {:.0} ms, +bwd {:.0} ms, +opt {:.0} ms",
            t1.as_secs_f64() * 1e3,
            t2.as_secs_f64() * 1e3,
            t0.elapsed().as_secs_f64() * 1e3
        );
    }
    Ok(())
}
