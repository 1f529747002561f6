//! Predictor training data from the expert JSONL (`<dir>/split.json`, `<dir>/scenes/<id>.jsonl`).
//!
//! Each state is recorded once per expert planner (4×) with the same target track; records are
//! deduplicated by (scene_id, replan), keeping the first successful one.
use crate::config::Config;
use crate::error::{io_err, NetError, Result};
use crate::features::{extract, Canon, RawFeatures};
use fafp_core::expert::dataset::Split;
use fafp_core::expert::episode::ExpertRecord;
use fafp_core::Vec3;
use std::collections::HashSet;
use std::io::BufRead;
use std::path::Path;

/// One predictor observation with its ground-truth future, in the ego frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    pub scene_id: String,
    pub replan: usize,
    pub history: Vec<Vec3>,
    pub future: Vec<Vec3>,
    pub obstacles: Vec<Vec3>,
    pub uav_vel: Vec3,
    pub uav_acc: Vec3,
    pub dt: f32,
}

fn v3(a: &[f32; 3]) -> Vec3 {
    Vec3::new(a[0], a[1], a[2])
}

impl Sample {
    pub fn from_record(r: &ExpertRecord) -> Sample {
        Sample {
            scene_id: r.scene_id.clone(),
            replan: r.replan,
            history: r.target_history.iter().map(v3).collect(),
            future: r.target_future.iter().map(v3).collect(),
            obstacles: r.obstacles.iter().map(v3).collect(),
            uav_vel: v3(&r.uav_state.velocity),
            uav_acc: v3(&r.uav_state.acceleration),
            dt: r.dt,
        }
    }
}

pub fn load_split(dir: &Path) -> Result<Split> {
    let p = dir.join("split.json");
    let text = std::fs::read_to_string(&p).map_err(|e| io_err(&p, e))?;
    serde_json::from_str(&text).map_err(|e| NetError::Parse { path: p.display().to_string(), reason: e.to_string() })
}

/// Samples of the given scenes, deduplicated by (scene_id, replan); only `success` records, and only
/// those with the model's L and H.
pub fn load_scenes(dir: &Path, ids: &[String], cfg: &Config) -> Result<Vec<Sample>> {
    let mut out = Vec::new();
    let mut seen: HashSet<(String, usize)> = HashSet::new();
    for id in ids {
        let p = dir.join("scenes").join(format!("{id}.jsonl"));
        let f = std::fs::File::open(&p).map_err(|e| io_err(&p, e))?;
        for (i, line) in std::io::BufReader::new(f).lines().enumerate() {
            let line = line.map_err(|e| io_err(&p, e))?;
            if line.trim().is_empty() {
                continue;
            }
            let r: ExpertRecord = serde_json::from_str(&line).map_err(|e| NetError::Parse { path: format!("{}:{}", p.display(), i + 1), reason: e.to_string() })?;
            if !r.success || r.target_history.len() != cfg.history || r.target_future.len() != cfg.horizon {
                continue;
            }
            if seen.insert((r.scene_id.clone(), r.replan)) {
                out.push(Sample::from_record(&r));
            }
        }
    }
    Ok(out)
}

/// A sample turned into model features once, with its ground truth in the canonical frame.
pub struct Prepared {
    pub canon: Canon,
    pub feats: RawFeatures,
    /// H × 3 canonical ground-truth future.
    pub gt: Vec<f32>,
}

impl Prepared {
    pub fn new(s: &Sample, cfg: &Config) -> Result<Prepared> {
        let (canon, feats) = extract(&s.history, &s.obstacles, &s.uav_vel, &s.uav_acc, cfg.history, cfg.dt, cfg.max_points)?;
        let gt = s.future.iter().take(cfg.horizon).flat_map(|p| {
            let q = canon.point_in(p);
            [q.x, q.y, q.z]
        }).collect();
        Ok(Prepared { canon, feats, gt })
    }

    /// True future minus the CV base (canonical, H × 3).
    pub fn residual(&self, cfg: &Config) -> Vec<f32> {
        self.gt.iter().zip(self.canon.base(cfg.horizon, cfg.dt)).map(|(g, b)| g - b).collect()
    }
}

pub fn prepare_all(samples: &[Sample], cfg: &Config) -> Result<Vec<Prepared>> {
    samples.iter().filter(|s| s.future.iter().all(|p| p.iter().all(|x| x.is_finite()))).map(|s| Prepared::new(s, cfg)).collect()
}
