//! The setpoint the streamer sends, and the safety gate in front of it: a pure, total clamp
//! (non-finite → hold, speed/acceleration limits, geofence/altitude box).
use fafp_types::Vec3;
use serde::Serialize;

/// Where a setpoint came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Source {
    /// Position hold (pre-stream, stale inputs, no valid plan, mode lost, stop).
    Hold,
    /// Climb to the mission altitude over the hold point.
    Takeoff,
    /// Sampled from the current plan.
    Plan,
}

/// Scene ENU setpoint; yaw ENU (rad).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Setpoint {
    pub position: Vec3,
    pub velocity: Vec3,
    pub acceleration: Vec3,
    pub yaw: f32,
    pub source: Source,
}

impl Setpoint {
    pub fn hold(position: Vec3, yaw: f32) -> Self {
        Setpoint { position, velocity: Vec3::zeros(), acceleration: Vec3::zeros(), yaw, source: Source::Hold }
    }

    /// What goes on the wire: the acceleration feed-forward plus `k`·velocity in the horizontal
    /// plane, the acceleration the vehicle's linear drag (k = drag per unit mass, 1/s) will take
    /// away. PX4 feeds a setpoint's acceleration forward but leaves drag to its slow velocity
    /// integrator (MPC_XY_VEL_I_ACC), so without this the vehicle flies slower than its reference
    /// and falls behind it. `max_accel` bounds the result; holds (zero velocity) are unchanged.
    pub fn with_drag_feedforward(self, k: f32, max_accel: f32) -> Self {
        if !(k > 0.0) {
            return self;
        }
        let mut a = self.acceleration;
        a.x += k * self.velocity.x;
        a.y += k * self.velocity.y;
        let (acceleration, _) = limit(a, max_accel);
        Setpoint { acceleration, ..self }
    }
}

/// Bounds how fast the plan's acceleration feed-forward may change (m/s³), as PX4's own trajectory
/// generators bound jerk (MPC_JERK_MAX). A plan's acceleration is its second difference every 0.2 s:
/// piecewise constant, and on a slow, repaired plan it flips by several m/s² from step to step
/// (through real PX4, half of its RMS was faster than 0.3 s), which PX4 flies as tilt commands.
/// Sustained accelerations pass after `|Δa| / max_jerk`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JerkLimiter {
    /// The acceleration last sent (zero before any: the stream starts on holds).
    last: Vec3,
}

impl JerkLimiter {
    /// The acceleration to send after `dt` s (0 or non-finite `max_jerk` = unlimited).
    pub fn apply(&mut self, a: Vec3, dt: f32, max_jerk: f32) -> Vec3 {
        let d = a - self.last;
        let step = max_jerk * dt.max(0.0);
        let limited = max_jerk > 0.0 && max_jerk.is_finite() && d.iter().all(|x| x.is_finite()) && d.norm() > step;
        self.last = if limited { self.last + d * (step / d.norm()) } else { a };
        self.last
    }

    /// Start again from zero (a hold or take-off setpoint sends none).
    pub fn reset(&mut self) {
        self.last = Vec3::zeros();
    }
}

/// Limits applied to every plan-derived setpoint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Clamp {
    pub max_speed: f32,
    pub max_accel: f32,
    pub box_min: Vec3,
    pub box_max: Vec3,
}

/// What the clamp changed (counted in the status).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Clamped {
    pub non_finite: bool,
    pub speed: bool,
    pub accel: bool,
    pub fence: bool,
}

fn finite(v: &Vec3) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn limit(v: Vec3, max: f32) -> (Vec3, bool) {
    let n = v.norm();
    if n > max {
        (v * (max / n), true)
    } else {
        (v, false)
    }
}

/// Clamp `sp`: a non-finite position gives a hold at `fallback`; non-finite velocity/acceleration
/// become zero; a non-finite yaw becomes `fallback_yaw`. Position is clamped into the box and
/// velocity/acceleration components that push further out of a face the position touches are zeroed.
pub fn clamp(sp: Setpoint, c: &Clamp, fallback: Vec3, fallback_yaw: f32) -> (Setpoint, Clamped) {
    let mut out = sp;
    let mut what = Clamped::default();
    if !finite(&sp.position) {
        what.non_finite = true;
        let hold = Setpoint::hold(fallback, if fallback_yaw.is_finite() { fallback_yaw } else { 0.0 });
        return (hold, what);
    }
    if !finite(&sp.velocity) {
        what.non_finite = true;
        out.velocity = Vec3::zeros();
    }
    if !finite(&sp.acceleration) {
        what.non_finite = true;
        out.acceleration = Vec3::zeros();
    }
    if !sp.yaw.is_finite() {
        what.non_finite = true;
        out.yaw = if fallback_yaw.is_finite() { fallback_yaw } else { 0.0 };
    }
    for i in 0..3 {
        let p = out.position[i];
        if p <= c.box_min[i] {
            what.fence |= p < c.box_min[i];
            out.position[i] = c.box_min[i];
            out.velocity[i] = out.velocity[i].max(0.0);
            out.acceleration[i] = out.acceleration[i].max(0.0);
        } else if p >= c.box_max[i] {
            what.fence |= p > c.box_max[i];
            out.position[i] = c.box_max[i];
            out.velocity[i] = out.velocity[i].min(0.0);
            out.acceleration[i] = out.acceleration[i].min(0.0);
        }
    }
    (out.velocity, what.speed) = limit(out.velocity, c.max_speed);
    (out.acceleration, what.accel) = limit(out.acceleration, c.max_accel);
    (out, what)
}

/// Yaw (ENU) from `from` toward `to`; `keep` when they are (nearly) on top of each other.
pub fn yaw_toward(from: &Vec3, to: &Vec3, keep: f32) -> f32 {
    let d = to - from;
    if d.x.hypot(d.y) > 0.1 {
        d.y.atan2(d.x)
    } else {
        keep
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c() -> Clamp {
        Clamp { max_speed: 4.0, max_accel: 3.0, box_min: Vec3::new(-50.0, -50.0, 1.0), box_max: Vec3::new(50.0, 50.0, 6.0) }
    }

    fn sp(p: Vec3, v: Vec3, a: Vec3) -> Setpoint {
        Setpoint { position: p, velocity: v, acceleration: a, yaw: 0.3, source: Source::Plan }
    }

    #[test]
    fn inside_limits_untouched() {
        let s = sp(Vec3::new(1.0, 2.0, 2.5), Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.0, 1.0, 0.0));
        assert_eq!(clamp(s, &c(), Vec3::zeros(), 0.0), (s, Clamped::default()));
    }

    #[test]
    fn drag_feedforward_adds_k_times_horizontal_velocity_within_the_limit() {
        let s = sp(Vec3::new(1.0, 2.0, 2.5), Vec3::new(2.0, -1.0, 0.5), Vec3::new(0.5, 0.0, 0.0));
        let o = s.with_drag_feedforward(1.0, 10.0);
        assert_eq!((o.position, o.velocity), (s.position, s.velocity));
        assert!((o.acceleration - Vec3::new(2.5, -1.0, 0.0)).norm() < 1e-6, "{:?}", o.acceleration);
        assert_eq!(s.with_drag_feedforward(0.0, 10.0), s, "off");
        assert_eq!(Setpoint::hold(s.position, 0.0).with_drag_feedforward(1.0, 10.0).acceleration, Vec3::zeros());
        let big = sp(Vec3::zeros(), Vec3::new(8.0, 0.0, 0.0), Vec3::new(3.0, 0.0, 0.0)).with_drag_feedforward(1.0, 5.0);
        assert!((big.acceleration.norm() - 5.0).abs() < 1e-5);
        assert_eq!(s.with_drag_feedforward(f32::NAN, 10.0), s, "a non-finite gain is off");
    }

    #[test]
    fn speed_accel_fence() {
        let s = sp(Vec3::new(60.0, 0.0, 0.2), Vec3::new(10.0, 0.0, -5.0), Vec3::new(0.0, 9.0, -9.0));
        let (o, w) = clamp(s, &c(), Vec3::zeros(), 0.0);
        assert!(w.fence && w.accel && !w.speed, "outward velocity removed before the speed limit");
        assert_eq!(o.position, Vec3::new(50.0, 0.0, 1.0));
        // outward x and z velocity/acceleration removed, rest limited
        assert_eq!(o.velocity, Vec3::zeros());
        assert!((o.acceleration - Vec3::new(0.0, 3.0, 0.0)).norm() < 1e-5);
        assert!(o.velocity.norm() <= 4.0 + 1e-6 && o.acceleration.norm() <= 3.0 + 1e-6);
        let (o, w) = clamp(sp(Vec3::new(0.0, 0.0, 2.0), Vec3::new(3.0, 4.0, 0.0) * 2.0, Vec3::zeros()), &c(), Vec3::zeros(), 0.0);
        assert!(w.speed && !w.fence);
        assert!((o.velocity - Vec3::new(2.4, 3.2, 0.0)).norm() < 1e-5, "direction kept");
    }

    #[test]
    fn non_finite_is_total() {
        let nan = f32::NAN;
        let (o, w) = clamp(sp(Vec3::new(nan, 0.0, 2.0), Vec3::zeros(), Vec3::zeros()), &c(), Vec3::new(1.0, 1.0, 2.0), 0.5);
        assert!(w.non_finite);
        assert_eq!(o, Setpoint::hold(Vec3::new(1.0, 1.0, 2.0), 0.5));
        let mut s = sp(Vec3::new(0.0, 0.0, 2.0), Vec3::new(nan, 0.0, 0.0), Vec3::new(f32::INFINITY, 0.0, 0.0));
        s.yaw = nan;
        let (o, w) = clamp(s, &c(), Vec3::zeros(), 0.5);
        assert!(w.non_finite && o.velocity == Vec3::zeros() && o.acceleration == Vec3::zeros() && o.yaw == 0.5);
        // every combination of finite / non-finite fields yields a finite setpoint inside the box
        for mask in 0..16u32 {
            let pick = |b: u32, v: f32| if mask & (1 << b) != 0 { nan } else { v };
            let s = Setpoint { position: Vec3::new(pick(0, 3.0), 0.0, 2.0), velocity: Vec3::new(pick(1, 9.0), 0.0, 0.0), acceleration: Vec3::new(0.0, pick(2, 9.0), 0.0), yaw: pick(3, 1.0), source: Source::Plan };
            let (o, _) = clamp(s, &c(), Vec3::new(0.0, 0.0, 2.0), f32::NAN);
            assert!(finite(&o.position) && finite(&o.velocity) && finite(&o.acceleration) && o.yaw.is_finite(), "{mask}");
            assert!(o.velocity.norm() <= 4.0 + 1e-5 && o.acceleration.norm() <= 3.0 + 1e-5);
        }
    }

    #[test]
    fn yaw_toward_target() {
        assert!((yaw_toward(&Vec3::zeros(), &Vec3::new(0.0, 5.0, 0.0), 0.0) - std::f32::consts::FRAC_PI_2).abs() < 1e-6);
        assert_eq!(yaw_toward(&Vec3::zeros(), &Vec3::new(0.0, 0.0, 5.0), 0.7), 0.7);
    }

    #[test]
    fn jerk_limiter_slews_and_passes_what_lasts() {
        let mut j = JerkLimiter::default();
        j.reset();
        let a = Vec3::new(4.0, 0.0, 0.0);
        let first = j.apply(a, 0.05, 8.0);
        assert!((first.x - 0.4).abs() < 1e-5, "{first:?}");
        let mut last = first;
        for _ in 0..20 {
            last = j.apply(a, 0.05, 8.0);
        }
        assert!((last - a).norm() < 1e-5, "a sustained acceleration passes: {last:?}");
        // An alternating ±4 m/s² every 0.2 s comes out within ±1.6 m/s².
        let mut peak = 0.0f32;
        for k in 0..80 {
            let s = if (k / 4) % 2 == 0 { 4.0 } else { -4.0 };
            peak = peak.max(j.apply(Vec3::new(0.0, s, 0.0), 0.05, 8.0).y.abs());
        }
        assert!(peak <= 4.0 + 1e-4);
        let mut k = JerkLimiter::default();
        assert_eq!(k.apply(a, 0.05, 0.0), a, "0 = unlimited");
    }
}
