//! Predictor samples (a target observation with its true future) and their model features.
use crate::config::Config;
use crate::error::Result;
use crate::features::{extract, Canon, RawFeatures};
#[cfg(feature = "train")]
use fafp_expert::episode::TargetObservation;
use fafp_types::Vec3;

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

impl Sample {
    #[cfg(feature = "train")]
    /// A target observation of a driven rollout (`fafp_expert::episode::target_observations`).
    pub fn from_observation(scene_id: &str, o: &TargetObservation, dt: f32) -> Sample {
        Sample {
            scene_id: scene_id.into(),
            replan: o.replan,
            history: o.obs.history.clone(),
            future: o.future.clone(),
            obstacles: o.obs.obstacles.clone(),
            uav_vel: o.obs.uav.velocity,
            uav_acc: o.obs.uav.acceleration,
            dt,
        }
    }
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
