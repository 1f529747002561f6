//! Collision prevention lets go gradually (pure): what it took off the setpoint comes back at a
//! bounded rate instead of at once.
//!
//! Collision prevention ([`crate::collision_prevention`]) is re-evaluated on every setpoint from
//! the measured state. Where an obstacle stops binding (passing it by, the vehicle drifting back,
//! a plane dropping out of range) its correction vanished in one 50 ms step: through real PX4 the
//! position setpoint then jumped up to 1.7 m forward in 0.15 s and the velocity setpoint by 1–2 m/s,
//! and PX4 flew that step as a burst of 1–1.5 m/s next to the tree that had caused the correction
//! (CI gate ID 22, the deepest contact of its flight). So the correction of the last setpoint is
//! carried into the next one, shrunk by at most `speed`·dt (position) and `accel`·dt (velocity), and
//! collision prevention then runs on the plan's setpoint plus that carry. It engages at once as
//! before (it still has the last word), it only releases at a bounded rate; the carry is dropped
//! where the plan's own setpoint jumps (a new plan from the measured state) and on holds.
use fafp_types::Vec3;

/// A plan setpoint farther than this from where the last one was heading (m) is a new start, not
/// the same path: the carried correction was made against the old one and is dropped.
pub const RESTART_M: f32 = 0.25;

#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CpRelease {
    /// Collision prevention's correction of the last setpoint: its output − the plan's setpoint.
    dp: Vec3,
    dv: Vec3,
    /// The plan's own (uncorrected) setpoint of the last step: position, velocity.
    last: Option<(Vec3, Vec3)>,
}

fn shrink(x: Vec3, step: f32) -> Vec3 {
    let n = x.norm();
    if !(n > step) || !n.is_finite() {
        Vec3::zeros()
    } else {
        x * (1.0 - step / n)
    }
}

impl CpRelease {
    /// The correction to add to the plan's setpoint (`plan` = position, velocity) before collision
    /// prevention, `dt` s after the last: the last correction shrunk by `speed`·dt and `accel`·dt.
    /// Zero rates = off (nothing carried: the correction goes at once, as without this).
    pub fn carried(&mut self, plan: (Vec3, Vec3), dt: f32, speed: f32, accel: f32) -> (Vec3, Vec3) {
        if let Some((p, v)) = self.last {
            if (plan.0 - (p + v * dt.max(0.0))).norm() > RESTART_M || !plan.0.iter().all(|x| x.is_finite()) {
                self.reset();
            }
        }
        self.last = Some(plan);
        let dp = if speed > 0.0 { shrink(self.dp, speed * dt.max(0.0)) } else { Vec3::zeros() };
        let dv = if accel > 0.0 { shrink(self.dv, accel * dt.max(0.0)) } else { Vec3::zeros() };
        (dp, dv)
    }

    /// Remember what collision prevention made of the plan's setpoint (`out` = its position and
    /// velocity) as the correction to carry.
    pub fn record(&mut self, plan: (Vec3, Vec3), out: (Vec3, Vec3)) {
        let (dp, dv) = (out.0 - plan.0, out.1 - plan.1);
        let ok = |x: &Vec3| x.iter().all(|e| e.is_finite());
        (self.dp, self.dv) = if ok(&dp) && ok(&dv) { (dp, dv) } else { (Vec3::zeros(), Vec3::zeros()) };
    }

    /// Forget everything (a hold or take-off setpoint; collision prevention off).
    pub fn reset(&mut self) {
        *self = CpRelease::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f32, y: f32) -> Vec3 {
        Vec3::new(x, y, 2.5)
    }

    #[test]
    fn a_correction_comes_back_at_the_rate_then_ends() {
        let mut r = CpRelease::default();
        let plan = |k: usize| (v(0.1 * k as f32, 0.0), Vec3::new(2.0, 0.0, 0.0));
        assert_eq!(r.carried(plan(0), 0.05, 1.0, 2.0), (Vec3::zeros(), Vec3::zeros()), "nothing to carry at first");
        // Collision prevention held the setpoint 0.8 m back and took 1.5 m/s off it.
        r.record(plan(0), (plan(0).0 - Vec3::new(0.8, 0.0, 0.0), Vec3::new(0.5, 0.0, 0.0)));
        let (dp, dv) = r.carried(plan(1), 0.05, 1.0, 2.0);
        assert!((dp.x + 0.75).abs() < 1e-5 && (dv.x + 1.4).abs() < 1e-5, "{dp:?} {dv:?}");
        // It no longer binds: what was carried in is what goes out, and shrinks again next step.
        r.record(plan(1), (plan(1).0 + dp, plan(1).1 + dv));
        let (dp, dv) = r.carried(plan(2), 0.05, 1.0, 2.0);
        assert!((dp.x + 0.70).abs() < 1e-5 && (dv.x + 1.3).abs() < 1e-5, "{dp:?} {dv:?}");
        r.record(plan(2), (plan(2).0 + dp, plan(2).1 + dv));
        let mut k = 2;
        while dp_norm(&mut r, &mut k, plan) > 0.0 {}
        assert!((16..=17).contains(&k), "0.8 m at 1 m/s: gone after 0.8 s (16 steps of 0.05 s), not {k}");
    }

    fn dp_norm(r: &mut CpRelease, k: &mut usize, plan: impl Fn(usize) -> (Vec3, Vec3)) -> f32 {
        *k += 1;
        let (dp, dv) = r.carried(plan(*k), 0.05, 1.0, 2.0);
        r.record(plan(*k), (plan(*k).0 + dp, plan(*k).1 + dv));
        dp.norm()
    }

    #[test]
    fn zero_rates_carry_nothing() {
        let mut r = CpRelease::default();
        let p = (v(0.0, 0.0), Vec3::zeros());
        r.carried(p, 0.05, 0.0, 0.0);
        r.record(p, (v(-1.0, 0.0), Vec3::new(-1.0, 0.0, 0.0)));
        assert_eq!(r.carried(p, 0.05, 0.0, 0.0), (Vec3::zeros(), Vec3::zeros()));
    }

    #[test]
    fn a_jump_of_the_plan_drops_the_carry() {
        let mut r = CpRelease::default();
        let p = (v(0.0, 0.0), Vec3::new(1.0, 0.0, 0.0));
        r.carried(p, 0.05, 1.0, 2.0);
        r.record(p, (v(-1.0, 0.0), Vec3::zeros()));
        // On its way (0.05 m on at 1 m/s): carried.
        assert!(r.carried((v(0.05, 0.0), p.1), 0.05, 1.0, 2.0).0.norm() > 0.9);
        r.record((v(0.05, 0.0), p.1), (v(-0.9, 0.0), Vec3::zeros()));
        // A new plan started 1 m to the side: the correction belonged to the old one.
        assert_eq!(r.carried((v(0.1, 1.0), p.1), 0.05, 1.0, 2.0), (Vec3::zeros(), Vec3::zeros()));
    }

    #[test]
    fn non_finite_outputs_are_not_carried() {
        let mut r = CpRelease::default();
        let p = (v(0.0, 0.0), Vec3::zeros());
        r.carried(p, 0.05, 1.0, 2.0);
        r.record(p, (Vec3::new(f32::NAN, 0.0, 0.0), Vec3::zeros()));
        assert_eq!(r.carried(p, 0.05, 1.0, 2.0), (Vec3::zeros(), Vec3::zeros()));
    }
}
