//! Save/load round trip; corrupt, mismatched and missing weight files give clear errors naming
//! the file / tensor / shape; fused inference matches the training path.
mod common;
use candle_core::{DType, Device, Tensor};
use fafp_plan::flow::Denoiser;
use fafp_types::planner::Planner;
use fafp_flow_net::checkpoint::{sidecar_path, Model};
use fafp_flow_net::config::{Config, NormStats, Variant};
use fafp_flow_net::FlowPlanner;
use std::collections::HashMap;
use std::sync::Arc;

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("fafp-flow-net-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn saved(variant: Variant, dir: &std::path::Path) -> std::path::PathBuf {
    let cfg = Config::tiny();
    let m = Model::fresh(&cfg, variant, NormStats::identity(cfg.horizon)).unwrap();
    let p = dir.join("m.safetensors");
    m.save(&p, serde_json::json!({"test": true})).unwrap();
    p
}

#[test]
fn round_trip_gives_identical_plans() {
    let dir = tmp("rt");
    let p = saved(Variant::Adapter, &dir);
    let a = Arc::new(Model::load(&p, Some(Variant::Adapter)).unwrap());
    let b = Arc::new(Model::load(&p, None).unwrap());
    let s = common::scenario(3, 64);
    let pa = FlowPlanner::from_model("flow-adapter", a)
        .unwrap()
        .plan(&common::input(&s, 7))
        .unwrap();
    let pb = FlowPlanner::from_model("flow-adapter", b)
        .unwrap()
        .plan(&common::input(&s, 7))
        .unwrap();
    assert_eq!(pa, pb);
    assert!(Model::load(&p, Some(Variant::Base))
        .unwrap_err()
        .to_string()
        .contains("variant"));
}

/// A half-precision copy (how a large preset ships) loads, widened to F32, and plans within the
/// F16 rounding of the original; other dtypes are refused with the tensor's name.
#[test]
fn half_precision_file_loads_and_other_dtypes_are_refused() {
    let dir = tmp("f16");
    let p = saved(Variant::Adapter, &dir);
    let t = candle_core::safetensors::load(&p, &Device::Cpu).unwrap();
    let half: HashMap<String, Tensor> = t.iter().map(|(k, v)| (k.clone(), v.to_dtype(DType::F16).unwrap())).collect();
    let ph = dir.join("half.safetensors");
    candle_core::safetensors::save(&half, &ph).unwrap();
    std::fs::copy(sidecar_path(&p), sidecar_path(&ph)).unwrap();
    let s = common::scenario(3, 64);
    let plan = |path: &std::path::Path| {
        let m = Arc::new(Model::load(path, Some(Variant::Adapter)).unwrap());
        FlowPlanner::from_model("flow-adapter", m).unwrap().plan(&common::input(&s, 7)).unwrap()
    };
    let (full, widened) = (plan(&p), plan(&ph));
    let worst = full.iter().zip(&widened).map(|(a, b)| (a - b).norm()).fold(0.0f32, f32::max);
    assert!(worst > 0.0 && worst < 0.05, "F16 copy plans {worst} m away from the F32 original");
    let ints: HashMap<String, Tensor> = t.iter().map(|(k, v)| (k.clone(), v.to_dtype(DType::I64).unwrap())).collect();
    candle_core::safetensors::save(&ints, &ph).unwrap();
    let e = Model::load(&ph, None).unwrap_err().to_string();
    assert!(e.contains("I64") && e.contains("expected F32"), "{e}");
}

#[test]
fn corrupt_file_is_a_clear_error() {
    let dir = tmp("corrupt");
    let p = saved(Variant::Base, &dir);
    std::fs::write(&p, b"this is not a safetensors file").unwrap();
    let e = Model::load(&p, None).unwrap_err().to_string();
    assert!(
        e.contains("m.safetensors") && e.contains("not a readable safetensors"),
        "{e}"
    );
}

#[test]
fn mismatched_shape_names_the_tensor() {
    let dir = tmp("shape");
    let p = saved(Variant::Base, &dir);
    let mut t = candle_core::safetensors::load(&p, &Device::Cpu).unwrap();
    t.insert(
        "head.weight".into(),
        Tensor::zeros((5, 7), DType::F32, &Device::Cpu).unwrap(),
    );
    candle_core::safetensors::save(&t, &p).unwrap();
    let e = Model::load(&p, None).unwrap_err().to_string();
    assert!(e.contains("`head.weight`") && e.contains("[5, 7]"), "{e}");
    // Missing tensor.
    t.remove("head.weight");
    candle_core::safetensors::save(&t, &p).unwrap();
    let e = Model::load(&p, None).unwrap_err().to_string();
    assert!(e.contains("`head.weight`") && e.contains("missing"), "{e}");
    // Extra tensor.
    let mut t2: HashMap<String, Tensor> =
        candle_core::safetensors::load(saved(Variant::Base, &dir), &Device::Cpu).unwrap();
    t2.insert(
        "bogus".into(),
        Tensor::zeros(3, DType::F32, &Device::Cpu).unwrap(),
    );
    candle_core::safetensors::save(&t2, &p).unwrap();
    let e = Model::load(&p, None).unwrap_err().to_string();
    assert!(e.contains("`bogus`"), "{e}");
}

#[test]
fn missing_files_are_clear_errors() {
    let dir = tmp("missing");
    let e = FlowPlanner::load("flow-base", &dir)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("flow-base.safetensors") && e.contains("not found"), "{e}");
    let p = saved(Variant::Base, &dir);
    std::fs::remove_file(&p).unwrap();
    let e = Model::load(&p, None).unwrap_err().to_string();
    assert!(e.contains("not found") && e.contains("FAFP_WEIGHTS"), "{e}");
    let p = saved(Variant::Base, &dir);
    std::fs::write(sidecar_path(&p), "{").unwrap();
    assert!(Model::load(&p, None)
        .unwrap_err()
        .to_string()
        .contains("sidecar"));
}

#[test]
fn fused_inference_matches_training_path() {
    for variant in [Variant::Base, Variant::Vpred, Variant::Adapter] {
        let cfg = Config::tiny();
        let m = Model::fresh(&cfg, variant, NormStats::identity(cfg.horizon)).unwrap();
        let s = common::sample(&cfg, 5);
        let cb = fafp_flow_net::batch::cond_batch(&cfg, &[&s.cond]).unwrap();
        let x = Tensor::randn(
            0f32,
            1.0,
            (1, cfg.traj_tokens, 3 * cfg.waypoints_per_token()),
            &Device::Cpu,
        )
        .unwrap();
        let lam = Tensor::new(&[0.3f32], &Device::Cpu).unwrap();
        let run = |fused| {
            m.net
                .predict_x1(&x, &lam, &m.net.condition(&cb, None, fused).unwrap(), fused)
                .unwrap()
        };
        let d = (run(true) - run(false))
            .unwrap()
            .abs()
            .unwrap()
            .max_all()
            .unwrap()
            .to_scalar::<f32>()
            .unwrap();
        assert!(
            d < 1e-4,
            "{variant:?}: fused vs training path differ by {d}"
        );
    }
}

#[test]
fn denoiser_rejects_bad_input() {
    let cfg = Config::tiny();
    let m = Arc::new(Model::fresh(&cfg, Variant::Base, NormStats::identity(cfg.horizon)).unwrap());
    let mut p = FlowPlanner::from_model("flow-base", m).unwrap();
    let s = common::scenario(1, 64);
    let d = p.denoiser();
    assert!(d
        .predict_clean(&[fafp_types::Vec3::zeros(); 64], 0.0)
        .is_err());
    d.condition(&common::input(&s, 1)).unwrap();
    assert!(d
        .predict_clean(&[fafp_types::Vec3::zeros(); 10], 0.0)
        .is_err());
    let mut bad = [fafp_types::Vec3::zeros(); 64];
    bad[3].x = f32::NAN;
    assert!(d.predict_clean(&bad, 0.0).is_err());
}
