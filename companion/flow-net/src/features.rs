//! Raw planner inputs → fixed-size, scaled feature arrays. One function serves training (expert
//! records) and inference (`PlannerInput`), so the two cannot drift.
use crate::config::{AdapterFuture, Config, Prior};
use crate::error::{FlowNetError, Result};
use fafp_plan::follow_prior::{follow_prior, lagged_target_path};
use fafp_plan::planners::FOLLOW_DISTANCE;
use fafp_types::vehicle::Limits;
use fafp_types::Vec3;

/// Per-sample condition features (flat, row-major).
#[derive(Clone, Debug, PartialEq)]
pub struct CondFeatures {
    /// obs_points × 4: nearest points (x, y, z) / pos_scale and a valid flag (padding = 0).
    pub obs: Vec<f32>,
    /// 12: UAV position, velocity, acceleration (scaled), z_min, z_max, altitude (/ pos_scale).
    pub uav: Vec<f32>,
    /// history_tokens × (3·history_chunk): target history / pos_scale, oldest first.
    pub hist: Vec<f32>,
    /// futures × traj_tokens × (3·wpt + 2): future chunk / pos_scale, relative timestamp, probability.
    pub fut: Vec<f32>,
    /// traj_tokens × (3·wpt + 1): most confident future chunk / pos_scale and relative timestamp.
    pub aux: Vec<f32>,
    /// H × 3 (m, ego): the obstacle-blind follow prior (`fafp_plan::follow_prior`) of the most
    /// confident future — the centre of the trajectory normalisation; zeros when `cfg.prior` is
    /// `none`. The network also sees it (/ pos_scale) as a per-trajectory-token bias.
    pub reference: Vec<f32>,
}

pub fn fut_dim(cfg: &Config) -> usize {
    3 * cfg.waypoints_per_token() + 2
}
pub fn aux_dim(cfg: &Config) -> usize {
    3 * cfg.waypoints_per_token() + 1
}
pub fn hist_dim(cfg: &Config) -> usize {
    3 * cfg.history_chunk
}
pub const UAV_DIM: usize = 12;
pub const OBS_DIM: usize = 4;

/// Raw inputs, all in the ego frame.
pub struct RawCondition<'a> {
    pub uav: [[f32; 3]; 3],
    /// z_min, z_max, altitude.
    pub band: [f32; 3],
    /// Speed and acceleration limits (m/s, m/s²) and the waypoint spacing (s), for the prior.
    pub max_speed: f32,
    pub max_accel: f32,
    pub dt: f32,
    pub history: &'a [[f32; 3]],
    pub obstacles: &'a [[f32; 3]],
    pub futures: &'a [Vec<[f32; 3]>],
    pub logits: &'a [f32],
}

fn finite(p: &[f32; 3]) -> bool {
    p.iter().all(|x| x.is_finite())
}

fn softmax(l: &[f32]) -> Vec<f32> {
    let m = l.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let e: Vec<f32> = l.iter().map(|x| (x - m).exp()).collect();
    let s: f32 = e.iter().sum();
    e.iter().map(|x| x / s).collect()
}

pub fn build(cfg: &Config, raw: &RawCondition) -> Result<CondFeatures> {
    let s = cfg.pos_scale;
    if raw.history.is_empty()
        || !raw.history.iter().all(finite)
        || !raw.uav.iter().all(finite)
        || !raw.band.iter().all(|x| x.is_finite())
        || !(raw.max_speed > 0.0 && raw.max_accel > 0.0 && raw.dt > 0.0)
    {
        return Err(FlowNetError::Input(
            "UAV state, limits or target history empty / non-finite".into(),
        ));
    }
    if raw.futures.is_empty()
        || raw.futures.len() != raw.logits.len()
        || !raw.logits.iter().all(|x| x.is_finite())
    {
        return Err(FlowNetError::Input(format!(
            "{} futures with {} logits",
            raw.futures.len(),
            raw.logits.len()
        )));
    }
    if raw
        .futures
        .iter()
        .any(|f| f.len() < cfg.horizon || !f.iter().all(finite))
    {
        return Err(FlowNetError::Input(format!(
            "future hypotheses must be {} finite waypoints",
            cfg.horizon
        )));
    }
    // Obstacles: nearest obs_points finite points (stable order by distance), padded with flag 0.
    let mut pts: Vec<&[f32; 3]> = raw.obstacles.iter().filter(|p| finite(p)).collect();
    pts.sort_by(|a, b| {
        (a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
            .total_cmp(&(b[0] * b[0] + b[1] * b[1] + b[2] * b[2]))
    });
    let mut obs = vec![0f32; cfg.obs_points * OBS_DIM];
    for (i, p) in pts.iter().take(cfg.obs_points).enumerate() {
        obs[i * 4..i * 4 + 4].copy_from_slice(&[p[0] / s, p[1] / s, p[2] / s, 1.0]);
    }
    let [p, v, a] = raw.uav;
    let uav = vec![
        p[0] / s,
        p[1] / s,
        p[2] / s,
        v[0] / cfg.vel_scale,
        v[1] / cfg.vel_scale,
        v[2] / cfg.vel_scale,
        a[0] / cfg.acc_scale,
        a[1] / cfg.acc_scale,
        a[2] / cfg.acc_scale,
        raw.band[0] / s,
        raw.band[1] / s,
        raw.band[2] / s,
    ];
    // History: the last L samples, left-padded with the oldest one.
    let l = cfg.history;
    let hist: Vec<f32> = (0..l)
        .flat_map(|i| {
            let j = (raw.history.len() + i).saturating_sub(l);
            let q = raw.history[j.min(raw.history.len() - 1)];
            [q[0] / s, q[1] / s, q[2] / s]
        })
        .collect();
    let wpt = cfg.waypoints_per_token();
    let span = cfg.horizon as f32;
    let probs = softmax(raw.logits);
    // K hypotheses in order of confidence (cycled when fewer than cfg.futures).
    let mut order: Vec<usize> = (0..raw.futures.len()).collect();
    order.sort_by(|&x, &y| raw.logits[y].total_cmp(&raw.logits[x]));
    let mut fut = Vec::with_capacity(cfg.futures * cfg.traj_tokens * fut_dim(cfg));
    for k in 0..cfg.futures {
        let h = order[k % order.len()];
        for t in 0..cfg.traj_tokens {
            for w in 0..wpt {
                let q = raw.futures[h][t * wpt + w];
                fut.extend_from_slice(&[q[0] / s, q[1] / s, q[2] / s]);
            }
            fut.push(((t * wpt) as f32 + 0.5 * wpt as f32) / span);
            fut.push(probs[h]);
        }
    }
    let best = order[0];
    // The adapter's future: the most confident hypothesis, or the confidence-weighted mean.
    let adapter_point = |i: usize| -> [f32; 3] {
        match cfg.adapter_future {
            AdapterFuture::Top1 => raw.futures[best][i],
            AdapterFuture::Mean => raw.futures.iter().zip(&probs).fold([0f32; 3], |acc, (f, &p)| {
                [acc[0] + p * f[i][0], acc[1] + p * f[i][1], acc[2] + p * f[i][2]]
            }),
        }
    };
    let mut aux = Vec::with_capacity(cfg.traj_tokens * aux_dim(cfg));
    for t in 0..cfg.traj_tokens {
        for w in 0..wpt {
            let q = adapter_point(t * wpt + w);
            aux.extend_from_slice(&[q[0] / s, q[1] / s, q[2] / s]);
        }
        aux.push(((t * wpt) as f32 + 0.5 * wpt as f32) / span);
    }
    let reference = match cfg.prior {
        Prior::None => vec![0f32; cfg.horizon * 3],
        Prior::Follow => {
            let v = |q: &[f32; 3]| Vec3::new(q[0], q[1], q[2]);
            let history: Vec<Vec3> = raw.history.iter().map(v).collect();
            let future: Vec<Vec3> = raw.futures[best][..cfg.horizon].iter().map(v).collect();
            let path = lagged_target_path(&history, &future, raw.dt, FOLLOW_DISTANCE);
            let limits = Limits {
                max_speed: raw.max_speed,
                max_accel: raw.max_accel,
                z_min: raw.band[0],
                z_max: raw.band[1],
                altitude: raw.band[2],
            };
            follow_prior(v(&p), v(&raw.uav[1]), &path, raw.dt, &limits)
                .iter()
                .flat_map(|q| [q.x, q.y, q.z])
                .collect()
        }
    };
    Ok(CondFeatures {
        obs,
        uav,
        hist,
        fut,
        aux,
        reference,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two hypotheses, constant along the horizon: (10, 0, 0) at logit ln 3 and (0, 10, 0) at 0,
    /// so probabilities 0.75 / 0.25.
    fn aux_of(future: AdapterFuture) -> Vec<f32> {
        let cfg = Config { adapter_future: future, ..Config::tiny() };
        let futures = vec![vec![[10.0, 0.0, 0.0]; cfg.horizon], vec![[0.0, 10.0, 0.0]; cfg.horizon]];
        let history = vec![[0.0, 0.0, 0.0]; cfg.history];
        let raw = RawCondition {
            uav: [[0.0; 3]; 3],
            band: [-1.0, 1.0, 0.0],
            max_speed: 4.0,
            max_accel: 5.0,
            dt: cfg.dt,
            history: &history,
            obstacles: &[],
            futures: &futures,
            logits: &[3f32.ln(), 0.0],
        };
        build(&cfg, &raw).expect("features").aux
    }

    #[test]
    fn the_adapter_reads_the_most_confident_future_or_the_weighted_mean() {
        let s = Config::tiny().pos_scale;
        let top1 = aux_of(AdapterFuture::Top1);
        assert!((top1[0] - 10.0 / s).abs() < 1e-6 && top1[1].abs() < 1e-6, "{:?}", &top1[..3]);
        let mean = aux_of(AdapterFuture::Mean);
        assert!((mean[0] - 7.5 / s).abs() < 1e-5 && (mean[1] - 2.5 / s).abs() < 1e-5, "{:?}", &mean[..3]);
        assert_eq!(top1.len(), mean.len());
    }
}
