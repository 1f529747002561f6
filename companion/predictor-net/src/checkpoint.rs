//! Checkpoints: `<stem>.safetensors` (weights) + `<stem>.json` (config, normalisation statistics,
//! training summary). Loading checks every tensor's name and shape against the config, so a corrupt
//! or mismatched file is a clear error naming the tensor, never a panic or silent garbage.
use crate::config::Config;
use crate::error::{io_err, NetError, Result};
use crate::model::PredictorNet;
use crate::stats::Stats;
use candle_core::{DType, Device, Tensor};
use candle_nn::{VarBuilder, VarMap};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

pub const META_SCHEMA: &str = "fafp.predictor.v1";

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Meta {
    pub schema: String,
    pub config: Config,
    pub stats: Stats,
    /// Free-form training summary (epochs, losses, wall time); not needed for inference.
    #[serde(default)]
    pub training: Option<serde_json::Value>,
}

/// `weights/predictor` → (`weights/predictor.safetensors`, `weights/predictor.json`).
pub fn paths(stem: &Path) -> (PathBuf, PathBuf) {
    (stem.with_extension("safetensors"), stem.with_extension("json"))
}

pub fn save(varmap: &VarMap, meta: &Meta, stem: &Path) -> Result<()> {
    let (w, j) = paths(stem);
    if let Some(dir) = w.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| io_err(dir, e))?;
    }
    varmap.save(&w).map_err(|e| NetError::Weights { path: w.display().to_string(), reason: e.to_string() })?;
    let text = serde_json::to_string_pretty(meta).map_err(|e| NetError::Parse { path: j.display().to_string(), reason: e.to_string() })?;
    std::fs::write(&j, text).map_err(|e| io_err(&j, e))
}

pub fn load_meta(path: &Path) -> Result<Meta> {
    let text = std::fs::read_to_string(path).map_err(|e| io_err(path, e))?;
    let meta: Meta = serde_json::from_str(&text).map_err(|e| NetError::Parse { path: path.display().to_string(), reason: e.to_string() })?;
    if meta.schema != META_SCHEMA {
        return Err(NetError::Parse { path: path.display().to_string(), reason: format!("schema `{}`, expected `{META_SCHEMA}`", meta.schema) });
    }
    if !meta.stats.is_consistent(meta.config.horizon) {
        return Err(NetError::Parse { path: path.display().to_string(), reason: "normalisation statistics have the wrong lengths or non-finite values".into() });
    }
    Ok(meta)
}

/// Names and shapes the config's model expects.
pub fn expected_shapes(cfg: &Config, stats: &Stats) -> Result<HashMap<String, Vec<usize>>> {
    let vm = VarMap::new();
    let vb = VarBuilder::from_varmap(&vm, DType::F32, &Device::Cpu);
    PredictorNet::new(cfg, stats, vb)?;
    let data = vm.data().lock().map_err(|_| NetError::Input("var map lock poisoned".into()))?;
    Ok(data.iter().map(|(k, v)| (k.clone(), v.dims().to_vec())).collect())
}

/// Load weights for `meta`, verifying names, shapes and finiteness.
pub fn load_weights(path: &Path, meta: &Meta, dev: &Device) -> Result<HashMap<String, Tensor>> {
    let werr = |reason: String| NetError::Weights { path: path.display().to_string(), reason };
    if !path.exists() {
        return Err(werr("file not found".into()));
    }
    let tensors = candle_core::safetensors::load(path, dev).map_err(|e| werr(format!("not a readable safetensors file: {e}")))?;
    let expected = expected_shapes(&meta.config, &meta.stats)?;
    let mut names: Vec<&String> = expected.keys().collect();
    names.sort();
    for name in names {
        let shape = &expected[name];
        let t = tensors.get(name).ok_or_else(|| werr(format!("missing tensor `{name}` (shape {shape:?})")))?;
        if t.dims() != shape.as_slice() {
            return Err(werr(format!("tensor `{name}` has shape {:?}, the config expects {shape:?}", t.dims())));
        }
        if t.dtype() != DType::F32 {
            return Err(werr(format!("tensor `{name}` has dtype {:?}, expected F32", t.dtype())));
        }
        let bad = t.flatten_all()?.to_vec1::<f32>()?.iter().any(|x| !x.is_finite());
        if bad {
            return Err(werr(format!("tensor `{name}` has non-finite values")));
        }
    }
    if let Some(extra) = tensors.keys().find(|k| !expected.contains_key(*k)) {
        return Err(werr(format!("unexpected tensor `{extra}` (not in the config's model)")));
    }
    Ok(tensors)
}

/// Build the network from a checkpoint stem.
pub fn load_net(stem: &Path, dev: &Device) -> Result<(PredictorNet, Meta)> {
    let (tensors, meta) = load_checked(stem, dev)?;
    let vb = VarBuilder::from_tensors(tensors, DType::F32, dev);
    let net = PredictorNet::new(&meta.config, &meta.stats, vb)?;
    Ok((net, meta))
}

/// The checked tensors and metadata of a checkpoint stem.
pub fn load_checked(stem: &Path, dev: &Device) -> Result<(HashMap<String, Tensor>, Meta)> {
    let (w, j) = paths(stem);
    let meta = load_meta(&j)?;
    Ok((load_weights(&w, &meta, dev)?, meta))
}

/// Parameter count of a var map.
pub fn param_count(varmap: &VarMap) -> usize {
    varmap.all_vars().iter().map(|v| v.elem_count()).sum()
}
