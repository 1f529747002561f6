//! `companion bench`: the fixed ID/OOD benchmark. Episodes run in parallel on all cores; every
//! method sees the same scenes; results are deterministic except `Time`.
use crate::clock::WallClock;
use crate::missions;
use crate::registry;
use crate::report::{self, EpisodeRow};
use anyhow::{bail, Context, Result};
use clap::Args;
use fafp_bench::contact_diagnosis::{diagnose, Cause, Contact};
use fafp_bench::metrics::episode_metrics;
use fafp_bench::mission::Mission;
use fafp_bench::rollout::{run_episode, EpisodeContext, RolloutOptions};
use fafp_plan::trail_guide::TrailGuide;
use fafp_bench::scene::{generate_group, Scene};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use std::path::PathBuf;

#[derive(Args, Clone)]
pub struct BenchArgs {
    /// Benchmark suite of embedded missions: id, ood or all (benchmark v2), v1-id, v1-ood or v1-all
    /// (ignored when --mission is given); `paper` (v2) and `v1-paper` run every comparison, ablation
    /// and stress test of the paper and write its tables (beside the paper's numbers), the checked
    /// claims and the figures into --out.
    #[arg(long, default_value = "id")]
    pub suite: String,
    /// Comma-separated methods: preset names (`companion method` lists them), e.g.
    /// future-mpc,direct-chase, or method files (*.toml, e.g. mission_configs/methods/ours.toml).
    #[arg(long, value_delimiter = ',', default_value = "future-mpc")]
    pub methods: Vec<String>,
    /// Output directory for summary.json, tables.md, episodes.csv, meta.json.
    #[arg(long)]
    pub out: PathBuf,
    /// Override the episode seed of every mission (the paper's is 123).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Run only the first N effective episodes of each group.
    #[arg(long)]
    pub episodes_per_group: Option<usize>,
    /// Mission files to run instead of the embedded suite (repeatable).
    #[arg(long)]
    pub mission: Vec<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Spatial bias (m) added to predicted futures (the paper's predictor-stress test uses 8).
    #[arg(long, default_value_t = 0.0)]
    pub future_bias: f32,
    /// Target predictor shared by every method: `learned` (the Mamba predictor, default),
    /// `constant-velocity`, or `oracle` (the target's true future; the predictor ablation's bound).
    #[arg(long, default_value = registry::DEFAULT_PREDICTOR)]
    pub predictor: String,
    /// Temperature of the flow planners' initial noise instead of each method's own (every preset:
    /// the fixed 0.25, chosen on episode seed 7; 1 = the textbook N(0, I); 0 samples the network's
    /// deterministic mean path). Every other method ignores it.
    #[arg(long)]
    pub noise_scale: Option<f32>,
    /// Bootstrap resamples.
    #[arg(long, default_value_t = 10_000)]
    pub resamples: usize,
    /// Also write contacts.csv and contacts.md: every collided step with its cause: `fallback`
    /// (rejected plan), `unseen` (no obstacle sample near the contact), `model` (the fitted
    /// geometry said clear) or `repair` (the model saw the violation; the repair left it).
    #[arg(long)]
    pub contacts: bool,
    /// Condition every method on the target's trail while the target is farther than the mission's
    /// track tolerance and out of sight (`companion run`'s `planning.trail_guide`; not the paper's
    /// protocol).
    #[arg(long)]
    pub trail_guide: bool,
    /// Plan as `companion run` flies with its default configuration (mission_configs/companion.toml,
    /// [planning]): every method without its own `[shaping]` gets that shaping (a method file with
    /// `[shaping]` is always run with it; `companion method --flown` writes one). Its clearances are
    /// widened by `clearance_margin_m`, each plan eased in and smoothed before it is executed
    /// (`fafp_plan::smoothing::Shaping`), and a plan whose executable prefix jumps farther than the
    /// vehicle can fly rejected as a failed replan (`fafp_plan::safety::feasibility`). Plans are still
    /// executed exactly (no collision prevention, no tracking error); not the paper's protocol.
    #[arg(long)]
    pub as_flown: bool,
    /// Fly each plan's executable prefix through a model of a multicopter behind PX4's position and
    /// velocity loops (`fafp_bench::tracking`: PX4 v1.16 gains, the SIH quadrotor's drag, a lagged
    /// response, streamed as `companion run` streams) instead of exactly, and replan as `companion
    /// run` does (from the plan while within planning.replan_from_plan_within_m of it, else from the
    /// flown state). Collisions are checked on the flown path. Not the paper's protocol.
    #[arg(long)]
    pub tracked: bool,
    /// With --as-flown / --tracked: `companion run`'s settings from this companion.toml instead of
    /// its defaults.
    #[arg(long, value_name = "FILE")]
    pub companion_config: Option<std::path::PathBuf>,
    /// Check the benchmark's calibration criteria instead of comparing methods: runs direct-chase,
    /// follow-prior and future-mpc on every ID and OOD group of the benchmark version --suite names
    /// (v2 unless it starts with `v1`), writes calibration.md / calibration.json beside the usual
    /// report and exits non-zero when a criterion fails (mission_configs/README.md lists them).
    #[arg(long)]
    pub calibrate: bool,
}

pub struct Group {
    pub mission: Mission,
    pub scenes: Vec<Scene>,
    pub skipped: Vec<(usize, String)>,
}

/// Generate every group's scenes (in parallel over groups).
pub fn build_groups(missions: Vec<Mission>, limit: Option<usize>) -> Result<Vec<Group>> {
    missions
        .into_par_iter()
        .map(|mut m| {
            if let Some(n) = limit {
                m.episodes = m.episodes.min(n);
            }
            let g = generate_group(&m)?;
            Ok(Group { mission: m, scenes: g.scenes, skipped: g.skipped })
        })
        .collect()
}

/// One benchmark run of `a`'s methods on `a`'s suite or missions. `companion bench` sends
/// `--calibrate` and the paper suites to their own modules first (main.rs).
pub fn run(a: BenchArgs) -> Result<()> {
    let started = std::time::Instant::now();
    let groups = prepare(&a)?;
    run_groups(&a, &groups, started)
}

/// Check the arguments and generate the scenes of every group `a` names.
pub fn prepare(a: &BenchArgs) -> Result<Vec<Group>> {
    let mut ms = if a.mission.is_empty() { missions::suite(&a.suite)? } else { a.mission.iter().map(|p| missions::load_file(p)).collect::<Result<_>>()? };
    if let Some(s) = a.seed {
        for m in &mut ms {
            m.episode_seed = s;
        }
    }
    if a.methods.is_empty() {
        bail!("--methods is empty");
    }
    if let Some(s) = a.noise_scale {
        if !(s.is_finite() && s >= 0.0) {
            bail!("--noise-scale must be a finite number ≥ 0, got {s}");
        }
    }
    for name in &a.methods {
        registry::make_planner_with(name, a.noise_scale)?;
    }
    registry::bench_predictor(&a.predictor)?;
    if let Some(t) = a.threads {
        // Only the first call in a process sets the global pool (the paper suite runs several benches).
        let _ = rayon::ThreadPoolBuilder::new().num_threads(t).build_global();
    }
    eprintln!("generating scenes for {} groups…", ms.len());
    build_groups(ms, a.episodes_per_group)
}

/// Run every method of `a` on `groups` (from [`prepare`]) and write the report into `a.out`; the
/// recorded wall time counts from `started`.
pub fn run_groups(a: &BenchArgs, groups: &[Group], started: std::time::Instant) -> Result<()> {
    let rows = evaluate(a, groups)?;
    write_report(a, groups, &rows, started)
}

/// Every method of `a` on every episode of `groups`: one row per episode × method, and the
/// diagnosed contacts when `a.contacts`.
pub fn evaluate(a: &BenchArgs, groups: &[Group]) -> Result<(Vec<EpisodeRow>, Vec<ContactRow>)> {
    let jobs: Vec<(usize, usize)> = groups.iter().enumerate().flat_map(|(g, gr)| (0..gr.scenes.len()).map(move |e| (g, e))).collect();
    let bar = ProgressBar::new((jobs.len() * a.methods.len()) as u64);
    bar.set_style(ProgressStyle::with_template("{bar:40} {pos}/{len} episodes·methods  {elapsed} (eta {eta}) {msg}").unwrap_or_else(|_| ProgressStyle::default_bar()));
    // `companion run`'s planning and streaming settings (its defaults or --companion-config), for
    // --as-flown and --tracked.
    let run_cfg = match &a.companion_config {
        Some(p) => fafp_runtime::config::CompanionConfig::from_toml(&std::fs::read_to_string(p).with_context(|| format!("reading --companion-config {}", p.display()))?)?,
        None => fafp_runtime::config::CompanionConfig::default(),
    };
    let flown = &run_cfg.planning;
    let tracking = fafp_bench::tracking::TrackingModel { lead_s: run_cfg.setpoint.lead_s as f32, drag_feedforward: run_cfg.setpoint.drag_feedforward_per_s as f32, ..fafp_bench::tracking::TrackingModel::px4() };
    let opts = RolloutOptions {
        future_bias: a.future_bias,
        record_plans: a.contacts,
        oracle_futures: a.predictor == registry::ORACLE,
        trail_guide: None,
        shaping: None,
        reject_infeasible: false,
        tracking: a.tracked.then_some(tracking),
        replan_from_plan_within_m: flown.replan_from_plan_within_m,
    };
    // Each method resolved once (a method file is read here, not per episode).
    let methods: Vec<(&String, fafp_plan::method::Method)> = a.methods.iter().map(|n| Ok((n, registry::method_with(n, a.noise_scale)?))).collect::<Result<_>>()?;
    let results: Vec<(EpisodeRow, Vec<ContactRow>)> = jobs
        .par_iter()
        .map(|&(g, e)| -> Result<Vec<(EpisodeRow, Vec<ContactRow>)>> {
            let gr = &groups[g];
            let scene = &gr.scenes[e];
            let ctx = EpisodeContext::new(scene);
            let predictor = registry::bench_predictor(&a.predictor)?;
            let clock = WallClock::new();
            let mut out = vec![];
            let setup = gr.mission.replan_setup();
            for (method, m) in &methods {
                let mut planner = registry::build(m).with_context(|| format!("method `{method}`"))?;
                // A method's own [shaping], else with --as-flown companion run's [planning]: as it flies.
                let shaping = m.shaping.or_else(|| a.as_flown.then(|| flown.flight_shaping()));
                if let Some(s) = &shaping {
                    s.configure(planner.as_mut(), &setup);
                }
                let trail_guide = (a.trail_guide || shaping.is_some_and(|s| s.trail_guide))
                    .then(|| TrailGuide::new(gr.mission.rollout.dt, scene.uav_radius, gr.mission.rollout.track_tolerance));
                let opts = RolloutOptions {
                    trail_guide,
                    shaping: shaping.map(|s| s.shaping(&setup, planner.as_ref())),
                    reject_infeasible: shaping.is_some(),
                    replan_from_plan_within_m: shaping.map_or(flown.replan_from_plan_within_m, |s| s.replan_from_plan_within_m),
                    ..opts
                };
                let res = run_episode(&ctx, &gr.mission, planner.as_mut(), predictor.as_ref(), &clock, opts);
                let metrics = episode_metrics(&res, gr.mission.rollout.dt, gr.mission.rollout.track_tolerance);
                let contacts = if a.contacts {
                    let (geometry, d_safe) = m.safety_model();
                    let r = &gr.mission.rollout;
                    diagnose(&res, &ctx.field, r.k_exec, r.check_step, geometry, d_safe)
                        .into_iter()
                        .map(|c| ContactRow { split: gr.mission.split.as_str().to_string(), group: gr.mission.name.clone(), episode: scene.episode, method: (*method).clone(), contact: c })
                        .collect()
                } else {
                    vec![]
                };
                let row = EpisodeRow {
                    split: gr.mission.split.as_str().to_string(),
                    group: gr.mission.name.clone(),
                    episode: scene.episode,
                    candidate: scene.candidate,
                    method: (*method).clone(),
                    metrics,
                    collided: res.collisions.iter().any(|c| *c),
                    planner_failures: res.planner_failures,
                    first_failure: res.first_failure.clone(),
                };
                out.push((row, contacts));
                bar.inc(1);
            }
            Ok(out)
        })
        .collect::<Result<Vec<_>>>()?
        .into_iter()
        .flatten()
        .collect();
    bar.finish_and_clear();
    let (rows, contacts): (Vec<EpisodeRow>, Vec<Vec<ContactRow>>) = results.into_iter().unzip();
    Ok((rows, contacts.into_iter().flatten().collect()))
}

/// summary.json, tables.md, episodes.csv, meta.json (and contacts.* when `a.contacts`) into `a.out`.
pub fn write_report(a: &BenchArgs, groups: &[Group], (rows, contacts): &(Vec<EpisodeRow>, Vec<ContactRow>), started: std::time::Instant) -> Result<()> {
    let wall = started.elapsed().as_secs_f64();
    let skips: Vec<(String, usize, usize)> = groups.iter().map(|g| (g.mission.name.clone(), g.scenes.len(), g.skipped.len())).collect();
    let skip_reasons: Vec<(String, usize, String)> = groups.iter().flat_map(|g| g.skipped.iter().map(|(c, r)| (g.mission.name.clone(), *c, r.clone()))).collect();
    let rep = report::Report::build(&rows, &a.methods, &skips, a.resamples);
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    rep.write(&a.out, rows, wall, &std::env::args().collect::<Vec<_>>().join(" "), a.future_bias, &skip_reasons)?;
    if a.contacts {
        write_contacts(&a.out, contacts, &a.methods)?;
    }
    println!("{}", rep.markdown());
    eprintln!("wrote {}/summary.json, tables.md, episodes.csv, meta.json in {wall:.1} s", a.out.display());
    Ok(())
}

/// One diagnosed contact of one episode.
pub struct ContactRow {
    pub split: String,
    pub group: String,
    pub episode: usize,
    pub method: String,
    pub contact: Contact,
}

/// contacts.csv (one row per collided step) and contacts.md (per split and method: collided steps
/// and episodes by cause; an episode counts under the cause of its first contact).
fn write_contacts(out: &std::path::Path, contacts: &[ContactRow], methods: &[String]) -> Result<()> {
    let mut csv = String::from("split,group,episode,method,step,replan,x,y,z,true_clearance,model_clearance,waypoint_model_clearance,step_length,nearest_sample,cause\n");
    for r in contacts {
        let c = &r.contact;
        csv += &format!(
            "{},{},{},{},{},{},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{}\n",
            r.split, r.group, r.episode, r.method, c.step, c.replan, c.point.x, c.point.y, c.point.z, c.true_clearance, c.model_clearance, c.waypoint_model_clearance, c.step_length, c.nearest_sample, c.cause.as_str()
        );
    }
    std::fs::write(out.join("contacts.csv"), csv).with_context(|| format!("writing {}/contacts.csv", out.display()))?;
    let mut md = String::from("| split | method | collided steps | episodes | fallback | unseen | model | repair |\n|---|---|---|---|---|---|---|---|\n");
    for split in ["id", "ood"] {
        for m in methods {
            let rows: Vec<&ContactRow> = contacts.iter().filter(|r| r.split == split && &r.method == m).collect();
            let mut first: std::collections::BTreeMap<(&str, usize), Cause> = Default::default();
            for r in &rows {
                first.entry((r.group.as_str(), r.episode)).or_insert(r.contact.cause);
            }
            let by = |c: Cause| {
                let steps = rows.iter().filter(|r| r.contact.cause == c).count();
                let eps = first.values().filter(|x| **x == c).count();
                format!("{steps} ({eps})")
            };
            md += &format!("| {split} | {m} | {} | {} | {} | {} | {} | {} |\n", rows.len(), first.len(), by(Cause::Fallback), by(Cause::Unseen), by(Cause::Model), by(Cause::Repair));
        }
    }
    md += "\nCells: collided steps (episodes whose first contact had that cause). Causes: fafp_bench::contact_diagnosis.\n";
    std::fs::write(out.join("contacts.md"), md).with_context(|| format!("writing {}/contacts.md", out.display()))?;
    Ok(())
}
