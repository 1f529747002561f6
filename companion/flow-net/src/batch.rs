//! Samples → batched tensors in the network's normalised space.
use crate::config::{Config, NormStats};
#[cfg(feature = "train")]
use crate::data::Sample;
use crate::features::{aux_dim, fut_dim, hist_dim, CondFeatures, OBS_DIM, UAV_DIM};
use crate::model::CondBatch;
use candle_core::{Device, Result, Tensor};

pub fn cond_batch(cfg: &Config, conds: &[&CondFeatures]) -> Result<CondBatch> {
    let b = conds.len();
    let cat = |f: &dyn Fn(&CondFeatures) -> &Vec<f32>| -> Vec<f32> {
        conds.iter().flat_map(|c| f(c).iter().copied()).collect()
    };
    let dev = &Device::Cpu;
    Ok(CondBatch {
        obs: Tensor::from_vec(cat(&|c| &c.obs), (b, cfg.obs_points, OBS_DIM), dev)?,
        uav: Tensor::from_vec(cat(&|c| &c.uav), (b, UAV_DIM), dev)?,
        hist: Tensor::from_vec(
            cat(&|c| &c.hist),
            (b, cfg.history_tokens(), hist_dim(cfg)),
            dev,
        )?,
        fut: Tensor::from_vec(
            cat(&|c| &c.fut),
            (b, cfg.futures, cfg.traj_tokens, fut_dim(cfg)),
            dev,
        )?,
        aux: Tensor::from_vec(cat(&|c| &c.aux), (b, cfg.traj_tokens, aux_dim(cfg)), dev)?,
        reference: Tensor::from_vec(
            cat(&|c| &c.reference)
                .iter()
                .map(|x| x / cfg.pos_scale)
                .collect::<Vec<f32>>(),
            (b, cfg.traj_tokens, 3 * cfg.waypoints_per_token()),
            dev,
        )?,
    })
}

/// Flat H×3 metres → normalised values (same layout) around the per-sample `centre` (H×3, m).
pub fn normalise(norm: &NormStats, centre: &[f32], x: &[f32]) -> Vec<f32> {
    x.chunks(3)
        .zip(centre.chunks(3))
        .enumerate()
        .flat_map(|(k, (p, c))| {
            (0..3).map(move |a| (p[a] - c[a] - norm.mean[k][a]) / norm.std[k][a])
        })
        .collect()
}

pub fn denormalise(norm: &NormStats, centre: &[f32], x: &[f32]) -> Vec<f32> {
    x.chunks(3)
        .zip(centre.chunks(3))
        .enumerate()
        .flat_map(|(k, (p, c))| {
            (0..3).map(move |a| p[a] * norm.std[k][a] + norm.mean[k][a] + c[a])
        })
        .collect()
}

/// Normalised expert trajectories [B, T, 3·wpt].
#[cfg(feature = "train")]
pub fn target_batch(cfg: &Config, norm: &NormStats, samples: &[&Sample]) -> Result<Tensor> {
    let v: Vec<f32> = samples
        .iter()
        .flat_map(|s| normalise(norm, &s.cond.reference, &s.x1))
        .collect();
    Tensor::from_vec(
        v,
        (
            samples.len(),
            cfg.traj_tokens,
            3 * cfg.waypoints_per_token(),
        ),
        &Device::Cpu,
    )
}
