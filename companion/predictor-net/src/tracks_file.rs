//! A file of predictor samples: `<stem>.safetensors` (arrays) + `<stem>.json` (scene ids, replans,
//! and the key of what made them), so target tracks are made once and reused by later stages.
use crate::data::Sample;
use crate::error::{io_err, NetError, Result};
use candle_core::{Device, Tensor};
use fafp_types::Vec3;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::Path;

pub const SCHEMA: &str = "fafp.target_tracks.v1";

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Sidecar {
    schema: String,
    /// What made the samples; a reader compares it with what it would make.
    key: serde_json::Value,
    scene_ids: Vec<String>,
    replans: Vec<usize>,
}

fn werr(path: &Path, reason: impl std::fmt::Display) -> NetError {
    NetError::Weights { path: path.display().to_string(), reason: reason.to_string() }
}

/// Write `samples` (all with the same history and future lengths) under `stem`.
pub fn save(stem: &Path, key: &serde_json::Value, samples: &[Sample]) -> Result<()> {
    let n = samples.len();
    let (l, h) = samples.first().map(|s| (s.history.len(), s.future.len())).unwrap_or((0, 0));
    if samples.iter().any(|s| s.history.len() != l || s.future.len() != h) {
        return Err(NetError::Data("samples differ in history or horizon length".into()));
    }
    let p = samples.iter().map(|s| s.obstacles.len()).max().unwrap_or(0).max(1);
    let flat = |f: &dyn Fn(&Sample) -> Vec<Vec3>, len: usize| -> Vec<f32> {
        samples.iter().flat_map(|s| {
            let mut v: Vec<f32> = f(s).iter().flat_map(|q| [q.x, q.y, q.z]).collect();
            v.resize(len * 3, 0.0);
            v
        }).collect()
    };
    let dev = Device::Cpu;
    let mut t: HashMap<String, Tensor> = HashMap::new();
    t.insert("history".into(), Tensor::from_vec(flat(&|s| s.history.clone(), l), (n, l, 3), &dev)?);
    t.insert("future".into(), Tensor::from_vec(flat(&|s| s.future.clone(), h), (n, h, 3), &dev)?);
    t.insert("obstacles".into(), Tensor::from_vec(flat(&|s| s.obstacles.clone(), p), (n, p, 3), &dev)?);
    t.insert("n_obstacles".into(), Tensor::from_vec(samples.iter().map(|s| s.obstacles.len() as u32).collect::<Vec<_>>(), n, &dev)?);
    t.insert("uav".into(), Tensor::from_vec(flat(&|s| vec![s.uav_vel, s.uav_acc], 2), (n, 2, 3), &dev)?);
    t.insert("dt".into(), Tensor::from_vec(samples.iter().map(|s| s.dt).collect::<Vec<_>>(), n, &dev)?);
    if let Some(d) = stem.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(d).map_err(|e| io_err(d, e))?;
    }
    let w = stem.with_extension("safetensors");
    candle_core::safetensors::save(&t, &w).map_err(|e| werr(&w, e))?;
    let side = Sidecar { schema: SCHEMA.into(), key: key.clone(), scene_ids: samples.iter().map(|s| s.scene_id.clone()).collect(), replans: samples.iter().map(|s| s.replan).collect() };
    let j = stem.with_extension("json");
    std::fs::write(&j, serde_json::to_string(&side).map_err(|e| werr(&j, e))?).map_err(|e| io_err(&j, e))
}

/// Read the samples under `stem` when the file exists and was made with `key`; `Ok(None)` when it
/// is absent or was made otherwise (so the caller makes them again).
pub fn load(stem: &Path, key: &serde_json::Value) -> Result<Option<Vec<Sample>>> {
    let (w, j) = (stem.with_extension("safetensors"), stem.with_extension("json"));
    let Ok(text) = std::fs::read_to_string(&j) else { return Ok(None) };
    let side: Sidecar = serde_json::from_str(&text).map_err(|e| NetError::Parse { path: j.display().to_string(), reason: e.to_string() })?;
    if side.schema != SCHEMA || side.key != *key {
        return Ok(None);
    }
    let t = candle_core::safetensors::load(&w, &Device::Cpu).map_err(|e| werr(&w, e))?;
    let get = |name: &str| t.get(name).ok_or_else(|| werr(&w, format!("missing tensor `{name}`")));
    let (hist, fut, obs, uav) = (get("history")?.to_vec3::<f32>()?, get("future")?.to_vec3::<f32>()?, get("obstacles")?.to_vec3::<f32>()?, get("uav")?.to_vec3::<f32>()?);
    let (nobs, dt) = (get("n_obstacles")?.to_vec1::<u32>()?, get("dt")?.to_vec1::<f32>()?);
    let n = side.scene_ids.len();
    if [hist.len(), fut.len(), obs.len(), uav.len(), nobs.len(), dt.len(), side.replans.len()].iter().any(|&m| m != n) {
        return Err(werr(&w, format!("arrays do not all hold the sidecar's {n} samples")));
    }
    let v = |rows: &[Vec<f32>], take: usize| -> Vec<Vec3> { rows.iter().take(take).map(|r| Vec3::new(r[0], r[1], r[2])).collect() };
    Ok(Some(
        (0..n)
            .map(|i| Sample {
                scene_id: side.scene_ids[i].clone(),
                replan: side.replans[i],
                history: v(&hist[i], usize::MAX),
                future: v(&fut[i], usize::MAX),
                obstacles: v(&obs[i], nobs[i] as usize),
                uav_vel: Vec3::new(uav[i][0][0], uav[i][0][1], uav[i][0][2]),
                uav_acc: Vec3::new(uav[i][1][0], uav[i][1][1], uav[i][1][2]),
                dt: dt[i],
            })
            .collect(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_round_trip_and_another_key_is_a_miss() {
        let mut s = crate::synthetic::samples(5, 1, 16, 64, 0.2);
        s[2].obstacles.truncate(3);
        let dir = std::env::temp_dir().join(format!("fafp_tracks_{}", std::process::id()));
        let stem = dir.join("t");
        let key = serde_json::json!({ "scenes": 5 });
        save(&stem, &key, &s).unwrap();
        assert_eq!(load(&stem, &key).unwrap().unwrap(), s);
        assert!(load(&stem, &serde_json::json!({ "scenes": 6 })).unwrap().is_none());
        assert!(load(&dir.join("absent"), &key).unwrap().is_none());
        let _ = std::fs::remove_dir_all(dir);
    }
}
