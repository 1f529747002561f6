//! Status for monitors: one JSON document built from the shared state (pure apart from the locks),
//! published on `<prefix>/status` with the latest setpoint on `<prefix>/setpoint` at `status_hz`.
use crate::shared::{lock, Shared};
use crate::vehicle::px4_mode_name;
use serde_json::{json, Value};

pub fn status(shared: &Shared, heartbeat_timeout: f64) -> Value {
    let now = shared.clock.now();
    let v = *lock(&shared.vehicle);
    let (target_age, lidar_age, stale, counts, rejects) = {
        let i = lock(&shared.inputs);
        (i.target_age(now), i.lidar_age(now), i.staleness(now), i.counts, i.rejects.counts.clone())
    };
    let plan = lock(&shared.plan).clone();
    let r = lock(&shared.report).clone();
    json!({
        "stamp": now,
        "phase": r.phase,
        "autopilot_connected": v.heartbeat_fresh(now, heartbeat_timeout),
        "heartbeat_age_s": v.heartbeat_at.map(|t| now - t),
        "mavlink_rx_age_s": v.last_rx_at.map(|t| now - t),
        "armed": v.armed(),
        "offboard": v.offboard(),
        "mode": px4_mode_name(v.custom_mode),
        "custom_mode": v.custom_mode,
        "position_enu": v.enu(&shared.frames).map(|(p, _, _)| [p.x, p.y, p.z]),
        "inputs": {
            "target_age_s": target_age,
            "lidar_age_s": lidar_age,
            "fresh": stale.is_none(),
            "stale_reason": stale.map(|s| s.as_str()),
        },
        "hold_reason": r.hold_reason,
        "plan": {
            "seq": plan.as_ref().map(|p| p.seq),
            "age_s": plan.as_ref().map(|p| now - p.t0),
            "valid": plan.as_ref().is_some_and(|p| p.sample(now).is_some()),
            "latency_s": r.last_latency_s,
            "max_latency_s": r.max_latency_s,
            "mean_latency_s": if r.replans > 0 { r.sum_latency_s / r.replans as f64 } else { 0.0 },
        },
        "counters": {
            "tracks": counts.tracks,
            "clouds": counts.clouds,
            "empty_clouds": counts.empty_clouds,
            "dropped_points": counts.dropped_points,
            "rejected": counts.rejected,
            "rejects": rejects,
            "replans": r.replans,
            "planner_failures": r.planner_failures,
            "plans_dropped": r.plans_dropped,
            "trail_guided_replans": r.trail_guided,
            "setpoints": r.setpoints,
            "clamped_setpoints": r.clamped,
            "collision_prevention_setpoints": r.cp_active,
            "tick_overruns": r.tick_overruns,
            "commands": r.commands,
            "mavlink_rx": r.mavlink_rx,
            "mavlink_rx_errors": r.mavlink_rx_errors,
            "link_losses": r.link_losses,
            "link_resumes": r.link_resumes,
        },
        "last_planner_error": r.last_planner_error,
    })
}
