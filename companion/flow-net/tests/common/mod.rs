//! Synthetic samples and planner inputs for the tests (no data files needed).
#![allow(dead_code)]
use fafp_types::ego::EgoFrame;
use fafp_types::rng::Rng;
use fafp_types::planner::PlannerInput;
use fafp_types::vehicle::{Limits, UavState};
use fafp_types::predictor::TargetFutures;
use fafp_types::Vec3;
use fafp_flow_net::config::Config;
use fafp_flow_net::data::Sample;
use fafp_flow_net::features::{build, RawCondition};

pub struct Scenario {
    pub history: Vec<Vec3>,
    pub obstacles: Vec<Vec3>,
    pub futures: TargetFutures,
    pub expert: Vec<Vec3>,
}

/// Target ahead moving with a random planar velocity; the "expert" trails it by 2 m.
pub fn scenario(seed: u64, horizon: usize) -> Scenario {
    let mut r = Rng::new(seed);
    let v = Vec3::new(r.uniform_f32(0.5, 2.0), r.uniform_f32(-1.0, 1.0), 0.0);
    let p0 = Vec3::new(r.uniform_f32(2.0, 6.0), r.uniform_f32(-2.0, 2.0), 0.0);
    let history: Vec<Vec3> = (0..16)
        .map(|i| p0 + v * ((i as f32 - 15.0) * 0.2))
        .collect();
    let fut: Vec<Vec3> = (1..=horizon).map(|k| p0 + v * (k as f32 * 0.2)).collect();
    let hyps: Vec<Vec<Vec3>> = (0..4)
        .map(|j| {
            fut.iter()
                .map(|p| p + Vec3::new(0.0, 0.1 * j as f32, 0.0))
                .collect()
        })
        .collect();
    let obstacles: Vec<Vec3> = (0..40)
        .map(|_| {
            Vec3::new(
                r.uniform_f32(-8.0, 8.0),
                r.uniform_f32(-8.0, 8.0),
                r.uniform_f32(-1.0, 2.0),
            )
        })
        .collect();
    let expert: Vec<Vec3> = fut
        .iter()
        .enumerate()
        .map(|(k, p)| (p - v.normalize() * 2.0) * ((k + 1) as f32 / horizon as f32).min(1.0).sqrt())
        .collect();
    Scenario {
        history,
        obstacles,
        futures: TargetFutures {
            hypotheses: hyps,
            logits: vec![0.5, 0.1, -0.2, -1.0],
        },
        expert,
    }
}

fn a3(v: &Vec3) -> [f32; 3] {
    [v.x, v.y, v.z]
}

pub fn sample(cfg: &Config, seed: u64) -> Sample {
    let s = scenario(seed, cfg.horizon);
    let hist: Vec<[f32; 3]> = s.history.iter().map(a3).collect();
    let obs: Vec<[f32; 3]> = s.obstacles.iter().map(a3).collect();
    let fut: Vec<Vec<[f32; 3]>> = s
        .futures
        .hypotheses
        .iter()
        .map(|h| h.iter().map(a3).collect())
        .collect();
    let raw = RawCondition {
        uav: [[0.0; 3], [1.0, 0.0, 0.0], [0.0; 3]],
        band: [-1.5, 3.5, 0.0],
        max_speed: 4.0,
        max_accel: 5.0,
        dt: 0.2,
        history: &hist,
        obstacles: &obs,
        futures: &fut,
        logits: &s.futures.logits,
    };
    let cond = build(cfg, &raw).expect("features");
    Sample {
        cond,
        x1: s.expert.iter().flat_map(|p| [p.x, p.y, p.z]).collect(),
    }
}

pub const LIMITS: Limits = Limits {
    max_speed: 4.0,
    max_accel: 5.0,
    z_min: -1.5,
    z_max: 3.5,
    altitude: 0.0,
};

pub fn input<'a>(s: &'a Scenario, seed: u64) -> PlannerInput<'a> {
    PlannerInput {
        frame: EgoFrame::new(Vec3::zeros(), 0.0),
        uav: UavState {
            position: Vec3::zeros(),
            velocity: Vec3::new(1.0, 0.0, 0.0),
            acceleration: Vec3::zeros(),
        },
        target_history: &s.history,
        obstacles: &s.obstacles,
        views: &[],
        futures: &s.futures,
        dt: 0.2,
        horizon: 64,
        k_exec: 4,
        limits: LIMITS,
        replan_index: 0,
        noise_seed: seed,
    }
}
