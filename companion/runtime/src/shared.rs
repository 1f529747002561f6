//! State shared by the runtime's threads. Every lock is held only to copy or swap a value, never
//! across I/O or planning, so the 20 Hz streamer cannot be blocked by the planner.
use crate::clock::UnixClock;
use crate::collision_prevention::CpReport;
use crate::frames::Frames;
use crate::inputs::InputStore;
use crate::mcap_log::LogSender;
use crate::setpoint::Setpoint;
use crate::timed_plan::TimedPlan;
use crate::vehicle::VehicleState;
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex, MutexGuard};

/// Counters and latest values for the status message.
#[derive(Clone, Debug, Default)]
pub struct Report {
    pub phase: &'static str,
    /// The latest setpoint as the plan gave it, and as it was sent (with the drag feed-forward).
    pub last_setpoint: Option<Setpoint>,
    pub last_sent: Option<Setpoint>,
    /// What collision prevention did to the latest setpoint.
    pub last_cp: CpReport,
    pub hold_reason: Option<&'static str>,
    pub setpoints: u64,
    pub clamped: u64,
    /// Setpoints collision prevention changed.
    pub cp_active: u64,
    pub tick_overruns: u64,
    pub commands: u64,
    pub mavlink_rx: u64,
    pub mavlink_rx_errors: u64,
    pub replans: u64,
    pub planner_failures: u64,
    /// Kept plans dropped after a failed replan because they ran into points perceived since.
    pub plans_dropped: u64,
    /// Replans that planned toward the target's trail because the target was out of sight.
    pub trail_guided: u64,
    pub last_planner_error: Option<String>,
    pub last_latency_s: f64,
    pub max_latency_s: f64,
    pub sum_latency_s: f64,
    /// MAVLink link losses while flying, and re-entries into OFFBOARD after one ([`crate::offboard`]).
    pub link_losses: u64,
    pub link_resumes: u64,
}

pub struct Shared {
    pub clock: UnixClock,
    pub frames: Frames,
    pub vehicle: Mutex<VehicleState>,
    pub inputs: Mutex<InputStore>,
    pub plan: Mutex<Option<Arc<TimedPlan>>>,
    pub report: Mutex<Report>,
    /// Graceful stop requested (SIGINT/SIGTERM or the embedding test).
    pub stop: Arc<AtomicBool>,
    /// The streamer has finished its stop sequence: every other loop exits.
    pub shutdown: AtomicBool,
    pub log: LogSender,
}

/// Lock, recovering the data if another thread panicked while holding it (the values stay valid:
/// every writer replaces whole values).
pub fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}
