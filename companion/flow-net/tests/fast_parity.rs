//! `fast::FastNet` computes what the candle model computes (fused inference path), for every
//! variant, on random-init tiny nets and on the shipped weights; bad input is an error.
mod common;
use candle_core::{Device, Tensor};
use fafp_types::rng::Rng;
use fafp_flow_net::batch::cond_batch;
use fafp_flow_net::checkpoint::Model;
use fafp_flow_net::config::{Config, NormStats, Variant};
use fafp_flow_net::fast::FastNet;
use fafp_flow_net::features::CondFeatures;
use fafp_flow_net::planner::{variant_of, weights_dir, weights_file, PLANNER_NAMES};

const TOL: f32 = 1e-4;

fn randn(r: &mut Rng, n: usize) -> Vec<f32> {
    (0..n).map(|_| r.normal() as f32).collect()
}

/// A scenario's features with noise on every entry (so no input is structurally zero).
fn features(cfg: &Config, seed: u64) -> CondFeatures {
    let mut c = common::sample(cfg, seed).cond;
    let mut r = Rng::new(1000 + seed);
    for v in [
        &mut c.obs,
        &mut c.uav,
        &mut c.hist,
        &mut c.fut,
        &mut c.aux,
        &mut c.reference,
    ] {
        v.iter_mut().for_each(|x| *x += 0.1 * r.normal() as f32);
    }
    c
}

/// Largest |fast − candle| over several conditions × flow states × λ (0 and 1 included).
fn max_error(model: &Model) -> f32 {
    let net = &model.net;
    let cfg = &net.cfg;
    let fast = FastNet::new(net).unwrap();
    let (t, w3) = (cfg.traj_tokens, 3 * cfg.waypoints_per_token());
    let mut r = Rng::new(7);
    let mut worst = 0f32;
    for seed in 0..3 {
        let f = features(cfg, seed);
        let cond = net
            .condition(&cond_batch(cfg, &[&f]).unwrap(), None, true)
            .unwrap();
        let fc = fast.condition(&f).unwrap();
        for lam in [0.0, 1.0, r.uniform_f32(0.0, 1.0), r.uniform_f32(0.0, 1.0)] {
            let x = randn(&mut r, t * w3);
            let want = net
                .predict_x1(
                    &Tensor::from_vec(x.clone(), (1, t, w3), &Device::Cpu).unwrap(),
                    &Tensor::new(&[lam], &Device::Cpu).unwrap(),
                    &cond,
                    true,
                )
                .unwrap()
                .flatten_all()
                .unwrap()
                .to_vec1::<f32>()
                .unwrap();
            let mut got = vec![0f32; fast.state_len()];
            fast.predict_x1(&fc, &x, lam, &mut got).unwrap();
            for (a, b) in got.iter().zip(&want) {
                assert!(a.is_finite(), "non-finite fast output");
                worst = worst.max((a - b).abs());
            }
        }
    }
    worst
}

fn tiny(variant: Variant) -> Model {
    // α_max 1 instead of 0.015, so an adapter-path mismatch is not hidden by a tiny residual scale.
    let cfg = Config {
        adapter_alpha_max: 1.0,
        ..Config::tiny()
    };
    Model::fresh(&cfg, variant, NormStats::identity(cfg.horizon)).unwrap()
}

#[test]
fn tiny_random_init_matches_candle() {
    for v in [Variant::Base, Variant::Vpred, Variant::Adapter] {
        let e = max_error(&tiny(v));
        eprintln!("tiny {v:?}: max |fast − candle| = {e:.2e}");
        assert!(e <= TOL, "{v:?}: max |fast − candle| = {e:e}");
    }
}

#[test]
fn shipped_weights_match_candle() {
    for name in PLANNER_NAMES {
        let variant = variant_of(name).unwrap();
        let model = Model::load(&weights_file(&weights_dir(), name), Some(variant))
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let e = max_error(&model);
        eprintln!("{name}: max |fast − candle| = {e:.2e}");
        assert!(e <= TOL, "{name}: max |fast − candle| = {e:e}");
    }
}

#[test]
fn repeated_calls_and_own_scratch_agree_bitwise() {
    let model = tiny(Variant::Adapter);
    let fast = FastNet::new(&model.net).unwrap();
    let fc = fast.condition(&features(&model.net.cfg, 0)).unwrap();
    let x = randn(&mut Rng::new(3), fast.state_len());
    let mut a = vec![0f32; fast.state_len()];
    let mut b = a.clone();
    fast.predict_x1(&fc, &x, 0.3, &mut a).unwrap();
    fast.predict_x1(&fc, &x, 0.9, &mut b).unwrap();
    fast.predict_x1(&fc, &x, 0.3, &mut b).unwrap();
    assert_eq!(a, b);
    fast.predict_x1_with(&fc, &x, 0.3, &mut b, &mut fast.scratch())
        .unwrap();
    assert_eq!(a, b);
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let model = tiny(Variant::Base);
    let fast = FastNet::new(&model.net).unwrap();
    let f = features(&model.net.cfg, 0);
    let fc = fast.condition(&f).unwrap();
    let n = fast.state_len();
    let x = vec![0.1f32; n];
    let mut out = vec![0f32; n];

    let mut bad = x.clone();
    bad[5] = f32::NAN;
    assert!(fast.predict_x1(&fc, &bad, 0.5, &mut out).is_err());
    bad[5] = f32::INFINITY;
    assert!(fast.predict_x1(&fc, &bad, 0.5, &mut out).is_err());
    assert!(fast.predict_x1(&fc, &x, f32::NAN, &mut out).is_err());
    assert!(fast.predict_x1(&fc, &x[1..], 0.5, &mut out).is_err());
    assert!(fast.predict_x1(&fc, &x, 0.5, &mut out[1..]).is_err());

    let mut g = f.clone();
    g.fut[3] = f32::NAN;
    assert!(fast.condition(&g).is_err());
    let mut g = f.clone();
    g.reference[0] = f32::NEG_INFINITY;
    assert!(fast.condition(&g).is_err());
    let mut g = f.clone();
    g.obs.pop();
    assert!(fast.condition(&g).is_err());

    // A condition from a differently shaped network is rejected, not indexed out of range.
    let other = tiny(Variant::Adapter);
    let other_fast = FastNet::new(&other.net).unwrap();
    let oc = other_fast.condition(&f).unwrap();
    assert!(fast.predict_x1(&oc, &x, 0.5, &mut out).is_err());
    assert!(fast.predict_x1(&fc, &x, 0.5, &mut out).is_ok());
}
