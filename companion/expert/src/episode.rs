//! Expert records along a closed-loop rollout of the expert itself.
//!
//! States: the UAV starts at the scene's start and, at every replan of the benchmark protocol
//! (t = r·K_exec·Δt), the expert plans and its first K_exec waypoints are executed exactly as
//! `rollout::run_episode` executes a plan — so the recorded states are the ones an expert-driven
//! UAV visits (the behaviour-cloning distribution), not synthetic offsets. A failed replan
//! continues the previous plan as the benchmark does; the rollout stops at a hard collision.
//! The observation is built by `rollout::observe` on `rollout::target_history_world`, the same
//! calls the benchmark makes, so a record holds exactly what a planner sees.
use super::follow::{plan_follow, ExpertConfig, FollowProblem};
use super::timing::DynLimits;
use super::PlannerKind;
use fafp_bench::mission::Mission;
use fafp_types::rng::{hash_str, Rng};
use fafp_bench::perception::Sensor;
use fafp_bench::rollout::{continue_plan, execute_prefix, target_history_world, Clock, EpisodeContext};
use fafp_plan::observe::{observe, sensor_heading, predict_and_plan, Observation};
use fafp_types::planner::Planner;
use fafp_types::protocol::ReplanSetup;
use fafp_types::vehicle::UavState;
use fafp_types::predictor::Predictor;
use fafp_types::Vec3;
use serde::{Deserialize, Serialize};

pub const RECORD_SCHEMA: &str = "fafp.expert.v1";

/// Target samples before "now" given to the follow-point search (6 s at Δt = 0.2 s).
const PAST_SAMPLES: usize = 30;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameRecord {
    /// World position of the ego origin (the UAV) and yaw of the ego x axis (rad).
    pub origin: [f32; 3],
    pub yaw: f32,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StateRecord {
    pub position: [f32; 3],
    pub velocity: [f32; 3],
    pub acceleration: [f32; 3],
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimitsRecord {
    pub max_speed: f32,
    pub max_accel: f32,
    pub z_min: f32,
    pub z_max: f32,
    pub altitude: f32,
}

/// One JSONL line. Vectors are in the ego frame of `frame` unless named otherwise.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExpertRecord {
    pub schema: String,
    pub scene_id: String,
    pub mission: String,
    pub candidate: usize,
    pub scene_seed: u64,
    pub planner: String,
    pub replan: usize,
    /// Episode time of this state (s).
    pub t: f32,
    pub dt: f32,
    /// Final waypoints collision-free with the margin and dynamically feasible.
    pub success: bool,
    pub failure: Option<String>,
    pub frame: FrameRecord,
    /// Ego UAV state (position is the origin).
    pub uav_state: StateRecord,
    pub limits: LimitsRecord,
    /// L target positions, oldest → newest (the last is the current target).
    pub target_history: Vec<[f32; 3]>,
    /// Ground-truth target positions at steps 1..H.
    pub target_future: Vec<[f32; 3]>,
    /// Local obstacle points (≤ M) exactly as the planner observes them.
    pub obstacles: Vec<[f32; 3]>,
    /// Expert waypoints p_1..p_H (empty when no geometric path was found).
    pub expert: Vec<[f32; 3]>,
    /// Smallest obstacle-surface distance along the expert minus the UAV radius (m).
    pub min_clearance: Option<f32>,
    /// Length of the smoothed geometric path (m).
    pub path_length: f32,
    /// Via-point legs (of H / 16) whose straight line was blocked, so the planner searched.
    pub searched_legs: usize,
    /// Wall time of the expert (geometric planning + smoothing + timing), s.
    pub plan_seconds: f64,
}

fn arr(v: &Vec3) -> [f32; 3] {
    [v.x, v.y, v.z]
}

/// The expert's label for one observed state: plan from `uav` toward the target's true future.
/// Returns the record and the plan's world waypoints (empty when it failed).
#[allow(clippy::too_many_arguments)]
fn label_state(ctx: &EpisodeContext, mission: &Mission, scene_id: &str, kind: PlannerKind, planner: &mut dyn super::GeometricPlanner, cfg: &ExpertConfig, clock: &dyn Clock, replan: usize, uav: &UavState, obs: &Observation, i_now: usize) -> (ExpertRecord, Option<Vec<Vec3>>) {
    let scene = ctx.scene;
    let r = &mission.rollout;
    let track = &scene.target;
    let frame = obs.frame;
    let limits = DynLimits { max_speed: mission.uav.max_speed, max_accel: mission.uav.max_accel, dt: r.dt, horizon: r.horizon };
    let first = i_now.saturating_sub(PAST_SAMPLES);
    let target_path: Vec<Vec3> = (first..=i_now + r.horizon).map(|i| track.pos(i)).collect();
    let prob = FollowProblem {
        field: &ctx.field,
        arena_min: [scene.bounds.min[0], scene.bounds.min[1]],
        arena_max: [scene.bounds.max[0], scene.bounds.max[1]],
        uav_radius: scene.uav_radius,
        p0: uav.position,
        v0: uav.velocity,
        target_path: &target_path,
        now: i_now - first,
        z_band: mission.uav.altitude_band,
        limits,
    };
    let mut rng = Rng::derive(scene.seed, &[hash_str(&scene.mission), scene.candidate as u64, hash_str(kind.name()), replan as u64]);
    let started = clock.now_secs();
    let plan = plan_follow(&prob, cfg, planner, &mut rng);
    let plan_seconds = clock.now_secs() - started;
    let rec = ExpertRecord {
        schema: RECORD_SCHEMA.into(),
        scene_id: scene_id.into(),
        mission: scene.mission.clone(),
        candidate: scene.candidate,
        scene_seed: scene.seed,
        planner: kind.name().into(),
        replan,
        t: (replan * r.k_exec) as f32 * r.dt,
        dt: r.dt,
        success: plan.success,
        failure: plan.failure.clone(),
        frame: FrameRecord { origin: arr(&frame.origin), yaw: frame.yaw },
        uav_state: StateRecord { position: arr(&obs.uav.position), velocity: arr(&obs.uav.velocity), acceleration: arr(&obs.uav.acceleration) },
        limits: LimitsRecord { max_speed: obs.limits.max_speed, max_accel: obs.limits.max_accel, z_min: obs.limits.z_min, z_max: obs.limits.z_max, altitude: obs.limits.altitude },
        target_history: obs.history.iter().map(arr).collect(),
        target_future: (1..=r.horizon).map(|k| arr(&frame.point_to_ego(&track.pos(i_now + k)))).collect(),
        obstacles: obs.obstacles.iter().map(arr).collect(),
        expert: plan.waypoints.iter().map(|p| arr(&frame.point_to_ego(p))).collect(),
        min_clearance: plan.min_clearance.is_finite().then_some(plan.min_clearance),
        path_length: super::space::path_length(&plan.path),
        searched_legs: plan.searched_legs,
        plan_seconds,
    };
    let ok = plan.success.then_some(plan.waypoints);
    (rec, ok)
}

/// Execute the first K_exec waypoints of `world` as `run_episode` does; true when a segment hits
/// an obstacle.
fn execute(ctx: &EpisodeContext, mission: &Mission, uav: &mut UavState, world: &[Vec3]) -> bool {
    let r = &mission.rollout;
    let mut hit = false;
    execute_prefix(uav, world, r.k_exec, r.dt, |_, a, b| hit |= ctx.field.segment_collides(a, b, ctx.scene.uav_radius, r.check_step));
    hit
}

fn start_state(ctx: &EpisodeContext) -> (UavState, f32) {
    let s = &ctx.scene.uav_start;
    (UavState { position: Vec3::from(s.position), velocity: Vec3::from(s.velocity), acceleration: Vec3::zeros() }, s.yaw)
}

/// What replan `replan` observes, as `run_episode` observes it: the target's history up to now, the
/// sensor looking where the vehicle is heading (with its scans' fields of view), the ego frame. Returns (the target's sample index
/// now, the observation).
fn observe_replan(ctx: &EpisodeContext, setup: &ReplanSetup, sensor: &mut Sensor, uav: &UavState, yaw: f32, fallback: &[Vec3], replan: usize) -> (usize, Observation) {
    let r = &setup.rollout;
    let t = (replan * r.k_exec) as f32 * r.dt;
    let (i_now, history_world) = target_history_world(&ctx.scene.target, t, r.history);
    let look = sensor_heading(&uav.position, fallback, r.k_exec, r.dt, &history_world, yaw);
    let cloud = sensor.sense(&ctx.cloud, &ctx.field, t, &uav.position, look);
    let obs = observe(setup, uav, yaw, &history_world, cloud);
    (i_now, obs.with_views(&sensor.views()))
}

/// All records of one scene for one expert planner. `scene_id` names the scene in the records.
pub fn expert_episode(ctx: &EpisodeContext, mission: &Mission, scene_id: &str, kind: PlannerKind, cfg: &ExpertConfig, clock: &dyn Clock) -> Vec<ExpertRecord> {
    let setup = mission.replan_setup();
    let r = &setup.rollout;
    let (mut uav, mut yaw) = start_state(ctx);
    let mut planner = kind.make();
    let mut fallback: Vec<Vec3> = vec![];
    let mut sensor = Sensor::new(mission);
    let mut out = Vec::with_capacity(r.max_replans);
    for replan in 0..r.max_replans {
        let (i_now, obs) = observe_replan(ctx, &setup, &mut sensor, &uav, yaw, &fallback, replan);
        yaw = obs.frame.yaw;
        let (rec, plan) = label_state(ctx, mission, scene_id, kind, planner.as_mut(), cfg, clock, replan, &uav, &obs, i_now);
        out.push(rec);
        let world = plan.unwrap_or_else(|| continue_plan(&fallback, &uav, r.k_exec, r.horizon));
        let hit = execute(ctx, mission, &mut uav, &world);
        fallback = world;
        if hit {
            break;
        }
    }
    out
}

/// Run `driver` exactly as `run_episode` runs it (collisions included, a failed replan continues
/// the previous plan) and hand every replan's state to `on_state(replan, uav, obs, i_now)` before
/// the driver plans from it.
pub fn drive(ctx: &EpisodeContext, mission: &Mission, driver: &mut dyn Planner, predictor: &dyn Predictor, mut on_state: impl FnMut(usize, &UavState, &Observation, usize)) {
    let setup = mission.replan_setup();
    let r = &setup.rollout;
    let (mut uav, mut yaw) = start_state(ctx);
    driver.reset();
    let mut fallback: Vec<Vec3> = vec![];
    let mut sensor = Sensor::new(mission);
    for replan in 0..r.max_replans {
        let (i_now, obs) = observe_replan(ctx, &setup, &mut sensor, &uav, yaw, &fallback, replan);
        yaw = obs.frame.yaw;
        on_state(replan, &uav, &obs, i_now);
        let world = match predict_and_plan(&setup, &obs, driver, predictor, replan, 0.0) {
            Ok(p) => p.iter().map(|q| obs.frame.point_to_world(q)).collect(),
            Err(_) => continue_plan(&fallback, &uav, r.k_exec, r.horizon),
        };
        execute(ctx, mission, &mut uav, &world);
        fallback = world;
    }
}

/// DAgger records: the states a `driver` planner visits (see [`drive`]), each labelled by every
/// expert in `kinds`. Labels teach the learner to recover from the states its own errors lead to,
/// which the expert's rollout never visits.
#[allow(clippy::too_many_arguments)]
pub fn driven_episode(ctx: &EpisodeContext, mission: &Mission, scene_id: &str, kinds: &[PlannerKind], cfg: &ExpertConfig, clock: &dyn Clock, driver: &mut dyn Planner, predictor: &dyn Predictor) -> Vec<ExpertRecord> {
    let mut planners: Vec<_> = kinds.iter().map(|k| k.make()).collect();
    let mut out = Vec::with_capacity(mission.rollout.max_replans * kinds.len());
    drive(ctx, mission, driver, predictor, |replan, uav, obs, i_now| {
        for (k, p) in kinds.iter().zip(planners.iter_mut()) {
            out.push(label_state(ctx, mission, scene_id, *k, p.as_mut(), cfg, clock, replan, uav, obs, i_now).0);
        }
    });
    out
}

/// One state of the target as the UAV observes it, with the target's true future: a predictor's
/// training sample. Vectors are in the observation's ego frame.
#[derive(Clone, Debug)]
pub struct TargetObservation {
    pub replan: usize,
    pub obs: Observation,
    /// Ground-truth target positions at steps 1..H.
    pub future: Vec<Vec3>,
}

/// The target states a `driver`-flown UAV observes (see [`drive`]), with their true futures.
pub fn target_observations(ctx: &EpisodeContext, mission: &Mission, driver: &mut dyn Planner, predictor: &dyn Predictor) -> Vec<TargetObservation> {
    let r = &mission.rollout;
    let track = &ctx.scene.target;
    let mut out = Vec::with_capacity(r.max_replans);
    drive(ctx, mission, driver, predictor, |replan, _, obs, i_now| {
        let future = (1..=r.horizon).map(|k| obs.frame.point_to_ego(&track.pos(i_now + k))).collect();
        out.push(TargetObservation { replan, obs: obs.clone(), future });
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use fafp_bench::rollout::FrozenClock;
    use fafp_bench::scene::generate_episode;

    /// The minimal one-episode mission with `max_replans`, and its episode 0.
    fn unit_episode(max_replans: usize) -> (Mission, fafp_bench::scene::Scene) {
        let text = fafp_bench::mission::MINIMAL.replace("name = \"t\"", "name = \"expert_unit\"\nepisodes = 1");
        let mut m = Mission::from_toml(&text).unwrap();
        m.rollout.max_replans = max_replans;
        let scene = generate_episode(&m, 0).unwrap();
        (m, scene)
    }

    #[test]
    fn records_match_the_protocol_and_are_deterministic() {
        let (m, scene) = unit_episode(3);
        let ctx = EpisodeContext::new(&scene);
        let cfg = ExpertConfig::default();
        let a = expert_episode(&ctx, &m, "s0", PlannerKind::RrtConnect, &cfg, &FrozenClock);
        assert_eq!(a.len(), 3);
        for rec in &a {
            assert_eq!((rec.target_history.len(), rec.target_future.len()), (16, 64));
            assert!(rec.obstacles.len() <= 256);
            assert!(rec.success, "{:?}", rec.failure);
            assert_eq!(rec.expert.len(), 64);
            assert!(rec.min_clearance.unwrap() >= cfg.margin - 1e-4);
            // Follows: ends within a few metres of the target's final position.
            let (e, f) = (Vec3::from(rec.expert[63]), Vec3::from(rec.target_future[63]));
            assert!((e - f).xy().norm() < 5.0, "end {} m from target", (e - f).xy().norm());
        }
        // Second state was reached by executing the first plan's prefix.
        assert!(Vec3::from(a[1].frame.origin) != Vec3::from(a[0].frame.origin));
        let b = expert_episode(&ctx, &m, "s0", PlannerKind::RrtConnect, &cfg, &FrozenClock);
        assert_eq!(a, b);
        let line = serde_json::to_string(&a[0]).unwrap();
        assert_eq!(serde_json::from_str::<ExpertRecord>(&line).unwrap(), a[0]);
    }

    #[test]
    fn driven_records_follow_the_driver_and_label_every_state() {
        let (m, scene) = unit_episode(4);
        let ctx = EpisodeContext::new(&scene);
        let cfg = ExpertConfig::default();
        let kinds = [PlannerKind::RrtConnect, PlannerKind::RrtStar];
        let predictor = fafp_plan::predictor::ConstantVelocityPredictor::default();
        let run = || {
            let mut driver = fafp_plan::planners::make("direct-chase").unwrap();
            driven_episode(&ctx, &m, "s0", &kinds, &cfg, &FrozenClock, driver.as_mut(), &predictor)
        };
        let a = run();
        assert_eq!(a.len(), 4 * kinds.len());
        // Both experts label the same state; states come from the driver, not the expert.
        assert_eq!(a[0].frame, a[1].frame);
        assert_eq!((a[0].planner.as_str(), a[1].planner.as_str()), ("rrtconnect", "rrtstar"));
        let own = expert_episode(&ctx, &m, "s0", PlannerKind::RrtConnect, &cfg, &FrozenClock);
        assert_eq!(own[0].frame, a[0].frame, "first state is the scene start");
        assert_ne!(own[2].frame, a[4].frame, "later states are the driver's");
        assert_eq!(a, run());
        // The predictor's samples are the same states with the target's true future.
        let mut driver = fafp_plan::planners::make("direct-chase").unwrap();
        let obs = target_observations(&ctx, &m, driver.as_mut(), &predictor);
        assert_eq!(obs.len(), 4);
        for (o, rec) in obs.iter().zip(a.iter().step_by(kinds.len())) {
            assert_eq!(o.obs.frame.origin, Vec3::from(rec.frame.origin));
            assert_eq!(o.future.len(), 64);
            assert!((o.future[0] - Vec3::from(rec.target_future[0])).norm() < 1e-5);
        }
    }
}
