//! Time parameterisation of a geometric path into H waypoints at Δt that a double integrator with
//! the mission's speed and acceleration limits can fly, and the check that they can.
//!
//! Three stages: (1) a speed profile along the path from its curvature (lateral acceleration) and a
//! backward braking pass; (2) path progress s(t) that tracks a reference progress s_ref(t) (where
//! the target-following schedule wants the UAV to be) under that profile; (3) a discrete
//! double-integrator tracker of the resulting on-path reference that clamps acceleration and speed
//! exactly, so the output is feasible by construction and stays on the path wherever the reference
//! itself is feasible (it leaves the path only to absorb an initial velocity mismatch).
use fafp_types::Vec3;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DynLimits {
    pub max_speed: f32,
    pub max_accel: f32,
    pub dt: f32,
    pub horizon: usize,
}

/// Resampling step of the path for the speed profile (m).
const DS: f32 = 0.1;
/// Fractions of the limits the reference may use; the rest is left to the tracker, which clamps
/// to the exact limits. Chosen on the training pool (episode seed 0) by the share of replans at
/// which the expert's own rollout is within 8 m of the target (docs/TRAINING.md, "The expert on
/// v2"): 0.6 / 0.5 made it brake into every turn of the v2 forests and lose sprinting targets.
const SPEED_USE: f32 = 0.95;
const LATERAL_USE: f32 = 0.9;
const TANGENTIAL_USE: f32 = 0.8;
/// Time constants (s) with which progress and position errors are corrected.
const PROGRESS_TC: f32 = 1.0;
const TRACK_TC: f32 = 0.4;

/// Uniform arc-length resampling (spacing `ds`, last point kept).
pub fn resample(path: &[Vec3], ds: f32) -> Vec<Vec3> {
    let mut out = vec![];
    let Some(first) = path.first() else { return out };
    out.push(*first);
    let mut carry = 0.0f32;
    for w in path.windows(2) {
        let l = (w[1] - w[0]).norm();
        if l < 1e-9 {
            continue;
        }
        let mut s = ds - carry;
        while s <= l {
            out.push(w[0] + (w[1] - w[0]) * (s / l));
            s += ds;
        }
        carry = l - (s - ds);
    }
    if let Some(last) = path.last() {
        if out.last().is_some_and(|p| (p - last).norm() > 1e-4) {
            out.push(*last);
        }
    }
    out
}

/// Menger curvature through three points.
fn curvature(a: &Vec3, b: &Vec3, c: &Vec3) -> f32 {
    let (ab, bc, ca) = ((b - a).norm(), (c - b).norm(), (a - c).norm());
    let area2 = (b - a).cross(&(c - a)).norm();
    if ab * bc * ca < 1e-9 {
        0.0
    } else {
        2.0 * area2 / (ab * bc * ca)
    }
}

/// Point of the resampled path at arc length s (linear between samples).
fn at(pts: &[Vec3], s: f32) -> Vec3 {
    let k = (s / DS).floor().max(0.0) as usize;
    if k + 1 >= pts.len() {
        return *pts.last().unwrap_or(&Vec3::zeros());
    }
    let u = (s / DS - k as f32).clamp(0.0, 1.0);
    pts[k] * (1.0 - u) + pts[k + 1] * u
}

/// Speed profile value at arc length s.
fn prof_at(prof: &[f32], s: f32) -> f32 {
    let k = ((s / DS).round().max(0.0) as usize).min(prof.len().saturating_sub(1));
    prof.get(k).copied().unwrap_or(0.0)
}

/// H waypoints p_1..p_H following `path` (which starts at the UAV position `p0`) on the progress
/// schedule `s_ref` (H + 1 arc lengths, s_ref[0] = 0), starting with velocity `v0`.
pub fn parameterise(path: &[Vec3], s_ref: &[f32], p0: &Vec3, v0: &Vec3, lim: &DynLimits) -> Vec<Vec3> {
    let pts = resample(path, DS);
    let n = pts.len();
    let total = DS * (n.saturating_sub(2)) as f32 + if n >= 2 { (pts[n - 1] - pts[n - 2]).norm() } else { 0.0 };
    // (1) speed profile: curvature limit (κ over ±0.3 m so a kink reads as a tight turn), braking
    // to rest at the path end.
    let (a_lat, a_tan) = (LATERAL_USE * lim.max_accel, TANGENTIAL_USE * lim.max_accel);
    let v_cap = SPEED_USE * lim.max_speed;
    let w = 3usize;
    let mut prof: Vec<f32> = (0..n)
        .map(|k| {
            if k < w || k + w >= n {
                return v_cap;
            }
            let kappa = curvature(&pts[k - w], &pts[k], &pts[k + w]);
            if kappa > 1e-6 {
                v_cap.min((a_lat / kappa).sqrt())
            } else {
                v_cap
            }
        })
        .collect();
    if let Some(last) = prof.last_mut() {
        *last = 0.0;
    }
    for k in (0..n.saturating_sub(1)).rev() {
        prof[k] = prof[k].min((prof[k + 1] * prof[k + 1] + 2.0 * a_tan * DS).sqrt());
    }
    // (2) progress along the path.
    let dt = lim.dt;
    let tangent = if n >= 2 { (pts[1] - pts[0]).normalize() } else { Vec3::zeros() };
    let mut s = 0.0f32;
    let mut sd = v0.dot(&tangent).clamp(0.0, prof_at(&prof, 0.0));
    let mut q = Vec::with_capacity(lim.horizon + 1);
    q.push(*p0);
    for i in 1..=lim.horizon {
        let r_prev = s_ref.get(i - 1).copied().unwrap_or(total);
        let r_now = s_ref.get(i).copied().unwrap_or(r_prev);
        let cmd = (r_now - r_prev) / dt + (r_prev - s) / PROGRESS_TC;
        let lim_v = prof_at(&prof, s).min(prof_at(&prof, s + sd * dt));
        sd = cmd.clamp(sd - a_tan * dt, sd + a_tan * dt).clamp(0.0, lim_v.max(0.0));
        s = (s + sd * dt).min(total);
        q.push(at(&pts, s));
    }
    // (3) exact-limit double-integrator tracking of the on-path reference q_1..q_H.
    let (mut p, mut v) = (*p0, *v0);
    let mut out = Vec::with_capacity(lim.horizon);
    for i in 1..=lim.horizon {
        let v_des = (q[i] - q[i - 1]) / dt + (q[i - 1] - p) / TRACK_TC;
        let mut a = (v_des - v) / dt;
        if a.norm() > lim.max_accel {
            a *= lim.max_accel / a.norm();
        }
        let mut vn = v + a * dt;
        // Projection onto the speed ball never increases |Δv| (v is inside it), so the
        // acceleration limit still holds after this clamp.
        if vn.norm() > lim.max_speed {
            vn *= lim.max_speed / vn.norm();
        }
        v = vn;
        p += v * dt;
        out.push(p);
    }
    out
}

/// Finite-difference speed and acceleration of `waypoints` flown from (`p0`, `v0`) — the same
/// differences the rollout uses for the UAV state — within the limits (0.1 % tolerance).
pub fn check_dynamics(p0: &Vec3, v0: &Vec3, waypoints: &[Vec3], lim: &DynLimits) -> std::result::Result<(), String> {
    if waypoints.len() != lim.horizon {
        return Err(format!("{} waypoints, expected {}", waypoints.len(), lim.horizon));
    }
    let (mut prev, mut v_prev) = (*p0, *v0);
    for (i, p) in waypoints.iter().enumerate() {
        if !p.iter().all(|x| x.is_finite()) {
            return Err(format!("waypoint {i} not finite"));
        }
        let v = (p - prev) / lim.dt;
        let a = (v - v_prev) / lim.dt;
        if v.norm() > lim.max_speed * 1.001 + 1e-4 {
            return Err(format!("speed {:.3} m/s at step {} > {}", v.norm(), i + 1, lim.max_speed));
        }
        if a.norm() > lim.max_accel * 1.001 + 1e-3 {
            return Err(format!("acceleration {:.3} m/s² at step {} > {}", a.norm(), i + 1, lim.max_accel));
        }
        prev = *p;
        v_prev = v;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const LIM: DynLimits = DynLimits { max_speed: 4.0, max_accel: 5.0, dt: 0.2, horizon: 64 };

    fn schedule(speed: f32) -> Vec<f32> {
        (0..=64).map(|i| speed * i as f32 * 0.2).collect()
    }

    #[test]
    fn respects_limits_and_gives_64_waypoints() {
        // An L-shaped path with a sharp corner, a schedule faster than the speed limit, and an
        // initial velocity pointing the wrong way.
        let path = vec![Vec3::zeros(), Vec3::new(10.0, 0.0, 0.0), Vec3::new(10.0, 30.0, 0.0), Vec3::new(-20.0, 30.0, 0.0)];
        for (v0, speed) in [(Vec3::zeros(), 2.0), (Vec3::new(0.0, -3.5, 0.0), 6.0), (Vec3::new(3.9, 0.0, 0.0), 0.5)] {
            let wp = parameterise(&path, &schedule(speed), &Vec3::zeros(), &v0, &LIM);
            assert_eq!(wp.len(), 64);
            check_dynamics(&Vec3::zeros(), &v0, &wp, &LIM).unwrap();
        }
    }

    #[test]
    fn follows_a_feasible_schedule_on_the_path() {
        // Straight path, feasible 2 m/s schedule from rest: progress converges onto the schedule.
        let path = vec![Vec3::zeros(), Vec3::new(40.0, 0.0, 0.0)];
        let wp = parameterise(&path, &schedule(2.0), &Vec3::zeros(), &Vec3::zeros(), &LIM);
        assert!(wp.iter().all(|p| p.y.abs() < 1e-4 && p.z.abs() < 1e-4));
        assert!((wp[63].x - 25.6).abs() < 1.0, "end {}", wp[63].x);
        // Corner: the trajectory cuts it by little (it slows down for the turn).
        let path = vec![Vec3::zeros(), Vec3::new(10.0, 0.0, 0.0), Vec3::new(10.0, 20.0, 0.0)];
        let wp = parameterise(&path, &schedule(2.0), &Vec3::zeros(), &Vec3::zeros(), &LIM);
        let seg = |p: &Vec3, a: &Vec3, b: &Vec3| {
            let ab = b - a;
            let t = ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
            (a + ab * t - p).norm()
        };
        let off = wp.iter().map(|p| seg(p, &path[0], &path[1]).min(seg(p, &path[1], &path[2]))).fold(0.0f32, f32::max);
        assert!(off < 0.3, "left the path by {off}");
        check_dynamics(&Vec3::zeros(), &Vec3::zeros(), &wp, &LIM).unwrap();
    }

    #[test]
    fn rejects_infeasible_waypoints() {
        let wp: Vec<Vec3> = (1..=64).map(|i| Vec3::new(i as f32, 0.0, 0.0)).collect(); // 5 m/s
        assert!(check_dynamics(&Vec3::zeros(), &Vec3::zeros(), &wp, &LIM).is_err());
        assert!(check_dynamics(&Vec3::zeros(), &Vec3::zeros(), &wp[..10], &LIM).is_err());
    }
}
