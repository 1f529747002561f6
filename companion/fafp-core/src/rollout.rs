//! The paper's receding-horizon rollout protocol (Appendix "Rollout Protocol").
//!
//! Each replan: target history (L samples at Δt), ego frame facing the target, ego-frame obstacle
//! points (R_obs, M), predictor futures (K × H), planner → H waypoints; the first K_exec are executed
//! exactly (a kinematic UAV, as in the paper's benchmark), checked densely for hard collision against
//! the true geometry, and the loop repeats up to `max_replans` times. Clock injected: the core never
//! reads time itself.
use crate::ego::EgoFrame;
use crate::error::{CoreError, Result};
use crate::geometry::ObstacleField;
use crate::mission::Mission;
use crate::perception::{local_obstacles, PointIndex, Sensor};
use crate::scene::Scene;
use crate::trail_guide::{self, TrailGuide};
use crate::Vec3;

/// UAV kinematic state.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct UavState {
    pub position: Vec3,
    pub velocity: Vec3,
    pub acceleration: Vec3,
}

/// K target-future hypotheses over H steps with confidence logits (ego frame unless stated).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TargetFutures {
    pub hypotheses: Vec<Vec<Vec3>>,
    pub logits: Vec<f32>,
}

impl TargetFutures {
    /// Index of the most confident hypothesis.
    pub fn best(&self) -> usize {
        self.logits.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).map(|(i, _)| i).unwrap_or(0)
    }

    /// Softmax of the logits.
    pub fn probabilities(&self) -> Vec<f32> {
        let m = self.logits.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        let e: Vec<f32> = self.logits.iter().map(|l| (l - m).exp()).collect();
        let s: f32 = e.iter().sum();
        e.iter().map(|x| x / s).collect()
    }

    pub fn is_finite(&self) -> bool {
        self.logits.iter().all(|x| x.is_finite()) && self.hypotheses.iter().flatten().all(|p| p.iter().all(|x| x.is_finite()))
    }
}

/// Limits every planner respects; altitudes in the ego frame (z relative to the UAV).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    pub max_speed: f32,
    pub max_accel: f32,
    pub z_min: f32,
    pub z_max: f32,
    /// Desired flight altitude, ego z.
    pub altitude: f32,
}

/// What a planner sees at one replan. All vectors in the ego frame.
pub struct PlannerInput<'a> {
    pub frame: EgoFrame,
    pub uav: UavState,
    /// Target positions, oldest → newest (the last is the current target), spacing `dt`.
    pub target_history: &'a [Vec3],
    /// Local obstacle points (≤ M).
    pub obstacles: &'a [Vec3],
    pub futures: &'a TargetFutures,
    pub dt: f32,
    pub horizon: usize,
    pub k_exec: usize,
    pub limits: Limits,
    pub replan_index: usize,
    pub noise_seed: u64,
}

/// A trajectory planner: H ego-frame waypoints p_{t+1..t+H} at spacing Δt.
pub trait Planner: Send {
    fn name(&self) -> &str;
    /// Called at the start of every episode (clears warm starts).
    fn reset(&mut self) {}
    fn plan(&mut self, input: &PlannerInput) -> Result<Vec<Vec3>>;
    /// Extra obstacle clearance (m) on top of the planner's own safety distances. The benchmark
    /// executes plans exactly (margin 0); a real vehicle tracks its setpoints with some error, and
    /// `companion run` adds its `planning.clearance_margin_m` here. Planners without a clearance
    /// notion (direct-chase, the unrepaired flow planners) ignore it.
    fn set_clearance_margin(&mut self, _margin: f32) {}
    /// The longest step (m) the safety repair may leave between consecutive waypoints of the
    /// executable prefix (it never lengthens one beyond this): `companion run` passes its plan check's
    /// bound when `planning.repair_max_step` is on. Planners without a repair ignore it.
    fn set_max_step(&mut self, _max_step: f32) {}
}

/// What a predictor sees. All vectors in the ego frame.
pub struct PredictorInput<'a> {
    pub target_history: &'a [Vec3],
    pub obstacles: &'a [Vec3],
    pub uav: UavState,
    pub dt: f32,
    pub horizon: usize,
    pub k: usize,
}

/// Target-motion predictor: K futures with logits.
pub trait Predictor: Send + Sync {
    fn name(&self) -> &str;
    fn predict(&self, input: &PredictorInput) -> Result<TargetFutures>;
}

/// Monotonic seconds, injected by the caller.
pub trait Clock {
    fn now_secs(&self) -> f64;
}

/// A clock that never advances (for tests and deterministic golden runs).
pub struct FrozenClock;
impl Clock for FrozenClock {
    fn now_secs(&self) -> f64 {
        0.0
    }
}

/// Options that perturb the protocol for stress tests; defaults are the paper's protocol.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RolloutOptions {
    /// Spatial bias (m) added to every predicted future point along the ego +y axis
    /// (the paper's "8 m biased predictor" stress test).
    pub future_bias: f32,
    /// Keep every replan's world-frame plan in the result (for figures).
    pub record_plans: bool,
    /// Replace the predictor by the target's true future (every hypothesis; the paper's oracle
    /// ablation). The predictor passed in is then unused.
    pub oracle_futures: bool,
    /// Condition the planner on the target's trail while the target is out of sight
    /// ([`crate::trail_guide`]; not in the paper's protocol, off by default).
    pub trail_guide: Option<TrailGuide>,
    /// Shape every plan as `companion run` does before it is executed ([`crate::smoothing::Shaping`];
    /// not in the paper's protocol, off by default).
    pub shaping: Option<crate::smoothing::Shaping>,
    /// Reject a plan whose executable prefix is not flyable, as `companion run` does
    /// ([`crate::feasibility::check_prefix`]): the replan counts as failed and the last plan goes on.
    /// Not in the paper's protocol (which executes any plan exactly), off by default.
    pub reject_infeasible: bool,
    /// Fly each plan's executable prefix through a model of PX4's tracking
    /// ([`crate::tracking::Tracker`]) instead of exactly; the next replan then starts from the plan's
    /// own state while the vehicle is within `replan_from_plan_within_m` of it, else from the flown
    /// state, as `companion run` does. Not in the paper's protocol, off by default.
    pub tracking: Option<crate::tracking::TrackingModel>,
    /// See `tracking` (m; `companion run`'s `planning.replan_from_plan_within_m`).
    pub replan_from_plan_within_m: f32,
}

/// The target's true future as K identical hypotheses (for the oracle ablation).
struct OracleFutures(Vec<Vec3>);

impl Predictor for OracleFutures {
    fn name(&self) -> &str {
        "oracle"
    }

    fn predict(&self, input: &PredictorInput) -> Result<TargetFutures> {
        let h: Vec<Vec3> = self.0.iter().take(input.horizon).copied().collect();
        Ok(TargetFutures { hypotheses: vec![h; input.k.max(1)], logits: vec![0.0; input.k.max(1)] })
    }
}

/// Executed episode.
#[derive(Clone, Debug, Default)]
pub struct EpisodeResult {
    /// UAV start, then executed states p_1..p_T (world frame).
    pub start: Vec3,
    pub states: Vec<Vec3>,
    /// Target position at each executed state's time.
    pub target: Vec<Vec3>,
    /// Dense hard-collision indicator h_t of the motion into each executed state.
    pub collisions: Vec<bool>,
    /// Wall seconds per replan (predictor + planner).
    pub replan_seconds: Vec<f64>,
    /// Replans whose plan was rejected (wrong length, non-finite, planner error).
    pub planner_failures: usize,
    pub first_failure: Option<String>,
    /// World-frame plans, when recorded.
    pub plans: Vec<Vec<Vec3>>,
    /// World-frame obstacle samples each replan's planner received, when plans are recorded.
    pub observed_obstacles: Vec<Vec<Vec3>>,
    /// Replan indices whose plan was rejected (the fallback ran instead).
    pub failed_replans: Vec<usize>,
}

/// Check a plan: exactly `horizon` finite waypoints.
pub fn validate_plan(plan: &[Vec3], horizon: usize) -> Result<()> {
    if plan.len() != horizon {
        return Err(CoreError::InvalidPlan(format!("{} waypoints, expected {horizon}", plan.len())));
    }
    if let Some(i) = plan.iter().position(|p| !p.iter().all(|x| x.is_finite())) {
        return Err(CoreError::InvalidPlan(format!("waypoint {i} is not finite")));
    }
    Ok(())
}

/// Scene-derived structures reused across all replans (and across methods) of one episode.
pub struct EpisodeContext<'s> {
    pub scene: &'s Scene,
    pub field: ObstacleField,
    pub cloud: PointIndex,
}

impl<'s> EpisodeContext<'s> {
    pub fn new(scene: &'s Scene) -> Self {
        EpisodeContext { scene, field: ObstacleField::new(&scene.obstacles), cloud: PointIndex::new(&scene.surface_points) }
    }
}

/// What one replan observes, all in the ego frame (built the same way by the benchmark and the runtime).
#[derive(Clone, Debug)]
pub struct Observation {
    pub frame: EgoFrame,
    /// Target history, oldest → newest; the last sample is the current target.
    pub history: Vec<Vec3>,
    /// Local obstacle points (≤ M), cropped to R_obs and farthest-point sampled.
    pub obstacles: Vec<Vec3>,
    pub uav: UavState,
    pub limits: Limits,
}

/// Build the planner's observation: ego frame at the UAV facing the newest target sample (keeping
/// `yaw` when the target is overhead), ego target history, R_obs/M crop of `cloud`, ego UAV state, limits.
/// `uav` and `target_history_world` are in the world frame; `target_history_world` must not be empty.
pub fn observe(mission: &Mission, uav: &UavState, yaw: f32, target_history_world: &[Vec3], cloud: &PointIndex) -> Observation {
    let r = &mission.rollout;
    let target_now = target_history_world.last().copied().unwrap_or(uav.position);
    let frame = EgoFrame::facing(uav.position, target_now, yaw);
    let history: Vec<Vec3> = target_history_world.iter().map(|p| frame.point_to_ego(p)).collect();
    let obstacles = local_obstacles(cloud, &frame, r.r_obs, r.obs_samples);
    let uav_ego = UavState { position: Vec3::zeros(), velocity: frame.vec_to_ego(&uav.velocity), acceleration: frame.vec_to_ego(&uav.acceleration) };
    let limits = Limits {
        max_speed: mission.uav.max_speed,
        max_accel: mission.uav.max_accel,
        z_min: mission.uav.altitude_band[0] - uav.position.z,
        z_max: mission.uav.altitude_band[1] - uav.position.z,
        altitude: mission.target.altitude - uav.position.z,
    };
    Observation { frame, history, obstacles, uav: uav_ego, limits }
}

/// [`observe`] with the trail guide. `trail_world` is the target's trail in the world frame (oldest
/// → newest at Δt, ending at the current target, at least `rollout.history` samples). Without a
/// guide, or while the target is in sight of the perceived obstacle points, this is `observe` on
/// the trail's last `history` samples; otherwise (target hidden and farther than the guide's
/// `engage`) the history ends at the newest trail sample in sight. Returns the observation and how many samples back its target is (0 = the target now).
pub fn observe_guided(mission: &Mission, uav: &UavState, yaw: f32, trail_world: &[Vec3], cloud: &PointIndex, guide: Option<&TrailGuide>) -> (Observation, usize) {
    let n = trail_world.len();
    let obs = observe(mission, uav, yaw, &trail_world[n.saturating_sub(mission.rollout.history)..], cloud);
    let Some(g) = guide else { return (obs, 0) };
    let points: Vec<Vec3> = obs.obstacles.iter().map(|q| obs.frame.point_to_world(q)).collect();
    let j = g.target_index(trail_world, &uav.position, &points);
    if j + 1 >= n {
        return (obs, 0);
    }
    let history = trail_guide::history_ending_at(trail_world, j, mission.rollout.history);
    (observe(mission, uav, yaw, &history, cloud), n - 1 - j)
}

/// Predict target futures (optionally biased along ego +y) and plan; the plan is validated and in the ego frame.
pub fn predict_and_plan(
    mission: &Mission,
    obs: &Observation,
    planner: &mut dyn Planner,
    predictor: &dyn Predictor,
    replan_index: usize,
    future_bias: f32,
) -> Result<Vec<Vec3>> {
    let r = &mission.rollout;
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
            futures: &futures,
            dt: r.dt,
            horizon: r.horizon,
            k_exec: r.k_exec,
            limits: obs.limits,
            replan_index,
            noise_seed: mission.noise_seed,
        };
        let plan = planner.plan(&input)?;
        validate_plan(&plan, r.horizon)?;
        Ok(plan)
    })
}

/// Track index of time `t` and the last `history` target samples up to it (world frame, oldest →
/// newest), as every replan observes them; shared with the expert-data rollout.
pub fn target_history_world(track: &crate::scene::TargetTrack, t: f32, history: usize) -> (usize, Vec<Vec3>) {
    let i_now = track.index_at(t);
    (i_now, (0..history).map(|k| track.pos((i_now + k + 1).saturating_sub(history))).collect())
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

/// Execute the first `k_exec` waypoints of `world` exactly (the benchmark's protocol): the UAV's
/// velocity and acceleration are finite differences. `on_step(k, from, to)` sees each segment.
pub fn execute_prefix(uav: &mut UavState, world: &[Vec3], k_exec: usize, dt: f32, mut on_step: impl FnMut(usize, &Vec3, &Vec3)) {
    let mut prev = uav.position;
    let mut prev_v = uav.velocity;
    for (k, q) in world.iter().take(k_exec).enumerate() {
        on_step(k, &prev, q);
        let v = (q - prev) / dt;
        uav.acceleration = (v - prev_v) / dt;
        prev_v = v;
        prev = *q;
    }
    uav.position = prev;
    uav.velocity = prev_v;
}

/// The benchmark's fallback after a failed replan: the last plan past its executed prefix, padded
/// with its last point (or the UAV's position when there is none).
pub fn continue_plan(last: &[Vec3], uav: &UavState, k_exec: usize, horizon: usize) -> Vec<Vec3> {
    let mut f: Vec<Vec3> = last.iter().skip(k_exec).copied().collect();
    f.resize(horizon, *f.last().unwrap_or(&uav.position));
    f
}

/// Run one episode of the protocol.
pub fn run_episode(
    ctx: &EpisodeContext,
    mission: &Mission,
    planner: &mut dyn Planner,
    predictor: &dyn Predictor,
    clock: &dyn Clock,
    opts: RolloutOptions,
) -> EpisodeResult {
    let scene = ctx.scene;
    let r = &mission.rollout;
    let track = &scene.target;
    let mut uav = UavState { position: Vec3::from(scene.uav_start.position), velocity: Vec3::from(scene.uav_start.velocity), acceleration: Vec3::zeros() };
    let mut yaw = scene.uav_start.yaw;
    let mut res = EpisodeResult { start: uav.position, ..Default::default() };
    planner.reset();
    let mut fallback: Vec<Vec3> = vec![];
    let mut sensor = Sensor::new(mission);
    let mut tracker = opts.tracking.map(crate::tracking::Tracker::new);
    // With tracking: the state the last plan's executed prefix ended in (where the plan is now).
    let mut planned: Option<UavState> = None;
    for replan in 0..r.max_replans {
        let t = (replan * r.k_exec) as f32 * r.dt;
        let trail_samples = trail_guide::samples_kept(opts.trail_guide.as_ref(), r.history);
        let (i_now, trail_world) = target_history_world(track, t, trail_samples);
        let history_world = &trail_world[trail_samples - r.history..];
        let look = sensor_heading(&uav.position, &fallback, r.k_exec, r.dt, history_world, yaw);
        let cloud = sensor.sense(&ctx.cloud, &ctx.field, t, &uav.position, look);
        let start = if tracker.is_some() { crate::tracking::start_state(uav, planned, opts.replan_from_plan_within_m) } else { uav };
        let (obs, _) = observe_guided(mission, &start, yaw, &trail_world, cloud, opts.trail_guide.as_ref());
        let frame = obs.frame;
        yaw = frame.yaw;
        let oracle = opts.oracle_futures.then(|| OracleFutures((1..=r.horizon).map(|k| frame.point_to_ego(&track.pos(i_now + k))).collect()));
        let predictor: &dyn Predictor = match &oracle {
            Some(o) => o,
            None => predictor,
        };
        let started = clock.now_secs();
        let plan = predict_and_plan(mission, &obs, planner, predictor, replan, opts.future_bias);
        res.replan_seconds.push(clock.now_secs() - started);
        let plan = match &opts.shaping {
            Some(s) => plan.map(|p| s.apply(p, obs.uav.position, obs.uav.velocity, r.dt, &obs.obstacles, -frame.origin.z)),
            None => plan,
        };
        let plan = plan.map(|p| p.iter().map(|q| frame.point_to_world(q)).collect::<Vec<Vec3>>()).and_then(|w| {
            if opts.reject_infeasible {
                let pts: Vec<Vec3> = std::iter::once(start.position).chain(w.iter().copied()).collect();
                crate::feasibility::check_prefix(&pts, mission.uav.max_speed, r.dt, r.k_exec)?;
            }
            Ok(w)
        });
        let world: Vec<Vec3> = match plan {
            Ok(w) => w,
            Err(e) => {
                // Safe behaviour: continue the last valid plan, else hold position.
                res.planner_failures += 1;
                res.failed_replans.push(replan);
                res.first_failure.get_or_insert_with(|| format!("replan {replan}: {e}"));
                continue_plan(&fallback, &start, r.k_exec, r.horizon)
            }
        };
        let on_step = |k: usize, prev: &Vec3, q: &Vec3| {
            res.collisions.push(ctx.field.segment_collides(prev, q, scene.uav_radius, r.check_step));
            res.states.push(*q);
            let tk = t + (k + 1) as f32 * r.dt;
            res.target.push(track.pos(track.index_at(tk)));
        };
        match tracker.as_mut() {
            Some(tr) => {
                let mut exact = start;
                execute_prefix(&mut exact, &world, r.k_exec, r.dt, |_, _, _| {});
                planned = Some(exact);
                let pts: Vec<Vec3> = std::iter::once(start.position).chain(world.iter().copied()).collect();
                tr.fly(&mut uav, &pts, r.dt, r.k_exec, on_step);
            }
            None => execute_prefix(&mut uav, &world, r.k_exec, r.dt, on_step),
        }
        if opts.record_plans {
            res.plans.push(world.clone());
            res.observed_obstacles.push(obs.obstacles.iter().map(|q| frame.point_to_world(q)).collect());
        }
        fallback = world;
    }
    res
}
