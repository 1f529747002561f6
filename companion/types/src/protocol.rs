//! The replan protocol's numbers (the paper's Appendix "Rollout Protocol") and what a replan needs
//! of the vehicle: shared by the benchmark's missions and by flight, which has no mission.
use crate::error::{CoreError, Result};
use serde::{Deserialize, Serialize};

/// The paper's rollout protocol (Appendix "Rollout Protocol"); defaults are the paper's values.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rollout {
    #[serde(default = "d_horizon")]
    pub horizon: usize,
    #[serde(default = "d_dt")]
    pub dt: f32,
    #[serde(default = "d_history")]
    pub history: usize,
    #[serde(default = "d_k_exec")]
    pub k_exec: usize,
    #[serde(default = "d_r_obs")]
    pub r_obs: f32,
    #[serde(default = "d_m_obs")]
    pub obs_samples: usize,
    #[serde(default = "d_replans")]
    pub max_replans: usize,
    /// Tracking tolerance r for STT@r / STR@r (m).
    #[serde(default = "d_track_tol")]
    pub track_tolerance: f32,
    /// Dense collision-check spacing along executed motion (m).
    #[serde(default = "d_check_step")]
    pub check_step: f32,
    /// Target-future hypotheses K.
    #[serde(default = "d_k_fut")]
    pub futures: usize,
}

impl Default for Rollout {
    fn default() -> Self {
        Rollout {
            horizon: d_horizon(),
            dt: d_dt(),
            history: d_history(),
            k_exec: d_k_exec(),
            r_obs: d_r_obs(),
            obs_samples: d_m_obs(),
            max_replans: d_replans(),
            track_tolerance: d_track_tol(),
            check_step: d_check_step(),
            futures: d_k_fut(),
        }
    }
}

impl Rollout {
    /// Episode duration in seconds (replans × K_exec × Δt).
    pub fn duration(&self) -> f32 {
        (self.max_replans * self.k_exec) as f32 * self.dt
    }
}

fn d_horizon() -> usize { 64 }
fn d_dt() -> f32 { 0.2 }
fn d_history() -> usize { 16 }
fn d_k_exec() -> usize { 4 }
fn d_r_obs() -> f32 { 8.0 }
fn d_m_obs() -> usize { 256 }
fn d_replans() -> usize { 25 }
fn d_track_tol() -> f32 { 8.0 }
fn d_check_step() -> f32 { 0.05 }
fn d_k_fut() -> usize { 4 }

/// Everything one replan needs besides its inputs: the protocol, the vehicle's limits and radius,
/// the following altitude and the noise seed. The benchmark takes it from a mission
/// (`Mission::replan_setup`), flight from its runtime config ([`ReplanSetup::for_flight`]).
#[derive(Clone, Debug, PartialEq)]
pub struct ReplanSetup {
    pub rollout: Rollout,
    /// Hard-collision radius of the vehicle (m).
    pub radius: f32,
    /// Speed and acceleration limits the planners respect (m/s, m/s²).
    pub max_speed: f32,
    pub max_accel: f32,
    /// Allowed altitude band (m, world z).
    pub altitude_band: [f32; 2],
    /// Following altitude (m, world z).
    pub altitude: f32,
    /// Obstacle sub-sampling ties and flow-sampler noise.
    pub noise_seed: u64,
}

/// The vehicle's hard-collision radius when nothing says otherwise: a benchmark mission's default
/// `uav.radius` and a flight without a mission.
pub const DEFAULT_RADIUS_M: f32 = 0.25;

impl ReplanSetup {
    /// A flight's setup: the vehicle's limits, the following altitude and the paper's protocol
    /// (noise seed 0, radius [`DEFAULT_RADIUS_M`]).
    pub fn for_flight(max_speed: f32, max_accel: f32, altitude_band: [f32; 2], altitude: f32) -> Result<ReplanSetup> {
        let bad = |field: &str, msg: String| Err(CoreError::SetupField { field: field.into(), reason: msg });
        if !(max_speed.is_finite() && max_speed > 0.0) {
            return bad("max_speed", format!("must be > 0, got {max_speed}"));
        }
        if !(max_accel.is_finite() && max_accel > 0.0) {
            return bad("max_accel", format!("must be > 0, got {max_accel}"));
        }
        let [lo, hi] = altitude_band;
        if !(lo.is_finite() && hi.is_finite() && 0.0 < lo && lo <= hi) {
            return bad("altitude_band", format!("must be [lo, hi] with 0 < lo <= hi, got {altitude_band:?}"));
        }
        if !(lo <= altitude && altitude <= hi) {
            return bad("altitude", format!("{altitude} m is outside the altitude band {altitude_band:?}"));
        }
        Ok(ReplanSetup { rollout: Rollout::default(), radius: DEFAULT_RADIUS_M, max_speed, max_accel, altitude_band, altitude, noise_seed: 0 })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_flight_setup_holds_the_vehicle_limits_and_the_paper_rollout() {
        let r = ReplanSetup::for_flight(3.5, 4.0, [1.0, 5.0], 2.5).unwrap();
        assert_eq!((r.max_speed, r.max_accel, r.altitude_band, r.altitude), (3.5, 4.0, [1.0, 5.0], 2.5));
        assert_eq!(r.rollout, Rollout::default());
        assert_eq!((r.rollout.horizon, r.rollout.history, r.rollout.k_exec, r.rollout.futures), (64, 16, 4, 4));
        let e = ReplanSetup::for_flight(3.5, 4.0, [1.0, 5.0], 7.0).unwrap_err().to_string();
        assert!(e.contains("altitude") && e.contains("outside"), "{e}");
        assert!(ReplanSetup::for_flight(-1.0, 4.0, [1.0, 5.0], 2.5).unwrap_err().to_string().contains("max_speed"));
        assert!(ReplanSetup::for_flight(3.5, f32::NAN, [1.0, 5.0], 2.5).unwrap_err().to_string().contains("max_accel"));
        assert!(ReplanSetup::for_flight(3.5, 4.0, [5.0, 1.0], 2.5).unwrap_err().to_string().contains("altitude_band"));
    }
}
