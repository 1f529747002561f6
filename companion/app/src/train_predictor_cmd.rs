//! `companion train-predictor`: train the Mamba target predictor on target tracks made from the
//! scene generator (`target_tracks`) and run the paper's predictor quality probe.
//!
//! `companion train-predictor --out weights/predictor [--scenes 3000] [--minutes 20]` makes the
//! tracks, trains, keeps the best-on-validation checkpoint, then probes it on the held-out test
//! scenes. `--probe` only probes an existing checkpoint. The probe writes
//! docs/results/predictor_probe.md and the "Target predictor" section of docs/TRAINING.md.
use anyhow::{Context, Result};
use clap::Args;
use fafp_plan::predictor::ConstantVelocityPredictor;
use crate::target_tracks;
use fafp_predictor_net::data::prepare_all;
use fafp_predictor_net::probe::{bins, evaluate, markdown, ProbeRow, PER_BIN};
use fafp_predictor_net::train::{train, TrainEvent, TrainOptions};
use fafp_predictor_net::{Config, LearnedPredictor};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Args)]
pub struct TrainPredictorArgs {
    /// Training scenes in the pool (split 80/10/10 by scene; ~25 samples each).
    #[arg(long, default_value_t = 2000)]
    pub scenes: usize,
    /// Target tracks file stem: reused when it holds this pool (same scenes, driver, missions),
    /// else made and written there. Empty: always make them.
    #[arg(long, default_value = "out/tracks/target_tracks")]
    pub tracks: PathBuf,
    /// Make the target tracks again even when the file holds this pool (after a generator change).
    #[arg(long)]
    pub fresh_tracks: bool,
    /// Planner that flies the UAV while the target is observed.
    #[arg(long, default_value = crate::target_tracks::DEFAULT_DRIVER)]
    pub driver: String,
    /// Checkpoint stem: writes <out>.safetensors and <out>.json.
    #[arg(long, default_value = "weights/predictor")]
    pub out: PathBuf,
    /// Optimiser steps (the budget that makes a run reproducible).
    #[arg(long, default_value_t = 4000)]
    pub steps: usize,
    /// Steps between validations (the best validation checkpoint is kept).
    #[arg(long, default_value_t = 250)]
    pub eval_every: usize,
    /// Peak learning rate (warm-up 100 steps, cosine decay).
    #[arg(long, default_value_t = 6e-4)]
    pub lr: f64,
    /// Weight of the confidence (cross-entropy toward the best hypothesis) term.
    #[arg(long, default_value_t = 0.5)]
    pub ce_weight: f64,
    /// Continue from this checkpoint stem (weights and normalisation statistics) instead of a fresh
    /// initialisation: a second stage with other settings.
    #[arg(long)]
    pub init: Option<PathBuf>,
    /// Wall-time guard for training (minutes): a slower machine stops early and says so.
    #[arg(long, default_value_t = 40.0)]
    pub minutes: f64,
    #[arg(long, default_value_t = 32)]
    pub batch: usize,
    /// Training threads (the target tracks are made on every core).
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    /// Only run the quality probe on the checkpoint at --out.
    #[arg(long)]
    pub probe: bool,
    /// Skip the probe after training.
    #[arg(long)]
    pub no_probe: bool,
    /// Where the probe table goes.
    #[arg(long, default_value = "docs/results/predictor_probe.md")]
    pub probe_out: PathBuf,
    /// Training notes file whose "## Target predictor" section is (re)written.
    #[arg(long, default_value = "docs/TRAINING.md")]
    pub docs: PathBuf,
}

pub fn run(a: TrainPredictorArgs) -> Result<()> {
    let cfg = Config::small();
    let t = Instant::now();
    let cache = (!a.tracks.as_os_str().is_empty()).then_some(a.tracks.as_path());
    let tracks = target_tracks::load_or_generate(cache, !a.fresh_tracks, a.scenes, &a.driver, a.probe)?;
    eprintln!("train-predictor: target tracks of {} scenes made in {:.1}s", tracks.samples.len(), t.elapsed().as_secs_f64());
    // candle's matmuls take their thread count from this variable at each call.
    std::env::set_var("RAYON_NUM_THREADS", a.threads.to_string());
    if !a.probe {
        let tr = prepare_all(&tracks.of(&tracks.split.train), &cfg)?;
        let va = prepare_all(&tracks.of(&tracks.split.val), &cfg)?;
        eprintln!("train-predictor: {} train / {} val records", tr.len(), va.len());
        if a.steps == 0 || a.eval_every == 0 {
            anyhow::bail!("--steps and --eval-every must be >= 1");
        }
        let opts = TrainOptions { epochs: a.steps.div_ceil(a.eval_every), epoch_steps: a.eval_every, batch: a.batch, lr: a.lr, warmup: 100, ce_weight: a.ce_weight, init: a.init.clone(), max_seconds: a.minutes * 60.0, max_steps: Some(a.steps), provenance: serde_json::json!({
            "command": std::env::args().collect::<Vec<_>>().join(" "),
            "data": format!("target tracks of {} v2 ID training scenes (episode seed {}), driver {} with constant-velocity futures; split {} / {} / {} scenes", tracks.samples.len(), fafp_expert::dataset::TRAIN_EPISODE_SEED, a.driver, tracks.split.train.len(), tracks.split.val.len(), tracks.split.test.len()),
            "train_records": tr.len(), "val_records": va.len(),
        }), ..Default::default() };
        let pb = ProgressBar::new(0);
        pb.set_style(ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {pos}/{len} steps {msg}").map_err(|e| anyhow::anyhow!("{e}"))?);
        let mut on = |ev: TrainEvent| match ev {
            TrainEvent::Start { steps_per_epoch, epochs } => pb.set_length((steps_per_epoch * epochs) as u64),
            TrainEvent::Step { epoch, loss, .. } => {
                pb.inc(1);
                pb.set_message(format!("epoch {epoch} loss {loss:.3}"));
            }
            TrainEvent::Epoch(l) => {
                let line = format!(
                    "epoch {:2}: train loss {:.4} | val loss {:.4} ADE {:.3} FDE {:.3} minADE {:.3} (CV {:.3}) {} [{:.0}s]",
                    l.epoch, l.train_loss, l.val.loss, l.val.ade, l.val.fde, l.val.min_ade, l.val.cv_ade, if l.best { "*best" } else { "" }, l.seconds
                );
                // A hidden bar (stderr not a terminal) drops `println`, so log directly then.
                if pb.is_hidden() {
                    eprintln!("{line}");
                } else {
                    pb.println(line);
                }
            }
        };
        let rep = train(&cfg, &tr, &va, &opts, &a.out, &mut on)?;
        pb.finish_and_clear();
        if rep.steps < a.steps {
            eprintln!("train-predictor: WARNING stopped after {} of {} steps at the {} min wall-time guard", rep.steps, a.steps, a.minutes);
        }
        eprintln!("train-predictor: {} params, {} steps, best epoch {}, {:.0}s -> {}", rep.params, rep.steps, rep.best_epoch, rep.wall_seconds, a.out.display());
        let log = a.out.with_extension("train_log.json");
        std::fs::write(&log, serde_json::to_string_pretty(&rep)?).with_context(|| log.display().to_string())?;
        if a.no_probe {
            return Ok(());
        }
    }
    probe(&a, &tracks.of(&tracks.split.test), &cfg)
}

fn probe(a: &TrainPredictorArgs, test: &[fafp_predictor_net::data::Sample], cfg: &Config) -> Result<()> {
    let learned = LearnedPredictor::load(&a.out).with_context(|| format!("loading {}", a.out.display()))?;
    let (simple, complex) = bins(test, PER_BIN, 0);
    let cv = ConstantVelocityPredictor::default();
    let mut rows: Vec<ProbeRow> = vec![];
    let t = Instant::now();
    let mut calls = 0usize;
    for (bin, recs) in [("Simple", &simple), ("Complex", &complex)] {
        let (t1, mk) = evaluate(&learned, "learned Mamba", bin, recs, cfg.k);
        calls += recs.len();
        let (c1, cmk) = evaluate(&cv, "constant-velocity/CTRV", bin, recs, cfg.k);
        rows.extend([t1, mk, c1, cmk]);
    }
    let us = bench_us(&learned, &simple);
    let table = markdown(&rows);
    println!("{table}");
    eprintln!("probe: {} test records ({} simple, {} complex), {calls} learned calls, {:.1}s; learned predict median {us:.0} µs (one thread)", test.len(), simple.len(), complex.len(), t.elapsed().as_secs_f64());
    let training = learned.meta().training.clone().unwrap_or_default();
    let mut body = section(&table, test.len(), simple.len(), complex.len(), us, &training, a);
    body += &verdict(&rows);
    if let Some(d) = a.probe_out.parent() {
        std::fs::create_dir_all(d)?;
    }
    std::fs::write(&a.probe_out, format!("# Target predictor quality probe\n\n{body}")).with_context(|| a.probe_out.display().to_string())?;
    write_section(&a.docs, &body)?;
    Ok(())
}

fn bench_us(p: &LearnedPredictor, recs: &[&fafp_predictor_net::data::Sample]) -> f64 {
    use fafp_types::predictor::{Predictor, PredictorInput};
    use fafp_types::vehicle::UavState;
    let mut t: Vec<f64> = vec![];
    for s in recs.iter().cycle().take(200) {
        let input = PredictorInput { target_history: &s.history, obstacles: &s.obstacles, uav: UavState { position: fafp_types::Vec3::zeros(), velocity: s.uav_vel, acceleration: s.uav_acc }, dt: s.dt, horizon: s.future.len(), k: 4 };
        let t0 = Instant::now();
        let _ = p.predict(&input);
        t.push(t0.elapsed().as_secs_f64() * 1e6);
    }
    t.sort_by(f64::total_cmp);
    t.get(t.len() / 2).copied().unwrap_or(f64::NAN)
}

fn section(table: &str, n_test: usize, ns: usize, nc: usize, us: f64, training: &serde_json::Value, a: &TrainPredictorArgs) -> String {
    let cfg = Config::small();
    let log = epoch_table(&a.out.with_extension("train_log.json"));
    format!(
        "Commands: `companion train-predictor --scenes {scenes} --driver {driver} --steps {steps} --out {out} --threads {threads}` \
(make the target tracks, train, then probe; stage `predictor` of `scripts/train_all`), `companion train-predictor --probe` (probe the shipped checkpoint only).\n\n\
**Model** (`companion/predictor-net`, candle, one definition for training and inference). Inputs are mapped into a \
target-canonical frame (origin at the current target, x along its least-squares heading over the last 4 samples). \
History tokens (L = {l}): canonical position, finite-difference velocity and acceleration, relative timestamp → linear \
embedding, plus a context vector (PointNet over ≤ {mp} ego obstacle points with a masked max-pool, UAV velocity / \
acceleration / position relative to the target, target speed, and the nearest obstacle point in each of 16 \
bearing sectors around the target, capped at 8 m) added to every token. Backbone: {nl} Mamba blocks \
(d_model {d}, expand {e}, state N {n}, Δ rank {r}, causal depthwise conv {kc}; input-dependent Δ, B, C, diagonal \
A = −exp(A_log), sequential selective scan over the 16 tokens, SiLU gate, pre-RMSNorm residual). Head on the last token \
+ context: K = {k} × H = {h} residuals on constant-velocity extrapolation (scaled per step by the training residual \
RMS) and K confidence logits; outputs are rotated back to the UAV ego frame, most confident first. The config and \
normalisation statistics are stored in `weights/predictor.json` beside `weights/predictor.safetensors`; loading checks \
every tensor's name, shape, dtype and finiteness.\n\n\
**Objective**: relaxed winner-takes-all (weight 0.95 on the min-ADE hypothesis, 0.05 shared by the others) on ADE in \
metres + {ce} × cross-entropy of the logits toward the winner; AdamW peak lr {lr} (warm-up 100 steps, cosine decay to \
5 %), wd 1e-4, global grad-norm clip 1.0, batch {batch}, {steps} steps; validation every {every} steps; the checkpoint \
kept is the best validation top-1 (most confident hypothesis) ADE.\n\n\
**Data** (`companion/app/src/target_tracks.rs`): the ID missions of benchmark v2 at the training episode seed, {scenes} \
scenes split 80/10/10 by scene id; in each, a UAV flown by `{driver}` (constant-velocity futures) observes the target at \
every replan as a planner does (16-sample history, forward lidar points, UAV state); each observation with the \
target's true 12.8 s future is one record.\n\n\
{log}\n\
**Probe** (paper Appendix \"Target Predictor Quality Probe\"). Held-out records: the test split's {n_test} unique states. \
Complexity score = mean absolute heading-change rate of the ground-truth 12.8 s future (rad/s: absolute wrapped \
heading differences of consecutive horizontal displacements > 2 cm, summed, divided by H·Δt). Simple = score ≤ median of \
the test records, Complex = above; {ns} / {nc} records drawn from the two bins with seed 0 (cap {PER_BIN} per bin). \
\"top-1\" is the most confident hypothesis (what the planners use first); \"min over K\" the oracle best of the 4. The \
constant-velocity rows are `fafp_plan::predictor::ConstantVelocityPredictor` (CV + three decaying-turn CTRV hypotheses \
with back-test logits) on the same records. Learned `predict` median latency: {us:.0} µs (one thread, release, incl. \
feature extraction).\n\n{table}\n\
Checkpoint training summary (from the weights' JSON): `{training}`\n",
        scenes = a.scenes, driver = a.driver, threads = a.threads, out = a.out.display(), steps = a.steps, ce = a.ce_weight, lr = a.lr, batch = a.batch, every = a.eval_every, l = cfg.history, mp = cfg.max_points, nl = cfg.n_layers,
        d = cfg.d_model, e = cfg.expand, n = cfg.d_state, r = cfg.dt_rank, kc = cfg.d_conv, k = cfg.k, h = cfg.horizon
    )
}

/// An honest reading of the table: learned vs constant velocity per bin, the goals on
/// complex targets, and the paper's numbers.
fn verdict(rows: &[ProbeRow]) -> String {
    let mut s = String::from("\n**Reading.** ");
    for b in rows.chunks(4) {
        if let [t1, mk, c1, cmk] = b {
            s += &format!(
                "{}: learned top-1 ADE/FDE {:.2}/{:.2} m vs constant-velocity {:.2}/{:.2} m ({:.2}× CV's ADE); min-over-K {:.2}/{:.2} m \
({:.2}× CV's top-1 ADE) vs CV's {:.2}/{:.2} m; top-1 is the best hypothesis in {:.0} % of records (CV: {:.0} %). ",
                t1.bin, t1.ade, t1.fde, c1.ade, c1.fde, t1.ade / c1.ade, mk.ade, mk.fde, mk.ade / c1.ade, cmk.ade, cmk.fde, 100.0 * t1.top1_best, 100.0 * c1.top1_best
            );
        }
    }
    if let Some([t1, mk, c1, _]) = rows.chunks(4).find(|b| b[0].bin == "Complex").and_then(|b| <&[ProbeRow; 4]>::try_from(b).ok()) {
        let goal = |ok: bool| if ok { "met" } else { "NOT met" };
        s += &format!(
            "\n\nGoals on complex targets: top-1 ADE ≤ 0.6 × CV's: {:.2}× ({}); min-over-4 ≤ 0.4 × CV's top-1: {:.2}× ({}); top-1 is the best in ≥ 50 %: {:.0} % ({}). ",
            t1.ade / c1.ade, goal(t1.ade <= 0.6 * c1.ade), mk.ade / c1.ade, goal(mk.ade <= 0.4 * c1.ade), 100.0 * t1.top1_best, goal(t1.top1_best >= 0.5)
        );
    }
    s += "The paper reports target ADE/FDE 0.21/0.45 m (simple) and 0.28/0.64 m (complex) without giving its horizon or \
target motion; ours is 12.8 s of benchmark-v2 targets that sprint to 7 m/s, stop for 1–3 s and double back at random, so \
the along-track error of any single guess is metres and we do not reproduce the paper's figure. Closed-loop effect: \
docs/BENCHMARKS.md, \"Predictor ablation\".\n";
    s
}

/// Per-epoch table from the training log written next to the weights (empty if absent).
fn epoch_table(path: &Path) -> String {
    let Ok(text) = std::fs::read_to_string(path) else { return String::new() };
    let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) else { return String::new() };
    let f = |x: &serde_json::Value| x.as_f64().unwrap_or(f64::NAN);
    let mut s = format!(
        "**Training run** (`{}`): {} parameters, {} train / {} val records, {} steps, {} thread(s), wall {:.0} s, best epoch {}.\n\n\
| Epoch | Train loss | Val loss | Val ADE top-1 | Val FDE top-1 | Val minADE | Val CV ADE | Time (s) |\n|---:|---:|---:|---:|---:|---:|---:|---:|\n",
        path.display(), v["params"], v["train_records"], v["val_records"], v["steps"], v["threads"], f(&v["wall_seconds"]), v["best_epoch"]
    );
    for e in v["epochs"].as_array().map(|a| a.as_slice()).unwrap_or(&[]) {
        let m = &e["val"];
        s += &format!("| {}{} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.0} |\n", e["epoch"], if e["best"].as_bool() == Some(true) { "*" } else { "" }, f(&e["train_loss"]), f(&m["loss"]), f(&m["ade"]), f(&m["fde"]), f(&m["min_ade"]), f(&m["cv_ade"]), f(&e["seconds"]));
    }
    s
}

/// Replace (or append) the "## Target predictor" section of the training notes.
fn write_section(path: &Path, body: &str) -> Result<()> {
    let old = std::fs::read_to_string(path).unwrap_or_default();
    let head = "## Target predictor";
    let new_sec = format!("{head}\n\n{body}\n");
    let out = match old.find(head) {
        Some(i) => {
            let rest = &old[i + head.len()..];
            let end = rest.find("\n## ").map(|j| i + head.len() + j + 1).unwrap_or(old.len());
            format!("{}{}{}", &old[..i], new_sec, &old[end..])
        }
        None => format!("{}\n\n{new_sec}", old.trim_end()),
    };
    std::fs::write(path, out).with_context(|| path.display().to_string())
}
