//! One replan, built the same way by the benchmark's rollout and by `companion run`: the ego frame
//! facing the target, the ego-frame target history and obstacle crop, the vehicle's limits
//! ([`observe`]), then the predictor's futures and the planner's validated plan ([`predict_and_plan`]).
use crate::local_points::{local_obstacles, PointIndex};
use crate::trail_guide::{self, TrailGuide};
use fafp_types::ego::EgoFrame;
use fafp_types::error::Result;
use fafp_types::planner::{validate_plan, Planner, PlannerInput, SensorView};
use fafp_types::vehicle::{Limits, UavState};
use fafp_types::predictor::{Predictor, PredictorInput};
use fafp_types::protocol::ReplanSetup;
use fafp_types::Vec3;

/// What one replan observes, all in the ego frame (built the same way by the benchmark and the runtime).
#[derive(Clone, Debug)]
pub struct Observation {
    pub frame: EgoFrame,
    /// Target history, oldest → newest; the last sample is the current target.
    pub history: Vec<Vec3>,
    /// Local obstacle points (≤ M), cropped to R_obs and farthest-point sampled.
    pub obstacles: Vec<Vec3>,
    /// The fields of view the obstacle points were scanned in (empty: all-round or unknown).
    pub views: Vec<SensorView>,
    pub uav: UavState,
    pub limits: Limits,
}

impl Observation {
    /// The observation with the scans' fields of view (world frame) it was sensed in.
    pub fn with_views(mut self, views_world: &[SensorView]) -> Self {
        let f = self.frame;
        self.views = views_world.iter().map(|v| SensorView { origin: f.point_to_ego(&v.origin), heading: v.heading - f.yaw, ..*v }).collect();
        self
    }
}

/// Build the planner's observation: ego frame at the UAV facing the newest target sample (keeping
/// `yaw` when the target is overhead), ego target history, R_obs/M crop of `cloud`, ego UAV state, limits.
/// `uav` and `target_history_world` are in the world frame; `target_history_world` must not be empty.
pub fn observe(setup: &ReplanSetup, uav: &UavState, yaw: f32, target_history_world: &[Vec3], cloud: &PointIndex) -> Observation {
    let r = &setup.rollout;
    let target_now = target_history_world.last().copied().unwrap_or(uav.position);
    let frame = EgoFrame::facing(uav.position, target_now, yaw);
    let history: Vec<Vec3> = target_history_world.iter().map(|p| frame.point_to_ego(p)).collect();
    let obstacles = local_obstacles(cloud, &frame, r.r_obs, r.obs_samples);
    let uav_ego = UavState { position: Vec3::zeros(), velocity: frame.vec_to_ego(&uav.velocity), acceleration: frame.vec_to_ego(&uav.acceleration) };
    let limits = Limits {
        max_speed: setup.max_speed,
        max_accel: setup.max_accel,
        z_min: setup.altitude_band[0] - uav.position.z,
        z_max: setup.altitude_band[1] - uav.position.z,
        altitude: setup.altitude - uav.position.z,
    };
    Observation { frame, history, obstacles, views: vec![], uav: uav_ego, limits }
}

/// [`observe`] with the trail guide. `trail_world` is the target's trail in the world frame (oldest
/// → newest at Δt, ending at the current target, at least `rollout.history` samples). Without a
/// guide, or while the target is in sight of the perceived obstacle points, this is `observe` on
/// the trail's last `history` samples; otherwise (target hidden and farther than the guide's
/// `engage`) the history ends at the newest trail sample in sight. Returns the observation and how many samples back its target is (0 = the target now).
pub fn observe_guided(setup: &ReplanSetup, uav: &UavState, yaw: f32, trail_world: &[Vec3], cloud: &PointIndex, guide: Option<&TrailGuide>) -> (Observation, usize) {
    let n = trail_world.len();
    let obs = observe(setup, uav, yaw, &trail_world[n.saturating_sub(setup.rollout.history)..], cloud);
    let Some(g) = guide else { return (obs, 0) };
    let points: Vec<Vec3> = obs.obstacles.iter().map(|q| obs.frame.point_to_world(q)).collect();
    let j = g.target_index(trail_world, &uav.position, &points);
    if j + 1 >= n {
        return (obs, 0);
    }
    let history = trail_guide::history_ending_at(trail_world, j, setup.rollout.history);
    (observe(setup, uav, yaw, &history, cloud), n - 1 - j)
}

/// Predict target futures (optionally biased along ego +y) and plan; the plan is validated and in the ego frame.
pub fn predict_and_plan(
    setup: &ReplanSetup,
    obs: &Observation,
    planner: &mut dyn Planner,
    predictor: &dyn Predictor,
    replan_index: usize,
    future_bias: f32,
) -> Result<Vec<Vec3>> {
    let r = &setup.rollout;
    let pin = PredictorInput { target_history: &obs.history, obstacles: &obs.obstacles, uav: obs.uav, dt: r.dt, horizon: r.horizon, k: r.futures };
    predictor.predict(&pin).and_then(|mut futures| {
        if future_bias != 0.0 {
            for h in &mut futures.hypotheses {
                for p in h.iter_mut() {
                    p.y += future_bias;
                }
            }
        }
        let input = PlannerInput {
            frame: obs.frame,
            uav: obs.uav,
            target_history: &obs.history,
            obstacles: &obs.obstacles,
            views: &obs.views,
            futures: &futures,
            dt: r.dt,
            horizon: r.horizon,
            k_exec: r.k_exec,
            limits: obs.limits,
            replan_index,
            noise_seed: setup.noise_seed,
        };
        let plan = planner.plan(&input)?;
        validate_plan(&plan, r.horizon)?;
        Ok(plan)
    })
}

/// How far ahead on its plan the vehicle looks (s) and the least travel (m) that counts as moving:
/// `companion run`'s defaults (`setpoint.yaw_mode = "travel"`, `yaw_lookahead_s`).
pub const SENSOR_LOOKAHEAD_S: f32 = 1.0;
pub const SENSOR_MIN_TRAVEL_M: f32 = 0.5;

/// The heading the lidar faces at a replan, as the companion yaws in flight: toward the point
/// `SENSOR_LOOKAHEAD_S` ahead on the plan being flown (`last_plan`, whose waypoint `k_exec − 1` is
/// the vehicle now), else toward the newest target sample (`yaw` when that is overhead).
pub fn sensor_heading(uav: &Vec3, last_plan: &[Vec3], k_exec: usize, dt: f32, target_history_world: &[Vec3], yaw: f32) -> f32 {
    let ahead = k_exec.saturating_sub(1) + (SENSOR_LOOKAHEAD_S / dt).round() as usize;
    if let Some(p) = last_plan.get(ahead.min(last_plan.len().saturating_sub(1))) {
        let d = p - uav;
        if d.xy().norm() >= SENSOR_MIN_TRAVEL_M {
            return d.y.atan2(d.x);
        }
    }
    EgoFrame::facing(*uav, target_history_world.last().copied().unwrap_or(*uav), yaw).yaw
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::safety::seen_space::view_depth;

    #[test]
    fn views_move_to_the_ego_frame_with_the_points() {
        // A frame turned 0.7 rad about a vehicle at (1, 2); a view from (3, −1) facing 0.3 rad.
        let frame = EgoFrame::new(Vec3::new(1.0, 2.0, 2.5), 0.7);
        let world = SensorView { origin: Vec3::new(3.0, -1.0, 2.5), heading: 0.3, half_fov: 0.8, range: 8.0, min_range: 0.0 };
        let obs = Observation { frame, history: vec![], obstacles: vec![], views: vec![], uav: UavState::default(), limits: Limits { max_speed: 4.0, max_accel: 5.0, z_min: -1.0, z_max: 3.0, altitude: 0.0 } };
        let ego = obs.with_views(&[world]).views[0];
        // Any point has the same depth in the view, measured in either frame.
        for p in [Vec3::new(6.0, 0.0, 2.5), Vec3::new(3.0, 3.0, 2.5), Vec3::new(-2.0, -4.0, 2.5), Vec3::new(10.0, 2.0, 2.5)] {
            let q = frame.point_to_ego(&p);
            let (dw, de) = (view_depth([p.x, p.y], &world).0, view_depth([q.x, q.y], &ego).0);
            assert!((dw - de).abs() < 1e-4, "{p:?}: {dw} vs {de}");
        }
    }
}
