//! Flying a plan the way a multicopter behind PX4 does (pure), for the benchmark's
//! `--as-flown --tracking`: each plan's executable prefix goes through PX4's position and velocity
//! loops, a lagged acceleration response and linear drag instead of being executed exactly, so the
//! tracking error and lag reach the collision check and the next replan as they do in flight. It
//! samples a plan as `companion run`'s streamer does and starts each replan where flight does
//! (`fafp_plan::execution`).
use fafp_plan::execution::sample_waypoints;
use fafp_types::vehicle::UavState;
use fafp_types::Vec3;

/// A multicopter behind PX4's position and velocity loops (PX4 v1.16 defaults, the SIH quadrotor),
/// streamed a plan as `companion run` streams it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackingModel {
    /// MPC_XY_P / MPC_Z_P (1/s).
    pub position_gain: [f32; 2],
    /// MPC_XY_VEL_P_ACC / MPC_Z_VEL_P_ACC (m/s² per m/s).
    pub velocity_gain: [f32; 2],
    /// MPC_XY_VEL_I_ACC / MPC_Z_VEL_I_ACC (m/s² per m).
    pub velocity_integral: [f32; 2],
    /// Linear drag per mass (1/s): SIH_KDV / SIH_MASS.
    pub drag: f32,
    /// The streamer's acceleration feed-forward against drag (`setpoint.drag_feedforward_per_s`).
    pub drag_feedforward: f32,
    /// First-order lag (s) from commanded to flown acceleration (attitude loop and motors).
    pub response_s: f32,
    /// The stream samples the plan this far ahead (`setpoint.lead_s`).
    pub lead_s: f32,
    /// Horizontal acceleration limit (m/s²): the 45° tilt limit (MPC_TILTMAX_AIR).
    pub max_accel: f32,
    /// Integration step (s).
    pub step_s: f32,
}

impl TrackingModel {
    /// PX4 v1.16's defaults on the SIH quadrotor (1 kg, SIH_KDV 1 N/(m/s)) and `companion run`'s
    /// streamer defaults. The response lag lumps the attitude loop, the 0.05 s motor lag and PX4's
    /// 0.06 s setpoint pipeline (sitl_harness/params.py).
    pub fn px4() -> Self {
        TrackingModel { position_gain: [0.95, 1.0], velocity_gain: [1.8, 4.0], velocity_integral: [0.4, 2.0], drag: 1.0, drag_feedforward: 1.0, response_s: 0.15, lead_s: 0.1, max_accel: 9.81, step_s: 0.01 }
    }
}

/// The vehicle flown by a [`TrackingModel`]: what it carries from one plan to the next (the velocity
/// integrator and the acceleration it is flying).
#[derive(Clone, Debug)]
pub struct Tracker {
    pub model: TrackingModel,
    integral: Vec3,
    accel: Vec3,
}

impl Tracker {
    pub fn new(model: TrackingModel) -> Self {
        Tracker { model, integral: Vec3::zeros(), accel: Vec3::zeros() }
    }

    /// Flies `steps` plan steps of `dt` from `uav` (its true state) along `plan` (the start the plan
    /// was made from, then its waypoints every `dt`), streamed as `companion run` does (sampled
    /// `lead_s` ahead). `on_step(k, from, to)` sees the flown path of each step. `uav` ends at the
    /// flown state.
    pub fn fly(&mut self, uav: &mut UavState, plan: &[Vec3], dt: f32, steps: usize, mut on_step: impl FnMut(usize, &Vec3, &Vec3)) {
        let m = self.model;
        let sub = ((dt / m.step_s.max(1e-4)).round() as usize).max(1);
        let h = dt / sub as f32;
        let (mut p, mut v) = (uav.position, uav.velocity);
        for k in 0..steps {
            let from = p;
            for i in 0..sub {
                let t = k as f32 * dt + i as f32 * h;
                let (ps, vs, as_) = if plan.len() >= 2 { sample_waypoints(plan, dt, ((t + m.lead_s) / dt) as f64) } else { (plan.first().copied().unwrap_or(p), Vec3::zeros(), Vec3::zeros()) };
                let a_ff = as_ + vs * m.drag_feedforward;
                let mut cmd = Vec3::zeros();
                for (axis, g) in [(0usize, 0usize), (1, 0), (2, 1)] {
                    let u = vs[axis] + m.position_gain[g] * (ps[axis] - p[axis]);
                    let e = u - v[axis];
                    self.integral[axis] += e * h;
                    cmd[axis] = a_ff[axis] + m.velocity_gain[g] * e + m.velocity_integral[g] * self.integral[axis];
                }
                let xy = cmd.x.hypot(cmd.y);
                if xy > m.max_accel {
                    cmd.x *= m.max_accel / xy;
                    cmd.y *= m.max_accel / xy;
                }
                self.accel += (cmd - self.accel) * (h / (m.response_s + h));
                let a = self.accel - v * m.drag;
                v += a * h;
                p += v * h;
            }
            on_step(k, &from, &p);
        }
        uav.acceleration = self.accel - v * m.drag;
        uav.position = p;
        uav.velocity = v;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(v: f32, n: usize) -> Vec<Vec3> {
        (0..n).map(|k| Vec3::new(v * 0.2 * k as f32, 0.0, 2.5)).collect()
    }

    #[test]
    fn the_vehicle_lags_then_settles_onto_a_line_and_does_not_jump() {
        let plan = line(3.0, 65);
        let mut uav = UavState { position: plan[0], velocity: Vec3::new(3.0, 0.0, 0.0), acceleration: Vec3::zeros() };
        let mut tr = Tracker::new(TrackingModel::px4());
        let mut worst = 0.0f32;
        let lead = 3.0 * tr.model.lead_s;
        tr.fly(&mut uav, &plan, 0.2, 40, |k, _, q| {
            if k > 20 {
                worst = worst.max((q.x - 0.6 * (k + 1) as f32 - lead).abs());
            }
        });
        assert!(worst < 0.1, "settled onto the plan as streamed (lead_s ahead) on a 3 m/s line: {worst}");
        assert!((uav.velocity.x - 3.0).abs() < 0.2, "{:?}", uav.velocity);
        // A plan whose first waypoint is 5 m away: the vehicle flies toward it, it is not put there.
        let mut jump = line(1.0, 10);
        for q in jump.iter_mut().skip(1) {
            q.y += 5.0;
        }
        let mut uav = UavState { position: jump[0], velocity: Vec3::zeros(), acceleration: Vec3::zeros() };
        let mut step = 0.0f32;
        Tracker::new(TrackingModel::px4()).fly(&mut uav, &jump, 0.2, 1, |_, a, b| step = (b - a).norm());
        assert!(step < 1.0, "one 0.2 s step: {step} m");
    }
}
