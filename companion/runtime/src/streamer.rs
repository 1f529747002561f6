//! The 20 Hz control thread: offboard state machine tick, commands, companion heartbeat, and one
//! SET_POSITION_TARGET_LOCAL_NED per tick, on absolute deadlines (no drift; an overrun re-anchors).
//! It only copies values out of the shared state, so planning can never block it.
use crate::codec::track::TrackObs;
use crate::collision_prevention::{self as cp, CpReport};
use crate::config::{CompanionConfig, SetpointCfg, YawMode};
use crate::cp_release::CpRelease;
use crate::frames::vec_enu_to_ned;
use crate::inputs::Staleness;
use crate::mavlink_link::{self, Link};
use crate::mcap_log::Topic;
use crate::offboard::{Desired, Offboard, Phase};
use crate::offset_correction::{self, OffsetCorrection};
use crate::setpoint::{clamp, yaw_toward, Clamp, JerkLimiter, Setpoint, Source};
use crate::shared::{lock, Shared};
use crate::timed_plan::{PlanSample, TimedPlan};
use fafp_types::protocol::ReplanSetup;
use fafp_types::Vec3;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Chooses the setpoint in `Follow` (pure): the plan while inputs are fresh and a plan is valid,
/// otherwise a hold latched where the vehicle was when the hold began. After a hold, only a plan
/// made after the hold began is resumed (an older one would jump).
#[derive(Clone, Debug, Default)]
pub struct Selector {
    hold: Option<(Vec3, f64)>,
    yaw: f32,
    was_following: bool,
    /// `Some(look-ahead s)` = face the direction of travel while following a plan.
    travel_lookahead: Option<f64>,
    /// The plan is sampled this far ahead of now (s): see `SetpointCfg::lead_s`.
    lead: f64,
    /// Facing the direction of travel now (else the target).
    facing_travel: bool,
    /// Send the plan's mean acceleration over this centred window (s; 0 = its own second
    /// difference): see `SetpointCfg::accel_window_s`.
    accel_window: f64,
    /// Face the nearest obstacle within this distance when not facing travel (m; 0 = never): see
    /// `SetpointCfg::look_at_obstacle_within_m`.
    look_within: f32,
    /// The nearest obstacle point this tick, within `look_within` + `LOOK_KEEP_EXTRA_M` of the
    /// vehicle ([`Selector::see_obstacle`]).
    near_obstacle: Option<Vec3>,
    /// Facing that obstacle now.
    looking: bool,
}

/// Travel yaw's hysteresis: how far the plan must move within the look-ahead to face its direction
/// (m), and below which the heading returns to the target.
pub const TRAVEL_ENTER_M: f32 = 0.5;
pub const TRAVEL_LEAVE_M: f32 = 0.25;

/// How much farther than `look_at_obstacle_within_m` an obstacle may go before the heading returns to
/// the target (m): one threshold would flip the heading as the vehicle wanders about it.
pub const LOOK_KEEP_EXTRA_M: f32 = 0.5;
/// Obstacle points farther above or below the vehicle than this are not looked at (m): the lidar
/// scans ±15°.
const LOOK_MAX_DZ_M: f32 = 1.0;

/// The obstacle point of `points` horizontally nearest `vehicle`, within `within` and `LOOK_MAX_DZ_M`.
pub fn nearest_obstacle(points: &[Vec3], vehicle: &Vec3, within: f32) -> Option<Vec3> {
    points
        .iter()
        .filter(|p| (p.z - vehicle.z).abs() <= LOOK_MAX_DZ_M)
        .map(|p| ((p - vehicle).xy().norm(), *p))
        .filter(|(d, _)| *d <= within)
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, p)| p)
}

impl Selector {
    pub fn new(initial_yaw: f32) -> Self {
        Selector { hold: None, yaw: initial_yaw, was_following: false, travel_lookahead: None, lead: 0.0, facing_travel: false, accel_window: 0.0, look_within: 0.0, near_obstacle: None, looking: false }
    }

    /// Face the nearest obstacle within `within_m` while following without facing travel
    /// (`SetpointCfg::look_at_obstacle_within_m`; 0 = never).
    pub fn looking_at_obstacles(mut self, within_m: f32) -> Self {
        self.look_within = within_m.max(0.0);
        self
    }

    /// How far the streamer looks for the nearest obstacle point (m; 0 = it need not).
    pub fn look_radius(&self) -> f32 {
        if self.look_within > 0.0 { self.look_within + LOOK_KEEP_EXTRA_M } else { 0.0 }
    }

    /// The nearest obstacle point now (within [`Self::look_radius`]), before [`Self::select`].
    pub fn see_obstacle(&mut self, nearest: Option<Vec3>) {
        self.near_obstacle = nearest;
    }

    /// The heading while following without facing travel: the nearest obstacle from `vehicle` while
    /// one is near (with hysteresis), else the target from `from` (`face`).
    fn slow_yaw(&mut self, vehicle: &Vec3, from: &Vec3, target: Option<Vec3>) -> f32 {
        let reach = if self.looking { self.look_within + LOOK_KEEP_EXTRA_M } else { self.look_within };
        let near = self.near_obstacle.filter(|o| self.look_within > 0.0 && (o - vehicle).xy().norm() <= reach);
        self.looking = near.is_some();
        self.yaw = match (near, target) {
            (Some(o), _) => yaw_toward(vehicle, &o, self.yaw),
            (None, Some(t)) => yaw_toward(from, &t, self.yaw),
            (None, None) => self.yaw,
        };
        self.yaw
    }

    /// Stream the plan `lead_s` ahead of now, so that a vehicle that responds that much late flies the
    /// plan at its own time (`SetpointCfg::lead_s`). A plan is never sampled past its end.
    pub fn leading(mut self, lead_s: f64) -> Self {
        self.lead = lead_s.max(0.0);
        self
    }

    /// Send the plan's mean acceleration over a centred `window_s` instead of its own
    /// (`TimedPlan::mean_acceleration`; 0 = its own).
    pub fn averaging_acceleration(mut self, window_s: f64) -> Self {
        self.accel_window = window_s.max(0.0);
        self
    }

    /// Face the plan's position `lookahead_s` ahead while following (`YawMode::Travel`).
    pub fn facing_travel(mut self, lookahead_s: f64) -> Self {
        self.travel_lookahead = Some(lookahead_s);
        self
    }

    /// Returns the setpoint (None = send nothing) and the hold reason when holding in `Follow`.
    pub fn select(
        &mut self,
        now: f64,
        desired: Desired,
        plan: Option<&TimedPlan>,
        stale: Option<Staleness>,
        vehicle: Vec3,
        target: Option<&TrackObs>,
    ) -> (Option<Setpoint>, Option<&'static str>) {
        let target_now = target.map(|t| t.position + t.velocity * (now - t.stamp).clamp(0.0, 1.0) as f32);
        let face = |from: &Vec3, yaw: &mut f32| {
            if let Some(t) = target_now {
                *yaw = yaw_toward(from, &t, *yaw);
            }
            *yaw
        };
        let following = matches!(desired, Desired::Follow);
        if following && !self.was_following {
            // Entering follow: wait for a plan made from here, not one made on the way up.
            self.hold = Some((vehicle, now));
        }
        self.was_following = following;
        match desired {
            Desired::Nothing => (None, None),
            Desired::Hold(p) => (Some(Setpoint::hold(p, face(&p, &mut self.yaw))), None),
            Desired::Takeoff(p) => {
                let mut sp = Setpoint::hold(p, face(&p, &mut self.yaw));
                sp.source = Source::Takeoff;
                (Some(sp), None)
            }
            Desired::Follow => {
                let sample = plan.and_then(|pl| {
                    let at = (now + self.lead).min(pl.end_time());
                    let s = pl.sample(now).and_then(|_| pl.sample(at))?;
                    let acceleration = pl.mean_acceleration(at, self.accel_window).unwrap_or(s.acceleration);
                    Some((pl.t0, PlanSample { acceleration, ..s }))
                });
                let reason = match (stale, plan, sample) {
                    (Some(s), _, _) => Some(s.as_str()),
                    (None, None, _) => Some("no_plan"),
                    (None, Some(_), None) => Some("plan_expired"),
                    (None, Some(_), Some((t0, _))) if self.hold.is_some_and(|(_, since)| t0 < since) => Some("waiting_replan"),
                    _ => None,
                };
                match (reason, sample) {
                    (None, Some((_, s))) => {
                        self.hold = None;
                        let ahead = self.travel_lookahead.and_then(|la| plan.and_then(|pl| pl.sample((now + la).min(pl.end_time()))));
                        // Travel is faced once the plan moves more than TRAVEL_ENTER_M within the
                        // look-ahead and until it moves less than TRAVEL_LEAVE_M: a single threshold
                        // flipped the heading between travel and target in a stall (real PX4, v2 ID 14).
                        let moved = ahead.map(|a| (a.position - s.position).xy().norm());
                        self.facing_travel = moved.is_some_and(|m| m > if self.facing_travel { TRAVEL_LEAVE_M } else { TRAVEL_ENTER_M });
                        let yaw = match ahead {
                            Some(a) if self.facing_travel => {
                                self.looking = false;
                                self.yaw = yaw_toward(&s.position, &a.position, self.yaw);
                                self.yaw
                            }
                            _ => self.slow_yaw(&vehicle, &s.position, target_now),
                        };
                        (Some(Setpoint { position: s.position, velocity: s.velocity, acceleration: s.acceleration, yaw, source: Source::Plan }), None)
                    }
                    _ => {
                        let (p, _) = *self.hold.get_or_insert((vehicle, now));
                        (Some(Setpoint::hold(p, self.slow_yaw(&vehicle, &p, target_now))), reason)
                    }
                }
            }
        }
    }
}

/// Clamp box and limits from the config and the vehicle's limits (a zero-height fence z range = the altitude band).
pub fn clamp_limits(c: &SetpointCfg, m: &ReplanSetup) -> Clamp {
    let mut lo = Vec3::from(c.geofence_min);
    let mut hi = Vec3::from(c.geofence_max);
    if lo.z == hi.z {
        lo.z = m.altitude_band[0];
        hi.z = m.altitude_band[1];
    }
    Clamp {
        max_speed: if c.max_speed > 0.0 { c.max_speed } else { m.max_speed },
        max_accel: if c.max_accel > 0.0 { c.max_accel } else { m.max_accel },
        box_min: lo,
        box_max: hi,
    }
}

/// The log record of one setpoint: the reference (scene ENU) and, under `ned`, exactly what was sent
/// (`sent` = the reference with the drag feed-forward in its acceleration).
pub fn setpoint_json(sp: &Setpoint, sent: &Setpoint, cpr: &CpReport, now: f64, shared: &Shared) -> serde_json::Value {
    let ned = shared.frames.point_enu_to_ned(&sent.position);
    let v = |x: &Vec3| [x.x, x.y, x.z];
    serde_json::json!({
        "stamp": now, "frame": "enu", "source": sp.source,
        "collision_prevention": cpr.active, "nearest_obstacle": cpr.nearest.is_finite().then_some(cpr.nearest),
        "position": v(&sp.position), "velocity": v(&sp.velocity), "acceleration": v(&sp.acceleration), "yaw": sp.yaw,
        "ned": {"position": v(&ned), "velocity": v(&vec_enu_to_ned(&sent.velocity)),
                "acceleration": v(&vec_enu_to_ned(&sent.acceleration)), "yaw": crate::frames::yaw_enu_to_ned(sent.yaw)},
    })
}

/// Step (s) of the plan samples collision prevention's tracked path follows.
const PATH_STEP_S: f64 = 0.05;

pub fn run(shared: Arc<Shared>, link: Arc<Link>, cfg: CompanionConfig, setup: ReplanSetup) {
    let period = Duration::from_secs_f64(1.0 / cfg.setpoint.rate_hz);
    if let Err(e) = crate::rt::set_realtime(cfg.setpoint.realtime_priority) {
        if cfg.setpoint.realtime_priority > 0 {
            eprintln!("companion: setpoint thread at normal priority (SCHED_FIFO {} refused: {e})", cfg.setpoint.realtime_priority);
        }
    }
    let hb_period = 1.0 / cfg.mavlink.heartbeat_hz;
    let limits = clamp_limits(&cfg.setpoint, &setup);
    let cpc = &cfg.collision_prevention;
    let cp_params = cpc.params(setup.radius);
    let mut machine = Offboard::new(cfg.offboard.clone(), cfg.mavlink.heartbeat_timeout_s, setup.altitude);
    let mut selector = match cfg.setpoint.yaw_mode {
        YawMode::Travel => Selector::new(0.0).facing_travel(cfg.setpoint.yaw_lookahead_s),
        YawMode::Target => Selector::new(0.0),
    }
    .leading(cfg.setpoint.lead_s)
    .averaging_acceleration(cfg.setpoint.accel_window_s)
    .looking_at_obstacles(cfg.setpoint.look_at_obstacle_within_m);
    let mut jerk = JerkLimiter::default();
    let mut release = CpRelease::default();
    let mut offset = OffsetCorrection::default();
    let offset_gains = offset_correction::Gains {
        integral: cfg.setpoint.offset_correction_per_s,
        proportional: cfg.setpoint.offset_correction_p,
        max: cfg.setpoint.offset_correction_max_m,
    };
    let mut cp_was_active = false;
    let mut next_hb = 0.0f64;
    let mut deadline = Instant::now();
    loop {
        let now = shared.clock.now();
        let vehicle = *lock(&shared.vehicle);
        let measured = vehicle.enu(&shared.frames);
        let position = measured.map(|(p, _, _)| p);
        let stop = shared.stop.load(Ordering::Relaxed);
        let cmds = machine.step(now, &vehicle, position, stop);
        for c in &cmds {
            if let Err(e) = link.send(&mavlink_link::command(*c, vehicle.system_id, vehicle.component_id)) {
                eprintln!("companion: sending {c:?} failed: {e}");
            }
            shared.log.log_json(Topic::Events, now, &serde_json::json!({"stamp": now, "event": "command", "command": format!("{c:?}")}));
        }
        for (t, from, to) in machine.take_transitions() {
            eprintln!("companion: offboard {from} → {to}");
            shared.log.log_json(Topic::Events, t, &serde_json::json!({"stamp": t, "event": "phase", "from": from, "to": to}));
        }
        if now >= next_hb {
            let _ = link.send(&mavlink_link::heartbeat());
            next_hb = now + hb_period;
        }
        let desired = machine.desired();
        let (stale, target) = {
            let inp = lock(&shared.inputs);
            (inp.staleness(now), inp.latest_target())
        };
        let plan = lock(&shared.plan).clone();
        if let (Some(p), true) = (position, selector.look_radius() > 0.0) {
            // Recent clouds and the obstacle memory, as the planner is given them.
            let points = lock(&shared.inputs).points_for_collision_prevention(now, cfg.inputs.point_buffer_s, &p, selector.look_radius() + LOOK_MAX_DZ_M, true, Default::default());
            selector.see_obstacle(nearest_obstacle(&points, &p, selector.look_radius()));
        }
        let (sp, hold_reason) = selector.select(now, desired, plan.as_deref(), stale, position.unwrap_or_else(Vec3::zeros), target.as_ref());
        // The plan's acceleration jerk-limited before collision prevention, whose braking is not.
        let sp = match sp {
            Some(s) if s.source == Source::Plan => Some(Setpoint { acceleration: jerk.apply(s.acceleration, period.as_secs_f32(), cfg.setpoint.max_jerk), ..s }),
            other => {
                jerk.reset();
                other
            }
        };
        // Where the vehicle should be now: the plan at now (the setpoint leads it by lead_s) or the hold.
        let sp = sp.map(|s| {
            if offset_gains.is_off() {
                return s;
            }
            let wanted = match s.source {
                Source::Plan => plan.as_deref().and_then(|pl| pl.sample(now)).map(|x| x.position),
                Source::Hold => Some(s.position),
                Source::Takeoff => None,
            };
            match (wanted, position) {
                (Some(w), Some(p)) => {
                    // Not while collision prevention holds the vehicle off the plan on purpose.
                    let shift = offset.update(w, p, period.as_secs_f32(), offset_gains, !cp_was_active);
                    Setpoint { position: s.position + shift, ..s }
                }
                _ => {
                    offset.reset();
                    s
                }
            }
        });
        let mut clamped = false;
        let mut cpr = CpReport::default();
        let sp = sp.map(|sp| {
            if sp.source == Source::Plan {
                // Collision prevention first, so the clamp bounds what it adds.
                let sp = match measured {
                    Some((p, v, _)) if cpc.enabled => {
                        // On the plan's setpoint plus what is left of its last correction.
                        let plan_pv = (sp.position, sp.velocity);
                        let (dp, dv) = release.carried(plan_pv, period.as_secs_f32(), cpc.release_speed_mps, cpc.release_accel_mps2);
                        let sp = Setpoint { position: sp.position + dp, velocity: sp.velocity + dv, ..sp };
                        // The scan poses only when the unseen-space limit reads them (off by default).
                        let (near, scans) = {
                            let inp = lock(&shared.inputs);
                            {
                                let reach = cp::reach(&cp_params, &p, &v, (&sp.position, &sp.velocity));
                                let near = inp.points_for_collision_prevention(now, cpc.memory_s, &p, reach, cpc.use_obstacle_memory, cpc.drift_budget());
                                (near, cp_params.limits_unseen().then(|| inp.scan_poses(now, cpc.memory_s)))
                            }
                        };
                        // Passing by along the tracked path reads the plan from the setpoint's time on.
                        let ahead = plan.as_deref().filter(|_| cp_params.pass_by_tracked).map(|pl| {
                            let horizon = cp_params.path_horizon(v.norm().max(sp.velocity.norm()));
                            pl.ahead((now + cfg.setpoint.lead_s).min(pl.end_time()), horizon as f64, PATH_STEP_S)
                        });
                        let ahead = ahead.as_deref().map(|samples| cp::PlanAhead { dt: PATH_STEP_S as f32, samples });
                        let ((position, velocity, acceleration), r) = cp::filter_along(&cp_params, p, v, (sp.position, sp.velocity, sp.acceleration), &near, scans.as_deref(), ahead.as_ref());
                        cpr = r;
                        release.record(plan_pv, (position, velocity));
                        Setpoint { position, velocity, acceleration, ..sp }
                    }
                    _ => {
                        release.reset();
                        sp
                    }
                };
                let (out, what) = clamp(sp, &limits, position.unwrap_or(sp.position), sp.yaw);
                clamped = what != Default::default();
                out
            } else {
                release.reset();
                sp
            }
        });
        cp_was_active = cpr.active;
        let sent = sp.map(|sp| sp.with_drag_feedforward(cfg.setpoint.drag_feedforward_per_s, limits.max_accel));
        if let (Some(sp), Some(sent)) = (&sp, &sent) {
            let msg = mavlink_link::setpoint(sent, &shared.frames, shared.clock.boot_ms(), vehicle.system_id, vehicle.component_id);
            let _ = link.send(&msg);
            let mut j = setpoint_json(sp, sent, &cpr, now, &shared);
            if !offset_gains.is_off() {
                j["offset_correction"] = serde_json::json!([offset.shift().x, offset.shift().y]);
            }
            shared.log.log_json(Topic::Setpoint, now, &j);
        }
        {
            let mut rep = lock(&shared.report);
            rep.phase = machine.phase().name();
            rep.commands += cmds.len() as u64;
            rep.hold_reason = hold_reason;
            rep.link_losses = machine.link_losses;
            rep.link_resumes = machine.link_resumes;
            if let Some(sp) = sp {
                rep.setpoints += 1;
                rep.clamped += clamped as u64;
                rep.cp_active += cpr.active as u64;
                rep.last_cp = cpr;
                rep.last_setpoint = Some(sp);
                rep.last_sent = sent;
            }
        }
        if machine.phase() == Phase::Done {
            break;
        }
        deadline += period;
        let now_i = Instant::now();
        if deadline <= now_i {
            lock(&shared.report).tick_overruns += 1;
            deadline = now_i + period;
        }
        std::thread::sleep(deadline - now_i);
    }
    shared.shutdown.store(true, Ordering::Relaxed);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(t0: f64) -> TimedPlan {
        TimedPlan { seq: 1, t0, dt: 0.2, points: (0..65).map(|k| Vec3::new(0.2 * k as f32, 0.0, 2.5)).collect(), latency_s: 0.0 }
    }

    #[test]
    fn follow_holds_when_stale_and_resumes_only_newer_plans() {
        let mut s = Selector::new(0.0);
        let v = Vec3::new(0.0, 0.0, 2.5);
        let p_old = plan(99.0);
        // entering follow with a plan older than follow start → hold, waiting for a replan
        let (sp, r) = s.select(100.0, Desired::Follow, Some(&p_old), None, v, None);
        assert_eq!((sp.unwrap().source, r), (Source::Hold, Some("waiting_replan")));
        let p = plan(100.1);
        let (sp, r) = s.select(100.5, Desired::Follow, Some(&p), None, v, None);
        assert_eq!((sp.unwrap().source, r), (Source::Plan, None));
        // stale: hold at the vehicle position at that moment; the setpoint stops changing
        let here = Vec3::new(0.8, 0.0, 2.5);
        let (a, r) = s.select(101.0, Desired::Follow, Some(&p), Some(Staleness::TargetStale), here, None);
        let (b, _) = s.select(101.5, Desired::Follow, Some(&p), Some(Staleness::TargetStale), here + Vec3::new(0.3, 0.0, 0.0), None);
        assert_eq!(r, Some("target_stale"));
        assert_eq!(a.unwrap().position, here);
        assert_eq!(a.unwrap().position, b.unwrap().position);
        assert_eq!(b.unwrap().velocity, Vec3::zeros());
        // fresh again but the plan predates the hold → keep holding
        let (c, r) = s.select(101.6, Desired::Follow, Some(&p), None, here, None);
        assert_eq!((c.unwrap().source, r), (Source::Hold, Some("waiting_replan")));
        let (d, _) = s.select(102.0, Desired::Follow, Some(&plan(101.7)), None, here, None);
        assert_eq!(d.unwrap().source, Source::Plan);
        // the plan ran out
        let (e, r) = s.select(200.0, Desired::Follow, Some(&plan(101.7)), None, here, None);
        assert_eq!((e.unwrap().source, r), (Source::Hold, Some("plan_expired")));
    }

    #[test]
    fn yaw_faces_target() {
        let mut s = Selector::new(0.0);
        let t = TrackObs { stamp: 10.0, position: Vec3::new(0.0, 10.0, 2.5), velocity: Vec3::zeros(), id: 0 };
        let (sp, _) = s.select(10.0, Desired::Hold(Vec3::zeros()), None, None, Vec3::zeros(), Some(&t));
        assert!((sp.unwrap().yaw - std::f32::consts::FRAC_PI_2).abs() < 1e-6);
        assert_eq!(s.select(10.0, Desired::Nothing, None, None, Vec3::zeros(), None).0, None);
    }

    #[test]
    fn travel_yaw_faces_the_plan_ahead_and_the_target_when_slow() {
        // The plan runs along +x (1 m/s); the target is due north.
        let t = TrackObs { stamp: 10.0, position: Vec3::new(0.0, 10.0, 2.5), velocity: Vec3::zeros(), id: 0 };
        let mut s = Selector::new(0.0).facing_travel(1.0);
        let p = plan(9.0);
        s.select(9.0, Desired::Follow, Some(&p), None, Vec3::new(0.0, 0.0, 2.5), Some(&t));
        let (sp, _) = s.select(10.0, Desired::Follow, Some(&p), None, Vec3::new(1.0, 0.0, 2.5), Some(&t));
        assert!(sp.unwrap().yaw.abs() < 1e-6, "faces +x, the direction of travel");
        let mut target_mode = Selector::new(0.0);
        target_mode.select(9.0, Desired::Follow, Some(&p), None, Vec3::new(0.0, 0.0, 2.5), Some(&t));
        let (sp, _) = target_mode.select(10.0, Desired::Follow, Some(&p), None, Vec3::new(1.0, 0.0, 2.5), Some(&t));
        let want = (10.0f32).atan2(-1.0);
        assert!((sp.unwrap().yaw - want).abs() < 1e-5, "target mode faces the target");
        // A plan that barely moves (0.1 m/s → 0.1 m in the look-ahead): face the target.
        let slow = TimedPlan { seq: 2, t0: 9.5, dt: 0.2, points: (0..65).map(|k| Vec3::new(1.0 + 0.02 * k as f32, 0.0, 2.5)).collect(), latency_s: 0.0 };
        let (sp, _) = s.select(10.0, Desired::Follow, Some(&slow), None, Vec3::new(1.0, 0.0, 2.5), Some(&t));
        assert!(sp.unwrap().yaw > 1.0, "slow plan → toward the target (yaw {})", sp.unwrap().yaw);
    }

    #[test]
    fn travel_yaw_does_not_flip_around_one_threshold() {
        // Plans along +x that move `m` metres in the 1 s look-ahead; the target is due north.
        let t = TrackObs { stamp: 10.0, position: Vec3::new(0.0, 10.0, 2.5), velocity: Vec3::zeros(), id: 0 };
        let moving = |m: f32, t0: f64| TimedPlan { seq: 1, t0, dt: 0.2, points: (0..20).map(|k| Vec3::new(0.2 * m * k as f32, 0.0, 2.5)).collect(), latency_s: 0.0 };
        let mut s = Selector::new(0.0).facing_travel(1.0);
        s.select(9.0, Desired::Follow, Some(&moving(0.6, 9.0)), None, Vec3::new(0.0, 0.0, 2.5), Some(&t));
        let yaw = |s: &mut Selector, m: f32, now: f64| s.select(now, Desired::Follow, Some(&moving(m, 9.5)), None, Vec3::zeros(), Some(&t)).0.unwrap().yaw;
        assert!(yaw(&mut s, 0.6, 10.0).abs() < 1e-5, "0.6 m: travel");
        assert!(yaw(&mut s, 0.4, 10.1).abs() < 1e-5, "0.4 m after travel: still travel");
        assert!(yaw(&mut s, 0.2, 10.2) > 1.0, "0.2 m: the target");
        assert!(yaw(&mut s, 0.4, 10.3) > 1.0, "0.4 m after the target: still the target");
        assert!(yaw(&mut s, 0.6, 10.4).abs() < 1e-5, "0.6 m: travel again");
    }

    #[test]
    fn a_still_plan_faces_the_nearest_obstacle_until_it_is_farther_than_the_keep_distance() {
        // A still plan at the origin; the target due north, a trunk point due east.
        let t = TrackObs { stamp: 10.0, position: Vec3::new(0.0, 10.0, 2.5), velocity: Vec3::zeros(), id: 0 };
        let still = TimedPlan { seq: 1, t0: 9.5, dt: 0.2, points: vec![Vec3::new(0.0, 0.0, 2.5); 20], latency_s: 0.0 };
        let mut s = Selector::new(0.0).facing_travel(1.0).looking_at_obstacles(1.5);
        assert!((s.look_radius() - 2.0).abs() < 1e-6);
        s.select(9.6, Desired::Follow, Some(&still), None, Vec3::new(0.0, 0.0, 2.5), Some(&t));
        let yaw = |s: &mut Selector, east: f32, now: f64| {
            let v = Vec3::new(0.0, 0.0, 2.5);
            s.see_obstacle(nearest_obstacle(&[Vec3::new(east, 0.0, 2.6), Vec3::new(0.0, -3.0, 2.5)], &v, s.look_radius()));
            s.select(now, Desired::Follow, Some(&still), None, v, Some(&t)).0.unwrap().yaw
        };
        assert!(yaw(&mut s, 1.8, 10.0) > 1.5, "1.8 m away, not yet looked at: the target");
        assert!(yaw(&mut s, 1.2, 10.1).abs() < 1e-5, "1.2 m: faces the trunk (east)");
        assert!(yaw(&mut s, 1.8, 10.2).abs() < 1e-5, "back at 1.8 m: still the trunk");
        assert!(yaw(&mut s, 2.2, 10.3) > 1.5, "beyond 2 m: the target again");
        // Off: a still plan faces the target whatever is near.
        let mut off = Selector::new(0.0).facing_travel(1.0);
        assert_eq!(off.look_radius(), 0.0);
        off.select(9.6, Desired::Follow, Some(&still), None, Vec3::new(0.0, 0.0, 2.5), Some(&t));
        off.see_obstacle(Some(Vec3::new(1.0, 0.0, 2.5)));
        assert!(off.select(10.0, Desired::Follow, Some(&still), None, Vec3::new(0.0, 0.0, 2.5), Some(&t)).0.unwrap().yaw > 1.5);
    }

    #[test]
    fn nearest_obstacle_is_horizontal_and_ignores_points_far_above_or_below() {
        let v = Vec3::new(0.0, 0.0, 2.5);
        let pts = [Vec3::new(0.5, 0.0, 0.2), Vec3::new(1.0, 1.0, 3.0), Vec3::new(0.0, 1.2, 2.5)];
        assert_eq!(nearest_obstacle(&pts, &v, 2.0), Some(Vec3::new(0.0, 1.2, 2.5)));
        assert_eq!(nearest_obstacle(&pts, &v, 1.0), None);
        assert_eq!(nearest_obstacle(&[], &v, 2.0), None);
    }
}
