//! `companion data`: expert demonstrations for training (issue 3, item 1).
//!
//! Writes `<out>/scenes/<scene id>.jsonl` (one record per line, schema fafp.expert.v1, every
//! planner's records of that scene), `<out>/split.json` (80/10/10 by scene id, seed 0) and
//! `<out>/manifest.json`. Resumable: a scene file that exists and holds records of every requested
//! planner is kept; files are written under a temporary name and renamed when complete.
use crate::clock::WallClock;
use crate::missions;
use crate::registry;
use anyhow::{bail, Context, Result};
use clap::Args;
use fafp_expert::dataset::{first_effective, mission_quota, scene_id, split_scenes, training_mission, SPLIT_SEED, TRAIN_EPISODE_SEED};
use fafp_expert::episode::{driven_episode, expert_episode};
use fafp_expert::follow::ExpertConfig;
use fafp_expert::PlannerKind;
use fafp_plan::flow::sampler::UNIT_NOISE_SCALE;
use fafp_bench::mission::Mission;
use fafp_bench::rollout::EpisodeContext;
use fafp_bench::scene::generate_candidate;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::io::{BufRead, BufWriter, Write};
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct DataArgs {
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
    /// Scenes in the pool (split evenly over the missions; skipped generator candidates do not count).
    #[arg(long, default_value_t = 300)]
    pub scenes: usize,
    /// Expert planners, comma separated.
    #[arg(long, value_delimiter = ',', default_value = "rrtstar,rrtconnect,bitstar,prmstar")]
    pub planners: Vec<String>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Episode seed of the training scene pool (must differ from the benchmark's 123).
    #[arg(long, default_value_t = TRAIN_EPISODE_SEED)]
    pub seed: u64,
    /// Mission TOML files (default: the embedded ID forest missions).
    #[arg(long)]
    pub mission: Vec<PathBuf>,
    /// States per rollout (default: the mission's replans, 25).
    #[arg(long)]
    pub replans: Option<usize>,
    /// DAgger: the states are the ones this planner visits (e.g. flow-base, run as the benchmark
    /// runs it, with `--predictor`'s futures), labelled by every expert. Default: the expert's own
    /// rollout.
    #[arg(long)]
    pub driver: Option<String>,
    /// Target predictor of the DAgger driver: `learned` (default) or `constant-velocity`.
    #[arg(long, default_value = registry::DEFAULT_PREDICTOR)]
    pub predictor: String,
}

/// Per-planner tallies.
#[derive(Default, Clone)]
struct Tally {
    records: usize,
    success: usize,
    /// Records whose state has the target within the mission's track tolerance (the STT@8
    /// radius): how well the rollout that visited these states keeps up with the target.
    within: usize,
    seconds: f64,
}

impl Tally {
    fn add(&mut self, success: bool, within: bool, seconds: f64) {
        self.records += 1;
        self.success += success as usize;
        self.within += within as usize;
        self.seconds += seconds;
    }

    fn merge(&mut self, x: &Tally) {
        self.records += x.records;
        self.success += x.success;
        self.within += x.within;
        self.seconds += x.seconds;
    }
}

/// Whether the target (last history sample, ego frame: the UAV at the origin) is within `tol` m.
fn target_within(history: &[[f32; 3]], tol: f32) -> bool {
    history.last().is_some_and(|p| (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt() <= tol)
}

enum Outcome {
    Written(BTreeMap<String, Tally>),
    Kept(BTreeMap<String, Tally>),
}

/// One scene to produce: its id, mission index and generator candidate.
struct Job {
    id: String,
    mission: usize,
    candidate: usize,
}

/// The fields of a record the resume check and the summary need.
#[derive(Deserialize)]
struct RecordHead {
    planner: String,
    success: bool,
    plan_seconds: f64,
    target_history: Vec<[f32; 3]>,
}

/// Tallies of an existing scene file, or None if it is unreadable or misses a planner.
fn existing(path: &Path, planners: &[PlannerKind], tol: f32) -> Option<BTreeMap<String, Tally>> {
    let f = std::fs::File::open(path).ok()?;
    let mut t: BTreeMap<String, Tally> = BTreeMap::new();
    for line in std::io::BufReader::new(f).lines() {
        let h: RecordHead = serde_json::from_str(&line.ok()?).ok()?;
        t.entry(h.planner).or_default().add(h.success, target_within(&h.target_history, tol), h.plan_seconds);
    }
    planners.iter().all(|p| t.contains_key(p.name())).then_some(t)
}

fn run_scene(e: &Job, m: &Mission, planners: &[PlannerKind], cfg: &ExpertConfig, dir: &Path, driver: Option<&str>, predictor: &str) -> Result<Outcome> {
    let path = dir.join(format!("{}.jsonl", e.id));
    let tol = m.rollout.track_tolerance;
    if let Some(t) = existing(&path, planners, tol) {
        return Ok(Outcome::Kept(t));
    }
    let scene = generate_candidate(m, e.candidate).with_context(|| format!("scene {}", e.id))?;
    let ctx = EpisodeContext::new(&scene);
    let clock = WallClock::new();
    let tmp = dir.join(format!("{}.jsonl.tmp", e.id));
    let f = std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
    let mut w = BufWriter::new(f);
    let mut tally: BTreeMap<String, Tally> = BTreeMap::new();
    let records: Vec<_> = match driver {
        Some(name) => {
            // The DAgger round behind the shipped weights drove the learner at unit temperature.
            let mut d = registry::make_planner_with(name, Some(UNIT_NOISE_SCALE))?;
            driven_episode(&ctx, m, &e.id, planners, cfg, &clock, d.as_mut(), registry::make_predictor_named(predictor)?.as_ref())
        }
        None => planners.iter().flat_map(|&k| expert_episode(&ctx, m, &e.id, k, cfg, &clock)).collect(),
    };
    for rec in records {
        tally.entry(rec.planner.clone()).or_default().add(rec.success, target_within(&rec.target_history, tol), rec.plan_seconds);
        serde_json::to_writer(&mut w, &rec)?;
        w.write_all(b"\n")?;
    }
    w.into_inner().map_err(|e| e.into_error()).and_then(|f| f.sync_all()).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, &path).with_context(|| format!("renaming {} → {}", tmp.display(), path.display()))?;
    Ok(Outcome::Written(tally))
}

pub fn run(a: DataArgs) -> Result<()> {
    let base = if a.mission.is_empty() { missions::suite("id")? } else { a.mission.iter().map(|p| missions::load_file(p)).collect::<Result<_>>()? };
    let mut ms: Vec<Mission> = base.iter().map(|m| training_mission(m, a.seed)).collect::<std::result::Result<_, _>>()?;
    if let Some(r) = a.replans {
        if r == 0 {
            bail!("--replans must be >= 1");
        }
        for m in &mut ms {
            m.rollout.max_replans = r;
        }
    }
    let planners: Vec<PlannerKind> = a
        .planners
        .iter()
        .map(|n| PlannerKind::from_name(n).with_context(|| format!("unknown planner `{n}` (available: rrtstar, rrtconnect, bitstar, prmstar)")))
        .collect::<Result<_>>()?;
    if planners.is_empty() {
        bail!("--planners is empty");
    }
    if let Some(d) = &a.driver {
        // Fail before the scene loop when the driver (or its weights) is unavailable.
        registry::make_planner_with(d, Some(UNIT_NOISE_SCALE)).with_context(|| format!("--driver {d}"))?;
        registry::make_predictor_named(&a.predictor).context("--predictor")?;
    }
    if let Some(t) = a.threads {
        rayon::ThreadPoolBuilder::new().num_threads(t).build_global().context("thread pool")?;
    }
    let dir = a.out.join("scenes");
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let cfg = ExpertConfig::default();
    let started = std::time::Instant::now();
    // Which candidates are effective scenes (an existing file says so without regenerating).
    eprintln!("selecting {} scenes from {} missions…", a.scenes, ms.len());
    let chosen = ms
        .par_iter()
        .enumerate()
        .map(|(mi, m)| first_effective(m, mission_quota(a.scenes, ms.len(), mi), |c| dir.join(format!("{}.jsonl", scene_id(&m.name, m.episode_seed, c))).exists()))
        .collect::<std::result::Result<Vec<_>, _>>()?;
    let mut entries = vec![];
    let mut skipped = vec![];
    for (mi, (found, skips)) in chosen.iter().enumerate() {
        let m = &ms[mi];
        entries.extend(found.iter().map(|&c| Job { id: scene_id(&m.name, m.episode_seed, c), mission: mi, candidate: c }));
        skipped.extend(skips.iter().map(|(c, why)| serde_json::json!({ "id": scene_id(&m.name, m.episode_seed, *c), "reason": why })));
    }
    // Interleave the missions so progress (and an interrupted run) covers every density.
    entries.sort_by_key(|e| (e.candidate, e.mission));
    let bar = ProgressBar::new(entries.len() as u64);
    bar.set_style(ProgressStyle::with_template("{bar:40} {pos}/{len} scenes  {elapsed} (eta {eta}) {msg}").unwrap_or_else(|_| ProgressStyle::default_bar()));
    let outcomes: Vec<(String, Outcome)> = entries
        .par_iter()
        .map(|e| {
            let o = run_scene(e, &ms[e.mission], &planners, &cfg, &dir, a.driver.as_deref(), &a.predictor);
            bar.inc(1);
            o.map(|o| (e.id.clone(), o))
        })
        .collect::<Result<_>>()?;
    bar.finish_and_clear();
    let wall = started.elapsed().as_secs_f64();

    let (mut new_t, mut all_t) = (BTreeMap::<String, Tally>::new(), BTreeMap::<String, Tally>::new());
    let (mut ids, mut kept) = (vec![], 0usize);
    for (id, o) in &outcomes {
        let (t, fresh) = match o {
            Outcome::Written(t) => (t, true),
            Outcome::Kept(t) => {
                kept += 1;
                (t, false)
            }
        };
        ids.push(id.clone());
        for (p, x) in t {
            for acc in if fresh { vec![&mut new_t, &mut all_t] } else { vec![&mut all_t] } {
                acc.entry(p.clone()).or_default().merge(x);
            }
        }
    }
    let split = split_scenes(&ids, SPLIT_SEED);
    std::fs::write(a.out.join("split.json"), serde_json::to_string_pretty(&split)?).context("writing split.json")?;
    let per_planner: serde_json::Map<String, serde_json::Value> = all_t
        .iter()
        .map(|(p, t)| (p.clone(), serde_json::json!({ "records": t.records, "success": t.success, "success_rate": t.success as f64 / t.records.max(1) as f64, "target_within_tolerance": t.within as f64 / t.records.max(1) as f64, "mean_plan_seconds": t.seconds / t.records.max(1) as f64 })))
        .collect();
    let new_records: usize = new_t.values().map(|t| t.records).sum();
    let manifest = serde_json::json!({
        "schema": fafp_expert::episode::RECORD_SCHEMA,
        "command": std::env::args().collect::<Vec<_>>().join(" "),
        "scene_seed": a.seed,
        "split_seed": SPLIT_SEED,
        "missions": ms.iter().map(|m| m.name.clone()).collect::<Vec<_>>(),
        "planners": planners.iter().map(|p| p.name()).collect::<Vec<_>>(),
        "driver": a.driver,
        "driver_predictor": a.driver.as_ref().map(|_| a.predictor.clone()),
        "scenes": ids.len(),
        "skipped": skipped,
        "split": { "train": split.train.len(), "val": split.val.len(), "test": split.test.len() },
        "per_planner": per_planner,
        "config": format!("{cfg:?}"),
        "last_run": { "wall_seconds": wall, "threads": rayon::current_num_threads(), "new_records": new_records, "records_per_second": new_records as f64 / wall.max(1e-9) },
    });
    std::fs::write(a.out.join("manifest.json"), serde_json::to_string_pretty(&manifest)?).context("writing manifest.json")?;

    println!("expert data in {} — {} scenes ({} kept from an earlier run, {} skipped candidates)", a.out.display(), ids.len(), kept, skipped.len());
    println!("split (seed {SPLIT_SEED}): {} train / {} val / {} test", split.train.len(), split.val.len(), split.test.len());
    // "target near": share of the visited states with the target within the track tolerance.
    println!("{:<12} {:>8} {:>8} {:>9} {:>12} {:>12}", "planner", "records", "success", "rate", "target near", "mean plan s");
    for (p, t) in &all_t {
        let n = t.records.max(1) as f64;
        println!("{:<12} {:>8} {:>8} {:>8.1}% {:>11.1}% {:>12.4}", p, t.records, t.success, 100.0 * t.success as f64 / n, 100.0 * t.within as f64 / n, t.seconds / n);
    }
    println!("this run: {new_records} new records in {wall:.1} s on {} threads = {:.1} records/s", rayon::current_num_threads(), new_records as f64 / wall.max(1e-9));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::target_within;

    #[test]
    fn the_target_is_near_within_the_tolerance_of_the_uav_at_the_ego_origin() {
        assert!(target_within(&[[9.0, 9.0, 0.0], [3.0, 4.0, 0.0]], 5.0), "the last sample counts");
        assert!(!target_within(&[[3.0, 4.0, 0.0]], 4.99));
        assert!(!target_within(&[], 8.0), "no history, not near");
    }
}
