//! Weights (safetensors) + sidecar JSON (config, variant, normalisation statistics, tensor shapes,
//! training record) stored side by side, so inference is built from exactly what was trained.
//! Loading checks every tensor's name and shape and reports the first mismatch by name.
use crate::config::{Config, NormStats, Variant};
use crate::error::{io_err, FlowNetError, Result};
use crate::model::FlowNet;
use candle_core::{DType, Device, Tensor};
use candle_nn::{VarBuilder, VarMap};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

pub const SIDECAR_FORMAT: &str = "fafp.flownet.v1";

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sidecar {
    pub format: String,
    pub variant: Variant,
    pub config: Config,
    pub norm: NormStats,
    /// Tensor name → shape, as written.
    pub tensors: BTreeMap<String, Vec<usize>>,
    /// Free-form training record (stage, epochs, losses, wall time).
    #[serde(default)]
    pub training: serde_json::Value,
}

/// `foo.safetensors` → `foo.json`.
pub fn sidecar_path(weights: &Path) -> PathBuf {
    weights.with_extension("json")
}

/// A network with its trainable variables (training) or just loaded (inference).
pub struct Model {
    pub net: FlowNet,
    pub varmap: VarMap,
    pub norm: NormStats,
}

impl std::fmt::Debug for Model {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "Model({} {}, {} params)",
            self.net.cfg.preset,
            self.net.variant.as_str(),
            self.param_count()
        )
    }
}

impl Model {
    pub fn fresh(cfg: &Config, variant: Variant, norm: NormStats) -> Result<Self> {
        cfg.validate()?;
        norm.validate(cfg.horizon)?;
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
        let net = FlowNet::new(cfg, variant, vb)?;
        Ok(Model { net, varmap, norm })
    }

    pub fn param_count(&self) -> usize {
        self.varmap.all_vars().iter().map(|v| v.elem_count()).sum()
    }

    pub fn tensors(&self) -> HashMap<String, Tensor> {
        self.varmap
            .data()
            .lock()
            .map(|m| {
                m.iter()
                    .map(|(k, v)| (k.clone(), v.as_tensor().clone()))
                    .collect()
            })
            .unwrap_or_default()
    }

    pub fn save(&self, weights: &Path, training: serde_json::Value) -> Result<()> {
        let tensors = self.tensors();
        if let Some(dir) = weights.parent() {
            std::fs::create_dir_all(dir).map_err(|e| io_err(dir, e))?;
        }
        let tmp = weights.with_extension("safetensors.tmp");
        candle_core::safetensors::save(&tensors, &tmp)?;
        std::fs::rename(&tmp, weights).map_err(|e| io_err(weights, e))?;
        let side = Sidecar {
            format: SIDECAR_FORMAT.into(),
            variant: self.net.variant,
            config: self.net.cfg.clone(),
            norm: self.norm.clone(),
            tensors: tensors
                .iter()
                .map(|(k, t)| (k.clone(), t.dims().to_vec()))
                .collect(),
            training,
        };
        let sp = sidecar_path(weights);
        let text = serde_json::to_string_pretty(&side).map_err(|e| FlowNetError::Sidecar {
            path: sp.display().to_string(),
            reason: e.to_string(),
        })?;
        std::fs::write(&sp, text).map_err(|e| io_err(&sp, e))
    }

    /// Load weights + sidecar; `expect` checks the variant.
    pub fn load(weights: &Path, expect: Option<Variant>) -> Result<Self> {
        if !weights.exists() {
            return Err(FlowNetError::WeightFile {
                path: weights.display().to_string(),
                reason: "not found (train it with `companion train`, or set FAFP_WEIGHTS to the weights folder)".into(),
            });
        }
        let side = read_sidecar(weights)?;
        if let Some(v) = expect {
            if side.variant != v {
                return Err(FlowNetError::Sidecar {
                    path: sidecar_path(weights).display().to_string(),
                    reason: format!(
                        "variant `{}`, expected `{}`",
                        side.variant.as_str(),
                        v.as_str()
                    ),
                });
            }
        }
        let model = Model::fresh(&side.config, side.variant, side.norm.clone()).map_err(|e| {
            FlowNetError::Sidecar {
                path: sidecar_path(weights).display().to_string(),
                reason: e.to_string(),
            }
        })?;
        model.load_tensors(weights, None)?;
        Ok(model)
    }

    /// Copy tensors from a weight file into this model's variables. With `only`, only variables
    /// whose name passes the filter are required (and taken); otherwise the file must match exactly.
    pub fn load_tensors(&self, weights: &Path, only: Option<&dyn Fn(&str) -> bool>) -> Result<()> {
        let path = weights.display().to_string();
        if !weights.exists() {
            return Err(FlowNetError::WeightFile { path, reason: "not found (train it with `companion train`, or set FAFP_WEIGHTS to the weights folder)".into() });
        }
        let file = candle_core::safetensors::load(weights, &Device::Cpu).map_err(|e| {
            FlowNetError::WeightFile {
                path: path.clone(),
                reason: format!("not a readable safetensors file: {e}"),
            }
        })?;
        let vars = self
            .varmap
            .data()
            .lock()
            .map_err(|_| FlowNetError::WeightFile {
                path: path.clone(),
                reason: "variable map poisoned".into(),
            })?;
        if only.is_none() {
            if let Some(extra) = file.keys().filter(|k| !vars.contains_key(*k)).min() {
                return Err(FlowNetError::Tensor {
                    path,
                    tensor: extra.clone(),
                    reason: "present in the file but not in the model (config/variant mismatch)"
                        .into(),
                });
            }
        }
        let mut names: Vec<&String> = vars
            .keys()
            .filter(|k| only.map(|f| f(k)).unwrap_or(true))
            .collect();
        names.sort();
        for name in names {
            let var = &vars[name];
            let t = file.get(name).ok_or_else(|| FlowNetError::Tensor {
                path: path.clone(),
                tensor: name.clone(),
                reason: format!("missing (model expects shape {:?})", var.dims()),
            })?;
            if t.dims() != var.dims() {
                return Err(FlowNetError::Tensor {
                    path: path.clone(),
                    tensor: name.clone(),
                    reason: format!(
                        "shape {:?} in the file, model expects {:?}",
                        t.dims(),
                        var.dims()
                    ),
                });
            }
            // Half-precision files (a large preset shipped at half the size) are widened on load.
            let t = match t.dtype() {
                DType::F32 => t.clone(),
                DType::F16 | DType::BF16 => t.to_dtype(DType::F32)?,
                other => {
                    return Err(FlowNetError::Tensor {
                        path: path.clone(),
                        tensor: name.clone(),
                        reason: format!("dtype {other:?}, expected F32 (or F16 / BF16)"),
                    })
                }
            };
            let s = t.sum_all()?.to_scalar::<f32>()?;
            if !s.is_finite() {
                return Err(FlowNetError::Tensor {
                    path: path.clone(),
                    tensor: name.clone(),
                    reason: "contains non-finite values".into(),
                });
            }
            var.set(&t)?;
        }
        Ok(())
    }
}

pub fn read_sidecar(weights: &Path) -> Result<Sidecar> {
    let sp = sidecar_path(weights);
    let err = |reason: String| FlowNetError::Sidecar {
        path: sp.display().to_string(),
        reason,
    };
    let text = std::fs::read_to_string(&sp)
        .map_err(|e| err(format!("cannot read ({e}); it must sit beside the weights")))?;
    let side: Sidecar = serde_json::from_str(&text).map_err(|e| err(format!("not valid: {e}")))?;
    if side.format != SIDECAR_FORMAT {
        return Err(err(format!(
            "format `{}`, expected `{SIDECAR_FORMAT}`",
            side.format
        )));
    }
    side.config.validate().map_err(|e| err(e.to_string()))?;
    side.norm
        .validate(side.config.horizon)
        .map_err(|e| err(e.to_string()))?;
    Ok(side)
}
