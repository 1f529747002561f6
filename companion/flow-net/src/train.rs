//! Training loop for both stages: `planner` (base x-pred or v-pred, all parameters) and `adapter`
//! (gated adapter only; base loaded from its weights and frozen). AdamW, global-norm clipping,
//! validation every epoch on fixed noise draws, model selection on validation loss, resumable
//! checkpoints (weights + optimizer moments + state), and a wall-clock budget.
use crate::batch::{cond_batch, target_batch};
use crate::checkpoint::{read_sidecar, Model};
use crate::config::{AdapterFuture, Config, NormStats, Prior, Variant};
use crate::data::{load_split, Sample};
use crate::error::{io_err, FlowNetError, Result};
use crate::model::is_adapter_param;
use crate::optim::AdamW;
use candle_core::{Device, Tensor, Var};
use fafp_types::predictor::Predictor;
use fafp_types::rng::Rng;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    Planner,
    Adapter,
}

fn d_lr() -> f64 {
    2e-4
}
fn d_wd() -> f64 {
    1e-4
}
fn d_clip() -> f64 {
    1.0
}
fn d_true() -> bool {
    true
}

/// A training run (JSON file given to `companion train … --config`).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// Architecture preset (compact | paper | tiny); the adapter stage takes the base's config.
    #[serde(default)]
    pub preset: Option<String>,
    /// base | vpred (planner stage); ignored for the adapter stage.
    #[serde(default)]
    pub variant: Option<Variant>,
    /// Expert data folder (split.json + scenes/).
    pub data: PathBuf,
    /// More expert folders with the same scenes' split, e.g. DAgger records (`companion data
    /// --driver flow-base`); their train / val records join `data`'s.
    #[serde(default)]
    pub extra_data: Vec<PathBuf>,
    /// Planner stage: start from these weights (and keep their normalisation statistics) instead
    /// of a fresh network, e.g. to fine-tune on DAgger records.
    #[serde(default)]
    pub init_weights: Option<PathBuf>,
    /// Selected weights (best validation loss) are written here (+ sidecar .json).
    pub out: PathBuf,
    /// Resumable checkpoints.
    pub checkpoint_dir: PathBuf,
    /// Adapter stage: frozen base planner weights.
    #[serde(default)]
    pub base_weights: Option<PathBuf>,
    pub batch_size: usize,
    pub epochs: usize,
    /// Optimizer steps per epoch (0 = one pass over the training records).
    #[serde(default)]
    pub steps_per_epoch: usize,
    #[serde(default = "d_lr")]
    pub lr: f64,
    #[serde(default = "d_wd")]
    pub weight_decay: f64,
    #[serde(default = "d_clip")]
    pub grad_clip: f64,
    /// Stop (after validating) once this much wall time has been spent (0 = no limit).
    #[serde(default)]
    pub max_wall_minutes: f64,
    /// Stop (after validating) after this many optimiser steps in all (0 = no limit), e.g. to give
    /// two architectures the same number of updates.
    #[serde(default)]
    pub max_steps: usize,
    /// Validation records used per epoch (0 = all).
    #[serde(default)]
    pub val_records: usize,
    #[serde(default)]
    pub seed: u64,
    /// Scenes per split to load (0 = all; for smoke runs).
    #[serde(default)]
    pub max_scenes: usize,
    #[serde(default = "d_true")]
    pub resume: bool,
    /// The target predictor whose futures condition the network (`learned` or
    /// `constant-velocity`): the caller resolves the name and passes the predictor to [`run`].
    #[serde(default = "d_predictor")]
    pub predictor: String,
    /// Adapter stage: the future the adapter reads (default: the most confident hypothesis);
    /// stored in the adapter's config, so inference builds the same features.
    #[serde(default)]
    pub adapter_future: Option<AdapterFuture>,
    /// Planner stage: the normalisation centre, in place of the preset's (`follow`, the
    /// obstacle-blind follow prior, or `none`: whole trajectories, the anchor ablation). The
    /// adapter stage takes its base's.
    #[serde(default)]
    pub prior: Option<Prior>,
}

fn d_predictor() -> String {
    "learned".into()
}

impl TrainConfig {
    pub fn from_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| io_err(path, e))?;
        serde_json::from_str(&text)
            .map_err(|e| FlowNetError::Config(format!("{}: {e}", path.display())))
    }
}

/// Progress sink (the app wires a progress bar; tests use [`Silent`]).
pub trait Progress {
    fn start(&mut self, _total_steps: u64, _msg: &str) {}
    fn step(&mut self, _loss: f32) {}
    fn epoch(&mut self, _e: &EpochRecord) {}
    fn log(&mut self, _msg: &str) {}
}
pub struct Silent;
impl Progress for Silent {}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct EpochRecord {
    pub epoch: usize,
    pub steps: usize,
    pub train_loss: f32,
    pub val_loss: f32,
    pub selected: bool,
    pub wall_s: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TrainState {
    pub epoch: usize,
    pub step: usize,
    pub best_val: f32,
    pub best_epoch: usize,
    pub wall_s: f64,
    pub history: Vec<EpochRecord>,
}

#[derive(Clone, Debug, Serialize)]
pub struct TrainReport {
    pub stage: String,
    pub variant: String,
    pub preset: String,
    pub params_total: usize,
    pub params_trained: usize,
    pub train_records: usize,
    pub val_records: usize,
    pub state: TrainState,
    pub ms_per_step: f64,
    pub out: PathBuf,
}

/// Mean loss over `samples` on fixed per-sample noise draws (comparable across epochs).
pub fn validate(model: &Model, samples: &[Sample], batch: usize, seed: u64) -> Result<f32> {
    let cfg = &model.net.cfg;
    let (mut total, mut n) = (0f64, 0usize);
    for (ci, chunk) in samples.chunks(batch.max(1)).enumerate() {
        let refs: Vec<&Sample> = chunk.iter().collect();
        let mut rng = Rng::derive(seed, &[0x7a1, ci as u64]);
        let (x0, lam) = draw_noise(cfg, refs.len(), &mut rng)?;
        let loss = model.net.loss(
            &cond_batch(cfg, &refs.iter().map(|s| &s.cond).collect::<Vec<_>>())?,
            &target_batch(cfg, &model.norm, &refs)?,
            &x0,
            &lam,
            None,
        )?;
        total += loss.to_scalar::<f32>()? as f64 * refs.len() as f64;
        n += refs.len();
    }
    Ok((total / n.max(1) as f64) as f32)
}

fn draw_noise(cfg: &Config, b: usize, rng: &mut Rng) -> Result<(Tensor, Tensor)> {
    let w3 = 3 * cfg.waypoints_per_token();
    let x0: Vec<f32> = (0..b * cfg.traj_tokens * w3)
        .map(|_| rng.normal() as f32)
        .collect();
    let lam: Vec<f32> = (0..b).map(|_| rng.f64() as f32).collect();
    Ok((
        Tensor::from_vec(x0, (b, cfg.traj_tokens, w3), &Device::Cpu)?,
        Tensor::from_vec(lam, b, &Device::Cpu)?,
    ))
}

/// One optimizer step on `batch`; returns the loss.
pub fn train_step(
    model: &Model,
    opt: &mut AdamW,
    batch: &[&Sample],
    rng: &mut Rng,
    future_dropout: Option<f32>,
) -> Result<f32> {
    let cfg = &model.net.cfg;
    let (x0, lam) = draw_noise(cfg, batch.len(), rng)?;
    let keep = match future_dropout {
        Some(p) => Some(Tensor::from_vec(
            batch
                .iter()
                .map(|_| if rng.f64() < p as f64 { 0f32 } else { 1.0 })
                .collect::<Vec<_>>(),
            (batch.len(), 1, 1),
            &Device::Cpu,
        )?),
        None => None,
    };
    let cb = cond_batch(cfg, &batch.iter().map(|s| &s.cond).collect::<Vec<_>>())?;
    let loss = model.net.loss(
        &cb,
        &target_batch(cfg, &model.norm, batch)?,
        &x0,
        &lam,
        keep.as_ref(),
    )?;
    let grads = loss.backward()?;
    opt.step(&grads)?;
    Ok(loss.to_scalar::<f32>()?)
}

/// Trainable variables of a model for a stage.
pub fn trainable(model: &Model, stage: Stage) -> Result<Vec<(String, Var)>> {
    let vars = model
        .varmap
        .data()
        .lock()
        .map_err(|_| FlowNetError::Config("variable map poisoned".into()))?;
    Ok(vars
        .iter()
        .filter(|(k, _)| stage == Stage::Planner || is_adapter_param(k))
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect())
}

fn save_checkpoint(dir: &Path, model: &Model, opt: &AdamW, state: &TrainState) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| io_err(dir, e))?;
    model.save(
        &dir.join("last.safetensors"),
        serde_json::to_value(state).unwrap_or_default(),
    )?;
    let mut t = std::collections::HashMap::new();
    for (i, (name, _)) in opt.params.iter().enumerate() {
        t.insert(format!("m.{name}"), opt.m[i].as_tensor().clone());
        t.insert(format!("v.{name}"), opt.v[i].as_tensor().clone());
    }
    t.insert("t".to_string(), Tensor::new(&[opt.t as f32], &Device::Cpu)?);
    candle_core::safetensors::save(&t, dir.join("optimizer.safetensors"))?;
    let sp = dir.join("state.json");
    std::fs::write(&sp, serde_json::to_string_pretty(state).unwrap_or_default())
        .map_err(|e| io_err(&sp, e))
}

fn load_checkpoint(dir: &Path, model: &Model, opt: &mut AdamW) -> Result<Option<TrainState>> {
    let sp = dir.join("state.json");
    if !sp.exists() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&sp).map_err(|e| io_err(&sp, e))?;
    let state: TrainState = serde_json::from_str(&text)
        .map_err(|e| FlowNetError::Config(format!("{}: {e}", sp.display())))?;
    model.load_tensors(&dir.join("last.safetensors"), None)?;
    let op = dir.join("optimizer.safetensors");
    let t = candle_core::safetensors::load(&op, &Device::Cpu).map_err(|e| {
        FlowNetError::WeightFile {
            path: op.display().to_string(),
            reason: e.to_string(),
        }
    })?;
    for (i, (name, p)) in opt.params.iter().enumerate() {
        for (key, var) in [
            (format!("m.{name}"), &opt.m[i]),
            (format!("v.{name}"), &opt.v[i]),
        ] {
            let x = t.get(&key).ok_or_else(|| FlowNetError::Tensor {
                path: op.display().to_string(),
                tensor: key.clone(),
                reason: "missing".into(),
            })?;
            if x.dims() != p.dims() {
                return Err(FlowNetError::Tensor {
                    path: op.display().to_string(),
                    tensor: key,
                    reason: format!("shape {:?}, expected {:?}", x.dims(), p.dims()),
                });
            }
            var.set(x)?;
        }
    }
    opt.t = t
        .get("t")
        .map(|x| x.to_vec1::<f32>().map(|v| v[0] as usize))
        .transpose()?
        .unwrap_or(state.step);
    Ok(Some(state))
}

/// Build the model for a stage (fresh planner with fitted statistics, or base + fresh adapter).
pub fn build_model(
    tc: &TrainConfig,
    stage: Stage,
    train: &[Sample],
    cfg: &Config,
) -> Result<Model> {
    match stage {
        Stage::Planner => {
            let variant = tc.variant.unwrap_or(Variant::Base);
            if variant == Variant::Adapter {
                return Err(FlowNetError::Config(
                    "planner stage trains `base` or `vpred`; use the adapter stage for the adapter"
                        .into(),
                ));
            }
            if let Some(init) = &tc.init_weights {
                let model = Model::load(init, Some(variant))?;
                if model.net.cfg != *cfg {
                    return Err(FlowNetError::Config(format!(
                        "{}: init_weights were trained with preset `{}`, this config asks for `{}`",
                        init.display(),
                        model.net.cfg.preset,
                        cfg.preset
                    )));
                }
                return Ok(model);
            }
            // Statistics of the expert minus each sample's normalisation centre.
            let trajs: Vec<Vec<[f32; 3]>> = train
                .iter()
                .map(|s| {
                    s.x1.chunks(3)
                        .zip(s.cond.reference.chunks(3))
                        .map(|(x, c)| [x[0] - c[0], x[1] - c[1], x[2] - c[2]])
                        .collect()
                })
                .collect();
            let norm = NormStats::fit(
                &trajs.iter().map(|t| t.as_slice()).collect::<Vec<_>>(),
                cfg.horizon,
            )?;
            Model::fresh(cfg, variant, norm)
        }
        Stage::Adapter => {
            let base = tc
                .base_weights
                .as_ref()
                .ok_or_else(|| FlowNetError::Config("adapter stage needs `base_weights`".into()))?;
            let side = read_sidecar(base)?;
            if side.variant != Variant::Base {
                return Err(FlowNetError::Config(format!(
                    "{}: base_weights must be a `base` planner, found `{}`",
                    base.display(),
                    side.variant.as_str()
                )));
            }
            // `cfg` is the base's config with the adapter's own choices (`stage_config`).
            let model = Model::fresh(cfg, Variant::Adapter, side.norm)?;
            model.load_tensors(base, Some(&|n: &str| !is_adapter_param(n)))?;
            Ok(model)
        }
    }
}

/// The model config a stage trains (adapter: the base's, so features match).
pub fn stage_config(tc: &TrainConfig, stage: Stage) -> Result<Config> {
    match (stage, &tc.base_weights) {
        (Stage::Adapter, Some(b)) => {
            if tc.prior.is_some() {
                return Err(FlowNetError::Config("`prior` applies to the planner stage; the adapter stage takes its base's".into()));
            }
            let mut cfg = read_sidecar(b)?.config;
            if let Some(f) = tc.adapter_future {
                cfg.adapter_future = f;
            }
            Ok(cfg)
        }
        _ => {
            let mut cfg = Config::preset(tc.preset.as_deref().unwrap_or("compact"))?;
            if let Some(p) = tc.prior {
                cfg.prior = p;
            }
            Ok(cfg)
        }
    }
}

/// Train `stage` as `tc` says; `predictor` (the one `tc.predictor` names) makes the futures every
/// record is conditioned on, as the benchmark's predictor makes them at inference.
pub fn run(tc: &TrainConfig, stage: Stage, predictor: &dyn Predictor, progress: &mut dyn Progress) -> Result<TrainReport> {
    let started = Instant::now();
    let cfg = stage_config(tc, stage)?;
    progress.log(&format!(
        "loading {} (preset {}) …",
        tc.data.display(),
        cfg.preset
    ));
    let (mut train, mut val) = load_split(&cfg, &tc.data, predictor, tc.max_scenes)?;
    for extra in &tc.extra_data {
        let (t, v) = load_split(&cfg, extra, predictor, tc.max_scenes)?;
        progress.log(&format!("+ {}: {} train / {} val samples", extra.display(), t.len(), v.len()));
        train.extend(t);
        val.extend(v);
    }
    if tc.val_records > 0 && val.len() > tc.val_records {
        // Evenly spaced subset, fixed across epochs.
        let step = val.len() as f64 / tc.val_records as f64;
        val = (0..tc.val_records)
            .map(|i| val[(i as f64 * step) as usize].clone())
            .collect();
    }
    progress.log(&format!(
        "{} train / {} val samples (successful records), {:.1} s",
        train.len(),
        val.len(),
        started.elapsed().as_secs_f64()
    ));
    let model = build_model(tc, stage, &train, &cfg)?;
    let params = trainable(&model, stage)?;
    let params_trained: usize = params.iter().map(|(_, v)| v.elem_count()).sum();
    let mut opt = AdamW::new(params, tc.lr, tc.weight_decay, tc.grad_clip)?;
    let mut state = TrainState {
        epoch: 0,
        step: 0,
        best_val: f32::INFINITY,
        best_epoch: 0,
        wall_s: 0.0,
        history: vec![],
    };
    if tc.resume {
        if let Some(s) = load_checkpoint(&tc.checkpoint_dir, &model, &mut opt)? {
            progress.log(&format!(
                "resumed from {} at epoch {} (best val {:.4})",
                tc.checkpoint_dir.display(),
                s.epoch,
                s.best_val
            ));
            state = s;
        }
    }
    let bs = tc.batch_size.max(1);
    let steps_per_epoch = if tc.steps_per_epoch == 0 {
        train.len().div_ceil(bs)
    } else {
        tc.steps_per_epoch
    };
    let dropout = (stage == Stage::Adapter).then_some(cfg.adapter_future_dropout);
    let budget_s = tc.max_wall_minutes * 60.0;
    let wall0 = state.wall_s;
    let loop_start = Instant::now();
    let mut step_time = 0f64;
    let mut steps_timed = 0usize;
    let mut total = tc.epochs.saturating_sub(state.epoch) * steps_per_epoch;
    if tc.max_steps > 0 {
        total = total.min(tc.max_steps.saturating_sub(state.step));
    }
    progress.start(total as u64, &format!("{} {}", stage_name(stage), model.net.variant.as_str()));
    let mut order: Vec<usize> = vec![];
    let mut cursor = usize::MAX;
    // Wall-time or step budget used up (a resumed run counts its earlier wall time).
    let spent = |state: &TrainState| {
        (budget_s > 0.0 && wall0 + loop_start.elapsed().as_secs_f64() > budget_s)
            || (tc.max_steps > 0 && state.step >= tc.max_steps)
    };
    // A resumed run whose budget is already spent is finished: no extra step, epoch or validation.
    if spent(&state) {
        progress.log(&format!("budget already spent at epoch {} (step {})", state.epoch, state.step));
    }
    'epochs: while state.epoch < tc.epochs && !spent(&state) {
        let mut rng = Rng::derive(tc.seed, &[0x5eed, state.epoch as u64]);
        let (mut sum, mut n) = (0f64, 0usize);
        let mut budget_hit = false;
        for _ in 0..steps_per_epoch {
            if cursor + bs > order.len() {
                order = (0..train.len()).collect();
                for i in (1..order.len()).rev() {
                    order.swap(i, rng.below(i + 1));
                }
                cursor = 0;
            }
            let batch: Vec<&Sample> = order[cursor..(cursor + bs).min(order.len())]
                .iter()
                .map(|&i| &train[i])
                .collect();
            cursor += bs;
            let t0 = Instant::now();
            let loss = train_step(&model, &mut opt, &batch, &mut rng, dropout)?;
            step_time += t0.elapsed().as_secs_f64();
            steps_timed += 1;
            state.step += 1;
            sum += loss as f64;
            n += 1;
            progress.step(loss);
            if spent(&state) {
                budget_hit = true;
                break;
            }
        }
        let val_loss = validate(&model, &val, bs.max(32), tc.seed)?;
        state.epoch += 1;
        let selected = val_loss < state.best_val;
        state.wall_s = wall0 + loop_start.elapsed().as_secs_f64();
        let rec = EpochRecord {
            epoch: state.epoch,
            steps: n,
            train_loss: (sum / n.max(1) as f64) as f32,
            val_loss,
            selected,
            wall_s: state.wall_s,
        };
        progress.epoch(&rec);
        state.history.push(rec);
        if selected {
            state.best_val = val_loss;
            state.best_epoch = state.epoch;
            model.save(&tc.out, training_record(stage, tc, &state, params_trained))?;
        }
        save_checkpoint(&tc.checkpoint_dir, &model, &opt, &state)?;
        if budget_hit {
            progress.log(&format!(
                "budget reached after epoch {} (step {}, {:.1} min; limits: {:.1} min, {} steps)",
                state.epoch,
                state.step,
                state.wall_s / 60.0,
                tc.max_wall_minutes,
                tc.max_steps
            ));
            break 'epochs;
        }
    }
    // Rewrite the selected weights' sidecar with the full history.
    if tc.out.exists() {
        let best = Model::load(&tc.out, None)?;
        best.save(&tc.out, training_record(stage, tc, &state, params_trained))?;
    }
    Ok(TrainReport {
        stage: stage_name(stage).into(),
        variant: model.net.variant.as_str().into(),
        preset: cfg.preset.clone(),
        params_total: model.param_count(),
        params_trained,
        train_records: train.len(),
        val_records: val.len(),
        state,
        ms_per_step: 1e3 * step_time / steps_timed.max(1) as f64,
        out: tc.out.clone(),
    })
}

fn stage_name(s: Stage) -> &'static str {
    match s {
        Stage::Planner => "planner",
        Stage::Adapter => "adapter",
    }
}

fn training_record(
    stage: Stage,
    tc: &TrainConfig,
    state: &TrainState,
    params_trained: usize,
) -> serde_json::Value {
    serde_json::json!({
        "stage": stage_name(stage),
        "data": tc.data,
        "extra_data": tc.extra_data,
        "init_weights": tc.init_weights,
        "base_weights": tc.base_weights,
        "batch_size": tc.batch_size,
        "lr": tc.lr, "weight_decay": tc.weight_decay, "grad_clip": tc.grad_clip,
        "seed": tc.seed,
        "max_steps": tc.max_steps,
        "predictor": tc.predictor,
        "params_trained": params_trained,
        "best_epoch": state.best_epoch,
        "best_val_loss": state.best_val,
        "wall_s": state.wall_s,
        "history": state.history,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(extra: &str) -> TrainConfig {
        let text = format!(r#"{{"data": "d", "out": "o.safetensors", "checkpoint_dir": "c", "batch_size": 4, "epochs": 1, "steps_per_epoch": 1, "lr": 0.001, "weight_decay": 0.0, "grad_clip": 1.0, "max_wall_minutes": 0{extra}}}"#);
        serde_json::from_str(&text).unwrap()
    }

    #[test]
    fn the_planner_stage_takes_a_prior_override_and_the_adapter_stage_refuses_one() {
        assert_eq!(stage_config(&config(""), Stage::Planner).unwrap().prior, Prior::Follow);
        assert_eq!(stage_config(&config(r#", "prior": "none""#), Stage::Planner).unwrap().prior, Prior::None);
        let e = stage_config(&config(r#", "prior": "none", "base_weights": "b.safetensors""#), Stage::Adapter).unwrap_err();
        assert!(e.to_string().contains("prior"), "{e}");
    }

    #[test]
    #[should_panic(expected = "unknown variant `nearest`")]
    fn an_unknown_prior_is_refused() {
        config(r#", "prior": "nearest""#);
    }
}
