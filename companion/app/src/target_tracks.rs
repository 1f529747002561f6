//! Target-motion data for the predictor, made in memory from the scene generator.
//!
//! Scenes: the ID missions at the training episode seed (never a benchmark episode), split 80/10/10
//! by scene id exactly as the expert data is. In each scene a UAV is flown by a driver planner
//! (default `future-mpc`, with the constant-velocity predictor, so the data never depends on the
//! predictor being trained) and every replan's observation — the target history, the forward lidar
//! points, the UAV state, as a planner sees them — is a sample with the target's true future.
use crate::missions;
use anyhow::{Context, Result};
use fafp_expert::dataset::{mission_quota, scene_id, split_scenes, training_mission, Split, SPLIT_SEED, TRAIN_EPISODE_SEED};
use fafp_expert::episode::target_observations;
use fafp_bench::mission::Mission;
use fafp_plan::predictor::ConstantVelocityPredictor;
use fafp_bench::rollout::EpisodeContext;
use fafp_bench::scene::generate_candidate;
use fafp_predictor_net::data::Sample;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use std::collections::BTreeMap;

pub const DEFAULT_DRIVER: &str = "future-mpc";

pub struct Tracks {
    pub split: Split,
    /// Samples by scene id.
    pub samples: BTreeMap<String, Vec<Sample>>,
}

impl Tracks {
    pub fn of(&self, ids: &[String]) -> Vec<Sample> {
        ids.iter().filter_map(|id| self.samples.get(id)).flatten().cloned().collect()
    }
}

/// What a tracks file must have been made with to be reused: the pool, the driver, the training
/// seed and the text of every ID mission (a changed generator needs `--fresh-tracks`).
fn cache_key(scenes: usize, driver: &str) -> Result<serde_json::Value> {
    let missions: Vec<String> = missions::EMBEDDED.iter().map(|(f, t)| format!("{f}:{:016x}", fafp_types::rng::hash_str(t))).collect();
    Ok(serde_json::json!({ "scenes": scenes, "driver": driver, "train_episode_seed": TRAIN_EPISODE_SEED, "missions": missions, "version": env!("CARGO_PKG_VERSION") }))
}

/// The tracks of [`generate`], read from `cache` (a file stem) when `reuse` and it holds exactly this
/// pool, else made and (for a full pool) written there.
pub fn load_or_generate(cache: Option<&std::path::Path>, reuse: bool, scenes: usize, driver: &str, probe_only: bool) -> Result<Tracks> {
    let key = cache_key(scenes, driver)?;
    if let (Some(stem), true) = (cache, reuse) {
        if let Some(all) = fafp_predictor_net::tracks_file::load(stem, &key).with_context(|| format!("reading {}", stem.display()))? {
            eprintln!("target tracks: {} samples from {}", all.len(), stem.display());
            let mut samples: BTreeMap<String, Vec<Sample>> = BTreeMap::new();
            for s in all {
                samples.entry(s.scene_id.clone()).or_default().push(s);
            }
            let ids: Vec<String> = samples.keys().cloned().collect();
            return Ok(Tracks { split: split_scenes(&ids, SPLIT_SEED), samples });
        }
    }
    let t = generate(scenes, driver, probe_only)?;
    if let (Some(stem), false) = (cache, probe_only) {
        let all: Vec<Sample> = t.samples.values().flatten().cloned().collect();
        fafp_predictor_net::tracks_file::save(stem, &key, &all).with_context(|| format!("writing {}", stem.display()))?;
        eprintln!("target tracks: {} samples written to {}", all.len(), stem.display());
    }
    Ok(t)
}

/// A pool of `scenes` scenes over the ID missions (the first effective generator candidates of each,
/// as the expert data takes them). `probe_only`: only the test split's scenes are flown (the others
/// are generated to know the pool, not flown); otherwise every scene is generated and flown once.
pub fn generate(scenes: usize, driver: &str, probe_only: bool) -> Result<Tracks> {
    let ms: Vec<Mission> = missions::suite("id")?.iter().map(|m| training_mission(m, TRAIN_EPISODE_SEED)).collect::<std::result::Result<_, _>>()?;
    crate::registry::make_planner(driver).with_context(|| format!("--driver {driver}"))?;
    let bar = ProgressBar::new(scenes as u64);
    bar.set_style(ProgressStyle::with_template("target tracks {bar:30} {pos}/{len} scenes {elapsed} (eta {eta})").unwrap_or_else(|_| ProgressStyle::default_bar()));
    let cv = ConstantVelocityPredictor::default();
    let fly = |m: &Mission, id: &str, scene: &fafp_bench::scene::Scene| -> Result<Vec<Sample>> {
        let ctx = EpisodeContext::new(scene);
        let mut d = crate::registry::make_planner(driver)?;
        let obs = target_observations(&ctx, m, d.as_mut(), &cv);
        Ok(obs.iter().map(|o| Sample::from_observation(id, o, m.rollout.dt)).collect())
    };
    let made = pool(&ms, scenes, |m, id, scene| {
        bar.inc(1);
        if probe_only { Ok(vec![]) } else { fly(m, id, scene) }
    })?;
    bar.finish_and_clear();
    let ids: Vec<String> = made.keys().cloned().collect();
    let split = split_scenes(&ids, SPLIT_SEED);
    let samples = if probe_only {
        split.test.par_iter().map(|id| {
            let (mi, c, _) = &made[id];
            let scene = generate_candidate(&ms[*mi], *c).with_context(|| format!("scene {id}"))?;
            Ok((id.clone(), fly(&ms[*mi], id, &scene)?))
        }).collect::<Result<BTreeMap<_, _>>>()?
    } else {
        made.into_iter().map(|(id, (_, _, v))| (id, v)).collect()
    };
    Ok(Tracks { split, samples })
}

/// The first `mission_quota` effective candidates of every mission, `f` applied to each effective
/// scene (in parallel); a candidate the generator rejects is skipped, as the benchmark and the
/// expert data skip it. → scene id ↦ (mission index, candidate, f's value).
fn pool<T: Send>(ms: &[Mission], scenes: usize, f: impl Fn(&Mission, &str, &fafp_bench::scene::Scene) -> Result<T> + Sync) -> Result<BTreeMap<String, (usize, usize, T)>> {
    let mut out = BTreeMap::new();
    let mut next: Vec<usize> = vec![0; ms.len()];
    let mut have: Vec<usize> = vec![0; ms.len()];
    // Rounds: each mission's missing scenes from its next candidates, all missions in parallel.
    loop {
        let jobs: Vec<(usize, usize)> = (0..ms.len()).flat_map(|mi| (next[mi]..next[mi] + mission_quota(scenes, ms.len(), mi) - have[mi]).map(move |c| (mi, c))).collect();
        if jobs.is_empty() {
            return Ok(out);
        }
        for (mi, c) in &jobs {
            next[*mi] = next[*mi].max(c + 1);
            if *c > ms[*mi].max_candidates.max(scenes) * 20 {
                anyhow::bail!("mission `{}`: too many rejected candidates", ms[*mi].name);
            }
        }
        let made: Vec<Option<(String, usize, usize, T)>> = jobs
            .par_iter()
            .map(|&(mi, c)| {
                let m = &ms[mi];
                let id = scene_id(&m.name, m.episode_seed, c);
                let Ok(scene) = generate_candidate(m, c) else { return Ok(None) };
                Ok(Some((id.clone(), mi, c, f(m, &id, &scene)?)))
            })
            .collect::<Result<_>>()?;
        for (id, mi, c, v) in made.into_iter().flatten() {
            have[mi] += 1;
            out.insert(id, (mi, c, v));
        }
    }
}
