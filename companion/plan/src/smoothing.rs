//! Clearance-preserving smoothing of a plan, and its easing in from the velocity being flown, for a
//! real vehicle: [`Shaping`] is what `companion run` applies to every plan. The benchmark executes
//! plans as sampled, as the paper does, unless asked to fly them shaped (`companion bench --as-flown`).
//!
//! Why: the sampled plans are kinematically rough. Over the first 8 segments (dt 0.2 s) of each FCITL
//! plan the second differences were 2.0–5.8 m/s² RMS per flight (peaks near 19), against a vehicle
//! that lags its velocity setpoint by ≈ 0.3 s. A plan's first segment also need not continue the
//! vehicle's velocity, so every replan stepped the velocity setpoint. The vehicle drifted 0.3–0.8 m
//! off each 0.8 s prefix (docs/results/benchmarks_history.md, "Benchmark v1: where contacts come from, and FCITL tracking").
//!
//! What: a few gradient steps on the summed squared second differences (acceleration·dt²) of
//! `[p₋₁, p₀, q₁ … q_H]`. Here p₀ is the fixed start and p₋₁ = p₀ − v₀·dt makes the first segment
//! continue the measured velocity. A point's move is kept only if it leaves its clearance at least
//! min(its clearance before, `min_clearance`), so a smoothed point is never closer than d_safe to the
//! obstacle model unless the plan already was. It also stays within `max_shift` of the planned point,
//! so the plan's intent (which side of a tree) is kept.
use crate::catch_up::CatchUp;
use crate::observe::Observation;
use crate::safety::clearance::{self, Clearance, Geometry};
use crate::safety::seen_space::SeenSpace;
use fafp_types::speed_clearance::{self, SpeedClearance};
use fafp_types::Vec3;

/// How a plan is shaped before it is flown: eased in from the start velocity, then smoothed. One
/// definition for `companion run` and for the benchmark's `--as-flown` rows.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Shaping {
    /// The first this-many waypoints eased in from the start velocity ([`ease_in`]; 0 = off).
    pub ease_in_steps: usize,
    /// [`smooth`] (`iterations` 0 = off); its `min_clearance` is also the easing's floor.
    pub smooth: SmoothConfig,
    /// Last, the plan retimed along its own path while the target is far ([`crate::catch_up`]).
    pub catch_up: Option<CatchUp>,
    /// The planner's unseen-space margin ([`fafp_types::planner::Planner::unseen_margin`]): with
    /// views in the observation, the edge of seen space counts as a surface for the floors above,
    /// as it does for the planner's repair, so shaping never moves a waypoint farther out of what
    /// the sensor has seen (a 0.8 m smoothing shift took prefixes out of it in flight). None: only
    /// obstacles count.
    pub unseen_margin: Option<f32>,
}

impl Shaping {
    pub fn is_off(&self) -> bool {
        self.ease_in_steps == 0 && self.smooth.iterations == 0 && self.catch_up.is_none()
    }

    /// `traj` = the plan's H waypoints after `obs.uav`'s position, in `obs`'s ego frame, `dt` apart.
    /// The obstacle model (the one the flow planners' repair uses, with seen space when
    /// `unseen_margin` is set and `obs` has views) is built only when something is on.
    pub fn apply(&self, traj: Vec<Vec3>, obs: &Observation, dt: f32) -> Vec<Vec3> {
        if self.is_off() {
            return traj;
        }
        let (p0, v0) = (obs.uav.position, obs.uav.velocity);
        let target = obs.history.last().copied().unwrap_or(p0);
        let obstacles = clearance::build(&obs.obstacles, -obs.frame.origin.z, Geometry::default());
        let floor = self.smooth.min_clearance;
        let seen = match self.unseen_margin {
            Some(m) if !obs.views.is_empty() => Some(SeenSpace::new(obstacles.as_ref(), &obs.views, p0, m, floor - m)),
            _ => None,
        };
        let model: &dyn Clearance = match &seen {
            Some(s) => s,
            None => obstacles.as_ref(),
        };
        let eased = ease_in(&traj, p0, v0, dt, self.ease_in_steps, model, floor);
        let shaped = smooth(&eased, p0, v0, dt, model, &self.smooth);
        match &self.catch_up {
            Some(c) => c.apply(shaped, p0, v0, dt, target, model),
            None => shaped,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SmoothConfig {
    /// Gradient steps; 0 = off.
    pub iterations: usize,
    /// Step on the 4th-difference gradient; stable below 1/8.
    pub step: f32,
    /// Clearance a move may not cross below (m); the RSEPSS d_safe.
    pub min_clearance: f32,
    /// Largest distance a waypoint may end from where the planner put it (m).
    pub max_shift: f32,
    /// Each waypoint's floor grows by the speed it is planned at, as the planner's repair does
    /// ([`SpeedClearance`]): smoothing does not straighten a fast plan back toward the trees it passes.
    pub speed: Option<SpeedClearance>,
}

impl Default for SmoothConfig {
    fn default() -> Self {
        SmoothConfig { iterations: 0, step: 0.1, min_clearance: 0.6, max_shift: 0.5, speed: None }
    }
}

/// `traj` = H waypoints at t0 + k·dt (k = 1..H) after the start `p0` moving at `v0`; same frame as
/// `model`. Returns the smoothed H waypoints (the input unchanged when iterations = 0).
pub fn smooth(traj: &[Vec3], p0: Vec3, v0: Vec3, dt: f32, model: &dyn Clearance, cfg: &SmoothConfig) -> Vec<Vec3> {
    let h = traj.len();
    if cfg.iterations == 0 || h < 2 || !(dt > 0.0) {
        return traj.to_vec();
    }
    // pts[0] = p₋₁, pts[1] = p₀ (both fixed), pts[2..] = q₁..q_H.
    let mut pts = Vec::with_capacity(h + 2);
    pts.push(p0 - v0 * dt);
    pts.push(p0);
    pts.extend_from_slice(traj);
    let clear = |q: &Vec3| model.nearest(q).map_or(f32::INFINITY, |(d, _)| d);
    let floor = speed_clearance::extra(cfg.speed.as_ref(), traj, p0).into_iter().map(|e| cfg.min_clearance + e).collect::<Vec<_>>();
    let n = pts.len();
    let mut acc = vec![Vec3::zeros(); n];
    for _ in 0..cfg.iterations {
        // a_k for interior k; the free end has none.
        for k in 1..n - 1 {
            acc[k] = pts[k - 1] - pts[k] * 2.0 + pts[k + 1];
        }
        acc[0] = Vec3::zeros();
        acc[n - 1] = Vec3::zeros();
        let old = pts.clone();
        for j in 2..n {
            // ∂/∂p_j of ½Σ|a_k|² = a_{j-1} − 2a_j + a_{j+1}.
            let next = if j + 1 < n { acc[j + 1] } else { Vec3::zeros() };
            let g = acc[j - 1] - acc[j] * 2.0 + next;
            let mut q = old[j] - g * cfg.step;
            let from_plan = q - traj[j - 2];
            if from_plan.norm() > cfg.max_shift {
                q = traj[j - 2] + from_plan * (cfg.max_shift / from_plan.norm());
            }
            let before = clear(&old[j]);
            if q.iter().all(|v| v.is_finite()) && clear(&q) >= before.min(floor[j - 2]) {
                pts[j] = q;
            }
        }
    }
    pts.split_off(2)
}

/// Ease a new plan in from the velocity being flown. Its first `steps` waypoints are replaced by a
/// cubic Hermite curve from the start `p0` moving at `v0` to waypoint `steps` moving at the plan's
/// own velocity there, so the streamed velocity is continuous at the replan instead of stepping to
/// the new plan's first segment. A velocity step is what a flight controller turns into tracking
/// error: PX4 v1.16 SIH saw steps of up to 4 m/s within one 50 ms setpoint at replans, and a
/// cross-track error p95 of 0.8 m (docs/BENCHMARKS.md, "Flying through real PX4"). The curve is
/// taken only if every replaced waypoint keeps a clearance of at least min(the plan's own there,
/// `min_clearance`); otherwise the plan is returned unchanged. `traj` = H waypoints at k·dt
/// (k = 1..H) after `p0`, the same frame as `model`.
pub fn ease_in(traj: &[Vec3], p0: Vec3, v0: Vec3, dt: f32, steps: usize, model: &dyn Clearance, min_clearance: f32) -> Vec<Vec3> {
    let h = traj.len();
    if steps == 0 || h < steps + 1 || !(dt > 0.0) || !v0.iter().all(|x| x.is_finite()) {
        return traj.to_vec();
    }
    let clear = |q: &Vec3| model.nearest(q).map_or(f32::INFINITY, |(d, _)| d);
    // Waypoint `steps` (index steps − 1) and the plan's central-difference velocity there.
    let end = traj[steps - 1];
    let before = if steps >= 2 { traj[steps - 2] } else { p0 };
    let v_end = (traj[steps] - before) / (2.0 * dt);
    let t = steps as f32 * dt;
    let mut out = traj.to_vec();
    for (k, q) in out.iter_mut().take(steps - 1).enumerate() {
        let s = (k + 1) as f32 / steps as f32;
        let (s2, s3) = (s * s, s * s * s);
        let b = p0 * (2.0 * s3 - 3.0 * s2 + 1.0) + v0 * (t * (s3 - 2.0 * s2 + s)) + end * (3.0 * s2 - 2.0 * s3) + v_end * (t * (s3 - s2));
        if !b.iter().all(|x| x.is_finite()) || clear(&b) < clear(q).min(min_clearance) {
            return traj.to_vec();
        }
        *q = b;
    }
    out
}

/// Root-mean-square second difference / dt² (m/s²) of `[p₀, traj…]`: how jagged a plan is.
pub fn rms_acceleration(traj: &[Vec3], p0: Vec3, dt: f32) -> f32 {
    let pts: Vec<Vec3> = std::iter::once(p0).chain(traj.iter().copied()).collect();
    if pts.len() < 3 {
        return 0.0;
    }
    let s: f32 = pts.windows(3).map(|w| (w[0] - w[1] * 2.0 + w[2]).norm_squared()).sum();
    (s / (pts.len() - 2) as f32).sqrt() / (dt * dt)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::safety::clearance::{Cylinders, Points};
    use crate::safety::cylinder_fit::Cylinder;
    use fafp_types::rng::Rng;
    use fafp_types::ego::EgoFrame;
    use fafp_types::planner::SensorView;
    use fafp_types::vehicle::{Limits, UavState};

    fn jagged(rng: &mut Rng) -> Vec<Vec3> {
        (1..=32).map(|k| Vec3::new(0.6 * k as f32, 0.15 * rng.normal() as f32, 0.05 * rng.normal() as f32)).collect()
    }

    #[test]
    fn smoother_plans_continue_the_start_velocity() {
        let mut rng = Rng::new(5);
        let t = jagged(&mut rng);
        let cfg = SmoothConfig { iterations: 30, ..Default::default() };
        let none = Points(&[]);
        let s = smooth(&t, Vec3::zeros(), Vec3::new(3.0, 0.0, 0.0), 0.2, &none, &cfg);
        let (a0, a1) = (rms_acceleration(&t, Vec3::zeros(), 0.2), rms_acceleration(&s, Vec3::zeros(), 0.2));
        assert!(a1 < 0.5 * a0, "acceleration rms {a0} -> {a1}");
        assert!(s.iter().zip(&t).all(|(a, b)| (a - b).norm() <= cfg.max_shift + 1e-5));
        let off = smooth(&t, Vec3::zeros(), Vec3::zeros(), 0.2, &none, &SmoothConfig::default());
        assert_eq!(off, t, "0 iterations = unchanged");
    }

    /// Flying +x at 2 m/s; the new plan turns to +y at once from the same start.
    fn turn() -> (Vec<Vec3>, Vec3) {
        ((1..=16).map(|k| Vec3::new(0.0, 0.4 * k as f32, 0.0)).collect(), Vec3::new(2.0, 0.0, 0.0))
    }

    /// Largest change of segment velocity along `[p0, traj…]`, including from `v0` into the first.
    fn largest_step(traj: &[Vec3], p0: Vec3, v0: Vec3, dt: f32) -> f32 {
        let mut v = vec![v0];
        let pts: Vec<Vec3> = std::iter::once(p0).chain(traj.iter().copied()).collect();
        v.extend(pts.windows(2).map(|w| (w[1] - w[0]) / dt));
        v.windows(2).map(|w| (w[1] - w[0]).norm()).fold(0.0, f32::max)
    }

    #[test]
    fn an_eased_plan_starts_with_the_velocity_being_flown() {
        let (new, v0) = turn();
        let none = Points(&[]);
        let e = ease_in(&new, Vec3::zeros(), v0, 0.2, 3, &none, 0.6);
        let (before, after) = (largest_step(&new, Vec3::zeros(), v0, 0.2), largest_step(&e, Vec3::zeros(), v0, 0.2));
        assert!(after < 0.7 * before, "largest velocity step {before} -> {after} m/s");
        assert_eq!(&e[2..], &new[2..], "the curve joins the plan at waypoint `steps`");
        assert_eq!(ease_in(&new, Vec3::zeros(), v0, 0.2, 0, &none, 0.6), new, "0 steps = the plan");
        let straight: Vec<Vec3> = (1..=16).map(|k| v0 * 0.2 * k as f32).collect();
        let s = ease_in(&straight, Vec3::zeros(), v0, 0.2, 3, &none, 0.6);
        assert!(s.iter().zip(&straight).all(|(a, b)| (a - b).norm() < 1e-5), "a plan already continuing v0 is kept");
    }

    #[test]
    fn easing_is_refused_where_it_would_cut_toward_an_obstacle() {
        let (new, v0) = turn();
        // A post inside the turn: the curve would pass within 0.3 m of it.
        let model = Cylinders(vec![Cylinder { cx: 0.45, cy: 0.25, r: 0.1, z0: f32::NEG_INFINITY, z1: 10.0 }]);
        let free = ease_in(&new, Vec3::zeros(), v0, 0.2, 3, &Points(&[]), 0.6);
        assert!(free.iter().zip(&new).any(|(q, n)| model.nearest(q).unwrap().0 < model.nearest(n).unwrap().0.min(0.6)),
                "the test's post must block the free curve");
        assert_eq!(ease_in(&new, Vec3::zeros(), v0, 0.2, 3, &model, 0.6), new);
    }

    #[test]
    fn no_point_is_moved_below_the_clearance_floor() {
        let mut rng = Rng::new(9);
        let model = Cylinders(vec![
            Cylinder { cx: 6.0, cy: 0.9, r: 0.4, z0: f32::NEG_INFINITY, z1: 10.0 },
            Cylinder { cx: 12.0, cy: -0.8, r: 0.3, z0: f32::NEG_INFINITY, z1: 10.0 },
        ]);
        let cfg = SmoothConfig { iterations: 40, ..Default::default() };
        for _ in 0..50 {
            let t = jagged(&mut rng);
            let s = smooth(&t, Vec3::zeros(), Vec3::new(2.0, 0.5 * rng.normal() as f32, 0.0), 0.2, &model, &cfg);
            for (a, b) in t.iter().zip(&s) {
                let (da, db) = (model.nearest(a).unwrap().0, model.nearest(b).unwrap().0);
                assert!(db >= da.min(cfg.min_clearance) - 1e-5, "clearance {da} -> {db}");
            }
        }
    }

    #[test]
    fn a_fast_plan_keeps_its_speed_clearance_through_the_smoothing() {
        // 3 m/s past a post it bends round at 0.8 m: smoothing straightens it toward the post down to
        // the 0.6 m floor, but not below 0.6 + 0.1 s × (3 − 1.5) m/s = 0.75 m with the speed clearance.
        let model = Cylinders(vec![Cylinder { cx: 3.0, cy: 0.0, r: 0.1, z0: f32::NEG_INFINITY, z1: 10.0 }]);
        let plan: Vec<Vec3> = (1..=32).map(|k| {
            let x = 0.6 * k as f32;
            Vec3::new(x, -0.9 * (-(x - 3.0).powi(2) / 2.0).exp(), 0.0)
        }).collect();
        let lowest = |t: &[Vec3]| t.iter().map(|q| model.nearest(q).unwrap().0).fold(f32::INFINITY, f32::min);
        let cfg = SmoothConfig { iterations: 250, max_shift: 0.8, ..Default::default() };
        let speed = SpeedClearance { per_speed_s: 0.1, above_mps: 1.5, max_m: 0.3, slow_m: 0.0, slow_below_mps: 1.0, dt: 0.2 };
        let v0 = Vec3::new(3.0, 0.0, 0.0);
        let plain = smooth(&plan, Vec3::zeros(), v0, 0.2, &model, &cfg);
        let kept = smooth(&plan, Vec3::zeros(), v0, 0.2, &model, &SmoothConfig { speed: Some(speed), ..cfg });
        assert!(lowest(&plan) > 0.79, "the test's plan passes at 0.8 m ({})", lowest(&plan));
        assert!(lowest(&plain) < 0.7, "without it smoothing cuts toward the post ({})", lowest(&plain));
        assert!(lowest(&kept) >= 0.75 - 1e-4, "with it not below the speed floor ({})", lowest(&kept));
    }

    #[test]
    fn shaping_eases_in_then_smooths_and_off_is_the_plan() {
        let (new, v0) = turn();
        let smooth_cfg = SmoothConfig { iterations: 30, ..Default::default() };
        let on = Shaping { ease_in_steps: 3, smooth: smooth_cfg, catch_up: None, unseen_margin: None };
        let none = Points(&[]);
        let by_hand = smooth(&ease_in(&new, Vec3::zeros(), v0, 0.2, 3, &none, smooth_cfg.min_clearance), Vec3::zeros(), v0, 0.2, &none, &smooth_cfg);
        let obs = observation(v0, vec![]);
        assert_eq!(on.apply(new.clone(), &obs, 0.2), by_hand);
        assert_ne!(by_hand, new, "the test's plan must change");
        assert!(Shaping::default().is_off());
        assert_eq!(Shaping::default().apply(new.clone(), &obs, 0.2), new);
    }

    fn observation(v0: Vec3, views: Vec<SensorView>) -> Observation {
        let limits = Limits { max_speed: 4.0, max_accel: 5.0, z_min: -1.5, z_max: 3.5, altitude: 0.0 };
        Observation { frame: EgoFrame::new(Vec3::zeros(), 0.0), history: vec![Vec3::new(8.0, 0.0, 0.0)], obstacles: vec![], views, uav: UavState { position: Vec3::zeros(), velocity: v0, acceleration: Vec3::zeros() }, limits }
    }

    #[test]
    fn smoothing_keeps_what_it_moves_inside_seen_space() {
        // A plan that steps sideways out of a narrow view ahead: smoothing alone straightens it
        // (moving points out to the side); with the unseen margin no point ends farther outside
        // the view than the plan put it.
        let view = SensorView { origin: Vec3::zeros(), heading: 0.0, half_fov: 10f32.to_radians(), range: 8.0, min_range: 0.0 };
        let plan: Vec<Vec3> = (1..=64).map(|k| Vec3::new(0.3 * k as f32, if k % 2 == 0 { 0.6 } else { -0.6 } * (k as f32 / 64.0), 0.0)).collect();
        let smooth_cfg = SmoothConfig { iterations: 200, max_shift: 0.8, ..Default::default() };
        let v0 = Vec3::new(0.0, 1.5, 0.0);
        let obs = observation(v0, vec![view]);
        let off = Shaping { smooth: smooth_cfg, ..Default::default() }.apply(plan.clone(), &obs, 0.2);
        let on = Shaping { smooth: smooth_cfg, unseen_margin: Some(0.25), ..Default::default() }.apply(plan.clone(), &obs, 0.2);
        let depth = |q: &Vec3| crate::safety::seen_space::view_depth([q.x, q.y], &view).0.max(0.25 - q.xy().norm());
        let worst = |t: &[Vec3]| t.iter().zip(&plan).map(|(a, b)| depth(b).min(0.0) - depth(a).min(0.0)).fold(0.0f32, f32::max);
        assert!(worst(&off) > 0.05, "without the margin smoothing moves points out of the view ({})", worst(&off));
        assert!(worst(&on) <= 1e-4, "with it none ends farther out ({})", worst(&on));
    }
}
