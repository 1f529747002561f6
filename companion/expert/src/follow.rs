//! The expert at one UAV state: follow the target's true future.
//!
//! Via-points are the follow points `FOLLOW_DISTANCE` behind the target, measured along the
//! target's own path (which keeps the mission's route clearance, so they are free), at every
//! `via_every` steps of the horizon. A geometric planner connects UAV → via-points; the path is
//! shortcut per leg (so it still visits every via-point), corner-cut as a whole, and timed so the
//! UAV passes each via-point when the target schedule says so, with the target's own speed profile
//! in between, and catches up with its follow point at the speed limits where it is behind it.
//! Planning keeps `plan_slack` more clearance than the final check, room for the tracker's corner
//! cutting. All in the world frame, altitude held at the UAV's altitude unless
//! `vertical` > 0 (the ID forests are cylinders taller than the altitude band, so the plane loses
//! nothing there).
use super::smooth::{chaikin, reduce_vertices, shortcut};
use super::space::Space;
use super::timing::{check_dynamics, parameterise, DynLimits};
use super::GeometricPlanner;
use fafp_bench::geometry::ObstacleField;
use fafp_types::rng::Rng;
use fafp_types::Vec3;

#[derive(Clone, Debug, PartialEq)]
pub struct ExpertConfig {
    /// Safety margin beyond the UAV radius that the final waypoints keep (m).
    pub margin: f32,
    /// Extra clearance the geometric planners keep (m).
    pub plan_slack: f32,
    /// Via-point spacing in horizon steps.
    pub via_every: usize,
    pub follow_distance: f32,
    /// Sampling box padding around each leg (m).
    pub box_pad: f32,
    /// Vertical half-range of the planning box around the UAV altitude (m); 0 = altitude held.
    pub vertical: f32,
    pub shortcut_attempts: usize,
    pub chaikin_iterations: usize,
    /// The path starts with the UAV's momentum: its position after this time at constant velocity (s).
    pub lead_time: f32,
    /// Dense check spacing of the final waypoints (m).
    pub check_step: f32,
}

impl Default for ExpertConfig {
    fn default() -> Self {
        ExpertConfig {
            margin: 0.35,
            plan_slack: 0.1,
            via_every: 16,
            follow_distance: fafp_plan::planners::FOLLOW_DISTANCE,
            box_pad: 4.0,
            vertical: 0.0,
            shortcut_attempts: 30,
            chaikin_iterations: 3,
            lead_time: 0.3,
            check_step: 0.05,
        }
    }
}

/// Path length (m) over which a start inside the margin must regain the full margin.
const RECOVERY_ARC: f32 = 2.0;

/// One expert query, world frame.
pub struct FollowProblem<'a> {
    pub field: &'a ObstacleField,
    /// Scene arena (xy) that paths stay inside.
    pub arena_min: [f32; 2],
    pub arena_max: [f32; 2],
    pub uav_radius: f32,
    pub p0: Vec3,
    pub v0: Vec3,
    /// Target positions at steps −past..=H of the horizon, uniformly `dt` apart; `now` indexes step 0.
    pub target_path: &'a [Vec3],
    pub now: usize,
    /// World altitude band (m).
    pub z_band: [f32; 2],
    pub limits: DynLimits,
}

/// What the expert produced for one query.
#[derive(Clone, Debug, Default)]
pub struct ExpertPlan {
    /// H waypoints p_1..p_H (world), empty when no geometric path was found.
    pub waypoints: Vec<Vec3>,
    pub success: bool,
    pub failure: Option<String>,
    /// The smoothed geometric path (world).
    pub path: Vec<Vec3>,
    /// Smallest obstacle-surface distance along the waypoints, minus the UAV radius (m).
    pub min_clearance: f32,
    /// Legs whose straight line was blocked, i.e. where the planner had to search.
    pub searched_legs: usize,
}

impl ExpertPlan {
    fn failed(why: impl Into<String>) -> Self {
        ExpertPlan { failure: Some(why.into()), ..Default::default() }
    }
}

/// Point `back` metres of arc length behind sample `i` of `path`.
fn behind(path: &[Vec3], i: usize, back: f32) -> Vec3 {
    let mut left = back;
    let mut j = i.min(path.len() - 1);
    while j > 0 {
        let seg = (path[j] - path[j - 1]).norm();
        if seg >= left {
            return path[j] + (path[j - 1] - path[j]) * (left / seg.max(1e-9));
        }
        left -= seg;
        j -= 1;
    }
    path[0]
}

/// Nearest valid point to `p` on rings up to `max_r` (8 directions per 0.1 m ring) that `from`
/// reaches by a free straight segment (any, if `from` is None).
fn nudge(space: &Space, p: &Vec3, max_r: f32, from: Option<(&Space, &Vec3)>) -> Option<Vec3> {
    let ok = |q: &Vec3| space.is_valid(q) && from.is_none_or(|(s, f)| s.motion_valid(f, q));
    if ok(p) {
        return Some(*p);
    }
    let rings = (max_r / 0.1).round() as usize;
    for k in 1..=rings {
        let r = k as f32 * 0.1;
        for a in 0..8 {
            let th = a as f32 * std::f32::consts::FRAC_PI_4;
            let q = p + Vec3::new(r * th.cos(), r * th.sin(), 0.0);
            if ok(&q) {
                return Some(q);
            }
        }
    }
    None
}

/// Arc length of the point of `path` nearest `q`, searched from arc length `from` on.
fn project_from(path: &[Vec3], q: &Vec3, from: f32) -> f32 {
    let (mut acc, mut best) = (0.0f32, (f32::INFINITY, from));
    for w in path.windows(2) {
        let ab = w[1] - w[0];
        let l = ab.norm();
        if acc + l >= from && l > 1e-9 {
            let t = ((q - w[0]).dot(&ab) / (l * l)).clamp(0.0, 1.0);
            let s = (acc + t * l).max(from);
            let d = (w[0] + ab * ((s - acc) / l) - q).norm();
            if d < best.0 {
                best = (d, s);
            }
        }
        acc += l;
    }
    best.1
}

fn leg_space<'a>(field: &'a ObstacleField, clearance: f32, pts: &[Vec3], pad: f32, vertical: f32, prob: &FollowProblem) -> Space<'a> {
    let mut lo = pts[0];
    let mut hi = pts[0];
    for p in pts {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    let clip = |v: f32, i: usize, lo_side: bool| if lo_side { v.max(prob.arena_min[i]).min(lo[i]) } else { v.min(prob.arena_max[i]).max(hi[i]) };
    let z = prob.p0.z;
    let (z_lo, z_hi) = if vertical > 0.0 { ((z - vertical).max(prob.z_band[0]), (z + vertical).min(prob.z_band[1])) } else { (z, z) };
    Space::new(
        field,
        clearance,
        Vec3::new(clip(lo.x - pad, 0, true), clip(lo.y - pad, 1, true), z_lo.min(lo.z)),
        Vec3::new(clip(hi.x + pad, 0, false), clip(hi.y + pad, 1, false), z_hi.max(hi.z)),
    )
}

/// Plan the expert trajectory for one state.
pub fn plan_follow(prob: &FollowProblem, cfg: &ExpertConfig, planner: &mut dyn GeometricPlanner, rng: &mut Rng) -> ExpertPlan {
    let h = prob.limits.horizon;
    if prob.now + h >= prob.target_path.len() || cfg.via_every == 0 {
        return ExpertPlan::failed("target path shorter than the horizon");
    }
    let check_r = prob.uav_radius + cfg.margin;
    let plan_r = check_r + cfg.plan_slack;
    let z = prob.p0.z;
    let flat = |p: Vec3| if cfg.vertical > 0.0 { p } else { Vec3::new(p.x, p.y, z) };
    let future = &prob.target_path[prob.now..=prob.now + h];
    // Global space: the arena (plus the UAV, if it ever strays out), for nudging and smoothing.
    let all: Vec<Vec3> = std::iter::once(prob.p0).chain(future.iter().map(|p| flat(*p))).collect();
    let global = leg_space(prob.field, plan_r, &all, 1e4, cfg.vertical, prob);

    // A start inside the margin (a learner's state, DAgger) is allowed to leave it: the required
    // clearance ramps from the start's own to the margin over the first RECOVERY_ARC of path.
    let d0 = prob.field.distance(&prob.p0, check_r + 1.0);
    let start_r = if d0 >= check_r { check_r } else { d0 - 0.01 };
    if start_r < 0.05 {
        return ExpertPlan::failed(format!("start {d0:.3} m from an obstacle surface"));
    }
    let start_check = Space::new(prob.field, start_r, global.lo, global.hi);
    let reach = if start_r < check_r { 1.0 } else { 0.5 };

    // Start: where the UAV's momentum carries it, then out of the slack band if it is inside it.
    let mut prefix = vec![prob.p0];
    let lead = prob.p0 + prob.v0 * cfg.lead_time;
    if prob.v0.norm() > 0.2 && global.is_valid(&lead) && start_check.motion_valid(&prob.p0, &lead) {
        prefix.push(lead);
    }
    let from = *prefix.last().unwrap_or(&prob.p0);
    let Some(start) = nudge(&global, &from, reach, Some((&start_check, &from))) else {
        return ExpertPlan::failed(format!("start: no free state within {reach} m"));
    };
    if (start - from).norm() > 1e-6 {
        prefix.push(start);
    }

    // Via-points behind the target at steps via_every, 2·via_every, …, H.
    let mut steps: Vec<usize> = (1..=h / cfg.via_every).map(|j| j * cfg.via_every).collect();
    if steps.last() != Some(&h) {
        steps.push(h);
    }
    let mut points = vec![start];
    for &i in &steps {
        let g = flat(behind(prob.target_path, prob.now + i, cfg.follow_distance));
        match nudge(&global, &g, 1.0, None) {
            Some(q) => points.push(q),
            None => return ExpertPlan::failed(format!("via-point at step {i} blocked")),
        }
    }
    let leg_spaces = |pad: f32| -> Vec<Space> { points.windows(2).map(|w| leg_space(prob.field, plan_r, w, pad, cfg.vertical, prob)).collect() };
    let mut spaces = leg_spaces(cfg.box_pad);
    let mut legs = planner.solve_legs(&spaces, &points, rng);
    // Where a leg's box holds no way through (a gap the target fits but the UAV's clearance does
    // not), look for one in a box three times as wide before giving up.
    if legs.is_none() {
        spaces = leg_spaces(3.0 * cfg.box_pad);
        legs = planner.solve_legs(&spaces, &points, rng);
    }
    let Some(legs) = legs else {
        return ExpertPlan::failed("no geometric path");
    };
    let searched_legs = legs.iter().filter(|l| l.len() > 2).count();
    let mut path = prefix;
    for (leg, space) in legs.iter().zip(&spaces) {
        let short = shortcut(space, &reduce_vertices(space, leg), cfg.shortcut_attempts, rng);
        path.extend(short.into_iter().skip(1));
    }
    // Continue past the last via-point along the target's heading, so the timing does not brake
    // to rest at the horizon's end.
    let heading = (future[h] - future[h - 1]).xy();
    if heading.norm() > 1e-4 {
        let end = *path.last().unwrap_or(&start);
        let ext = end + Vec3::new(heading.x, heading.y, 0.0).normalize() * (0.5 * prob.limits.max_speed);
        if global.motion_valid(&end, &ext) {
            path.push(ext);
        }
    }
    let path = chaikin(&global, &path, cfg.chaikin_iterations);

    // Progress schedule: via-point j at its step, the target's arc-length profile in between.
    let mut sigma = vec![0.0f32; h + 1];
    for i in 1..=h {
        sigma[i] = sigma[i - 1] + (future[i] - future[i - 1]).xy().norm();
    }
    let mut knots = vec![(0usize, 0.0f32)];
    let mut s_from = 0.0f32;
    for (k, &i) in steps.iter().enumerate() {
        s_from = project_from(&path, &points[k + 1], s_from);
        knots.push((i, s_from));
    }
    // A UAV behind its follow point catches up: the reference is never behind the follow point of
    // the same step, projected onto this leg of the path. (The schedule alone starts at the UAV,
    // so an expert that fell behind planned to close the gap only by the next via-point, and
    // replanning every K_exec steps it never did.)
    let mut s_ref = vec![0.0f32; h + 1];
    for w in knots.windows(2) {
        let ((i0, s0), (i1, s1)) = (w[0], w[1]);
        let span = sigma[i1] - sigma[i0];
        let mut follow = s0;
        for (i, sr) in s_ref.iter_mut().enumerate().take(i1 + 1).skip(i0) {
            let u = if span > 1e-3 { (sigma[i] - sigma[i0]) / span } else { (i - i0) as f32 / (i1 - i0).max(1) as f32 };
            let g = flat(behind(prob.target_path, prob.now + i, cfg.follow_distance));
            follow = project_from(&path, &g, follow).clamp(s0, s1.max(s0));
            *sr = (s0 + (s1 - s0) * u).max(follow);
        }
    }
    let waypoints = parameterise(&path, &s_ref, &prob.p0, &prob.v0, &prob.limits);

    // Final check: exact count, dynamics, altitude band, dense clearance.
    let mut plan = ExpertPlan { waypoints, path, searched_legs, ..Default::default() };
    let mut min_d = f32::INFINITY;
    let mut short = false;
    let (mut prev, mut arc) = (prob.p0, 0.0f32);
    for q in &plan.waypoints {
        let seg = (q - prev).norm();
        let n = ((seg / cfg.check_step).ceil() as usize).max(1);
        for k in 1..=n {
            let u = k as f32 / n as f32;
            let d = prob.field.distance(&(prev + (q - prev) * u), check_r + 1.0);
            min_d = min_d.min(d);
            short |= d < start_r + (check_r - start_r) * ((arc + seg * u) / RECOVERY_ARC).min(1.0);
        }
        arc += seg;
        prev = *q;
    }
    plan.min_clearance = min_d - prob.uav_radius;
    plan.failure = if let Err(e) = check_dynamics(&prob.p0, &prob.v0, &plan.waypoints, &prob.limits) {
        Some(e)
    } else if short {
        Some(format!("clearance {:.3} m < margin {:.2} m", plan.min_clearance, cfg.margin))
    } else if plan.waypoints.iter().any(|p| p.z < prob.z_band[0] - 1e-3 || p.z > prob.z_band[1] + 1e-3) {
        Some("outside the altitude band".into())
    } else {
        None
    };
    plan.success = plan.failure.is_none();
    plan
}

#[cfg(test)]
mod tests {
    use super::*;
    use fafp_bench::geometry::Obstacle;

    /// Target flying +x at 2 m/s, 10 m ahead of the UAV; a 0.3 m post beside the UAV's start.
    fn problem<'a>(field: &'a ObstacleField, path: &'a [Vec3], p0: Vec3) -> FollowProblem<'a> {
        FollowProblem {
            field,
            arena_min: [-20.0, -20.0],
            arena_max: [60.0, 20.0],
            uav_radius: 0.25,
            p0,
            v0: Vec3::new(1.0, 0.0, 0.0),
            target_path: path,
            now: 0,
            z_band: [1.0, 4.0],
            limits: DynLimits { max_speed: 4.0, max_accel: 5.0, dt: 0.2, horizon: 64 },
        }
    }

    #[test]
    fn a_start_inside_the_margin_is_labelled_with_a_way_out() {
        let field = ObstacleField::new(&[Obstacle::Cylinder { center: [0.0, 1.0], radius: 0.3, z_min: 0.0, z_max: 8.0 }]);
        let path: Vec<Vec3> = (0..=64).map(|i| Vec3::new(10.0 + 0.4 * i as f32, 0.0, 2.5)).collect();
        let cfg = ExpertConfig::default();
        let run = |y: f32| plan_follow(&problem(&field, &path, Vec3::new(0.0, y, 2.5)), &cfg, super::super::PlannerKind::RrtConnect.make().as_mut(), &mut Rng::new(3));
        // 0.4 m from the post's surface: inside the 0.6 m margin, a way out exists.
        let plan = run(0.3);
        assert!(plan.success, "{:?}", plan.failure);
        let surface = |p: &Vec3| field.distance(p, 2.0);
        let d0 = surface(&Vec3::new(0.0, 0.3, 2.5));
        // Never closer than the start, and clear of the full margin after RECOVERY_ARC.
        let mut arc = 0.0;
        let mut prev = Vec3::new(0.0, 0.3, 2.5);
        for q in &plan.waypoints {
            arc += (q - prev).norm();
            prev = *q;
            assert!(surface(q) >= d0 - 0.02, "closer than the start: {} < {d0}", surface(q));
            if arc > RECOVERY_ARC {
                assert!(surface(q) >= 0.6 - 1e-3, "inside the margin {arc} m along: {}", surface(q));
            }
        }
        // Inside the post: no label.
        let inside = run(1.0);
        assert!(!inside.success && inside.failure.unwrap().starts_with("start"));
    }
}
