//! # fafp-runtime — the I/O shell of `companion run`
//!
//! Zenoh inputs (target track, lidar) → planning loop (any [`fafp_types::planner::Planner`]) →
//! 20 Hz PX4 offboard setpoints over MAVLink, with an MCAP flight log and Zenoh monitoring.
//! Pure parts (codecs, frames, offboard state machine, setpoint gate, input store, plan sampling)
//! are unit-tested without sockets; threads and sockets live in [`runtime`], [`streamer`],
//! [`planning_loop`], [`zenoh_io`], [`mavlink_link`], [`mcap_log`].
//!
//! | module | in | out |
//! |---|---|---|
//! | [`config`] | `companion.toml` + CLI overrides | validated [`config::CompanionConfig`] |
//! | [`codec`] | Zenoh payload bytes | [`codec::track::TrackObs`], [`codec::cloud::CloudObs`] or a counted [`codec::Reject`] |
//! | [`inputs`] | decoded observations | freshness, Δt target history, recent world points |
//! | [`obstacle_memory`] | world points | what was seen near the vehicle, kept while it stays near |
//! | [`frames`] | scene ENU | PX4 local NED (and back) |
//! | [`offboard`] | time, vehicle state, stop | phase, commands, desired setpoint kind |
//! | [`collision_prevention`] | a setpoint, the measured state, nearby points | the setpoint with approach speed limited |
//! | [`cp_release`] | the last correction of collision prevention | what of it the next setpoint still carries |
//! | [`setpoint`] | a setpoint | the clamped (total, finite) setpoint |
//! | [`timed_plan`] | a plan and a time | position / velocity / acceleration at that time |
//! | [`log_summary`] | an MCAP file | per-channel counts, rates, gaps |
//!
//! See docs/INTERFACES.md, section "companion run".
pub mod clock;
pub mod codec;
pub mod collision_prevention;
pub mod cp_release;
pub mod config;
pub mod error;
pub mod frames;
pub mod inputs;
pub mod link_url;
pub mod log_summary;
pub mod mavlink_link;
pub mod mcap_log;
pub mod monitor;
pub mod obstacle_memory;
pub mod offboard;
pub mod offset_correction;
pub mod planning_loop;
pub mod replay;
pub mod rt;
pub mod runtime;
pub mod setpoint;
pub mod shared;
pub mod streamer;
pub mod timed_plan;
pub mod vehicle;
pub mod zenoh_io;

pub use error::{Result, RuntimeError};
pub use runtime::{Companion, RunSummary};
