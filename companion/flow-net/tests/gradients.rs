//! Every trainable parameter receives a non-zero gradient (candle's fused ops would silently
//! pass none), for each variant; the adapter stage leaves the base untouched.
mod common;
use candle_core::{Device, Tensor};
use fafp_flow_net::batch::{cond_batch, target_batch};
use fafp_flow_net::checkpoint::Model;
use fafp_flow_net::config::{Config, NormStats, Variant};
use fafp_flow_net::train::{trainable, Stage};

fn check(variant: Variant, stage: Stage) {
    let cfg = Config::tiny();
    let model = Model::fresh(&cfg, variant, NormStats::identity(cfg.horizon)).unwrap();
    let samples: Vec<_> = (0..4).map(|i| common::sample(&cfg, i)).collect();
    let refs: Vec<_> = samples.iter().collect();
    let cb = cond_batch(&cfg, &refs.iter().map(|s| &s.cond).collect::<Vec<_>>()).unwrap();
    let x1 = target_batch(&cfg, &model.norm, &refs).unwrap();
    let x0 = x1.randn_like(0.0, 1.0).unwrap();
    let lam = Tensor::new(&[0.1f32, 0.4, 0.7, 0.9], &Device::Cpu).unwrap();
    let keep = Tensor::ones((4, 1, 1), candle_core::DType::F32, &Device::Cpu).unwrap();
    let loss = model.net.loss(&cb, &x1, &x0, &lam, Some(&keep)).unwrap();
    let grads = loss.backward().unwrap();
    let params = trainable(&model, stage).unwrap();
    assert!(!params.is_empty());
    let mut missing = vec![];
    for (name, var) in &params {
        match grads.get(var.as_tensor()) {
            Some(g)
                if g.abs()
                    .unwrap()
                    .sum_all()
                    .unwrap()
                    .to_scalar::<f32>()
                    .unwrap()
                    > 0.0 => {}
            _ => missing.push(name.clone()),
        }
    }
    assert!(
        missing.is_empty(),
        "{variant:?}: no gradient for {missing:?}"
    );
    if stage == Stage::Adapter {
        assert!(params.iter().all(|(n, _)| n.starts_with("adapter.")));
        assert!(model.param_count() > params.iter().map(|(_, v)| v.elem_count()).sum::<usize>());
    }
}

#[test]
fn base_gets_gradients_everywhere() {
    check(Variant::Base, Stage::Planner);
}

#[test]
fn vpred_gets_gradients_everywhere() {
    check(Variant::Vpred, Stage::Planner);
}

#[test]
fn adapter_params_get_gradients() {
    check(Variant::Adapter, Stage::Adapter);
}

#[test]
fn presets_build_with_expected_sizes() {
    let c = Config::compact();
    assert_eq!((c.d_model, c.layers, c.heads, c.traj_tokens, c.obs_tokens(), c.cond_tokens()), (128, 4, 4, 16, 32, 41));
    let p = Config::paper();
    assert_eq!((p.d_model, p.layers, p.heads, p.traj_tokens, p.obs_tokens()), (256, 6, 8, 64, 128));
    let m = Model::fresh(&c, Variant::Base, NormStats::identity(64)).unwrap();
    assert_eq!(m.param_count(), 1_172_428, "compact incl. the follow-prior token bias MLP");
    let m = Model::fresh(&p, Variant::Adapter, NormStats::identity(64)).unwrap();
    assert!(m.param_count() > 6_000_000);
    assert!(Config::preset("huge").is_err());
}
