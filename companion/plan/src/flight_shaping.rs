//! What `companion run` does to a method's plans between the planner and the vehicle: a clearance
//! margin for the tracking error, the repair's step bound, where a replan starts, the smoothing and
//! easing of each plan, the trail guide, and the refusal of plans the vehicle cannot fly. It is part
//! of a [`crate::method::Method`] (`[shaping]` in a method file) so that the benchmark runs exactly
//! what flies; `companion run` takes it from the method file or from its config's `[planning]`.
use crate::catch_up::{CatchUp, CATCH_UP_ACCEL, CATCH_UP_LAG_S};
use crate::safety::feasibility::max_step;
use crate::smoothing::{Shaping, SmoothConfig};
use fafp_types::planner::Planner;
use fafp_types::protocol::ReplanSetup;
use fafp_types::speed_clearance::SpeedClearance;
use serde::{Deserialize, Serialize};

/// Every field but the later `catch_up` and `catch_up_lag_s` is required in a method file, so a file says everything that
/// flies (a file without `catch_up` flies without it, as it did when it was written). The defaults are
/// `companion run`'s (mission_configs/companion.toml documents why each value).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlightShaping {
    /// Added to the planner's obstacle clearances (m; RSEPSS d_safe / d_trigger, the prefix guard,
    /// Future-MPC's d_safe): the tracking-error budget of a vehicle that does not fly its plan exactly.
    pub clearance_margin_m: f32,
    /// Bound the safety repair's steps by the plan check's (1.5 × max speed × Δt).
    pub repair_max_step: bool,
    /// Replan from the current plan's state at "now" while the vehicle is within this distance of it
    /// (m); farther off, from the measured state. 0 = always from the measured state.
    pub replan_from_plan_within_m: f32,
    /// Clearance-preserving smoothing steps per plan ([`crate::smoothing::smooth`]); 0 = off.
    pub smooth_iterations: usize,
    /// Farthest a smoothed waypoint may end from the sampled one (m).
    pub smooth_max_shift_m: f32,
    /// Waypoints (0.2 s each) over which a new plan eases in from the start velocity; 0 = off.
    pub ease_in_steps: usize,
    /// Plan toward the target's trail when it is out of sight beyond the track tolerance
    /// ([`crate::trail_guide`]).
    pub trail_guide: bool,
    /// Beyond the track tolerance from the target, fly each plan along its own path at up to the
    /// vehicle's max speed ([`crate::catch_up`]).
    #[serde(default)]
    pub catch_up: bool,
    /// While catching up, a waypoint is flown at most (its clearance − d_safe − `clearance_margin_m`)
    /// / this (s) faster than planned: PX4's lag turns a speed-up into cross-track error.
    #[serde(default = "d_catch_up_lag")]
    pub catch_up_lag_s: f32,
    /// With a planner that keeps its prefix inside seen space (`unseen_margin`), easing, smoothing
    /// and catching up keep to it too ([`Shaping::unseen_margin`]). false = they measure obstacles
    /// only (the ablation: 192 of 1081 replayed real-PX4 prefixes then left seen space).
    #[serde(default = "d_true")]
    pub seen_space: bool,
    /// Extra clearance per m/s a waypoint is planned faster than `clearance_above_speed_mps` (s), at
    /// most `clearance_speed_max_m`, in the repair (RSEPSS d_safe / d_trigger) and the smoothing's
    /// floor, not in the prefix guard ([`SpeedClearance`]). 0 = off.
    #[serde(default)]
    pub clearance_per_speed_s: f32,
    #[serde(default = "d_above_speed")]
    pub clearance_above_speed_mps: f32,
    #[serde(default = "d_speed_max")]
    pub clearance_speed_max_m: f32,
    /// Extra clearance of a waypoint planned still (m), fading to none at `clearance_slow_below_mps`,
    /// in the same places: PX4's hover wanders with EKF2's velocity error ([`SpeedClearance`]). 0 = off.
    #[serde(default)]
    pub clearance_slow_m: f32,
    #[serde(default = "d_slow_below")]
    pub clearance_slow_below_mps: f32,
}

fn d_catch_up_lag() -> f32 {
    CATCH_UP_LAG_S
}

fn d_true() -> bool {
    true
}

fn d_above_speed() -> f32 {
    1.5
}

fn d_speed_max() -> f32 {
    0.3
}

fn d_slow_below() -> f32 {
    1.0
}

impl Default for FlightShaping {
    fn default() -> Self {
        FlightShaping {
            clearance_margin_m: 0.2,
            repair_max_step: false,
            replan_from_plan_within_m: 1.0,
            smooth_iterations: 250,
            smooth_max_shift_m: 0.8,
            ease_in_steps: 0,
            trail_guide: false,
            catch_up: false,
            catch_up_lag_s: CATCH_UP_LAG_S,
            seen_space: true,
            clearance_per_speed_s: 0.0,
            clearance_above_speed_mps: d_above_speed(),
            clearance_speed_max_m: d_speed_max(),
            clearance_slow_m: 0.0,
            clearance_slow_below_mps: d_slow_below(),
        }
    }
}

impl FlightShaping {
    /// Refuse values out of range: `Err((field, why))`.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        fafp_types::error::non_negative(&[("clearance_margin_m", self.clearance_margin_m), ("replan_from_plan_within_m", self.replan_from_plan_within_m), ("smooth_max_shift_m", self.smooth_max_shift_m)])?;
        if !(self.catch_up_lag_s.is_finite() && self.catch_up_lag_s > 0.0) {
            return Err(("catch_up_lag_s", format!("must be a finite number > 0, got {}", self.catch_up_lag_s)));
        }
        if self.ease_in_steps > 16 {
            return Err(("ease_in_steps", "must be <= 16 (3.2 s)".into()));
        }
        if self.smooth_iterations > 1000 {
            return Err(("smooth_iterations", "must be <= 1000".into()));
        }
        self.speed_clearance(0.2).map_or(Ok(()), |s| s.validate())
    }

    /// The speed-dependent clearance for waypoints `dt` apart, when `clearance_per_speed_s` or
    /// `clearance_slow_m` is on.
    pub fn speed_clearance(&self, dt: f32) -> Option<SpeedClearance> {
        (self.clearance_per_speed_s != 0.0 || self.clearance_slow_m != 0.0).then_some(SpeedClearance {
            per_speed_s: self.clearance_per_speed_s,
            above_mps: self.clearance_above_speed_mps,
            max_m: self.clearance_speed_max_m,
            slow_m: self.clearance_slow_m,
            slow_below_mps: self.clearance_slow_below_mps,
            dt,
        })
    }

    /// Set the clearance margins and, with `repair_max_step`, the repair's step bound on `planner`.
    pub fn configure(&self, planner: &mut dyn Planner, setup: &ReplanSetup) {
        planner.set_clearance_margin(self.clearance_margin_m);
        planner.set_speed_clearance(self.speed_clearance(setup.rollout.dt));
        if self.repair_max_step {
            planner.set_max_step(max_step(setup.max_speed, setup.rollout.dt));
        }
    }

    /// The easing, smoothing and catching up every plan of `planner` gets before it is streamed,
    /// for a vehicle of `setup`; the floor of easing and smoothing is the RSEPSS d_safe +
    /// `clearance_margin_m`, and seen space bounds them as it bounds the planner's repair.
    pub fn shaping(&self, setup: &ReplanSetup, planner: &dyn Planner) -> Shaping {
        let floor = crate::flow::rsepss::RsepssConfig::default().d_safe + self.clearance_margin_m;
        Shaping {
            catch_up: self.catch_up.then_some(CatchUp { beyond_m: setup.rollout.track_tolerance, speed: setup.max_speed, accel: CATCH_UP_ACCEL, floor_m: floor, lag_s: self.catch_up_lag_s }),
            ease_in_steps: self.ease_in_steps,
            unseen_margin: planner.unseen_margin().filter(|_| self.seen_space),
            smooth: SmoothConfig {
                iterations: self.smooth_iterations,
                max_shift: self.smooth_max_shift_m,
                min_clearance: floor,
                speed: self.speed_clearance(setup.rollout.dt),
                ..Default::default()
            },
        }
    }
}
