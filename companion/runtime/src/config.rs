//! `companion run` configuration: one strict TOML file (`mission_configs/companion.toml`), unknown keys
//! rejected, explicit defaults, validation that names the field. CLI flags override single fields
//! (see [`Overrides`]). Every field is documented here and in the shipped file.
use crate::error::{field_err, Result, RuntimeError};
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CompanionConfig {
    /// Planner name (`future-mpc`, `direct-chase`, …; any name the app registry knows).
    #[serde(default = "d_planner")]
    pub planner: String,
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
    pub planning: PlanningCfg,
    #[serde(default)]
    pub inputs: InputsCfg,
    #[serde(default)]
    pub setpoint: SetpointCfg,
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
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OffboardCfg {
    /// Send MAV_CMD_COMPONENT_ARM_DISARM before requesting OFFBOARD.
    #[serde(default = "d_true")]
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
    /// World-frame obstacle points are kept this long for cropping (s).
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
}

fn d_planner() -> String { "future-mpc".into() }
fn d_mav_url() -> String { "udpin:0.0.0.0:14540".into() }
fn d_sysid() -> u8 { 1 }
fn d_compid() -> u8 { 191 }
fn d_hb_hz() -> f64 { 1.0 }
fn d_hb_timeout() -> f64 { 3.0 }
fn d_zmode() -> String { "peer".into() }
fn d_prefix() -> String { "fafp/uav0".into() }
fn d_true() -> bool { true }
fn d_prestream() -> f64 { 1.0 }
fn d_retry() -> f64 { 1.5 }
fn d_tries() -> u32 { 5 }
fn d_alt_tol() -> f32 { 0.3 }
fn d_stop_hold() -> f64 { 1.0 }
fn d_min_period() -> f64 { 0.2 }
fn d_target_stale() -> f64 { 1.0 }
fn d_lidar_stale() -> f64 { 0.5 }
fn d_point_buffer() -> f64 { 3.0 }
fn d_max_points() -> usize { 200_000 }
fn d_max_future() -> f64 { 0.5 }
fn d_sp_hz() -> f64 { 20.0 }
fn d_fence_min() -> [f32; 3] { [-1.0e4, -1.0e4, 0.0] }
fn d_fence_max() -> [f32; 3] { [1.0e4, 1.0e4, 0.0] }
fn d_rt_prio() -> u8 { 20 }
fn d_status_hz() -> f64 { 2.0 }
fn d_flush() -> f64 { 1.0 }
fn d_chunk() -> u64 { 256 * 1024 }

macro_rules! empty_default {
    ($($t:ty),*) => {$(impl Default for $t { fn default() -> Self { toml::from_str("").expect("all fields have defaults") } })*};
}
empty_default!(MavlinkCfg, ZenohCfg, OffboardCfg, PlanningCfg, InputsCfg, SetpointCfg, MonitorCfg, LogCfg);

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
        self.validate()?;
        Ok(self)
    }

    pub fn validate(&self) -> Result<()> {
        let pos = |f: &str, v: f64| if v.is_finite() && v > 0.0 { Ok(()) } else { Err(field_err(f, "must be finite and > 0")) };
        let nonneg = |f: &str, v: f64| if v.is_finite() && v >= 0.0 { Ok(()) } else { Err(field_err(f, "must be finite and ≥ 0")) };
        if !self.home_enu.iter().all(|x| x.is_finite()) {
            return Err(field_err("home_enu", "must be finite"));
        }
        crate::mavlink_link::parse_url(&self.mavlink.url).map_err(|e| field_err("mavlink.url", e.to_string()))?;
        pos("mavlink.heartbeat_hz", self.mavlink.heartbeat_hz)?;
        pos("mavlink.heartbeat_timeout_s", self.mavlink.heartbeat_timeout_s)?;
        if !matches!(self.zenoh.mode.as_str(), "peer" | "client") {
            return Err(field_err("zenoh.mode", "must be `peer` or `client`"));
        }
        let p = &self.zenoh.prefix;
        if p.is_empty() || p.starts_with('/') || p.ends_with('/') || p.contains(['*', '$', '?', '#']) {
            return Err(field_err("zenoh.prefix", "must be a plain key like `fafp/uav0` (no leading/trailing `/`, no wildcards)"));
        }
        nonneg("offboard.prestream_s", self.offboard.prestream_s)?;
        pos("offboard.retry_s", self.offboard.retry_s)?;
        if self.offboard.max_tries == 0 {
            return Err(field_err("offboard.max_tries", "must be ≥ 1"));
        }
        pos("offboard.altitude_tolerance", self.offboard.altitude_tolerance as f64)?;
        nonneg("offboard.stop_hold_s", self.offboard.stop_hold_s)?;
        nonneg("planning.period_s", self.planning.period_s)?;
        nonneg("planning.min_period_s", self.planning.min_period_s)?;
        pos("inputs.target_stale_s", self.inputs.target_stale_s)?;
        pos("inputs.lidar_stale_s", self.inputs.lidar_stale_s)?;
        pos("inputs.point_buffer_s", self.inputs.point_buffer_s)?;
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
        let e = CompanionConfig::from_toml("[setpoint]\nrate_hz = 1.0\n").unwrap_err();
        assert!(e.to_string().contains("setpoint.rate_hz"), "{e}");
        let e = CompanionConfig::from_toml("[mavlink]\nurl = \"tcp:1.2.3.4\"\n").unwrap_err();
        assert!(e.to_string().contains("mavlink.url"), "{e}");
        let e = CompanionConfig::from_toml("[zenoh]\nprefix = \"a/*\"\n").unwrap_err();
        assert!(e.to_string().contains("zenoh.prefix"), "{e}");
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
}
