//! `companion run` configuration: one strict TOML file (`mission_configs/companion.toml`), unknown keys
//! rejected, explicit defaults, validation that names the field. CLI flags override single fields
//! (see [`Overrides`]). Every field is documented here and in the shipped file.
use crate::error::{field_err, Result, RuntimeError};
use fafp_plan::flight_shaping::FlightShaping;
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CompanionConfig {
    /// Planner name (`future-mpc`, `direct-chase`, …; any name the app registry knows).
    #[serde(default = "d_planner")]
    pub planner: String,
    /// Target predictor every replan conditions on: `learned` (the Mamba predictor, weights checked
    /// at start) or `constant-velocity`.
    #[serde(default = "d_predictor")]
    pub predictor: String,
    /// Vehicle home (PX4 local-NED origin) in the scene ENU frame, metres.
    #[serde(default)]
    pub home_enu: [f32; 3],
    #[serde(default)]
    pub mavlink: MavlinkCfg,
    #[serde(default)]
    pub zenoh: ZenohCfg,
    #[serde(default)]
    pub offboard: OffboardCfg,
    #[serde(default)]
    pub flight: FlightCfg,
    #[serde(default)]
    pub planning: PlanningCfg,
    #[serde(default)]
    pub inputs: InputsCfg,
    #[serde(default)]
    pub setpoint: SetpointCfg,
    #[serde(default)]
    pub collision_prevention: CollisionPreventionCfg,
    #[serde(default)]
    pub monitor: MonitorCfg,
    #[serde(default)]
    pub log: LogCfg,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MavlinkCfg {
    /// `udpin:HOST:PORT` (bind and reply to the last sender, like MAVSDK's offboard port) or `udpout:HOST:PORT`.
    #[serde(default = "d_mav_url")]
    pub url: String,
    /// Our MAVLink system id (the vehicle's, as onboard components use).
    #[serde(default = "d_sysid")]
    pub system_id: u8,
    /// Our component id (191 = MAV_COMP_ID_ONBOARD_COMPUTER).
    #[serde(default = "d_compid")]
    pub component_id: u8,
    /// Companion HEARTBEAT rate (Hz).
    #[serde(default = "d_hb_hz")]
    pub heartbeat_hz: f64,
    /// Autopilot lost when no heartbeat for this long (s).
    #[serde(default = "d_hb_timeout")]
    pub heartbeat_timeout_s: f64,
    /// MAVLink 2 message signing: path of a file holding the 32-byte secret key as 64 hex characters
    /// (surrounding whitespace ignored). Empty = signing off. When set, every outgoing frame is signed
    /// and incoming unsigned or badly signed frames are dropped (counted). The key is never logged.
    #[serde(default)]
    pub signing_key_file: String,
    /// Signature link id of our outgoing frames (0–255; one per link of this system).
    #[serde(default)]
    pub signing_link_id: u8,
}

impl MavlinkCfg {
    /// The signing key from `signing_key_file` (`None` when signing is off). Errors name the field and
    /// never contain the key or any of the file's content.
    pub fn load_signing_key(&self) -> Result<Option<[u8; 32]>> {
        if self.signing_key_file.is_empty() {
            return Ok(None);
        }
        let f = "mavlink.signing_key_file";
        let bytes = std::fs::read(&self.signing_key_file).map_err(|e| field_err(f, format!("{}: {e}", self.signing_key_file)))?;
        parse_signing_key(&bytes).map(Some).map_err(|why| field_err(f, format!("{}: {why}", self.signing_key_file)))
    }
}

/// A MAVLink 2 signing key file's content: exactly 64 hex characters (32 bytes), whitespace around
/// them ignored. The error says what is wrong without echoing the content.
pub fn parse_signing_key(content: &[u8]) -> std::result::Result<[u8; 32], String> {
    let want = "must hold the 32-byte secret key as exactly 64 hex characters";
    let text = std::str::from_utf8(content).map_err(|_| format!("{want} (the file is not text; a raw binary key is not accepted)"))?;
    let hex = text.trim_matches(|c: char| c.is_ascii_whitespace());
    if hex.len() != 64 || !hex.bytes().all(|b| b.is_ascii_hexdigit()) {
        let n = hex.chars().count();
        let non_hex = hex.chars().filter(|c| !c.is_ascii_hexdigit()).count();
        return Err(format!("{want} (found {n} characters, {non_hex} of them not hex)"));
    }
    let mut key = [0u8; 32];
    for (k, pair) in key.iter_mut().zip(hex.as_bytes().chunks_exact(2)) {
        let digit = |b: u8| (b as char).to_digit(16).expect("checked hex") as u8;
        *k = digit(pair[0]) << 4 | digit(pair[1]);
    }
    Ok(key)
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ZenohCfg {
    /// `peer` or `client`.
    #[serde(default = "d_zmode")]
    pub mode: String,
    /// Endpoints to connect to, e.g. `tcp/127.0.0.1:7447`.
    #[serde(default)]
    pub connect: Vec<String>,
    /// Endpoints to listen on, e.g. `tcp/127.0.0.1:7447`.
    #[serde(default)]
    pub listen: Vec<String>,
    /// Multicast scouting (off by default: explicit endpoints only, nothing leaves loopback in tests).
    #[serde(default)]
    pub multicast_scouting: bool,
    /// Key prefix, e.g. `fafp/uav0` (keys `<prefix>/target/track`, …).
    #[serde(default = "d_prefix")]
    pub prefix: String,
    /// A Zenoh JSON5 config file loaded first (any Zenoh setting); the fields of this section
    /// override its mode, endpoints, scouting, TLS files and access control. Empty = none.
    #[serde(default)]
    pub config_file: String,
    /// Read-only remote monitoring: Zenoh access control in the companion's own session.
    #[serde(default)]
    pub access_control: AccessControlCfg,
    /// Certificates for `tls/` endpoints (docs/RELIABILITY.md).
    #[serde(default)]
    pub tls: TlsCfg,
    /// Reconnect to `connect` endpoints after a lost session: first retry after this long (ms)…
    #[serde(default = "d_reconnect_init")]
    pub reconnect_init_ms: u64,
    /// … then doubling up to this (ms). Zenoh's own default (1 s → 4 s) can leave the inputs away for
    /// up to ~4 s after a router/publisher restart; 250 → 500 ms bounds it at ~0.5 s + handshake.
    #[serde(default = "d_reconnect_max")]
    pub reconnect_max_ms: u64,
}

/// `[zenoh.access_control]`: when enabled, sessions on a *trusted* link (interface AND protocol
/// listed) keep full access; every other session may only subscribe to `<prefix>/status`,
/// `<prefix>/plan`, `<prefix>/setpoint` and receive those: its puts (inputs, anything), deletes,
/// queries and other keys are dropped by Zenoh on arrival. See docs/RELIABILITY.md.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AccessControlCfg {
    #[serde(default)]
    pub enabled: bool,
    /// Trusted links are on one of these network interfaces (the companion's side of the link;
    /// empty = any interface).
    #[serde(default = "d_trusted_ifaces")]
    pub trusted_interfaces: Vec<String>,
    /// … and use one of these link protocols (`tcp`, `udp`, `tls`, `quic`, `unixsock-stream`, …;
    /// empty = any protocol).
    #[serde(default = "d_trusted_protocols")]
    pub trusted_protocols: Vec<String>,
}

/// `[zenoh.tls]`: PEM files for `tls/` endpoints. Empty = not set.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TlsCfg {
    /// Server certificate chain presented on `tls/` listen endpoints.
    #[serde(default)]
    pub listen_certificate: String,
    /// Its private key (keep it out of the repository).
    #[serde(default)]
    pub listen_private_key: String,
    /// CA that verifies the other side: a router's certificate on `tls/` connect endpoints, client
    /// certificates with `enable_mtls`.
    #[serde(default)]
    pub root_ca_certificate: String,
    /// Require client certificates signed by `root_ca_certificate` on `tls/` listen endpoints.
    #[serde(default)]
    pub enable_mtls: bool,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OffboardCfg {
    /// Send MAV_CMD_COMPONENT_ARM_DISARM before requesting OFFBOARD. Off by default: on a vehicle
    /// the companion streams hold setpoints and waits for the pilot to arm (`companion run --arm`
    /// turns it on; the demo and the harness do).
    #[serde(default)]
    pub arm: bool,
    /// Request OFFBOARD ourselves (false: wait for the pilot to switch, then follow).
    #[serde(default = "d_true")]
    pub request_offboard: bool,
    /// Hold setpoints streamed before the first mode request (s; PX4 docs ask for ≥ 1 s).
    #[serde(default = "d_prestream")]
    pub prestream_s: f64,
    /// Re-send a command (arm / mode) when the heartbeat does not confirm it within this time (s).
    #[serde(default = "d_retry")]
    pub retry_s: f64,
    /// Give up after this many tries of one command (phase `failed`, streaming continues).
    #[serde(default = "d_tries")]
    pub max_tries: u32,
    /// Climb to the mission altitude after OFFBOARD is confirmed, before following.
    #[serde(default = "d_true")]
    pub takeoff: bool,
    /// Takeoff done when |z − altitude| below this (m).
    #[serde(default = "d_alt_tol")]
    pub altitude_tolerance: f32,
    /// When the pilot/failsafe leaves OFFBOARD: false = do not fight it (report, keep streaming hold);
    /// true = request OFFBOARD again.
    #[serde(default)]
    pub reclaim_offboard: bool,
    /// MAVLink link lost when nothing at all arrived from the autopilot for this long (s) while we
    /// were flying it (PX4 streams LOCAL_POSITION_NED at ~30 Hz; the default = PX4's COM_OF_LOSS_T,
    /// after which PX4 has left OFFBOARD for its failsafe). Phase `link_lost`: hold, keep all state.
    #[serde(default = "d_link_loss")]
    pub link_loss_s: f64,
    /// When the link comes back after a loss and the vehicle is armed but no longer in OFFBOARD (the
    /// offboard-loss failsafe took it while we could not hear it): true = re-run the handshake
    /// (stream hold `prestream_s`, DO_SET_MODE OFFBOARD, confirmed by heartbeat) and follow again;
    /// false = treat it like a pilot switch (`external`). Never arms or takes off again.
    #[serde(default = "d_true")]
    pub resume_after_link_loss: bool,
    /// On stop: hold this long (s) before landing / exiting.
    #[serde(default = "d_stop_hold")]
    pub stop_hold_s: f64,
    /// On stop: send MAV_CMD_NAV_LAND after the hold.
    #[serde(default)]
    pub land_on_stop: bool,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanningCfg {
    /// Replan period (s); the paper's K_exec·Δt = 0.8 s. 0 = mission k_exec·dt.
    #[serde(default)]
    pub period_s: f64,
    /// Replan at once (not before this long after the last replan, s) when inputs become fresh and
    /// there is no valid plan.
    #[serde(default = "d_min_period")]
    pub min_period_s: f64,
    /// Added to the planner's obstacle clearance (m): the tracking-error budget for a vehicle that
    /// does not fly its plan exactly, as the benchmark's execution does (mission_configs/companion.toml).
    #[serde(default = "d_clearance_margin")]
    pub clearance_margin_m: f32,
    /// Bound the safety repair's steps by the plan check's (1.5 × max speed × Δt): the repair never
    /// makes the executable prefix jump, so the plan is not rejected for it
    /// (`fafp_plan::flow::rsepss::RsepssConfig::max_step`).
    #[serde(default)]
    pub repair_max_step: bool,
    /// Replan from where the current plan says the vehicle should be (position, velocity,
    /// acceleration at "now") instead of the measured state, while the two are closer than this
    /// (m): consecutive plans then join without a setpoint jump. 0 = always from the measured state.
    #[serde(default = "d_replan_from_plan")]
    pub replan_from_plan_within_m: f32,
    /// Clearance-preserving smoothing of each plan before it is streamed (gradient steps on its
    /// squared accelerations, first segment continuing the measured velocity; no move below the
    /// RSEPSS d_safe + `clearance_margin_m`): `fafp_plan::smoothing`. 0 = stream the plan as sampled.
    #[serde(default = "d_smooth_iterations")]
    pub smooth_iterations: usize,
    /// Farthest a smoothed waypoint may end from the sampled one (m).
    #[serde(default = "d_smooth_max_shift")]
    pub smooth_max_shift_m: f32,
    /// Each new plan eases in from the start velocity: its first this-many waypoints (dt 0.2 s each)
    /// become a cubic Hermite curve from the start state to the plan, so the streamed velocity does not
    /// step at the replan; refused where a replaced waypoint would lose clearance below the smoothing's
    /// floor (`fafp_plan::smoothing::ease_in`). 0 = stream the plan's own start.
    #[serde(default = "d_ease_in_steps")]
    pub ease_in_steps: usize,
    /// When the target is farther than the mission's track tolerance (8 m) and an obstacle hides
    /// it, plan toward the newest sample of its trail (the last 10 s) that is in sight, so the
    /// vehicle follows the target's way round a wall instead of sliding along it
    /// (`fafp_plan::trail_guide`; `companion bench --trail-guide` measures it).
    #[serde(default = "d_trail_guide")]
    pub trail_guide: bool,
    /// While the target is farther than the mission's track tolerance (8 m), fly each plan along its
    /// own path faster, up to the vehicle's max speed (accelerating at 2 m/s², braking for the path's end),
    /// never slower than planned (`fafp_plan::catch_up`).
    #[serde(default = "d_catch_up")]
    pub catch_up: bool,
    /// While catching up, a waypoint is flown at most (its clearance − d_safe − `clearance_margin_m`)
    /// / this (s) faster than planned.
    #[serde(default = "d_catch_up_lag")]
    pub catch_up_lag_s: f32,
    /// Easing, smoothing and catching up keep to seen space as a planner with `unseen_margin`
    /// (`ours`) does (`fafp_plan::smoothing::Shaping::unseen_margin`); false = obstacles only.
    #[serde(default = "d_true")]
    pub shaping_in_seen_space: bool,
    /// Extra clearance per m/s a waypoint is planned faster than `clearance_above_speed_mps` (s), at
    /// most `clearance_speed_max_m`, in the repair and the smoothing's floor
    /// (`fafp_types::speed_clearance`). 0 = off.
    #[serde(default = "d_clearance_per_speed")]
    pub clearance_per_speed_s: f32,
    #[serde(default = "d_clearance_above_speed")]
    pub clearance_above_speed_mps: f32,
    #[serde(default = "d_clearance_speed_max")]
    pub clearance_speed_max_m: f32,
    /// Extra clearance of a waypoint planned still (m), fading linearly to none at
    /// `clearance_slow_below_mps`, in the repair and the smoothing's floor: PX4's hover wanders with
    /// EKF2's velocity error (`fafp_types::speed_clearance`). 0 = off.
    #[serde(default = "d_clearance_slow")]
    pub clearance_slow_m: f32,
    #[serde(default = "d_clearance_slow_below")]
    pub clearance_slow_below_mps: f32,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputsCfg {
    /// Target observation older than this → hold (s).
    #[serde(default = "d_target_stale")]
    pub target_stale_s: f64,
    /// Lidar cloud older than this → hold (s).
    #[serde(default = "d_lidar_stale")]
    pub lidar_stale_s: f64,
    /// World-frame obstacle points from this long ago feed the planner's crop (s); collision
    /// prevention remembers its own `memory_s`.
    #[serde(default = "d_point_buffer")]
    pub point_buffer_s: f64,
    /// Clouds with more points are rejected (`too_large`) before decoding their data.
    #[serde(default = "d_max_points")]
    pub max_cloud_points: usize,
    /// Stamps further than this in the future are rejected (s).
    #[serde(default = "d_max_future")]
    pub max_future_s: f64,
    /// Reject empty clouds (counted either way). Default false: a lidar that sees nothing in open
    /// space is a valid observation and keeps the lidar input fresh.
    #[serde(default)]
    pub reject_empty_clouds: bool,
    /// The lidar's horizontal field of view (deg), centred on the heading of each cloud's pose: the
    /// planner is given each recent cloud's view and a method with `unseen_margin` (`ours`) keeps
    /// its executable prefix inside them. 0 = unknown (no views: unseen space counts free).
    #[serde(default = "d_lidar_hfov")]
    pub lidar_hfov_deg: f32,
    /// The lidar's range (m): how far each view reaches.
    #[serde(default = "d_lidar_range")]
    pub lidar_range_m: f32,
    /// The lidar's vertical field of view (deg, centred on the horizon): a view taken at another
    /// height than the vehicle's covers its height only from |Δz| / tan(half of it) out
    /// (`InputStore::recent_views`). 0 = unknown: every view counts from its origin.
    #[serde(default = "d_lidar_vfov")]
    pub lidar_vfov_deg: f32,
    /// Points seen within `obstacle_memory_radius_m` (horizontally) of where the vehicle is now are
    /// also given to the planner for this long after they were last seen (s), beyond
    /// `point_buffer_s`: a forward lidar no longer sees the trunk beside a vehicle that turned away.
    /// 0 = off (the planner gets `point_buffer_s` only).
    #[serde(default = "d_memory_s")]
    pub obstacle_memory_s: f64,
    /// How near the vehicle a remembered point must be to be kept (m).
    #[serde(default = "d_memory_radius")]
    pub obstacle_memory_radius_m: f32,
    /// The memory keeps one point per cube of this edge (m).
    #[serde(default = "d_memory_voxel")]
    pub obstacle_memory_voxel_m: f32,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SetpointCfg {
    /// SET_POSITION_TARGET_LOCAL_NED rate (Hz).
    #[serde(default = "d_sp_hz")]
    pub rate_hz: f64,
    /// Speed clamp (m/s); 0 = mission `uav.max_speed`.
    #[serde(default)]
    pub max_speed: f32,
    /// Acceleration clamp (m/s²); 0 = mission `uav.max_accel`.
    #[serde(default)]
    pub max_accel: f32,
    /// Geofence box in the scene ENU frame (m); z defaults to the mission altitude band when equal.
    #[serde(default = "d_fence_min")]
    pub geofence_min: [f32; 3],
    #[serde(default = "d_fence_max")]
    pub geofence_max: [f32; 3],
    /// SCHED_FIFO priority of the streamer thread (1–99; 0 = normal scheduling). Best effort: without
    /// the permission (CAP_SYS_NICE / rtprio limit) it runs at normal priority and says so once.
    #[serde(default = "d_rt_prio")]
    pub realtime_priority: u8,
    /// Where the vehicle (and its forward sensor) points while following a plan: `travel` = toward
    /// the plan's position `yaw_lookahead_s` ahead (the 90° lidar then sees what the vehicle flies
    /// into), `target` = toward the target. Holds and take-off face the target (a hold while
    /// following, the nearest obstacle instead with `look_at_obstacle_within_m`).
    #[serde(default = "d_yaw_mode")]
    pub yaw_mode: YawMode,
    /// Look-ahead of `travel` (s); closer than 0.5 m of travel → face the target.
    #[serde(default = "d_yaw_lookahead")]
    pub yaw_lookahead_s: f64,
    /// While following without facing travel (the plan still or slow, or a hold), face the nearest
    /// obstacle point (recent or remembered) within this horizontal distance of the vehicle instead
    /// of the target, until it is `LOOK_KEEP_EXTRA_M` farther: the forward lidar then keeps seeing
    /// the trunk a hovering vehicle wanders toward (EKF2's velocity error) and collision prevention
    /// reads where it is now, not where a drifted estimate left it. 0 = off.
    #[serde(default)]
    pub look_at_obstacle_within_m: f32,
    /// Linear drag per unit mass of the vehicle (1/s), fed forward as k·v in the sent acceleration
    /// (see `Setpoint::with_drag_feedforward`); 0 = off.
    #[serde(default = "d_drag_ff")]
    pub drag_feedforward_per_s: f32,
    /// How fast the plan's acceleration feed-forward may change (m/s³;
    /// `setpoint::JerkLimiter`, PX4's MPC_JERK_MAX is 8); 0 = unlimited.
    #[serde(default = "d_max_jerk")]
    pub max_jerk: f32,
    /// Send the plan's mean acceleration over this window centred on the setpoint's time (s,
    /// `TimedPlan::mean_acceleration`) instead of its own step-to-step second difference; 0 = its own.
    #[serde(default = "d_accel_window")]
    pub accel_window_s: f64,
    /// Stream the plan this far ahead of now (s, 0–0.5): a vehicle that lags its setpoints by about
    /// this much (PX4's response and pipeline, `sitl_harness calibrate` → lag) then flies the plan on
    /// time instead of behind it. 0 = the plan at now.
    #[serde(default = "d_lead")]
    pub lead_s: f64,
    /// Integral gain (1/s) of the correction of the autopilot's steady offset from its setpoints
    /// ([`crate::offset_correction`]): the sent position is shifted by the integral of (plan − reported
    /// position). 0 = off.
    #[serde(default = "d_offset_gain")]
    pub offset_correction_per_s: f32,
    /// Proportional gain (dimensionless) of that correction: the sent position is also shifted by
    /// this times (plan − reported position), which stiffens PX4's position loop to
    /// MPC_XY_P·(1 + this). 0 = off.
    #[serde(default = "d_offset_gain")]
    pub offset_correction_p: f32,
    /// Bound of that shift (m).
    #[serde(default = "d_offset_max")]
    pub offset_correction_max_m: f32,
}

/// Collision prevention on the measured state at the setpoint rate ([`crate::collision_prevention`]):
/// approach speed toward each obstacle point near the vehicle limited to what still stops short of it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CollisionPreventionCfg {
    #[serde(default = "d_true")]
    pub enabled: bool,
    /// Distance (m) from the vehicle's surface (mission `uav.radius`) at which approach speed reaches 0.
    #[serde(default = "d_cp_min_clearance")]
    pub min_clearance_m: f32,
    /// Obstacle points farther than this from the vehicle are ignored (m); with `pass_by`, those
    /// farther than this and than the paths it checks reach.
    #[serde(default = "d_cp_range")]
    pub range_m: f32,
    /// Deceleration (m/s²) and response delay (s) the approach-speed limit assumes.
    #[serde(default = "d_cp_brake_accel")]
    pub brake_accel: f32,
    #[serde(default = "d_cp_delay")]
    pub delay_s: f32,
    /// The autopilot's position-loop gain (1/s; PX4 MPC_XY_P).
    #[serde(default = "d_cp_position_gain")]
    pub position_gain: f32,
    /// Braking acceleration per m/s of measured approach speed above the limit (1/s).
    #[serde(default = "d_cp_brake_gain")]
    pub brake_gain: f32,
    /// The position setpoint moves back by at most this much along one obstacle's normal (m).
    #[serde(default = "d_cp_max_shift")]
    pub max_shift_m: f32,
    /// Lidar points are remembered this long for collision prevention (s; ≥ inputs.point_buffer_s
    /// is what makes sense: the trees beside and behind a vehicle the forward lidar no longer sees).
    #[serde(default = "d_cp_memory")]
    pub memory_s: f64,
    /// The lidar's horizontal field of view (deg): where the commanded velocity points into space no
    /// scan of the last `memory_s` looked at, approach toward that space is limited too
    /// (collision_prevention, "Unseen space is not free"). 0 (or ≥ 360) = off, the default: on the
    /// emulator it lost ID following and added a contact (docs/BENCHMARKS.md).
    #[serde(default = "d_cp_sensor_hfov")]
    pub sensor_hfov_deg: f32,
    /// How far along the commanded direction the space must have been seen (m; the lidar's range).
    #[serde(default = "d_cp_sensor_range")]
    pub sensor_range_m: f32,
    /// Inside the stop distance the vehicle is pushed back out to it at position_gain × the depth,
    /// at most this fast (m/s); 0 = no push (the approach stops, nothing more).
    #[serde(default = "d_cp_push_speed")]
    pub push_away_speed: f32,
    /// Collision prevention also reads the planner's obstacle memory (`inputs.obstacle_memory_s`):
    /// points seen before `memory_s` that lie within its range still count. Off by default: through
    /// real PX4 it held the vehicle near trees more often and touched more (docs/results/cp_memory_push).
    #[serde(default)]
    pub use_obstacle_memory: bool,
    /// Tracking-error budget for the position estimate's drift: a point seen `age` s ago counts
    /// `drift_budget_per_s`·age nearer (at most `drift_budget_max_m`), since each cloud was placed
    /// with the estimate of its own time. 0 = none, the default (docs/results/cp_drift_budget).
    #[serde(default = "d_cp_drift_per_s")]
    pub drift_budget_per_s: f32,
    #[serde(default = "d_cp_drift_max")]
    pub drift_budget_max_m: f32,
    /// Passing by: an obstacle outside the stop distance limits nothing while the straight paths
    /// ahead of the commanded and the measured velocity keep more than the stop distance +
    /// pass_by_margin_m from all its points (a gap's edges, a tree beside the path), and points count
    /// out to where those paths reach (at least `range_m`). false = every obstacle within `range_m`
    /// limits the approach toward it.
    #[serde(default = "d_true")]
    pub pass_by: bool,
    #[serde(default = "d_cp_pass_by_margin")]
    pub pass_by_margin_m: f32,
    /// Which path passing by checks (collision_prevention, "Passing by").
    #[serde(default)]
    pub pass_by_path: PassByPath,
    /// PX4's velocity-loop gain (m/s² per m/s; MPC_XY_VEL_P_ACC) for the tracked path.
    #[serde(default = "d_cp_velocity_gain")]
    pub velocity_gain: f32,
    /// Where an obstacle stops binding, what collision prevention took off the position setpoint
    /// comes back at most this fast (m/s) and what it took off the velocity setpoint at most this
    /// fast (m/s²) instead of in one step (`cp_release`). 0 = at once.
    #[serde(default = "d_cp_release_speed")]
    pub release_speed_mps: f32,
    #[serde(default = "d_cp_release_accel")]
    pub release_accel_mps2: f32,
}

/// The path ahead that passing by checks for obstacles near it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PassByPath {
    /// The straight lines ahead of the commanded and the measured velocity.
    #[default]
    Straight,
    /// The path PX4's position and velocity loops fly from the measured state onto the plan; an
    /// obstacle limits when that path closes in on it.
    Tracked,
}

impl CollisionPreventionCfg {
    pub fn drift_budget(&self) -> crate::inputs::DriftBudget {
        crate::inputs::DriftBudget { per_s: self.drift_budget_per_s, max: self.drift_budget_max_m }
    }

    /// The filter's settings for a vehicle of `radius` (m).
    pub fn params(&self, radius: f32) -> crate::collision_prevention::CpParams {
        crate::collision_prevention::CpParams {
            min_clearance: self.min_clearance_m,
            radius,
            range: self.range_m,
            brake_accel: self.brake_accel,
            delay_s: self.delay_s,
            position_gain: self.position_gain,
            brake_gain: self.brake_gain,
            max_shift: self.max_shift_m,
            sensor_half_fov: (0.5 * self.sensor_hfov_deg).to_radians(),
            sensor_range: self.sensor_range_m,
            push_speed: self.push_away_speed,
            pass_by_margin: self.pass_by.then_some(self.pass_by_margin_m),
            pass_by_tracked: self.pass_by_path == PassByPath::Tracked,
            velocity_gain: self.velocity_gain,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum YawMode {
    Travel,
    Target,
}

/// The vehicle's limits and following altitude when `companion run` flies without a benchmark
/// mission or scene (a real vehicle). With `--mission` / `--scene` the mission's values apply.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlightCfg {
    /// Speed and acceleration the planner may use (m/s, m/s²).
    #[serde(default = "d_flight_max_speed")]
    pub max_speed: f32,
    #[serde(default = "d_flight_max_accel")]
    pub max_accel: f32,
    /// Altitude band the plans stay in (m above home, ENU z).
    #[serde(default = "d_flight_altitude_band")]
    pub altitude_band: [f32; 2],
    /// Take-off and following altitude (m above home).
    #[serde(default = "d_flight_altitude")]
    pub altitude: f32,
}

impl Default for FlightCfg {
    fn default() -> Self {
        toml::from_str("").expect("all fields have defaults")
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MonitorCfg {
    /// `<prefix>/status` and `<prefix>/setpoint` publish rate (Hz, 1–5).
    #[serde(default = "d_status_hz")]
    pub status_hz: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LogCfg {
    /// MCAP flight-log path; empty = no log.
    #[serde(default)]
    pub path: String,
    /// Flush (close the chunk) at least this often (s).
    #[serde(default = "d_flush")]
    pub flush_s: f64,
    /// Target chunk size (bytes).
    #[serde(default = "d_chunk")]
    pub chunk_bytes: u64,
    /// fdatasync the file after every chunk flush, so a power loss (not only a killed process)
    /// also loses at most `flush_s` (docs/RELIABILITY.md).
    #[serde(default = "d_true")]
    pub fsync: bool,
}

fn d_planner() -> String { "ours".into() }
fn d_predictor() -> String { "learned".into() }
fn d_mav_url() -> String { "udpin:0.0.0.0:14540".into() }
fn d_sysid() -> u8 { 1 }
fn d_compid() -> u8 { 191 }
fn d_hb_hz() -> f64 { 1.0 }
fn d_hb_timeout() -> f64 { 3.0 }
fn d_zmode() -> String { "peer".into() }
fn d_prefix() -> String { "fafp/uav0".into() }
fn d_trusted_ifaces() -> Vec<String> { vec!["lo".into()] }
fn d_trusted_protocols() -> Vec<String> { vec!["tcp".into()] }
fn d_true() -> bool { true }
fn d_prestream() -> f64 { 1.0 }
fn d_retry() -> f64 { 1.5 }
fn d_tries() -> u32 { 5 }
fn d_alt_tol() -> f32 { 0.3 }
fn d_stop_hold() -> f64 { 1.0 }
fn d_link_loss() -> f64 { 1.0 }
fn d_reconnect_init() -> u64 { 250 }
fn d_reconnect_max() -> u64 { 500 }
fn d_min_period() -> f64 { 0.2 }
// The plan shaping's defaults are FlightShaping's (one definition for flight and for method files).
fn d_clearance_margin() -> f32 { FlightShaping::default().clearance_margin_m }
fn d_replan_from_plan() -> f32 { FlightShaping::default().replan_from_plan_within_m }
fn d_smooth_iterations() -> usize { FlightShaping::default().smooth_iterations }
fn d_yaw_mode() -> YawMode { YawMode::Travel }
fn d_lead() -> f64 { 0.1 }
fn d_max_jerk() -> f32 { 0.0 }
fn d_accel_window() -> f64 { 0.0 }
fn d_offset_gain() -> f32 { 0.0 }
fn d_offset_max() -> f32 { 0.8 }
fn d_drag_ff() -> f32 { 1.0 }
fn d_yaw_lookahead() -> f64 { 1.0 }
fn d_smooth_max_shift() -> f32 { FlightShaping::default().smooth_max_shift_m }
fn d_ease_in_steps() -> usize { FlightShaping::default().ease_in_steps }
fn d_flight_max_speed() -> f32 { 4.0 }
fn d_flight_max_accel() -> f32 { 5.0 }
fn d_flight_altitude_band() -> [f32; 2] { [1.0, 6.0] }
fn d_flight_altitude() -> f32 { 2.5 }
fn d_trail_guide() -> bool { FlightShaping::default().trail_guide }
fn d_catch_up() -> bool { FlightShaping::default().catch_up }
fn d_catch_up_lag() -> f32 { FlightShaping::default().catch_up_lag_s }
fn d_clearance_per_speed() -> f32 { FlightShaping::default().clearance_per_speed_s }
fn d_clearance_above_speed() -> f32 { FlightShaping::default().clearance_above_speed_mps }
fn d_clearance_speed_max() -> f32 { FlightShaping::default().clearance_speed_max_m }
fn d_clearance_slow() -> f32 { FlightShaping::default().clearance_slow_m }
fn d_clearance_slow_below() -> f32 { FlightShaping::default().clearance_slow_below_mps }
fn d_cp_min_clearance() -> f32 { 0.25 }
fn d_cp_range() -> f32 { 3.0 }
fn d_cp_brake_accel() -> f32 { 3.0 }
fn d_cp_delay() -> f32 { 0.3 }
fn d_cp_position_gain() -> f32 { 0.95 }
fn d_cp_brake_gain() -> f32 { 3.0 }
fn d_cp_max_shift() -> f32 { 1.0 }
fn d_cp_memory() -> f64 { 8.0 }
fn d_cp_sensor_hfov() -> f32 { 0.0 }
fn d_cp_sensor_range() -> f32 { 8.0 }
fn d_cp_push_speed() -> f32 { 0.3 }
fn d_cp_drift_per_s() -> f32 { 0.0 }
fn d_cp_drift_max() -> f32 { 0.0 }
fn d_cp_pass_by_margin() -> f32 { 0.25 }
fn d_cp_velocity_gain() -> f32 { 1.8 }
fn d_cp_release_speed() -> f32 { 0.0 }
fn d_cp_release_accel() -> f32 { 0.0 }
fn d_target_stale() -> f64 { 1.0 }
fn d_lidar_stale() -> f64 { 0.5 }
fn d_point_buffer() -> f64 { 3.0 }
fn d_lidar_hfov() -> f32 { 90.0 }
fn d_lidar_range() -> f32 { 8.0 }
fn d_lidar_vfov() -> f32 { 30.0 }
fn d_memory_s() -> f64 { 30.0 }
fn d_memory_radius() -> f32 { 3.0 }
fn d_memory_voxel() -> f32 { 0.1 }
fn d_max_points() -> usize { 200_000 }
fn d_max_future() -> f64 { 0.5 }
fn d_sp_hz() -> f64 { 20.0 }
fn d_fence_min() -> [f32; 3] { [-1.0e4, -1.0e4, 0.0] }
fn d_fence_max() -> [f32; 3] { [1.0e4, 1.0e4, 0.0] }
fn d_rt_prio() -> u8 { 20 }
fn d_status_hz() -> f64 { 2.0 }
fn d_flush() -> f64 { 0.5 }
fn d_chunk() -> u64 { 256 * 1024 }

macro_rules! empty_default {
    ($($t:ty),*) => {$(impl Default for $t { fn default() -> Self { toml::from_str("").expect("all fields have defaults") } })*};
}
empty_default!(MavlinkCfg, ZenohCfg, AccessControlCfg, TlsCfg, OffboardCfg, PlanningCfg, InputsCfg, SetpointCfg, CollisionPreventionCfg, MonitorCfg, LogCfg);

impl PlanningCfg {
    /// The plan shaping these settings fly (what `companion bench --as-flown` gives every method).
    pub fn flight_shaping(&self) -> FlightShaping {
        FlightShaping {
            clearance_margin_m: self.clearance_margin_m,
            repair_max_step: self.repair_max_step,
            replan_from_plan_within_m: self.replan_from_plan_within_m,
            smooth_iterations: self.smooth_iterations,
            smooth_max_shift_m: self.smooth_max_shift_m,
            ease_in_steps: self.ease_in_steps,
            trail_guide: self.trail_guide,
            catch_up: self.catch_up,
            catch_up_lag_s: self.catch_up_lag_s,
            seen_space: self.shaping_in_seen_space,
            clearance_per_speed_s: self.clearance_per_speed_s,
            clearance_above_speed_mps: self.clearance_above_speed_mps,
            clearance_speed_max_m: self.clearance_speed_max_m,
            clearance_slow_m: self.clearance_slow_m,
            clearance_slow_below_mps: self.clearance_slow_below_mps,
        }
    }

    /// Fly the shaping of a method file instead. Refused when this config sets any shaping key
    /// away from its default too: one place says what flies.
    pub fn take_method_shaping(&mut self, s: FlightShaping) -> Result<()> {
        let own = self.flight_shaping();
        if own != FlightShaping::default() && own != s {
            return Err(field_err(
                "planning",
                "the method file has its own [shaping] and this config's [planning] changes shaping keys (clearance_margin_m, repair_max_step, replan_from_plan_within_m, smooth_iterations, smooth_max_shift_m, ease_in_steps, trail_guide, catch_up, catch_up_lag_s, shaping_in_seen_space, clearance_per_speed_s, clearance_above_speed_mps, clearance_speed_max_m, clearance_slow_m, clearance_slow_below_mps) too: keep one",
            ));
        }
        let FlightShaping { clearance_margin_m, repair_max_step, replan_from_plan_within_m, smooth_iterations, smooth_max_shift_m, ease_in_steps, trail_guide, catch_up, catch_up_lag_s, seen_space, clearance_per_speed_s, clearance_above_speed_mps, clearance_speed_max_m, clearance_slow_m, clearance_slow_below_mps } = s;
        *self = PlanningCfg { clearance_margin_m, repair_max_step, replan_from_plan_within_m, smooth_iterations, smooth_max_shift_m, ease_in_steps, trail_guide, catch_up, catch_up_lag_s, shaping_in_seen_space: seen_space, clearance_per_speed_s, clearance_above_speed_mps, clearance_speed_max_m, clearance_slow_m, clearance_slow_below_mps, ..self.clone() };
        Ok(())
    }
}

impl Default for CompanionConfig {
    fn default() -> Self {
        toml::from_str("").expect("all fields have defaults")
    }
}

/// CLI overrides of single fields (`None` = keep the file's value).
#[derive(Clone, Debug, Default)]
pub struct Overrides {
    pub mavlink_url: Option<String>,
    pub zenoh_mode: Option<String>,
    pub zenoh_connect: Vec<String>,
    pub zenoh_listen: Vec<String>,
    pub prefix: Option<String>,
    pub home_enu: Option<[f32; 3]>,
    pub log_path: Option<String>,
    pub planner: Option<String>,
    pub predictor: Option<String>,
    /// `Some(true)`: arm the vehicle ourselves (`--arm`).
    pub arm: Option<bool>,
}

impl CompanionConfig {
    pub fn from_toml(text: &str) -> Result<Self> {
        let c: CompanionConfig = toml::from_str(text).map_err(|e| RuntimeError::ConfigParse(e.to_string()))?;
        c.validate()?;
        Ok(c)
    }

    /// Apply CLI overrides (connect/listen lists replace the file's when given), then re-validate.
    pub fn apply(mut self, o: Overrides) -> Result<Self> {
        if let Some(v) = o.mavlink_url { self.mavlink.url = v; }
        if let Some(v) = o.zenoh_mode { self.zenoh.mode = v; }
        if !o.zenoh_connect.is_empty() { self.zenoh.connect = o.zenoh_connect; }
        if !o.zenoh_listen.is_empty() { self.zenoh.listen = o.zenoh_listen; }
        if let Some(v) = o.prefix { self.zenoh.prefix = v; }
        if let Some(v) = o.home_enu { self.home_enu = v; }
        if let Some(v) = o.log_path { self.log.path = v; }
        if let Some(v) = o.planner { self.planner = v; }
        if let Some(v) = o.predictor { self.predictor = v; }
        if let Some(v) = o.arm { self.offboard.arm = v; }
        self.validate()?;
        Ok(self)
    }

    pub fn validate(&self) -> Result<()> {
        let pos = |f: &str, v: f64| if v.is_finite() && v > 0.0 { Ok(()) } else { Err(field_err(f, "must be finite and > 0")) };
        let nonneg = |f: &str, v: f64| if v.is_finite() && v >= 0.0 { Ok(()) } else { Err(field_err(f, "must be finite and ≥ 0")) };
        if !self.home_enu.iter().all(|x| x.is_finite()) {
            return Err(field_err("home_enu", "must be finite"));
        }
        let f = &self.flight;
        pos("flight.max_speed", f.max_speed as f64)?;
        pos("flight.max_accel", f.max_accel as f64)?;
        let [z0, z1] = f.altitude_band;
        if !(z0.is_finite() && z1.is_finite() && 0.0 < z0 && z0 < z1) {
            return Err(field_err("flight.altitude_band", "must be [low, high] with 0 < low < high"));
        }
        if !(z0 <= f.altitude && f.altitude <= z1) {
            return Err(field_err("flight.altitude", "must lie inside flight.altitude_band"));
        }
        crate::link_url::parse_url(&self.mavlink.url).map_err(|e| field_err("mavlink.url", e.to_string()))?;
        pos("mavlink.heartbeat_hz", self.mavlink.heartbeat_hz)?;
        pos("mavlink.heartbeat_timeout_s", self.mavlink.heartbeat_timeout_s)?;
        if !matches!(self.zenoh.mode.as_str(), "peer" | "client") {
            return Err(field_err("zenoh.mode", "must be `peer` or `client`"));
        }
        let p = &self.zenoh.prefix;
        if p.is_empty() || p.starts_with('/') || p.ends_with('/') || p.contains(['*', '$', '?', '#']) {
            return Err(field_err("zenoh.prefix", "must be a plain key like `fafp/uav0` (no leading/trailing `/`, no wildcards)"));
        }
        let acl = &self.zenoh.access_control;
        if acl.enabled && acl.trusted_interfaces.is_empty() && acl.trusted_protocols.is_empty() {
            return Err(field_err("zenoh.access_control.trusted_interfaces/trusted_protocols", "both empty would trust every session"));
        }
        const PROTOCOLS: [&str; 9] = ["tcp", "udp", "tls", "quic", "serial", "unixpipe", "unixsock-stream", "vsock", "ws"];
        if let Some(p) = acl.trusted_protocols.iter().find(|p| !PROTOCOLS.contains(&p.as_str())) {
            return Err(field_err("zenoh.access_control.trusted_protocols", format!("unknown protocol `{p}` (one of {})", PROTOCOLS.join(", "))));
        }
        if acl.trusted_interfaces.iter().any(|i| i.trim().is_empty()) {
            return Err(field_err("zenoh.access_control.trusted_interfaces", "empty interface name"));
        }
        let tls = &self.zenoh.tls;
        if self.zenoh.listen.iter().any(|e| e.starts_with("tls/")) && (tls.listen_certificate.is_empty() || tls.listen_private_key.is_empty()) {
            return Err(field_err("zenoh.tls.listen_certificate/listen_private_key", "required by a tls/ listen endpoint"));
        }
        if tls.enable_mtls && tls.root_ca_certificate.is_empty() {
            return Err(field_err("zenoh.tls.root_ca_certificate", "required by enable_mtls (it verifies client certificates)"));
        }
        nonneg("offboard.prestream_s", self.offboard.prestream_s)?;
        pos("offboard.retry_s", self.offboard.retry_s)?;
        pos("offboard.link_loss_s", self.offboard.link_loss_s)?;
        if self.zenoh.reconnect_init_ms == 0 || self.zenoh.reconnect_max_ms < self.zenoh.reconnect_init_ms {
            return Err(field_err("zenoh.reconnect_max_ms", "need 1 ≤ reconnect_init_ms ≤ reconnect_max_ms"));
        }
        if self.offboard.max_tries == 0 {
            return Err(field_err("offboard.max_tries", "must be ≥ 1"));
        }
        pos("offboard.altitude_tolerance", self.offboard.altitude_tolerance as f64)?;
        nonneg("offboard.stop_hold_s", self.offboard.stop_hold_s)?;
        nonneg("planning.period_s", self.planning.period_s)?;
        nonneg("planning.min_period_s", self.planning.min_period_s)?;
        self.planning.flight_shaping().validate().map_err(|(f, e)| field_err(&format!("planning.{f}"), e))?;
        if !(self.setpoint.yaw_lookahead_s > 0.0 && self.setpoint.yaw_lookahead_s <= 10.0) {
            return Err(field_err("setpoint.yaw_lookahead_s", "must be in (0, 10] s"));
        }
        // Each setpoint key that has a closed range: (value, low, high, field, what the range means).
        let sp = &self.setpoint;
        let ranges: [(f64, f64, f64, &str, &str); 7] = [
            (sp.lead_s, 0.0, 0.5, "setpoint.lead_s", "must be in [0, 0.5] s"),
            (sp.offset_correction_per_s as f64, 0.0, 2.0, "setpoint.offset_correction_per_s", "must be in [0, 2] 1/s (0 = off)"),
            (sp.offset_correction_p as f64, 0.0, 1.5, "setpoint.offset_correction_p", "must be in [0, 1.5] (0 = off; PX4 allows MPC_XY_P up to 2)"),
            (sp.offset_correction_max_m as f64, 0.0, 2.0, "setpoint.offset_correction_max_m", "must be in [0, 2] m"),
            (sp.accel_window_s, 0.0, 2.0, "setpoint.accel_window_s", "must be in [0, 2] s (0 = the plan's own acceleration)"),
            (sp.drag_feedforward_per_s as f64, 0.0, 5.0, "setpoint.drag_feedforward_per_s", "must be in [0, 5] 1/s"),
            (sp.look_at_obstacle_within_m as f64, 0.0, 5.0, "setpoint.look_at_obstacle_within_m", "must be in [0, 5] m (0 = off)"),
        ];
        for (value, low, high, field, why) in ranges {
            if !(low..=high).contains(&value) {
                return Err(field_err(field, why));
            }
        }
        if !(0.0..=1000.0).contains(&self.setpoint.max_jerk) {
            return Err(field_err("setpoint.max_jerk", "must be in [0, 1000] m/s³ (0 = unlimited)"));
        }
        let cp = &self.collision_prevention;
        nonneg("collision_prevention.min_clearance_m", cp.min_clearance_m as f64)?;
        pos("collision_prevention.range_m", cp.range_m as f64)?;
        pos("collision_prevention.brake_accel", cp.brake_accel as f64)?;
        if !(0.05..=2.0).contains(&cp.delay_s) {
            return Err(field_err("collision_prevention.delay_s", "must be in [0.05, 2] s"));
        }
        pos("collision_prevention.position_gain", cp.position_gain as f64)?;
        nonneg("collision_prevention.brake_gain", cp.brake_gain as f64)?;
        nonneg("collision_prevention.max_shift_m", cp.max_shift_m as f64)?;
        pos("collision_prevention.memory_s", cp.memory_s)?;
        if !(0.0..=360.0).contains(&cp.sensor_hfov_deg) {
            return Err(field_err("collision_prevention.sensor_hfov_deg", "must be in [0, 360] deg (0 = off)"));
        }
        pos("collision_prevention.sensor_range_m", cp.sensor_range_m as f64)?;
        if !(0.0..=1.0).contains(&cp.drift_budget_per_s) {
            return Err(field_err("collision_prevention.drift_budget_per_s", "must be in [0, 1] m/s (0 = no drift budget)"));
        }
        if !(0.0..=1.0).contains(&cp.drift_budget_max_m) {
            return Err(field_err("collision_prevention.drift_budget_max_m", "must be in [0, 1] m"));
        }
        if !(0.0..=10.0).contains(&cp.release_speed_mps) {
            return Err(field_err("collision_prevention.release_speed_mps", "must be in [0, 10] m/s (0 = release at once)"));
        }
        if !(0.0..=20.0).contains(&cp.release_accel_mps2) {
            return Err(field_err("collision_prevention.release_accel_mps2", "must be in [0, 20] m/s² (0 = release at once)"));
        }
        if !(0.0..=2.0).contains(&cp.push_away_speed) {
            return Err(field_err("collision_prevention.push_away_speed", "must be in [0, 2] m/s (0 = no push)"));
        }
        nonneg("collision_prevention.pass_by_margin_m", cp.pass_by_margin_m as f64)?;
        pos("collision_prevention.velocity_gain", cp.velocity_gain as f64)?;
        if cp.range_m <= cp.min_clearance_m {
            return Err(field_err("collision_prevention.range_m", "must exceed min_clearance_m"));
        }
        pos("inputs.target_stale_s", self.inputs.target_stale_s)?;
        pos("inputs.lidar_stale_s", self.inputs.lidar_stale_s)?;
        pos("inputs.point_buffer_s", self.inputs.point_buffer_s)?;
        if !(0.0..=180.0).contains(&self.inputs.lidar_vfov_deg) {
            return Err(field_err("inputs.lidar_vfov_deg", "must be in [0, 180] deg (0 = unknown)"));
        }
        if !(0.0..=360.0).contains(&self.inputs.lidar_hfov_deg) {
            return Err(field_err("inputs.lidar_hfov_deg", "must be in [0, 360] deg (0 = unknown)"));
        }
        pos("inputs.lidar_range_m", self.inputs.lidar_range_m as f64)?;
        if !(self.inputs.obstacle_memory_s >= 0.0 && self.inputs.obstacle_memory_s <= 600.0) {
            return Err(field_err("inputs.obstacle_memory_s", "must be in [0, 600] s (0 = off)"));
        }
        pos("inputs.obstacle_memory_radius_m", self.inputs.obstacle_memory_radius_m as f64)?;
        if !(self.inputs.obstacle_memory_voxel_m >= 0.01 && self.inputs.obstacle_memory_voxel_m <= 1.0) {
            return Err(field_err("inputs.obstacle_memory_voxel_m", "must be in [0.01, 1] m"));
        }
        nonneg("inputs.max_future_s", self.inputs.max_future_s)?;
        if self.inputs.max_cloud_points == 0 {
            return Err(field_err("inputs.max_cloud_points", "must be ≥ 1"));
        }
        pos("setpoint.rate_hz", self.setpoint.rate_hz)?;
        if self.setpoint.rate_hz < 2.0 {
            return Err(field_err("setpoint.rate_hz", "PX4 needs > 2 Hz"));
        }
        nonneg("setpoint.max_speed", self.setpoint.max_speed as f64)?;
        nonneg("setpoint.max_accel", self.setpoint.max_accel as f64)?;
        for i in 0..3 {
            let (lo, hi) = (self.setpoint.geofence_min[i], self.setpoint.geofence_max[i]);
            if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                return Err(field_err("setpoint.geofence_min/max", "must be finite with min ≤ max"));
            }
        }
        if self.setpoint.realtime_priority > 99 {
            return Err(field_err("setpoint.realtime_priority", "must be 0–99"));
        }
        if !(1.0..=5.0).contains(&self.monitor.status_hz) {
            return Err(field_err("monitor.status_hz", "must be in 1–5 Hz"));
        }
        pos("log.flush_s", self.log.flush_s)?;
        if self.log.chunk_bytes == 0 {
            return Err(field_err("log.chunk_bytes", "must be ≥ 1"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_and_shipped_file_parse() {
        let c = CompanionConfig::default();
        assert_eq!(c.mavlink.url, "udpin:0.0.0.0:14540");
        assert_eq!(c.mavlink.component_id, 191);
        let shipped = include_str!("../../../mission_configs/companion.toml");
        let f = CompanionConfig::from_toml(shipped).expect("shipped companion.toml parses");
        assert_eq!(f, c, "shipped file documents the defaults");
    }

    #[test]
    fn typo_key_is_refused() {
        let e = CompanionConfig::from_toml("[offboard]\narmm = true\n").unwrap_err();
        assert!(e.to_string().contains("armm"), "{e}");
        assert!(CompanionConfig::from_toml("plannr = \"x\"").is_err());
    }

    #[test]
    fn bad_values_name_the_field() {
        for (toml, field) in [
            ("[setpoint]\nrate_hz = 1.0\n", "setpoint.rate_hz"),
            ("[mavlink]\nurl = \"tcp:1.2.3.4\"\n", "mavlink.url"),
            ("[zenoh]\nprefix = \"a/*\"\n", "zenoh.prefix"),
            ("[collision_prevention]\npush_away_speed = 3.0\n", "collision_prevention.push_away_speed"),
            ("[collision_prevention]\nrelease_speed_mps = -1.0\n", "collision_prevention.release_speed_mps"),
            ("[setpoint]\naccel_window_s = 3.0\n", "setpoint.accel_window_s"),
            ("[setpoint]\noffset_correction_per_s = -0.5\n", "setpoint.offset_correction_per_s"),
            ("[setpoint]\noffset_correction_max_m = 5.0\n", "setpoint.offset_correction_max_m"),
            ("[setpoint]\noffset_correction_p = 3.0\n", "setpoint.offset_correction_p"),
            ("[setpoint]\nlook_at_obstacle_within_m = -1.0\n", "setpoint.look_at_obstacle_within_m"),
            ("[setpoint]\nlead_s = 0.8\n", "setpoint.lead_s"),
            ("[planning]\nclearance_slow_m = -0.2\n", "planning.clearance_slow_m"),
            ("[collision_prevention]\nrelease_accel_mps2 = 30.0\n", "collision_prevention.release_accel_mps2"),
            ("[collision_prevention]\npass_by_margin_m = -0.1\n", "collision_prevention.pass_by_margin_m"),
            ("[flight]\naltitude = 9.0\n", "flight.altitude"),
            ("[flight]\naltitude_band = [3.0, 2.0]\n", "flight.altitude_band"),
            ("[flight]\nmax_speed = 0.0\n", "flight.max_speed"),
            ("[planning]\nease_in_steps = 40\n", "planning.ease_in_steps"),
            ("[collision_prevention]\ndelay_s = 0.0\n", "collision_prevention.delay_s"),
            ("[collision_prevention]\nbrake_accel = -1.0\n", "collision_prevention.brake_accel"),
            ("[collision_prevention]\nrange_m = 0.1\n", "collision_prevention.range_m"),
            ("[collision_prevention]\nmemory_s = 0.0\n", "collision_prevention.memory_s"),
            ("[collision_prevention]\nsensor_hfov_deg = 400.0\n", "collision_prevention.sensor_hfov_deg"),
            ("[inputs]\nlidar_hfov_deg = -1.0\n", "inputs.lidar_hfov_deg"),
            ("[inputs]\nlidar_vfov_deg = 200.0\n", "inputs.lidar_vfov_deg"),
            ("[inputs]\nlidar_range_m = 0.0\n", "inputs.lidar_range_m"),
            ("[inputs]\nobstacle_memory_s = -1.0\n", "inputs.obstacle_memory_s"),
            ("[inputs]\nobstacle_memory_radius_m = 0.0\n", "inputs.obstacle_memory_radius_m"),
            ("[inputs]\nobstacle_memory_voxel_m = 0.0\n", "inputs.obstacle_memory_voxel_m"),
            ("[collision_prevention]\nsensor_range_m = 0.0\n", "collision_prevention.sensor_range_m"),
        ] {
            let e = CompanionConfig::from_toml(toml).unwrap_err();
            assert!(e.to_string().contains(field), "{field}: {e}");
        }
    }

    #[test]
    fn signing_key_file_is_checked_and_never_echoed() {
        let c = CompanionConfig::from_toml("[mavlink]\nsigning_key_file = \"\"\n").unwrap();
        assert_eq!(c.mavlink.load_signing_key().unwrap(), None, "empty = signing off");
        let hex = "00112233445566778899aabbccddeeff00112233445566778899AABBCCDDEEFF";
        let k = parse_signing_key(format!("  {hex}\n").as_bytes()).unwrap();
        assert_eq!((k[0], k[1], k[15], k[31]), (0x00, 0x11, 0xff, 0xff));
        let secret = "5ec2e75ec2e75ec2e75ec2e75ec2e75ec2e75ec2e75ec2e75ec2e75ec2e7";
        for bad in [&b""[..], secret.as_bytes(), format!("{secret}zzzz").as_bytes(), format!("{hex}00").as_bytes(), &[0x5e; 32][..], &[0xff; 64][..]] {
            let e = parse_signing_key(bad).unwrap_err();
            assert!(e.contains("64 hex characters"), "{e}");
            assert!(!e.contains("5ec2e7") && !e.contains("5e5e"), "key material in the message: {e}");
        }
        let dir = std::env::temp_dir().join(format!("fafp-sigkey-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("short.key");
        std::fs::write(&path, secret).unwrap();
        let cfg = MavlinkCfg { signing_key_file: path.to_string_lossy().into_owned(), ..Default::default() };
        let e = cfg.load_signing_key().unwrap_err().to_string();
        assert!(e.contains("mavlink.signing_key_file") && !e.contains("5ec2e7"), "{e}");
        std::fs::write(&path, hex).unwrap();
        assert_eq!(cfg.load_signing_key().unwrap(), Some(k));
        let missing = MavlinkCfg { signing_key_file: dir.join("nope.key").to_string_lossy().into_owned(), ..Default::default() };
        assert!(missing.load_signing_key().unwrap_err().to_string().contains("mavlink.signing_key_file"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn overrides_win() {
        let o = Overrides { mavlink_url: Some("udpin:127.0.0.1:1".into()), zenoh_listen: vec!["tcp/127.0.0.1:2".into()], home_enu: Some([1.0, 2.0, 0.0]), ..Default::default() };
        let c = CompanionConfig::default().apply(o).unwrap();
        assert_eq!(c.mavlink.url, "udpin:127.0.0.1:1");
        assert_eq!(c.zenoh.listen, vec!["tcp/127.0.0.1:2".to_string()]);
        assert_eq!(c.home_enu, [1.0, 2.0, 0.0]);
        assert!(CompanionConfig::default().apply(Overrides { zenoh_mode: Some("router".into()), ..Default::default() }).is_err());
    }

    #[test]
    fn zenoh_security_fields_are_checked() {
        let e = CompanionConfig::from_toml("[zenoh.access_control]\nenabled = true\ntrusted_protocols = [\"tcpp\"]\n").unwrap_err();
        assert!(e.to_string().contains("trusted_protocols"), "{e}");
        let e = CompanionConfig::from_toml("[zenoh.access_control]\nenabled = true\ntrusted_protocols = []\ntrusted_interfaces = []\n").unwrap_err();
        assert!(e.to_string().contains("trust every session"), "{e}");
        let e = CompanionConfig::from_toml("[zenoh]\nlisten = [\"tls/127.0.0.1:7448\"]\n").unwrap_err();
        assert!(e.to_string().contains("zenoh.tls.listen_certificate"), "{e}");
        let ok = CompanionConfig::from_toml("[zenoh]\nlisten = [\"tls/127.0.0.1:7448\"]\n[zenoh.tls]\nlisten_certificate = \"c.pem\"\nlisten_private_key = \"k.pem\"\n");
        assert!(ok.is_ok(), "{ok:?}");
    }
}
