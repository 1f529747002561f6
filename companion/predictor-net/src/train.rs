//! Training: winner-takes-all min-over-K ADE + cross-entropy of the logits toward the winner,
//! AdamW with linear warm-up and cosine decay over the step budget, global grad-norm clip 1.0,
//! validation every `epoch_steps` steps (an "epoch" here is a validation period; the data is walked
//! in reshuffled passes across them), best-on-validation checkpoint (top-1-by-confidence ADE).
//! The step budget makes a run reproducible; the wall-time bound only guards a slow machine.
use crate::batch::{build, Item};
use crate::checkpoint::{param_count, save, Meta, META_SCHEMA};
use crate::config::Config;
use crate::data::Prepared;
use crate::error::{NetError, Result};
use crate::model::PredictorNet;
use crate::stats::Stats;
use candle_core::{backprop::GradStore, DType, Device, Tensor, D};
use candle_nn::{AdamW, Optimizer, ParamsAdamW, VarBuilder, VarMap};
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

#[derive(Clone, Debug)]
pub struct TrainOptions {
    /// Validation periods.
    pub epochs: usize,
    /// Steps per validation period (capped at one pass over the data).
    pub epoch_steps: usize,
    pub batch: usize,
    /// Peak learning rate (after `warmup` steps, then cosine decay to 5 % at the last step).
    pub lr: f64,
    pub warmup: usize,
    pub weight_decay: f64,
    pub clip: f64,
    /// Relaxed WTA: the non-winners get this total weight (keeps all K hypotheses learning).
    pub wta_eps: f64,
    pub ce_weight: f64,
    /// Stop starting new steps after this many seconds (the epoch's validation still runs).
    pub max_seconds: f64,
    /// Stop after this many optimiser steps in total (smoke tests).
    pub max_steps: Option<usize>,
    pub seed: u64,
    /// What made the data and the run (command, inputs), stored in the checkpoint's JSON.
    pub provenance: serde_json::Value,
    /// Warm start: continue from this checkpoint stem (its weights and normalisation statistics).
    pub init: Option<std::path::PathBuf>,
}

impl Default for TrainOptions {
    fn default() -> Self {
        TrainOptions { epochs: 15, epoch_steps: usize::MAX, batch: 32, lr: 2e-4, warmup: 0, weight_decay: 1e-4, clip: 1.0, wta_eps: 0.05, ce_weight: 0.5, max_seconds: 12.0 * 60.0, max_steps: None, seed: 0, provenance: serde_json::Value::Null, init: None }
    }
}

#[derive(Clone, Debug, Default, Serialize)]
pub struct EvalMetrics {
    pub loss: f64,
    /// Top-1-by-confidence ADE / FDE (m).
    pub ade: f64,
    pub fde: f64,
    /// Min-over-K ADE / FDE (m).
    pub min_ade: f64,
    pub min_fde: f64,
    /// CV-extrapolation ADE on the same records (m).
    pub cv_ade: f64,
    pub n: usize,
}

#[derive(Clone, Debug, Serialize)]
pub struct EpochLog {
    pub epoch: usize,
    pub steps: usize,
    pub train_loss: f64,
    pub val: EvalMetrics,
    pub seconds: f64,
    pub best: bool,
}

#[derive(Clone, Debug, Serialize)]
pub struct TrainReport {
    pub params: usize,
    pub train_records: usize,
    pub val_records: usize,
    pub epochs: Vec<EpochLog>,
    pub best_epoch: usize,
    pub wall_seconds: f64,
    pub steps: usize,
    pub batch: usize,
    pub threads: usize,
}

pub enum TrainEvent<'a> {
    Start { steps_per_epoch: usize, epochs: usize },
    Step { epoch: usize, step: usize, loss: f64 },
    Epoch(&'a EpochLog),
}

/// Mamba initialisation: A_n = n (S4D-real), Δ bias = softplus⁻¹(Δ₀) with Δ₀ log-uniform in [1e-3, 1e-1].
pub fn mamba_init(varmap: &VarMap, cfg: &Config, seed: u64) -> Result<()> {
    let mut rng = fafp_types::rng::Rng::new(seed ^ 0x4d41_4d42);
    let (di, n) = (cfg.d_inner(), cfg.d_state);
    let names: Vec<String> = varmap.data().lock().map_err(|_| NetError::Input("var map lock poisoned".into()))?.keys().cloned().collect();
    let mut vm = varmap.clone();
    for name in names {
        if name.ends_with("A_log") {
            let a: Vec<f32> = (0..di).flat_map(|_| (1..=n).map(|j| (j as f32).ln())).collect();
            vm.set_one(&name, Tensor::from_vec(a, (di, n), &Device::Cpu)?)?;
        } else if name.ends_with("dt_proj.bias") {
            let b: Vec<f32> = (0..di)
                .map(|_| {
                    let dt = rng.uniform(1e-3f64.ln(), 1e-1f64.ln()).exp().max(1e-4);
                    (dt + (-(-dt).exp_m1()).ln()) as f32
                })
                .collect();
            vm.set_one(&name, Tensor::from_vec(b, di, &Device::Cpu)?)?;
        }
    }
    Ok(())
}

/// Per-sample [B][K] tables pulled out of a batch for metrics.
type Table = Vec<Vec<f32>>;

/// Loss of a batch: (total, ADE [B][K], FDE [B][K], logits [B][K]).
fn batch_loss(net: &PredictorNet, items: &[&Prepared], cfg: &Config, stats: &Stats, opts: &TrainOptions, dev: &Device) -> Result<(Tensor, Table, Table, Table)> {
    let b = items.len();
    let (k, h) = (cfg.k, cfg.horizon);
    let its: Vec<Item> = items.iter().map(|p| Item { canon: &p.canon, feats: &p.feats }).collect();
    let x = build(&its, cfg, stats, dev)?;
    let gt: Vec<f32> = items.iter().flat_map(|p| p.gt.iter().copied()).collect();
    let gt = Tensor::from_vec(gt, (b, 1, h, 3), dev)?;
    let (fut, logits) = net.forward(&x)?;
    let dist = (fut.broadcast_sub(&gt)?.sqr()?.sum(D::Minus1)? + 1e-6)?.sqrt()?; // [B, K, H]
    let ade = dist.mean(D::Minus1)?; // [B, K]
    let ade_v = ade.to_vec2::<f32>()?;
    let fde_v = dist.narrow(2, h - 1, 1)?.squeeze(2)?.to_vec2::<f32>()?;
    let mut w = vec![0.0f32; b * k];
    let mut onehot = vec![0.0f32; b * k];
    for (i, row) in ade_v.iter().enumerate() {
        let win = row.iter().enumerate().min_by(|a, c| a.1.total_cmp(c.1)).map(|(j, _)| j).unwrap_or(0);
        for j in 0..k {
            w[i * k + j] = if j == win { (1.0 - opts.wta_eps) as f32 } else { (opts.wta_eps / (k.max(2) - 1) as f64) as f32 };
        }
        onehot[i * k + win] = 1.0;
    }
    let w = Tensor::from_vec(w, (b, k), dev)?;
    let onehot = Tensor::from_vec(onehot, (b, k), dev)?;
    let reg = ((ade * w)?.sum_all()? / b as f64)?;
    // log-softmax from plain ops (the fused softmax has no backward).
    let m = logits.max_keepdim(D::Minus1)?.detach();
    let sh = logits.broadcast_sub(&m)?;
    let lse = sh.exp()?.sum_keepdim(D::Minus1)?.log()?;
    let lsm = sh.broadcast_sub(&lse)?;
    let ce = ((lsm * onehot)?.sum_all()?.neg()? / b as f64)?;
    let total = (reg + (ce * opts.ce_weight)?)?;
    let lg = logits.to_vec2::<f32>()?;
    Ok((total, ade_v, fde_v, lg))
}

/// Clip the global gradient norm to `max`; returns the norm before clipping.
pub fn clip_grads(grads: &mut GradStore, vars: &[candle_core::Var], max: f64) -> Result<f64> {
    let mut s = 0.0f64;
    for v in vars {
        if let Some(g) = grads.get(v.as_tensor()) {
            s += g.sqr()?.sum_all()?.to_scalar::<f32>()? as f64;
        }
    }
    let norm = s.sqrt();
    if norm > max && norm.is_finite() {
        let f = max / (norm + 1e-6);
        for v in vars {
            if let Some(g) = grads.get(v.as_tensor()) {
                let g2 = (g * f)?;
                grads.insert(v.as_tensor(), g2);
            }
        }
    }
    Ok(norm)
}

pub fn evaluate(net: &PredictorNet, data: &[Prepared], cfg: &Config, stats: &Stats, opts: &TrainOptions, dev: &Device) -> Result<EvalMetrics> {
    let mut m = EvalMetrics::default();
    let h = cfg.horizon;
    for chunk in data.chunks(128) {
        let refs: Vec<&Prepared> = chunk.iter().collect();
        let (loss, ade, fde, lg) = batch_loss(net, &refs, cfg, stats, opts, dev)?;
        m.loss += loss.to_scalar::<f32>()? as f64 * chunk.len() as f64;
        for (i, p) in chunk.iter().enumerate() {
            let best = lg[i].iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).map(|(j, _)| j).unwrap_or(0);
            let win = ade[i].iter().enumerate().min_by(|a, b| a.1.total_cmp(b.1)).map(|(j, _)| j).unwrap_or(0);
            m.ade += ade[i][best] as f64;
            m.fde += fde[i][best] as f64;
            m.min_ade += ade[i][win] as f64;
            m.min_fde += fde[i].iter().copied().fold(f32::INFINITY, f32::min) as f64;
            let base = p.canon.base(h, cfg.dt);
            let cv: f32 = p.gt.chunks_exact(3).zip(base.chunks_exact(3)).map(|(g, b)| ((g[0] - b[0]).powi(2) + (g[1] - b[1]).powi(2) + (g[2] - b[2]).powi(2)).sqrt()).sum::<f32>() / h as f32;
            m.cv_ade += cv as f64;
        }
        m.n += chunk.len();
    }
    let n = m.n.max(1) as f64;
    for x in [&mut m.loss, &mut m.ade, &mut m.fde, &mut m.min_ade, &mut m.min_fde, &mut m.cv_ade] {
        *x /= n;
    }
    Ok(m)
}

/// Train on `train`, select on `val`, write the best checkpoint to `out_stem` (.safetensors + .json).
pub fn train(cfg: &Config, train: &[Prepared], val: &[Prepared], opts: &TrainOptions, out_stem: &Path, on: &mut dyn FnMut(TrainEvent)) -> Result<TrainReport> {
    if train.is_empty() || val.is_empty() {
        return Err(NetError::Data(format!("{} training / {} validation records", train.len(), val.len())));
    }
    let t0 = Instant::now();
    let dev = Device::Cpu;
    let init = opts.init.as_ref().map(|stem| crate::checkpoint::load_meta(&crate::checkpoint::paths(stem).1)).transpose()?;
    if let Some(m) = &init {
        if m.config != *cfg {
            return Err(NetError::Input(format!("--init checkpoint has config {:?}, training {:?}", m.config, cfg)));
        }
    }
    let stats = match &init {
        Some(m) => m.stats.clone(),
        None => Stats::fit(train.iter().map(|p| (&p.feats, p.residual(cfg))), cfg.horizon),
    };
    let mut varmap = VarMap::new();
    let net = PredictorNet::new(cfg, &stats, VarBuilder::from_varmap(&varmap, DType::F32, &dev))?;
    match &opts.init {
        Some(stem) => varmap.load(crate::checkpoint::paths(stem).0).map_err(|e| NetError::Weights { path: stem.display().to_string(), reason: e.to_string() })?,
        None => mamba_init(&varmap, cfg, opts.seed)?,
    }
    let vars = varmap.all_vars();
    let params = param_count(&varmap);
    let mut opt = AdamW::new(vars.clone(), ParamsAdamW { lr: opts.lr, weight_decay: opts.weight_decay, ..Default::default() })?;
    let mut rng = fafp_types::rng::Rng::new(opts.seed);
    let mut order: Vec<usize> = (0..train.len()).collect();
    let steps_per_epoch = train.len().div_ceil(opts.batch).min(opts.epoch_steps.max(1));
    let total_steps = (steps_per_epoch * opts.epochs).min(opts.max_steps.unwrap_or(usize::MAX)).max(1);
    let lr_at = |step: usize| -> f64 {
        if step < opts.warmup {
            return opts.lr * (step + 1) as f64 / opts.warmup as f64;
        }
        let f = (step - opts.warmup) as f64 / (total_steps.saturating_sub(opts.warmup)).max(1) as f64;
        opts.lr * (0.05 + 0.95 * 0.5 * (1.0 + (std::f64::consts::PI * f.min(1.0)).cos()))
    };
    on(TrainEvent::Start { steps_per_epoch, epochs: opts.epochs });
    // A cursor through a permutation of the records, reshuffled at the end of each pass.
    let mut cursor = order.len();
    let mut report = TrainReport { params, train_records: train.len(), val_records: val.len(), epochs: vec![], best_epoch: 0, wall_seconds: 0.0, steps: 0, batch: opts.batch, threads: candle_core::utils::get_num_threads() };
    let mut best = f64::INFINITY;
    let mut stop = false;
    for epoch in 1..=opts.epochs {
        let (mut sum, mut n) = (0.0, 0usize);
        for s in 0..steps_per_epoch {
            if t0.elapsed().as_secs_f64() > opts.max_seconds || report.steps >= total_steps {
                stop = true;
                break;
            }
            if cursor + opts.batch > order.len() {
                for i in (1..order.len()).rev() {
                    order.swap(i, rng.below(i + 1));
                }
                cursor = 0;
            }
            let idx = &order[cursor..(cursor + opts.batch).min(order.len())];
            cursor += opts.batch;
            opt.set_learning_rate(lr_at(report.steps));
            let items: Vec<&Prepared> = idx.iter().map(|&i| &train[i]).collect();
            let (loss, ..) = batch_loss(&net, &items, cfg, &stats, opts, &dev)?;
            let lv = loss.to_scalar::<f32>()? as f64;
            let mut grads = loss.backward()?;
            clip_grads(&mut grads, &vars, opts.clip)?;
            opt.step(&grads)?;
            sum += lv;
            n += 1;
            report.steps += 1;
            on(TrainEvent::Step { epoch, step: s + 1, loss: lv });
        }
        if n == 0 {
            break;
        }
        let val_m = evaluate(&net, val, cfg, &stats, opts, &dev)?;
        let is_best = val_m.ade < best && val_m.ade.is_finite();
        let log = EpochLog { epoch, steps: n, train_loss: sum / n as f64, val: val_m, seconds: t0.elapsed().as_secs_f64(), best: is_best };
        if is_best {
            best = log.val.ade;
            report.best_epoch = epoch;
            let training = serde_json::json!({ "best_epoch": epoch, "val": &log.val, "params": params, "train_records": train.len(), "val_records": val.len(), "seconds": log.seconds, "steps": report.steps, "provenance": &opts.provenance, "options": format!("{:?}", TrainOptions { provenance: serde_json::Value::Null, ..opts.clone() }) });
            save(&varmap, &Meta { schema: META_SCHEMA.into(), config: cfg.clone(), stats: stats.clone(), training: Some(training) }, out_stem)?;
        }
        on(TrainEvent::Epoch(&log));
        report.epochs.push(log);
        if stop {
            break;
        }
    }
    report.wall_seconds = t0.elapsed().as_secs_f64();
    if report.best_epoch == 0 {
        return Err(NetError::Data("no epoch produced a finite validation ADE".into()));
    }
    Ok(report)
}
