//! `companion replay`: the planning half of a flight again, offline, from its MCAP log.
//!
//! The log holds every input as it was accepted (target track, lidar clouds, the vehicle's
//! LOCAL_POSITION_NED and ATTITUDE, the setpoints sent) with the time it arrived, and every replan
//! (a `/plan`, stamped with the time it was made, or a `planner_error` event). Replay feeds the
//! inputs into the same input store in arrival order and, at each logged replan, calls the same
//! [`planning_loop::replan`] on what had arrived by then, starting from the plan the flight was
//! flying (the logged one). With the flight's config the replayed plans match the logged ones (the
//! planner's noise is seeded by the replan's index), so a stall seen in a flight can be examined,
//! and other settings tried on exactly the inputs of that moment. Open loop: the vehicle, the target
//! and the sensing stay those of the flight.
use crate::codec::plan_msg::decode_plan;
use crate::config::CompanionConfig;
use crate::error::{Result, RuntimeError};
use crate::frames::Frames;
use crate::inputs::InputStore;
use crate::mcap_log::Topic;
use crate::planning_loop::{self, Planning, ReplanInput};
use crate::timed_plan::TimedPlan;
use crate::vehicle::VehicleState;
use fafp_plan::safety::clearance::Points;
use fafp_plan::safety::seen_space::SeenSpace;
use fafp_types::planner::SensorView;
use fafp_types::vehicle::UavState;
use fafp_types::Vec3;
use serde::Serialize;

/// One logged replan and its replay.
#[derive(Clone, Debug, Serialize)]
pub struct ReplayedPlan {
    /// Seconds after the first replan of the log.
    pub t: f64,
    /// The flight's outcome: "plan" or the planner error it logged.
    pub logged: String,
    /// The replay's outcome: "plan" or the planner error.
    pub replayed: String,
    /// Largest distance between a logged and a replayed waypoint (m); None unless both planned.
    pub max_diff_m: Option<f64>,
    /// Speeds (m/s) of the replayed plan's first 8 steps, from the start state on.
    pub prefix_speeds: Vec<f32>,
    /// Whether the replan started from the current plan's state (else from the measured one).
    pub from_plan: bool,
    /// Distance (m) from the start state to the newest target sample.
    pub target_distance_m: f32,
    /// The replayed plan's start and first 8 waypoints (scene ENU, m); empty when rejected.
    pub prefix: Vec<[f32; 3]>,
    /// How far the farthest of those 8 waypoints lies outside the space the lidar had seen (the
    /// views given to the planner, and the planner's `unseen_margin` disc about the start; m, 0
    /// inside); None when rejected or no views were known.
    pub outside_seen_m: Option<f32>,
}

#[derive(Clone, Debug, Default, Serialize)]
pub struct ReplaySummary {
    pub replans: usize,
    /// Replans whose outcome (plan / rejected) the replay reproduced.
    pub same_outcome: usize,
    /// Replans where both planned and every waypoint is within 1 cm of the logged one.
    pub same_plan: usize,
    pub logged_failures: usize,
    pub replayed_failures: usize,
    /// Replayed plans whose prefix leaves seen space by more than [`OUTSIDE_SEEN_M`].
    pub outside_seen: usize,
    pub plans: Vec<ReplayedPlan>,
}

/// A logged message the replay acts on, in arrival order.
enum Event {
    Track(Vec<u8>),
    Cloud(Vec<u8>),
    Position(Vec3, Vec3),
    Yaw(f32),
    Acceleration(Vec3),
    Replan { logged: std::result::Result<Vec<Vec3>, String> },
    /// The flight dropped its kept plan (`plan_dropped`).
    Dropped,
}

fn json(data: &[u8], topic: &str, at: f64) -> Result<serde_json::Value> {
    serde_json::from_slice(data).map_err(|e| RuntimeError::Log(format!("{topic} message at {at:.3} s: {e}")))
}

fn vec3(v: &serde_json::Value, keys: [&str; 3], topic: &str, at: f64) -> Result<Vec3> {
    let f = |k: &str| v[k].as_f64().map(|x| x as f32).ok_or_else(|| RuntimeError::Log(format!("{topic} message at {at:.3} s: field `{k}` missing or not a number")));
    Ok(Vec3::new(f(keys[0])?, f(keys[1])?, f(keys[2])?))
}

fn array3(v: &serde_json::Value, key: &str, topic: &str, at: f64) -> Result<Vec3> {
    let a = v[key].as_array().filter(|a| a.len() == 3).ok_or_else(|| RuntimeError::Log(format!("{topic} message at {at:.3} s: field `{key}` is not 3 numbers")))?;
    let c = |i: usize| a[i].as_f64().map(|x| x as f32).ok_or_else(|| RuntimeError::Log(format!("{topic} message at {at:.3} s: field `{key}[{i}]` is not a number")));
    Ok(Vec3::new(c(0)?, c(1)?, c(2)?))
}

/// The events of a flight log, each with its time (Unix s), in time order; a replan at the time
/// it was made (the `/plan` publish time, the `planner_error` stamp).
fn events(bytes: &[u8]) -> Result<Vec<(f64, Event)>> {
    let err = |e: mcap::McapError| RuntimeError::Log(e.to_string());
    if !bytes.starts_with(mcap::MAGIC) {
        return Err(RuntimeError::Log("not an MCAP file: no MCAP magic at byte 0".into()));
    }
    let complete = mcap::Summary::read(bytes).ok().flatten().is_some();
    let mut out = vec![];
    for m in mcap::MessageStream::new(bytes).map_err(err)? {
        let m = match m {
            Ok(m) => m,
            // A log cut off by a kill ends mid-record: replay what was flushed.
            Err(_) if !complete => break,
            Err(e) => return Err(err(e)),
        };
        let at = m.log_time as f64 * 1e-9;
        let topic = m.channel.topic.as_str();
        let data: &[u8] = &m.data;
        let ev = if topic == Topic::TargetTrack.name() {
            Event::Track(data.to_vec())
        } else if topic == Topic::Lidar.name() {
            Event::Cloud(data.to_vec())
        } else if topic == Topic::LocalPosition.name() {
            let v = json(data, topic, at)?;
            Event::Position(vec3(&v, ["x", "y", "z"], topic, at)?, vec3(&v, ["vx", "vy", "vz"], topic, at)?)
        } else if topic == Topic::Attitude.name() {
            let v = json(data, topic, at)?;
            Event::Yaw(v["yaw"].as_f64().ok_or_else(|| RuntimeError::Log(format!("{topic} message at {at:.3} s: field `yaw` missing")))? as f32)
        } else if topic == Topic::Setpoint.name() {
            Event::Acceleration(array3(&json(data, topic, at)?, "acceleration", topic, at)?)
        } else if topic == Topic::Plan.name() {
            let plan = decode_plan(data).ok_or_else(|| RuntimeError::Log(format!("{topic} message at {at:.3} s: not a foxglove.PosesInFrame")))?;
            let points = plan.positions.iter().map(|p| Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32)).collect();
            out.push((m.publish_time as f64 * 1e-9, Event::Replan { logged: Ok(points) }));
            continue;
        } else if topic == Topic::Events.name() {
            let v = json(data, topic, at)?;
            let stamp = v["stamp"].as_f64().unwrap_or(at);
            if v["event"] == "planner_error" {
                out.push((stamp, Event::Replan { logged: Err(v["error"].as_str().unwrap_or("").to_string()) }));
            } else if v["event"] == "plan_dropped" {
                out.push((stamp, Event::Dropped));
            }
            continue;
        } else {
            continue;
        };
        out.push((at, ev));
    }
    // Stable: messages logged at the same instant keep their order.
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    Ok(out)
}

/// A replayed prefix farther than this outside seen space is counted (m): beyond the 0.05 m the
/// prefix guard of `ours` allows, with slack.
pub const OUTSIDE_SEEN_M: f32 = 0.1;

/// How far the farthest of the first 8 waypoints after `pts[0]` lies outside the union of `views`
/// and the disc of radius `disc` about `pts[0]` (m, 0 inside; None without views).
fn outside_seen(pts: &[Vec3], views: &[SensorView], disc: f32) -> Option<f32> {
    let start = *pts.first()?;
    if views.is_empty() {
        return None;
    }
    let none = Points(&[]);
    let seen = SeenSpace::new(&none, views, start, disc, 0.0);
    Some(pts.iter().skip(1).take(8).map(|q| (-seen.depth(q).0).max(0.0)).fold(0.0, f32::max))
}

fn speeds(pts: &[Vec3], dt: f32) -> Vec<f32> {
    pts.windows(2).take(8).map(|w| (w[1] - w[0]).norm() / dt).collect()
}

/// Replay the replans of the flight log `bytes` with `cfg` (the flight's, or other settings to try)
/// and `planning`, built from it as `companion run` builds it.
pub fn replay(cfg: &CompanionConfig, mut planning: Planning, bytes: &[u8]) -> Result<ReplaySummary> {
    let dt = planning.setup.rollout.dt;
    let mut inputs = InputStore::new(cfg.inputs.clone(), planning.history_samples(), dt).keep_points_s(cfg.collision_prevention.memory_s);
    let frames = Frames::new(cfg.home_enu);
    let mut vehicle = VehicleState::default();
    let mut acceleration = Vec3::zeros();
    let mut yaw = 0.0f32;
    let mut plan: Option<TimedPlan> = None;
    let mut out = ReplaySummary::default();
    let mut first: Option<f64> = None;
    planning.planner.reset();
    for (now, ev) in events(bytes)? {
        match ev {
            Event::Track(b) => {
                inputs.ingest_track(&b, now);
            }
            Event::Cloud(b) => {
                inputs.ingest_cloud(&b, now);
            }
            Event::Position(p, v) => vehicle.on_local_position(p, v, now),
            Event::Yaw(y) => vehicle.on_attitude(y),
            Event::Acceleration(a) => acceleration = a,
            Event::Dropped => plan = None,
            Event::Replan { logged } => {
                let t = now - *first.get_or_insert(now);
                let history = inputs.history(planning.history_samples(), dt);
                let enu = vehicle.enu(&frames);
                let (Some(history), Some((position, velocity, vyaw))) = (history, enu) else {
                    return Err(RuntimeError::Log(format!("replan at {t:.2} s: no target track or vehicle position logged before it")));
                };
                if let Some(y) = vyaw {
                    yaw = y;
                }
                let points = inputs.planner_points(now, &position);
                let views = inputs.recent_views(now, Some(position.z));
                let planned = plan.as_ref().and_then(|pl| pl.sample(now)).map(|s| UavState { position: s.position, velocity: s.velocity, acceleration: s.acceleration });
                let measured = UavState { position, velocity, acceleration };
                let start = planning_loop::start_state(measured, planned, planning.replan_from_plan_within_m);
                let input = ReplanInput { history: &history, points: &points, views: &views, measured, yaw, planned, replan_index: out.replans };
                let replanned = planning_loop::replan(&mut planning, &input);
                let latency_s = replanned.latency_s;
                let target = history.last().copied().unwrap_or(start.position);
                let mut row = ReplayedPlan {
                    t,
                    logged: match &logged { Ok(_) => "plan".into(), Err(e) => e.clone() },
                    replayed: String::new(),
                    max_diff_m: None,
                    prefix_speeds: vec![],
                    prefix: vec![],
                    outside_seen_m: None,
                    from_plan: planned.is_some_and(|p| p.position == start.position),
                    target_distance_m: (target - start.position).xy().norm(),
                };
                match replanned.result {
                    Ok(pts) => {
                        row.replayed = "plan".into();
                        row.prefix_speeds = speeds(&pts, dt);
                        row.prefix = pts.iter().take(9).map(|p| [p.x, p.y, p.z]).collect();
                        row.outside_seen_m = outside_seen(&pts, &views, planning.planner.unseen_margin().unwrap_or(0.0));
                        out.outside_seen += usize::from(row.outside_seen_m.is_some_and(|m| m > OUTSIDE_SEEN_M));
                        if let Ok(l) = &logged {
                            row.max_diff_m = Some(l.iter().zip(&pts).map(|(a, b)| (a - b).norm() as f64).fold(0.0, f64::max) + if l.len() == pts.len() { 0.0 } else { f64::INFINITY });
                        }
                    }
                    Err(e) => {
                        row.replayed = e.to_string();
                        out.replayed_failures += 1;
                    }
                }
                // The vehicle flew the logged plan: the next replan starts from it, whatever was
                // replayed (a small difference, e.g. a message that reached the flight's planning loop
                // a moment before or after its clock read, then stays in one replan).
                out.logged_failures += usize::from(logged.is_err());
                out.same_outcome += usize::from(logged.is_ok() == (row.replayed == "plan"));
                if let Ok(points) = logged {
                    plan = Some(TimedPlan { seq: out.replans as u64, t0: now, dt: dt as f64, points, latency_s });
                }
                out.same_plan += usize::from(row.max_diff_m.is_some_and(|d| d < 0.01));
                out.replans += 1;
                out.plans.push(row);
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::codec::cloud::encode_cloud;
    use crate::codec::plan_msg::encode_plan;
    use crate::config::LogCfg;
    use crate::mcap_log::{self, LogSender};
    use fafp_types::protocol::ReplanSetup;
    use fafp_plan::planners::follow_prior::FollowPrior;
    use fafp_plan::predictor::ConstantVelocityPredictor;

    fn planning(cfg: &CompanionConfig) -> Planning {
        let setup = ReplanSetup::for_flight(4.0, 5.0, [1.0, 6.0], 2.5).unwrap();
        Planning::new(cfg, setup, Box::new(FollowPrior), Box::new(ConstantVelocityPredictor::default()))
    }

    /// A flight log as `companion run` writes one: a target flying +x at 2 m/s, a pole beside its
    /// path, the vehicle hovering at home, and a replan every 0.8 s made by [`planning_loop::replan`]
    /// on what had arrived (the last one rejected and logged as a planner error).
    fn flight_log(path: &std::path::Path, cfg: &CompanionConfig) {
        let (log, handle) = mcap_log::start(&LogCfg { path: path.to_string_lossy().into_owned(), ..Default::default() }).unwrap();
        let mut p = planning(cfg);
        let mut inputs = InputStore::new(cfg.inputs.clone(), p.history_samples(), 0.2).keep_points_s(cfg.collision_prevention.memory_s);
        let t0 = 1000.0;
        let mut replans = 0;
        for k in 0..60 {
            let now = t0 + k as f64 * 0.1;
            let track = format!(r#"{{"stamp": {now}, "frame": "enu", "position": [{}, 0.0, 2.5], "velocity": [2.0, 0.0, 0.0], "id": 0}}"#, 4.0 + 0.2 * k as f64).into_bytes();
            inputs.ingest_track(&track, now);
            log.log(Topic::TargetTrack, now, now, track);
            let cloud = encode_cloud(now, [0.0, 0.0, 2.5], [1.0, 0.0, 0.0, 0.0], &[[3.0, 1.0, 0.0], [3.0, 1.2, 0.0]]);
            inputs.ingest_cloud(&cloud, now);
            log.log(Topic::Lidar, now, now, cloud);
            log.log_json(Topic::LocalPosition, now, &serde_json::json!({"stamp": now, "x": 0.0, "y": 0.0, "z": -2.5, "vx": 0.0, "vy": 0.0, "vz": 0.0}));
            if k >= 20 && k % 8 == 4 {
                let history = inputs.history(p.history_samples(), 0.2).unwrap();
                let points = inputs.recent_points(now);
                let measured = UavState { position: Vec3::new(0.0, 0.0, 2.5), ..Default::default() };
                let views = inputs.recent_views(now, Some(2.5));
                let input = ReplanInput { history: &history, points: &points, views: &views, measured, yaw: 0.0, planned: None, replan_index: replans };
                replans += 1;
                let pts = planning_loop::replan(&mut p, &input).result.unwrap();
                if k == 52 {
                    log.log_json(Topic::Events, now, &serde_json::json!({"stamp": now, "event": "planner_error", "error": "invalid plan: as logged"}));
                } else {
                    log.log(Topic::Plan, now + 0.01, now, encode_plan(&TimedPlan { seq: 0, t0: now, dt: 0.2, points: pts, latency_s: 0.0 }));
                }
            }
        }
        drop(log);
        handle.finish().unwrap();
    }

    #[test]
    fn replay_plans_as_the_flight_did_and_other_settings_differently() {
        let dir = std::env::temp_dir().join(format!("fafp_replay_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("flight.mcap");
        // Replans start from the measured state, as the log's were made.
        let mut cfg = CompanionConfig::default();
        cfg.planning.replan_from_plan_within_m = 0.0;
        flight_log(&path, &cfg);
        let bytes = std::fs::read(&path).unwrap();
        let s = replay(&cfg, planning(&cfg), &bytes).unwrap();
        assert_eq!(s.replans, 5);
        assert_eq!(s.logged_failures, 1);
        assert_eq!(s.same_plan, 4, "{:?}", s.plans);
        assert_eq!(s.same_outcome, 4, "the replay plans where the flight was rejected");
        assert!(s.plans.iter().all(|p| p.prefix_speeds.len() == 8 && (p.target_distance_m - (4.0 + 0.2 * (p.t / 0.1 + 20.0)) as f32).abs() < 0.05), "{:?}", s.plans);
        // Another planner: other plans at the same moments.
        let setup = ReplanSetup::for_flight(4.0, 5.0, [1.0, 6.0], 2.5).unwrap();
        let chase = Planning::new(&cfg, setup, Box::new(fafp_plan::planners::direct_chase::DirectChase::default()), Box::new(ConstantVelocityPredictor::default()));
        let o = replay(&cfg, chase, &bytes).unwrap();
        assert_eq!(o.replans, 5);
        assert_eq!(o.same_plan, 0, "{:?}", o.plans);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_malformed_message_is_named_with_its_field_and_time() {
        let dir = std::env::temp_dir().join(format!("fafp_replay_bad_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("flight.mcap");
        let (log, handle): (LogSender, _) = mcap_log::start(&LogCfg { path: path.to_string_lossy().into_owned(), ..Default::default() }).unwrap();
        log.log_json(Topic::LocalPosition, 1000.5, &serde_json::json!({"stamp": 1000.5, "x": 0.0, "y": "north", "z": -2.5, "vx": 0.0, "vy": 0.0, "vz": 0.0}));
        drop(log);
        handle.finish().unwrap();
        let cfg = CompanionConfig::default();
        let e = replay(&cfg, planning(&cfg), &std::fs::read(&path).unwrap()).unwrap_err().to_string();
        assert!(e.contains("/vehicle/local_position_ned") && e.contains("`y`") && e.contains("1000.500"), "{e}");
        let e = replay(&cfg, planning(&cfg), b"not an mcap file").unwrap_err().to_string();
        assert!(e.contains("byte 0"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
