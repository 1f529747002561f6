//! Network part of a replan (one condition + 12 `predict_x1`) in candle vs `fast::FastNet`, per
//! variant: median and p90 over N replans, interleaved so both see the same machine load. Inputs
//! are random (the cost does not depend on them). One core:
//! `RAYON_NUM_THREADS=1 taskset -c 0 cargo run --release -p fafp-flow-net --example fast_replan_time -- 80`
use candle_core::{Device, Tensor};
use fafp_types::rng::Rng;
use fafp_flow_net::batch::cond_batch;
use fafp_flow_net::checkpoint::Model;
use fafp_flow_net::config::{Config, NormStats};
use fafp_flow_net::fast::FastNet;
use fafp_flow_net::features::{aux_dim, fut_dim, hist_dim, CondFeatures, OBS_DIM, UAV_DIM};
use fafp_flow_net::planner::{variant_of, weights_dir, weights_file, PLANNER_NAMES, STEPS};
use std::time::Instant;

fn randn(r: &mut Rng, n: usize) -> Vec<f32> {
    (0..n).map(|_| r.normal() as f32).collect()
}

fn features(cfg: &Config, r: &mut Rng) -> CondFeatures {
    CondFeatures {
        obs: randn(r, cfg.obs_points * OBS_DIM),
        uav: randn(r, UAV_DIM),
        hist: randn(r, cfg.history_tokens() * hist_dim(cfg)),
        fut: randn(r, cfg.futures * cfg.traj_tokens * fut_dim(cfg)),
        aux: randn(r, cfg.traj_tokens * aux_dim(cfg)),
        reference: randn(r, cfg.horizon * 3),
    }
}

/// Euler-style update toward x̂1, so each step sees a new state as in the sampler.
fn step(x: &mut [f32], x1: &[f32], k: usize) {
    let w = 1.0 / (STEPS - k) as f32;
    x.iter_mut().zip(x1).for_each(|(x, y)| *x += (y - *x) * w);
}

fn stats(mut t: Vec<f64>) -> (f64, f64) {
    t.sort_by(|a, b| a.total_cmp(b));
    let k = t.len();
    (t[k / 2], t[(k * 9 / 10).min(k - 1)])
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(80);
    println!(
        "{n} replans of 1 condition + {STEPS} predict_x1, threads={}",
        candle_core::utils::get_num_threads()
    );
    let dev = &Device::Cpu;
    for name in PLANNER_NAMES {
        let variant = variant_of(name).ok_or("unknown planner")?;
        let model = match Model::load(&weights_file(&weights_dir(), name), Some(variant)) {
            Ok(m) => m,
            Err(e) => {
                println!("{name}: {e}\n  → timing a fresh compact net of the same variant");
                let cfg = Config::compact();
                Model::fresh(&cfg, variant, NormStats::identity(cfg.horizon))?
            }
        };
        let (net, cfg) = (&model.net, &model.net.cfg);
        let fast = FastNet::new(net)?;
        let len = fast.state_len();
        let shape = (1, cfg.traj_tokens, 3 * cfg.waypoints_per_token());
        let mut r = Rng::new(5);
        let (mut tc, mut tf, mut tf_cond, mut err) = (vec![], vec![], vec![], 0f32);
        let mut out = vec![0f32; len];
        for i in 0..n + 5 {
            let f = features(cfg, &mut r);
            let x0 = randn(&mut r, len);

            let t0 = Instant::now();
            let cond = net.condition(&cond_batch(cfg, &[&f])?, None, true)?;
            let mut x = x0.clone();
            for k in 0..STEPS {
                let lam = k as f32 / STEPS as f32;
                let x1 = net
                    .predict_x1(
                        &Tensor::from_vec(x.clone(), shape, dev)?,
                        &Tensor::new(&[lam], dev)?,
                        &cond,
                        true,
                    )?
                    .flatten_all()?
                    .to_vec1::<f32>()?;
                step(&mut x, &x1, k);
            }
            let candle = t0.elapsed().as_secs_f64() * 1e3;
            let xc = x;

            let t0 = Instant::now();
            let fc = fast.condition(&f)?;
            let t_cond = t0.elapsed().as_secs_f64() * 1e3;
            let mut x = x0;
            for k in 0..STEPS {
                fast.predict_x1(&fc, &x, k as f32 / STEPS as f32, &mut out)?;
                step(&mut x, &out, k);
            }
            let fast_ms = t0.elapsed().as_secs_f64() * 1e3;
            if i >= 5 {
                tc.push(candle);
                tf.push(fast_ms);
                tf_cond.push(t_cond);
            }
            err = xc
                .iter()
                .zip(&x)
                .fold(err, |e, (a, b)| e.max((a - b).abs()));
        }
        let ((cm, cp), (fm, fp), (fcm, _)) = (stats(tc), stats(tf), stats(tf_cond));
        println!(
            "{name:<13} candle median {cm:.2} ms p90 {cp:.2} | fast median {fm:.2} ms p90 {fp:.2} \
             (condition {fcm:.2}) | speed-up {:.2}× | max |Δx| after {STEPS} steps {err:.1e}",
            cm / fm
        );
    }
    Ok(())
}
