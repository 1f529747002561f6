//! Integral correction of the autopilot's steady offset from the setpoints it is sent.
//!
//! PX4's position loop settles where its velocity loop believes the vehicle is still. An error u in
//! EKF2's velocity estimate (real PX4 v1.16 SIH: 0.20–0.27 m/s std, correlated over about 2.4 s,
//! docs/results/px4_estimator_error) therefore holds the vehicle about u / MPC_XY_P off its setpoint,
//! and the offset wanders as u does: hovering real PX4 drifted 0.3–0.9 m around a still setpoint,
//! into trunks beside it that the forward lidar did not see. The offset shows in the position PX4
//! reports, so the streamer integrates it and shifts the position it sends the other way; the vehicle
//! then sits on the plan. Horizontal only (the vertical loop has its own), bounded, and reset whenever
//! the stream is not on a plan or a hold.
use fafp_types::Vec3;

/// The gains: `integral` (1/s) on the offset's integral, `proportional` (dimensionless) on the offset
/// itself — which stiffens PX4's position loop to MPC_XY_P·(1 + proportional) — and `max` (m), the
/// bound of the whole shift.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Gains {
    pub integral: f32,
    pub proportional: f32,
    pub max: f32,
}

impl Gains {
    /// Both gains zero: the correction never shifts a setpoint, so the streamer skips it.
    pub fn is_off(&self) -> bool {
        self.integral <= 0.0 && self.proportional <= 0.0
    }
}

#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct OffsetCorrection {
    /// The integral part of the shift (m; z stays 0).
    integral: Vec3,
    /// The shift last returned.
    shift: Vec3,
}

impl OffsetCorrection {
    /// The shift to add after `dt` s in which the vehicle was measured at `measured` while it should
    /// have been at `wanted`: `proportional`·(wanted − measured) plus an integral that grows by
    /// `integral`·(wanted − measured)·dt, both within `max` (m). `active` false (collision prevention
    /// holds the vehicle off the plan on purpose) keeps the integral and sends it alone; a non-finite
    /// input does the same.
    pub fn update(&mut self, wanted: Vec3, measured: Vec3, dt: f32, g: Gains, active: bool) -> Vec3 {
        let mut e = wanted - measured;
        e.z = 0.0;
        let bound = |s: Vec3| if s.norm() > g.max { s * (g.max / s.norm()) } else { s };
        self.shift = if active && dt > 0.0 && e.iter().all(|x| x.is_finite()) {
            self.integral = bound(self.integral + e * (g.integral.max(0.0) * dt));
            bound(self.integral + e * g.proportional.max(0.0))
        } else {
            self.integral
        };
        self.shift
    }

    pub fn shift(&self) -> Vec3 {
        self.shift
    }

    pub fn reset(&mut self) {
        *self = OffsetCorrection::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// PX4's position loop as a first-order lag toward (setpoint + its own offset) — the offset a
    /// velocity-estimate error leaves — converges onto the plan with the correction, and not without.
    #[test]
    fn a_steady_autopilot_offset_is_taken_out_and_the_shift_stays_bounded() {
        let (dt, kp, offset) = (0.05f32, 0.95f32, Vec3::new(0.35, -0.2, 0.0));
        let wanted = Vec3::new(3.0, 4.0, 2.5);
        let g = |integral, proportional| Gains { integral, proportional, max: 0.8 };
        // Off: the whole offset; integral: none left; proportional 1: half of it.
        for (gains, expect_err) in [(g(0.0, 0.0), offset.norm()), (g(0.5, 0.0), 0.0), (g(0.0, 1.0), offset.norm() / 2.0)] {
            let mut c = OffsetCorrection::default();
            let mut p = wanted;
            for _ in 0..(30.0 / dt) as usize {
                let sent = wanted + c.update(wanted, p, dt, gains, true);
                p += (sent + offset - p) * (kp * dt);
            }
            assert!(((p - wanted).norm() - expect_err).abs() < 0.02, "{gains:?}: off by {}", (p - wanted).norm());
        }
        let mut c = OffsetCorrection::default();
        for _ in 0..1000 {
            c.update(Vec3::new(10.0, 0.0, 5.0), Vec3::zeros(), 0.05, g(0.5, 1.0), true);
        }
        assert!((c.shift().norm() - 0.8).abs() < 1e-5 && c.shift().z == 0.0);
        // Held off on purpose: the integral alone, unchanged.
        let held = c.update(Vec3::new(-10.0, 0.0, 0.0), Vec3::zeros(), 0.05, g(0.5, 1.0), false);
        assert!((held.norm() - 0.8).abs() < 1e-5 && held.x > 0.0);
        c.update(Vec3::new(f32::NAN, 0.0, 0.0), Vec3::zeros(), 0.05, g(0.5, 1.0), true);
        assert!(c.shift().iter().all(|x| x.is_finite()));
        c.reset();
        assert_eq!(c.shift(), Vec3::zeros());
    }
}
