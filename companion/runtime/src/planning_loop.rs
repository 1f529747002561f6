//! The planning loop, on its own thread: every `period` (K_exec·Δt = 0.8 s), or as soon as inputs
//! are fresh while no plan is valid, build the planner input as the benchmark does
//! ([`fafp_plan::observe::observe`]: ego frame facing the target, R_obs/M crop of the recent lidar
//! points, L-sample target history at Δt; in flight the points also include those remembered near
//! the vehicle, [`crate::obstacle_memory`]) and plan. A new plan is published time-stamped; a planner
//! error or an invalid plan keeps the last valid plan (it runs out on its own, then the streamer
//! holds) unless its checked prefix now runs into a perceived point ([`runs_into`]), which drops
//! it. Stale inputs drop the plan at once.
use crate::codec::plan_msg::encode_plan;
use crate::config::CompanionConfig;
use crate::mcap_log::Topic;
use crate::shared::{lock, Shared};
use crate::timed_plan::TimedPlan;
use fafp_types::protocol::ReplanSetup;
use fafp_plan::local_points::PointIndex;
use fafp_plan::observe::{observe_guided, predict_and_plan};
use fafp_types::planner::{Planner, SensorView};
use fafp_types::vehicle::UavState;
use fafp_types::predictor::Predictor;
use fafp_plan::trail_guide::TrailGuide;
use fafp_plan::smoothing::Shaping;
use fafp_types::error::CoreError;
use fafp_types::Vec3;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::{Duration, Instant};

pub struct Planning {
    pub setup: ReplanSetup,
    pub planner: Box<dyn Planner>,
    pub predictor: Box<dyn Predictor>,
    pub period_s: f64,
    pub min_period_s: f64,
    /// See `PlanningCfg::replan_from_plan_within_m`.
    pub replan_from_plan_within_m: f32,
    /// `PlanningCfg::shaping`: easing in and smoothing of every plan.
    pub shaping: Shaping,
    /// See `PlanningCfg::trail_guide` (None = off).
    pub trail_guide: Option<TrailGuide>,
    /// The setpoint clamp's geofence box (scene ENU, the altitude band in z): a plan's checked
    /// prefix must not head out of it ([`leaves_fence`]).
    pub fence: (Vec3, Vec3),
}

impl Planning {
    /// The planning half of `companion run`, from its config and mission (`companion replay` builds
    /// the same from a flight's config).
    pub fn new(cfg: &CompanionConfig, setup: ReplanSetup, mut planner: Box<dyn Planner>, predictor: Box<dyn Predictor>) -> Self {
        let r = &setup.rollout;
        let period_s = if cfg.planning.period_s > 0.0 { cfg.planning.period_s } else { r.k_exec as f64 * r.dt as f64 };
        cfg.planning.flight_shaping().configure(planner.as_mut(), &setup);
        let trail_guide = cfg.planning.trail_guide.then(|| TrailGuide::new(r.dt, setup.radius, r.track_tolerance));
        let clamp = crate::streamer::clamp_limits(&cfg.setpoint, &setup);
        Planning {
            period_s,
            min_period_s: cfg.planning.min_period_s,
            replan_from_plan_within_m: cfg.planning.replan_from_plan_within_m,
            shaping: cfg.planning.flight_shaping().shaping(&setup, planner.as_ref()),
            trail_guide,
            fence: (clamp.box_min, clamp.box_max),
            setup,
            planner,
            predictor,
        }
    }

    /// How many target samples the input store must keep for [`ReplanInput::history`].
    pub fn history_samples(&self) -> usize {
        fafp_plan::trail_guide::samples_kept(self.trail_guide.as_ref(), self.setup.rollout.history)
    }
}

pub use fafp_plan::execution::start_state;
use fafp_plan::safety::feasibility::FEASIBLE_PREFIX_STEPS;

/// A plan whose checked prefix goes farther outside the geofence box (the altitude band included)
/// than its start point by more than this (m) is rejected as a planner failure.
pub const FENCE_TOLERANCE_M: f32 = 0.05;

/// How far `p` lies outside the box [`lo`, `hi`] (m; 0 inside) (pure).
pub fn fence_excursion(p: &Vec3, lo: &Vec3, hi: &Vec3) -> f32 {
    ((lo - p).sup(&Vec3::zeros()) + (p - hi).sup(&Vec3::zeros())).norm()
}

/// The first of the first `steps` waypoints after the start (`points[0]`) that lies more than
/// `FENCE_TOLERANCE_M` farther outside the box than the start, with its excursion (pure). A plan
/// may start outside (a vehicle pushed out of the band) as long as it does not head farther out:
/// in flight through PX4, a vehicle sinking below its setpoint got plans that dived through the
/// band's floor toward the ground, and the clamp alone then held it at the floor of an altitude
/// that PX4's own height estimate had already placed 0.8 m too high.
pub fn leaves_fence(points: &[Vec3], steps: usize, lo: &Vec3, hi: &Vec3) -> Option<(usize, f32)> {
    let start = fence_excursion(points.first()?, lo, hi);
    points.iter().enumerate().skip(1).take(steps).map(|(j, q)| (j, fence_excursion(q, lo, hi))).find(|&(_, e)| e > start + FENCE_TOLERANCE_M)
}

/// The first of the waypoints of `plan` at `now`, `now` + Δt, … (`steps` steps on) that lies within
/// `radius` of one of `points` (world frame), or None (pure). A plan kept after a failed replan was
/// checked against the points of its own time; this checks it against those perceived now: on the
/// emulator a vehicle flew a kept plan at 5 m/s into a wall after two replans that saw the wall were
/// rejected as jumping.
pub fn runs_into(plan: &TimedPlan, now: f64, steps: usize, points: &[[f32; 3]], radius: f32) -> Option<usize> {
    (0..=steps).map_while(|k| plan.sample(now + k as f64 * plan.dt).map(|s| (k, s.position))).find_map(|(k, q)| points.iter().any(|o| (Vec3::from(*o) - q).norm() < radius).then_some(k))
}

/// Called with every new plan (encoded `foxglove.PosesInFrame`), e.g. the Zenoh publisher.
pub type PlanSink = Box<dyn Fn(&[u8]) + Send>;

/// When to replan (pure).
pub fn due(since_last: Option<f64>, have_valid_plan: bool, period: f64, min_period: f64) -> bool {
    match since_last {
        None => true,
        Some(s) => s >= period || (!have_valid_plan && s >= min_period),
    }
}

/// What one replan is given, as the loop reads it from the shared state (and `companion replay`
/// from a flight log): the target's world-frame history (oldest first, the trail guide's samples
/// included), the perceived obstacle points and the views they were scanned in, the vehicle's measured state and heading, and the
/// current plan's state at this time, if a plan is being flown.
pub struct ReplanInput<'a> {
    pub history: &'a [Vec3],
    pub points: &'a [[f32; 3]],
    /// The fields of view the points were scanned in (world frame; empty: unknown).
    pub views: &'a [SensorView],
    pub measured: UavState,
    pub yaw: f32,
    pub planned: Option<UavState>,
    pub replan_index: usize,
}

/// What one replan produced: the plan's world points (the start state first) or why it was
/// rejected, the predictor + planner wall time (s), and whether the trail guide steered it.
pub struct Replanned {
    pub result: std::result::Result<Vec<Vec3>, CoreError>,
    pub latency_s: f64,
    pub trail_guided: bool,
}

/// One replan: observe exactly as the benchmark does, predict and plan, shape the plan, and check
/// that the vehicle can fly its prefix and that it stays in the geofence. The planning loop and
/// `companion replay` both call this, so a replayed flight plans as the flight did.
pub fn replan(p: &mut Planning, input: &ReplanInput) -> Replanned {
    let r = &p.setup.rollout;
    let uav = start_state(input.measured, input.planned, p.replan_from_plan_within_m);
    let index = PointIndex::new(input.points);
    let (obs, guide_back) = observe_guided(&p.setup, &uav, input.yaw, input.history, &index, p.trail_guide.as_ref());
    let obs = obs.with_views(input.views);
    let started = Instant::now();
    let result = predict_and_plan(&p.setup, &obs, p.planner.as_mut(), p.predictor.as_ref(), input.replan_index, 0.0);
    let latency_s = started.elapsed().as_secs_f64();
    // Post-process (easing, smoothing) and check that the vehicle can fly the plan's prefix.
    let result = result.and_then(|ego| {
        let ego = p.shaping.apply(ego, &obs, r.dt);
        let mut pts = Vec::with_capacity(ego.len() + 1);
        pts.push(uav.position);
        pts.extend(ego.iter().map(|q| obs.frame.point_to_world(q)));
        fafp_plan::safety::feasibility::check_prefix(&pts, p.setup.max_speed, r.dt, r.k_exec)?;
        let steps = FEASIBLE_PREFIX_STEPS * r.k_exec;
        match leaves_fence(&pts, steps, &p.fence.0, &p.fence.1) {
            Some((j, out)) => Err(CoreError::InvalidPlan(format!("waypoint {j} of the plan is {out:.2} m outside the geofence (z {:.2} m)", pts[j].z))),
            None => Ok(pts),
        }
    });
    Replanned { result, latency_s, trail_guided: guide_back > 0 }
}

/// After a failed replan: the waypoint of the kept plan (its checked prefix from `now`) that runs
/// into a perceived point, if any; the plan is then dropped.
pub fn kept_plan_runs_into(p: &Planning, plan: &TimedPlan, now: f64, points: &[[f32; 3]]) -> Option<usize> {
    runs_into(plan, now, FEASIBLE_PREFIX_STEPS * p.setup.rollout.k_exec, points, p.setup.radius)
}

pub fn run(shared: Arc<Shared>, mut p: Planning, sink: PlanSink) {
    let r = p.setup.rollout.clone();
    p.planner.reset();
    let mut last_plan_at: Option<f64> = None;
    let mut replan_index = 0usize;
    let mut yaw = 0.0f32;
    let mut seq = 0u64;
    let trail_samples = p.history_samples();
    while !shared.shutdown.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(10));
        let now = shared.clock.now();
        let stale = lock(&shared.inputs).staleness(now);
        if stale.is_some() {
            // Never resume an old plan after a gap: it would jump to where the plan is "now".
            lock(&shared.plan).take();
            continue;
        }
        // A plan the streamer will not fly (it entered Follow after the plan was made and holds for a
        // newer one) counts as no plan, so the first following plan comes min_period_s later, not a
        // whole period.
        let waiting = lock(&shared.report).hold_reason == Some("waiting_replan");
        let have_valid = !waiting && lock(&shared.plan).as_ref().is_some_and(|pl| pl.sample(now).is_some());
        if !due(last_plan_at.map(|t| now - t), have_valid, p.period_s, p.min_period_s) {
            continue;
        }
        let Some((position, velocity, vyaw)) = lock(&shared.vehicle).enu(&shared.frames) else { continue };
        let (history, points, views) = {
            let inp = lock(&shared.inputs);
            (inp.history(trail_samples, r.dt), inp.planner_points(now, &position), inp.recent_views(now, Some(position.z)))
        };
        let Some(history) = history else { continue };
        let acceleration = lock(&shared.report).last_setpoint.map(|s| s.acceleration).unwrap_or_else(Vec3::zeros);
        if let Some(y) = vyaw {
            yaw = y;
        }
        let planned = lock(&shared.plan)
            .as_ref()
            .and_then(|pl| pl.sample(now))
            .map(|s| UavState { position: s.position, velocity: s.velocity, acceleration: s.acceleration });
        let input = ReplanInput { history: &history, points: &points, views: &views, measured: UavState { position, velocity, acceleration }, yaw, planned, replan_index };
        let Replanned { result, latency_s: latency, trail_guided } = replan(&mut p, &input);
        replan_index += 1;
        last_plan_at = Some(now);
        let mut rep = lock(&shared.report);
        rep.replans += 1;
        rep.trail_guided += u64::from(trail_guided);
        rep.last_latency_s = latency;
        rep.max_latency_s = rep.max_latency_s.max(latency);
        rep.sum_latency_s += latency;
        match result {
            Ok(pts) => {
                drop(rep);
                seq += 1;
                let plan = TimedPlan { seq, t0: now, dt: r.dt as f64, points: pts, latency_s: latency };
                let bytes = encode_plan(&plan);
                *lock(&shared.plan) = Some(Arc::new(plan));
                shared.log.log(Topic::Plan, shared.clock.now(), now, bytes.clone());
                sink(&bytes);
            }
            Err(e) => {
                rep.planner_failures += 1;
                let first = rep.last_planner_error.is_none();
                rep.last_planner_error = Some(e.to_string());
                drop(rep);
                if first {
                    eprintln!("companion: planner failed (keeping the last valid plan): {e}");
                }
                shared.log.log_json(Topic::Events, now, &serde_json::json!({"stamp": now, "event": "planner_error", "error": e.to_string()}));
                // The last valid plan is kept only while it stays clear of what is perceived now;
                // otherwise the streamer holds until a new plan is valid.
                let kept = lock(&shared.plan).clone();
                if let Some(k) = kept.and_then(|pl| kept_plan_runs_into(&p, &pl, now, &points)) {
                    lock(&shared.plan).take();
                    lock(&shared.report).plans_dropped += 1;
                    shared.log.log_json(Topic::Events, now, &serde_json::json!({"stamp": now, "event": "plan_dropped", "reason": format!("waypoint {k} of the kept plan is within the UAV radius of a perceived point")}));
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replan_schedule() {
        assert!(due(None, false, 0.8, 0.2));
        assert!(!due(Some(0.5), true, 0.8, 0.2));
        assert!(due(Some(0.8), true, 0.8, 0.2));
        assert!(due(Some(0.25), false, 0.8, 0.2), "sooner when no valid plan");
        assert!(!due(Some(0.1), false, 0.8, 0.2));
    }

    #[test]
    fn a_kept_plan_that_runs_into_a_perceived_point_is_found() {
        let plan = TimedPlan { seq: 1, t0: 10.0, dt: 0.2, points: (0..20).map(|i| Vec3::new(i as f32, 0.0, 2.5)).collect(), latency_s: 0.0 };
        let wall = [[6.1, 0.1, 2.5]];
        // From t = 10.4 (waypoint 2) on, the 4th waypoint after now (x = 6) is 0.14 m from the point.
        assert_eq!(runs_into(&plan, 10.4, 16, &wall, 0.25), Some(4));
        assert_eq!(runs_into(&plan, 10.4, 3, &wall, 0.25), None, "beyond the checked steps");
        assert_eq!(runs_into(&plan, 10.4, 16, &[[6.0, 0.5, 2.5]], 0.25), None, "0.5 m beside the path");
        assert_eq!(runs_into(&plan, 14.0, 16, &wall, 0.25), None, "the plan has run out");
    }

    #[test]
    fn a_plan_that_heads_out_of_the_fence_is_rejected() {
        let (lo, hi) = (Vec3::new(-10.0, -10.0, 1.0), Vec3::new(10.0, 10.0, 6.0));
        assert_eq!(fence_excursion(&Vec3::new(0.0, 0.0, 2.5), &lo, &hi), 0.0);
        assert!((fence_excursion(&Vec3::new(13.0, 0.0, -3.0), &lo, &hi) - 5.0).abs() < 1e-5);
        let level: Vec<Vec3> = (0..10).map(|i| Vec3::new(0.5 * i as f32, 0.0, 2.5)).collect();
        assert_eq!(leaves_fence(&level, 8, &lo, &hi), None);
        // The dive seen through PX4: from 1.6 m through the 1 m floor toward the ground.
        let dive: Vec<Vec3> = [1.6, 1.45, 1.25, 1.01, 0.74, 0.52, 0.62].iter().enumerate().map(|(i, z)| Vec3::new(0.5 * i as f32, 0.0, *z)).collect();
        let (j, out) = leaves_fence(&dive, 8, &lo, &hi).unwrap();
        assert_eq!(j, 4);
        assert!((out - 0.26).abs() < 1e-4, "{out}");
        // Starting below the floor is allowed while the plan climbs back (or holds within tolerance).
        let climb: Vec<Vec3> = [0.8, 0.78, 0.9, 1.1, 1.4].iter().enumerate().map(|(i, z)| Vec3::new(0.5 * i as f32, 0.0, *z)).collect();
        assert_eq!(leaves_fence(&climb, 8, &lo, &hi), None);
        let mut late = level;
        late[9].z = 0.0;
        assert_eq!(leaves_fence(&late, 8, &lo, &hi), None, "past the checked prefix");
        assert_eq!(leaves_fence(&[], 8, &lo, &hi), None);
    }
}
