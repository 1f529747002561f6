//! The paper's receding-horizon rollout protocol (Appendix "Rollout Protocol").
//!
//! Each replan: target history (L samples at Δt), ego frame facing the target, ego-frame obstacle
//! points (R_obs, M), predictor futures (K × H), planner → H waypoints; the first K_exec are executed
//! exactly (a kinematic UAV, as in the paper's benchmark), checked densely for hard collision against
//! the true geometry, and the loop repeats up to `max_replans` times. Clock injected: the core never
//! reads time itself.
use crate::geometry::ObstacleField;
use crate::mission::Mission;
use crate::perception::Sensor;
use crate::scene::Scene;
use fafp_plan::local_points::PointIndex;
use fafp_plan::observe::{observe_guided, predict_and_plan, sensor_heading};
use fafp_plan::trail_guide::{self, TrailGuide};
use fafp_types::planner::Planner;
use fafp_types::vehicle::UavState;
use fafp_types::predictor::{Predictor, PredictorInput, TargetFutures};
use fafp_types::error::Result;
use fafp_types::Vec3;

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
    /// ([`fafp_plan::trail_guide`]; not in the paper's protocol, off by default).
    pub trail_guide: Option<TrailGuide>,
    /// Shape every plan as `companion run` does before it is executed ([`fafp_plan::smoothing::Shaping`];
    /// not in the paper's protocol, off by default).
    pub shaping: Option<fafp_plan::smoothing::Shaping>,
    /// Reject a plan whose executable prefix is not flyable, as `companion run` does
    /// ([`fafp_plan::safety::feasibility::check_prefix`]): the replan counts as failed and the last plan goes on.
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

/// Track index of time `t` and the last `history` target samples up to it (world frame, oldest →
/// newest), as every replan observes them; shared with the expert-data rollout.
pub fn target_history_world(track: &crate::scene::TargetTrack, t: f32, history: usize) -> (usize, Vec<Vec3>) {
    let i_now = track.index_at(t);
    (i_now, (0..history).map(|k| track.pos((i_now + k + 1).saturating_sub(history))).collect())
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
    let setup = mission.replan_setup();
    let r = &setup.rollout;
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
        let start = if tracker.is_some() { fafp_plan::execution::start_state(uav, planned, opts.replan_from_plan_within_m) } else { uav };
        let (obs, _) = observe_guided(&setup, &start, yaw, &trail_world, cloud, opts.trail_guide.as_ref());
        let obs = obs.with_views(&sensor.views());
        let frame = obs.frame;
        yaw = frame.yaw;
        let oracle = opts.oracle_futures.then(|| OracleFutures((1..=r.horizon).map(|k| frame.point_to_ego(&track.pos(i_now + k))).collect()));
        let predictor: &dyn Predictor = match &oracle {
            Some(o) => o,
            None => predictor,
        };
        let started = clock.now_secs();
        let plan = predict_and_plan(&setup, &obs, planner, predictor, replan, opts.future_bias);
        res.replan_seconds.push(clock.now_secs() - started);
        let plan = match &opts.shaping {
            Some(s) => plan.map(|p| s.apply(p, &obs, r.dt)),
            None => plan,
        };
        let plan = plan.map(|p| p.iter().map(|q| frame.point_to_world(q)).collect::<Vec<Vec3>>()).and_then(|w| {
            if opts.reject_infeasible {
                let pts: Vec<Vec3> = std::iter::once(start.position).chain(w.iter().copied()).collect();
                fafp_plan::safety::feasibility::check_prefix(&pts, setup.max_speed, r.dt, r.k_exec)?;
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
