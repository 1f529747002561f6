//! Expert JSONL (scene-aligned, `fafp.expert.v1`) → training samples. Only successful records with
//! a full H-waypoint expert are used. Futures come from a swappable [`Predictor`] (constant velocity
//! during training here), computed once per record exactly as the planner would see them.
use crate::features::CondFeatures;
#[cfg(feature = "train")]
use {
    crate::config::Config,
    crate::error::{io_err, FlowNetError, Result},
    crate::features::{build, RawCondition},
    fafp_expert::episode::ExpertRecord,
    fafp_types::predictor::{Predictor, PredictorInput},
    fafp_types::vehicle::UavState,
    fafp_types::Vec3,
    serde::Deserialize,
    std::io::BufRead,
    std::path::Path,
};

#[derive(Clone, Debug)]
pub struct Sample {
    pub cond: CondFeatures,
    /// Expert waypoints p_1..p_H, ego frame (m), flat H × 3.
    pub x1: Vec<f32>,
}

#[cfg(feature = "train")]
#[derive(Deserialize)]
struct SplitFile {
    train: Vec<String>,
    val: Vec<String>,
}

#[cfg(feature = "train")]
fn v3(a: &[f32; 3]) -> Vec3 {
    Vec3::new(a[0], a[1], a[2])
}

#[cfg(feature = "train")]
/// One record → a sample (None for unsuccessful / incomplete records).
pub fn record_sample(
    cfg: &Config,
    rec: &ExpertRecord,
    predictor: &dyn Predictor,
) -> Result<Option<Sample>> {
    if !rec.success
        || rec.expert.len() != cfg.horizon
        || rec.target_history.is_empty()
        || !rec.expert.iter().flatten().all(|x| x.is_finite())
    {
        return Ok(None);
    }
    let hist: Vec<Vec3> = rec.target_history.iter().map(v3).collect();
    let obs: Vec<Vec3> = rec.obstacles.iter().map(v3).collect();
    let s = &rec.uav_state;
    let uav = UavState {
        position: v3(&s.position),
        velocity: v3(&s.velocity),
        acceleration: v3(&s.acceleration),
    };
    let pin = PredictorInput {
        target_history: &hist,
        obstacles: &obs,
        uav,
        dt: rec.dt,
        horizon: cfg.horizon,
        k: cfg.futures,
    };
    let fut = predictor.predict(&pin).map_err(|e| {
        FlowNetError::Data(format!(
            "predictor on {} replan {}: {e}",
            rec.scene_id, rec.replan
        ))
    })?;
    let futures: Vec<Vec<[f32; 3]>> = fut
        .hypotheses
        .iter()
        .map(|h| h.iter().map(|p| [p.x, p.y, p.z]).collect())
        .collect();
    let l = &rec.limits;
    let raw = RawCondition {
        uav: [s.position, s.velocity, s.acceleration],
        band: [l.z_min, l.z_max, l.altitude],
        max_speed: l.max_speed,
        max_accel: l.max_accel,
        dt: rec.dt,
        history: &rec.target_history,
        obstacles: &rec.obstacles,
        futures: &futures,
        logits: &fut.logits,
    };
    match build(cfg, &raw) {
        Ok(cond) => Ok(Some(Sample {
            cond,
            x1: rec.expert.iter().flatten().copied().collect(),
        })),
        Err(_) => Ok(None),
    }
}

#[cfg(feature = "train")]
/// All usable samples of one scene file.
pub fn load_scene(cfg: &Config, path: &Path, predictor: &dyn Predictor) -> Result<Vec<Sample>> {
    let f = std::fs::File::open(path).map_err(|e| io_err(path, e))?;
    let mut out = vec![];
    let predictor = RepeatMemo { inner: predictor, last: std::sync::Mutex::new(None) };
    let predictor = &predictor;
    for (i, line) in std::io::BufReader::new(f).lines().enumerate() {
        let line = line.map_err(|e| io_err(path, e))?;
        if line.trim().is_empty() {
            continue;
        }
        let rec: ExpertRecord = serde_json::from_str(&line)
            .map_err(|e| FlowNetError::Data(format!("{}:{}: {e}", path.display(), i + 1)))?;
        if let Some(s) = record_sample(cfg, &rec, predictor)? {
            out.push(s);
        }
    }
    Ok(out)
}

#[cfg(feature = "train")]
/// A predictor that answers a repeated input from memory: the DAgger records of one state (one per
/// expert) are adjacent and share the observation, so the (learned, costly) prediction runs once.
struct RepeatMemo<'a> {
    inner: &'a dyn Predictor,
    last: std::sync::Mutex<Option<(Vec<u32>, fafp_types::predictor::TargetFutures)>>,
}

#[cfg(feature = "train")]
impl Predictor for RepeatMemo<'_> {
    fn name(&self) -> &str {
        self.inner.name()
    }

    fn predict(&self, i: &PredictorInput) -> fafp_types::error::Result<fafp_types::predictor::TargetFutures> {
        let key: Vec<u32> = i.target_history.iter().chain(i.obstacles).chain([&i.uav.position, &i.uav.velocity, &i.uav.acceleration])
            .flat_map(|p| p.iter().map(|x| x.to_bits()).collect::<Vec<_>>())
            .chain([i.dt.to_bits(), i.horizon as u32, i.k as u32])
            .collect();
        let mut last = self.last.lock().map_err(|_| fafp_types::error::CoreError::InvalidInput("predictor memo poisoned".into()))?;
        if let Some((k, f)) = last.as_ref() {
            if *k == key {
                return Ok(f.clone());
            }
        }
        let f = self.inner.predict(i)?;
        *last = Some((key, f.clone()));
        Ok(f)
    }
}

#[cfg(feature = "train")]
/// Train and validation samples from an expert folder (`split.json` + `scenes/<id>.jsonl`).
/// `max_scenes` caps scenes per split (0 = all), for smoke runs.
pub fn load_split(
    cfg: &Config,
    dir: &Path,
    predictor: &dyn Predictor,
    max_scenes: usize,
) -> Result<(Vec<Sample>, Vec<Sample>)> {
    let sp = dir.join("split.json");
    let text = std::fs::read_to_string(&sp).map_err(|e| io_err(&sp, e))?;
    let split: SplitFile = serde_json::from_str(&text)
        .map_err(|e| FlowNetError::Data(format!("{}: {e}", sp.display())))?;
    let load = |ids: &[String]| -> Result<Vec<Sample>> {
        let n = if max_scenes == 0 {
            ids.len()
        } else {
            max_scenes.min(ids.len())
        };
        let mut all = vec![];
        for id in &ids[..n] {
            let p = dir.join("scenes").join(format!("{id}.jsonl"));
            if p.exists() {
                all.extend(load_scene(cfg, &p, predictor)?);
            }
        }
        Ok(all)
    };
    let (train, val) = (load(&split.train)?, load(&split.val)?);
    if train.is_empty() || val.is_empty() {
        return Err(FlowNetError::Data(format!(
            "{}: {} train / {} val usable records",
            dir.display(),
            train.len(),
            val.len()
        )));
    }
    Ok((train, val))
}
