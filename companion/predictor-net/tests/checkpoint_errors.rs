//! Corrupt or mismatched weights give a clear error naming the tensor / shape, never a panic.
mod common;
use candle_core::{DType, Device, Tensor};
use candle_nn::{VarBuilder, VarMap};
use fafp_predictor_net::checkpoint::{paths, save, Meta, META_SCHEMA};
use fafp_predictor_net::model::PredictorNet;
use fafp_predictor_net::stats::Stats;
use fafp_predictor_net::{Config, LearnedPredictor};
use std::path::PathBuf;

fn saved(name: &str) -> (PathBuf, VarMap, Meta) {
    let cfg = Config::tiny();
    let stats = Stats::identity(cfg.horizon);
    let vm = VarMap::new();
    PredictorNet::new(&cfg, &stats, VarBuilder::from_varmap(&vm, DType::F32, &Device::Cpu)).unwrap();
    let meta = Meta { schema: META_SCHEMA.into(), config: cfg, stats, training: None };
    let stem = common::tmp(name).join("predictor");
    save(&vm, &meta, &stem).unwrap();
    (stem, vm, meta)
}

fn err(stem: &std::path::Path) -> String {
    match LearnedPredictor::load(stem) {
        Ok(_) => panic!("loading should fail"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn good_checkpoint_loads() {
    let (stem, ..) = saved("good");
    LearnedPredictor::load(&stem).unwrap();
}

#[test]
fn truncated_file_is_a_clear_error() {
    let (stem, ..) = saved("corrupt");
    let (w, _) = paths(&stem);
    let bytes = std::fs::read(&w).unwrap();
    std::fs::write(&w, &bytes[..bytes.len() / 2]).unwrap();
    let e = err(&stem);
    assert!(e.contains("safetensors") && e.contains("predictor.safetensors"), "{e}");
}

#[test]
fn mismatched_config_names_the_tensor_and_shape() {
    let (stem, _, mut meta) = saved("mismatch");
    meta.config.d_model = 24;
    let (_, j) = paths(&stem);
    std::fs::write(&j, serde_json::to_string(&meta).unwrap()).unwrap();
    let e = err(&stem);
    assert!(e.contains("tensor `") && e.contains("shape"), "{e}");
}

#[test]
fn missing_and_extra_tensors_are_named() {
    let (stem, vm, meta) = saved("missing");
    let (w, _) = paths(&stem);
    let mut t: std::collections::HashMap<String, Tensor> = vm.data().lock().unwrap().iter().map(|(k, v)| (k.clone(), v.as_tensor().clone())).collect();
    t.remove("head.logit.weight");
    candle_core::safetensors::save(&t, &w).unwrap();
    let e = err(&stem);
    assert!(e.contains("missing tensor `head.logit.weight`"), "{e}");
    let mut t2 = t.clone();
    t2.insert("head.logit.weight".into(), Tensor::zeros((meta.config.k, meta.config.d_head), DType::F32, &Device::Cpu).unwrap());
    t2.insert("bogus".into(), Tensor::zeros(3, DType::F32, &Device::Cpu).unwrap());
    candle_core::safetensors::save(&t2, &w).unwrap();
    let e = err(&stem);
    assert!(e.contains("unexpected tensor `bogus`"), "{e}");
}

#[test]
fn non_finite_weights_and_bad_json_are_rejected() {
    let (stem, vm, _) = saved("nan");
    let (w, j) = paths(&stem);
    let mut t: std::collections::HashMap<String, Tensor> = vm.data().lock().unwrap().iter().map(|(k, v)| (k.clone(), v.as_tensor().clone())).collect();
    let shape = t["norm_f.weight"].dims().to_vec();
    t.insert("norm_f.weight".into(), Tensor::full(f32::NAN, shape, &Device::Cpu).unwrap());
    candle_core::safetensors::save(&t, &w).unwrap();
    assert!(err(&stem).contains("norm_f.weight"));
    std::fs::write(&j, "{not json").unwrap();
    assert!(err(&stem).contains("predictor.json"));
}
