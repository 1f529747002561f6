//! Collision prevention on the measured state, at the setpoint rate (pure): the last guard between
//! a plan and PX4's tracking error.
//!
//! The planner keeps its clearances around the *plan*; a vehicle behind PX4 flies up to ~1 m off it
//! (cross-track p95 0.8 m in the real-PX4 sweep), and every contact there happened with the setpoint
//! itself clear. So, like PX4's own Collision Prevention (CP_DIST, position mode only — it does
//! nothing in offboard), every setpoint is checked against the obstacle points near the vehicle's
//! *measured* position. The points are reduced to half-spaces around the vehicle (nearest point
//! first, points behind a plane or within 0.15 m in front of it dropped, so the clearance kept to
//! a dropped point can be up to 0.15 m less); for each, with normal n toward the obstacle and
//! h = distance − (radius + min_clearance):
//! - the velocity PX4 will command, u = v_sp + K_p·(p_sp − p) (PX4's MPC_XY_P position loop), may
//!   approach at most v_allow(h) = a·(−τ + √(τ² + 2h/a)): the speed from which the vehicle still
//!   stops within h after a response delay τ at deceleration a. Inside the stop distance (h < 0)
//!   the limit turns negative: the vehicle is pushed back out at K_p·|h|, at most `push_speed`, as
//!   PX4's position loop would fly it back to the stop distance. The push ends there, so it moves the
//!   vehicle at most |h| ≤ radius + min_clearance back along the way it came in (through real PX4 a
//!   vehicle held at the stop distance without it crept 0.3 m into a tree while its horizontal
//!   estimate drifted 0.17 m);
//! - excess approach speed is removed from u along n: from the velocity setpoint's approach first,
//!   then by moving the position setpoint back (at most `max_shift` per plane), and what the capped
//!   shift leaves from the velocity setpoint again (so u is what PX4 computes from what is sent);
//! - where a plane binds, or the vehicle already approaches faster than v_allow, feed-forward
//!   acceleration toward n is dropped, and the latter adds `brake_gain`·excess along −n (PX4's
//!   velocity loop alone brakes at only MPC_XY_VEL_P_ACC = 1.8 m/s² per m/s).
//!
//! The normals are horizontal (the distance stays the point's own), so the vertical setpoint is
//! never touched.
//!
//! Nothing changes where no plane binds. Motion along a wall is not limited (one plane, its foot);
//! passing a tree limits the radial part of the approach before the closest point.
//!
//! **Passing by** (`pass_by_margin`, on in the shipped config): a plane is a conservative stand-in for its points, and
//! toward a wall gap its two edges' planes cap the speed through the middle of a 2 m gap at ~2.3 m/s
//! (3 m/s² and 0.3 s), while the target flies on at 3–5 m/s. With passing by, a plane whose points
//! all stay more than the stop distance + margin from the straight paths ahead of the commanded and
//! the measured velocity (out to where the vehicle could stop) limits nothing; as soon as either path
//! comes near one of its points (the vehicle drifts toward an edge, the plan turns into the wall) it
//! limits as before, re-checked at every setpoint. The points then count out to where those paths
//! reach ([`CpParams::range_at`]), so a wall ahead is braked for while the vehicle can still stop. An obstacle that
//! enters `range` while the vehicle approaches faster than v_allow there (3.1 m/s with the defaults)
//! gets the braking term at once.
//!
//! **Passing by along the tracked path** (`pass_by_tracked`, with the plan ahead given to
//! [`filter_along`]): both straight lines start at the vehicle, and the planner keeps the plan only
//! d_safe + its margin from obstacle points, so a vehicle a few cm off its plan toward a tree it
//! passes is within the stop distance + margin of it and every line "comes near". The path checked is
//! then the one PX4's loops fly from the measured state onto the plan ([`tracked_path`]), and an
//! obstacle outside the stop distance limits only where that path closes in on it: within the stop
//! distance + margin and [`APPROACH_TOLERANCE`] closer than the vehicle is now.
//!
//! **Unseen space is not free** (optional, `sensor_half_fov` > 0; off in the shipped config: on the
//! emulator it lost following and added a contact). The forward lidar sees `sensor_half_fov` either
//! side of the heading, and PX4 turns the heading slower than the vehicle changes direction (through
//! real PX4 the vehicle flew > 45° off its heading 2.4× as often as on the emulator, and a contact
//! came from there: overshooting a target that doubled back, into a tree no scan had covered). So
//! where the commanded horizontal velocity points into space that no scan of the last `memory_s`
//! looked at (within its half-FOV and range, out to the stopping distance from the commanded
//! speed), the first unseen point along it acts as one more plane. Flying where the sensor has
//! looked (ahead, or back along the way it came) is not limited.
use fafp_types::Vec3;

/// Settings (`[collision_prevention]` in companion.toml).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CpParams {
    /// Distance (m) from the vehicle's surface to an obstacle at which approach speed reaches 0.
    pub min_clearance: f32,
    /// The vehicle's radius (m): the mission's `uav.radius`.
    pub radius: f32,
    /// Obstacle points farther than this from the vehicle's centre are ignored (m); passing by, at
    /// least as far as its paths reach ([`CpParams::range_at`]).
    pub range: f32,
    /// Deceleration the approach-speed limit assumes (m/s²).
    pub brake_accel: f32,
    /// Response delay the approach-speed limit assumes (s).
    pub delay_s: f32,
    /// PX4's position-loop gain MPC_XY_P (1/s): how the sent position error becomes velocity.
    pub position_gain: f32,
    /// Braking acceleration per m/s of measured approach speed above the limit (1/s).
    pub brake_gain: f32,
    /// The position setpoint moves back by at most this much along one obstacle's normal (m): a
    /// vehicle far behind its plan gets a bounded correction, not a jump of metres.
    pub max_shift: f32,
    /// Half the sensor's horizontal field of view (rad); ≤ 0 or ≥ π: no unseen-space limit.
    pub sensor_half_fov: f32,
    /// How far along the commanded direction space must have been seen (m).
    pub sensor_range: f32,
    /// Inside the stop distance, the speed (m/s) at which the vehicle is pushed back out at most; 0 =
    /// no push (approach stops, nothing more).
    pub push_speed: f32,
    /// Passing by: with `Some(margin)`, an obstacle outside the stop distance limits nothing while
    /// the straight paths ahead of the commanded and the measured velocity (out to where the vehicle
    /// could stop) keep more than the stop distance + margin (m, horizontal) from all of its points;
    /// `None`: every obstacle in range limits the approach toward it.
    pub pass_by_margin: Option<f32>,
    /// Passing by along the tracked path: with the plan ahead given ([`filter_along`]), the path
    /// checked is the one PX4's cascade flies from the measured state onto the plan ([`tracked_path`])
    /// instead of the two straight lines; false = the straight lines.
    pub pass_by_tracked: bool,
    /// PX4's velocity-loop gain MPC_XY_VEL_P_ACC (m/s² per m/s), for [`tracked_path`].
    pub velocity_gain: f32,
}

impl CpParams {
    /// Whether the unseen-space limit is on (a sensor FOV narrower than all-round is set).
    pub fn limits_unseen(&self) -> bool {
        self.sensor_half_fov > 0.0 && self.sensor_half_fov < std::f32::consts::PI
    }

    /// The distance (m) the vehicle flies from `speed` before it has stopped: response delay, then
    /// `brake_accel`.
    pub fn stopping_distance(&self, speed: f32) -> f32 {
        speed * self.delay_s + speed * speed / (2.0 * self.brake_accel.max(1e-3))
    }

    /// How far ahead (s) [`tracked_path`] follows the plan from `speed`: as long as flying the
    /// stopping distance at that speed takes (the obstacles that matter now, within
    /// [`CpParams::range_at`]), at least 1 s (long enough to see the vehicle turn onto the plan).
    pub fn path_horizon(&self, speed: f32) -> f32 {
        (self.delay_s + speed / (2.0 * self.brake_accel.max(1e-3))).max(1.0)
    }

    /// How far from the vehicle obstacle points count (m) at `speed`: `range`, and when passing by,
    /// at least as far as the paths it checks reach (the stop distance + margin + the stopping
    /// distance): an obstacle on the path is then seen while the vehicle can still stop for it (from
    /// 5 m/s, 3 m/s² and 0.3 s: 6.2 m; a fixed 3 m let a vehicle at 5 m/s fly into a wall through a
    /// stale plan on the emulator), and those off it limit nothing, however many.
    pub fn range_at(&self, speed: f32) -> f32 {
        match self.pass_by_margin {
            Some(m) => self.range.max(self.radius + self.min_clearance + m.max(0.0) + self.stopping_distance(speed)),
            None => self.range,
        }
    }
}

/// What the filter did on one setpoint (counted in the status, logged with the setpoint).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CpReport {
    /// At least one constraint changed the setpoint.
    pub active: bool,
    /// Distance from the vehicle's centre to the nearest obstacle point in range (m; ∞ = none).
    pub nearest: f32,
}

impl Default for CpReport {
    /// Nothing done, nothing in range.
    fn default() -> Self {
        CpReport { active: false, nearest: f32::INFINITY }
    }
}

/// At most this many half-spaces around the vehicle.
const MAX_PLANES: usize = 12;
/// Correction passes over the planes at most.
const MAX_PASSES: usize = 4;
/// See [`constraints`] (m).
const PLANE_TOLERANCE: f32 = 0.15;
/// See [`path_closes_in`] (m): range noise and the drift of remembered points are below this.
const APPROACH_TOLERANCE: f32 = 0.05;

/// Step (m) of the samples along the commanded direction in [`seen_distance`].
const SEEN_STEP: f32 = 0.25;
/// Below this horizontal commanded speed (m/s) the unseen-space limit does not apply.
const SEEN_MIN_SPEED: f32 = 0.3;

/// Distance from `p` along the horizontal unit direction `d` to the first sample (every
/// `SEEN_STEP`, out to `horizon`) that no scan (sensor position, heading) had within `half_fov` of
/// its heading and `range` of its position; ∞ when all are seen. Occlusion is not modelled: the
/// obstacles in view are the planes.
pub fn seen_distance(p: &Vec3, d: &Vec3, scans: &[(Vec3, f32)], half_fov: f32, range: f32, horizon: f32) -> f32 {
    let cos_half = half_fov.cos();
    let dirs: Vec<(f32, f32, f32, f32)> = scans.iter().map(|(c, h)| (c.x, c.y, h.cos(), h.sin())).collect();
    let n = (horizon.min(range) / SEEN_STEP).ceil() as usize;
    for k in 1..=n {
        let s = k as f32 * SEEN_STEP;
        let (qx, qy) = (p.x + d.x * s, p.y + d.y * s);
        let seen = dirs.iter().any(|&(cx, cy, hc, hs)| {
            let (dx, dy) = (qx - cx, qy - cy);
            let r = (dx * dx + dy * dy).sqrt();
            r <= range && (r < 1e-3 || dx * hc + dy * hs >= cos_half * r)
        });
        if !seen {
            return s - SEEN_STEP;
        }
    }
    f32::INFINITY
}

/// The approach speed from which a vehicle still stops within `h` (m) after `delay` (s) at
/// deceleration `a`; 0 at and inside the stop distance (h ≤ 0).
pub fn allowed_approach_speed(h: f32, a: f32, delay: f32) -> f32 {
    if h <= 0.0 {
        return 0.0;
    }
    a * (-delay + (delay * delay + 2.0 * h / a).sqrt())
}

/// The approach-speed limit of one plane `h` (m) beyond the stop distance: [`allowed_approach_speed`]
/// outside, and inside (h < 0) a push back out, −min(K_p·|h|, push_speed), that ends at the stop
/// distance.
fn approach_limit(c: &CpParams, h: f32) -> f32 {
    if h < 0.0 {
        return -(c.position_gain * -h).min(c.push_speed.max(0.0));
    }
    allowed_approach_speed(h, c.brake_accel, c.delay_s)
}

/// One half-space around the vehicle: distance to its nearest point, unit normal from the vehicle
/// toward it, and the points it stands for (its own and those behind it; empty = no obstacle
/// points, the unseen-space frontier).
#[derive(Debug)]
struct Plane {
    dist: f32,
    n: Vec3,
    points: Vec<Vec3>,
}

/// The obstacles around `p` within `range` as half-spaces, nearest first. The nearest point makes the
/// first plane (through it, facing `p`); every point behind a plane already made is dropped (the rest
/// of that tree or wall, kept with that plane), and the nearest point left makes the next — the
/// convex safe region of safe-flight-corridor planners. So a wall alongside gives one plane, its
/// foot, and motion along it is free.
///
/// Each normal is the horizontal direction to its point (the distance stays the point's own), so the
/// filter changes only horizontal motion. The scenes' walls and trees are vertical, and a lidar with
/// a few elevation rows samples a wall close by only above or below the vehicle: a 3-D normal toward
/// such a point tilts up to 50°, and removing the approach along it pushed the vehicle down (through
/// real PX4, at 7 m/s, into the ground). What lies above or below is the planner's and the altitude
/// band's; a point straight above or below makes no plane.
fn constraints(p: &Vec3, points: &[Vec3], range: f32) -> Vec<Plane> {
    let mut near: Vec<(f32, Vec3)> = points.iter().filter_map(|q| {
        let d = (q - p).norm();
        let h = (q.x - p.x).hypot(q.y - p.y);
        (d <= range && h > 1e-4).then_some((d, *q))
    }).collect();
    near.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut planes: Vec<Plane> = vec![];
    for (d, q) in near {
        // Points within PLANE_TOLERANCE in front of a plane count as on it: range noise and the drift
        // of the remembered points (`memory_s`) would otherwise cut a wall alongside into
        // slanted planes.
        let full = planes.len() == MAX_PLANES;
        match planes.iter_mut().find(|pl| pl.n.dot(&(q - pl.points[0])) >= -PLANE_TOLERANCE) {
            Some(pl) => pl.points.push(q),
            None if !full => {
                let n = Vec3::new(q.x - p.x, q.y - p.y, 0.0);
                planes.push(Plane { dist: d, n: n / n.norm(), points: vec![q] });
            }
            None => {}
        }
    }
    planes
}

/// How far from the vehicle at `p` (moving at `v`) [`filter`] looks for points for the setpoint `sp`
/// (position, velocity): [`CpParams::range_at`] the larger of the measured speed and that of the
/// velocity PX4 will command (a non-finite setpoint velocity counts as zero, as in the filter). The
/// streamer fetches exactly these points.
pub fn reach(c: &CpParams, p: &Vec3, v: &Vec3, sp: (&Vec3, &Vec3)) -> f32 {
    let vel = if sp.1.iter().all(|e| e.is_finite()) { *sp.1 } else { Vec3::zeros() };
    c.range_at((vel + (sp.0 - p) * c.position_gain).norm().max(v.norm()))
}

/// Whether the horizontal straight path from `p` along `u`, out to the distance the vehicle needs to
/// stop from |u| (plus `reach`), comes within `reach` (m) of one of `points`. Below 0.05 m/s there is
/// no direction: every point within `reach` of `p` counts.
fn path_comes_near(c: &CpParams, p: &Vec3, u: &Vec3, points: &[Vec3], reach: f32) -> bool {
    let speed = u.x.hypot(u.y);
    let (dx, dy) = if speed > 0.05 { (u.x / speed, u.y / speed) } else { (0.0, 0.0) };
    let len = reach + c.stopping_distance(speed);
    points.iter().any(|q| {
        let (rx, ry) = (q.x - p.x, q.y - p.y);
        let t = (rx * dx + ry * dy).clamp(0.0, len);
        (rx - t * dx).hypot(ry - t * dy) < reach
    })
}

/// The plan ahead of the setpoint being filtered: its (position, velocity, acceleration) every `dt`
/// s, the first at the setpoint's own time (held at the plan's end: velocity and acceleration zero).
#[derive(Clone, Copy, Debug)]
pub struct PlanAhead<'a> {
    pub dt: f32,
    pub samples: &'a [(Vec3, Vec3, Vec3)],
}

/// Where PX4's cascade flies the vehicle from the measured `p`, `v` onto the plan `ahead`
/// (horizontal; `p` first, then one position per sample): for the response delay it keeps its
/// velocity, then it accelerates by the plan's feed-forward + MPC_XY_VEL_P_ACC × (plan velocity +
/// MPC_XY_P × position error − velocity), as PX4's position and velocity loops do.
pub fn tracked_path(c: &CpParams, p: &Vec3, v: &Vec3, ahead: &PlanAhead) -> Vec<Vec3> {
    let dt = ahead.dt.max(1e-3);
    let (mut x, mut vel) = (Vec3::new(p.x, p.y, 0.0), Vec3::new(v.x, v.y, 0.0));
    let mut path = Vec::with_capacity(ahead.samples.len() + 1);
    path.push(x);
    for (k, (xp, vp, ap)) in ahead.samples.iter().enumerate() {
        if (k as f32 + 0.5) * dt >= c.delay_s {
            let u = Vec3::new(vp.x, vp.y, 0.0) + (Vec3::new(xp.x, xp.y, 0.0) - x) * c.position_gain;
            vel += (Vec3::new(ap.x, ap.y, 0.0) + (u - vel) * c.velocity_gain) * dt;
        }
        x += vel * dt;
        path.push(x);
    }
    path
}

/// Horizontal distance from `q` to the segment `a`–`b`.
fn segment_distance(q: &Vec3, a: &Vec3, b: &Vec3) -> f32 {
    let (ex, ey) = (b.x - a.x, b.y - a.y);
    let (rx, ry) = (q.x - a.x, q.y - a.y);
    let l2 = ex * ex + ey * ey;
    let t = if l2 > 1e-9 { ((rx * ex + ry * ey) / l2).clamp(0.0, 1.0) } else { 0.0 };
    (rx - t * ex).hypot(ry - t * ey)
}

/// Passing by along a path (`path[0]` = the vehicle): whether it comes within `reach` of one of
/// `points` *and* closer to them than the vehicle is now by more than [`APPROACH_TOLERANCE`]. A
/// vehicle already within `reach` of a tree (tracking error, a plan that keeps d_safe + 0.2 m)
/// is then free to fly on along a path that does not close in on it.
fn path_closes_in(path: &[Vec3], points: &[Vec3], reach: f32) -> bool {
    let Some(p) = path.first() else { return false };
    let now = points.iter().map(|q| (q.x - p.x).hypot(q.y - p.y)).fold(f32::INFINITY, f32::min);
    let bound = reach.min(now - APPROACH_TOLERANCE);
    points.iter().any(|q| path.windows(2).any(|w| segment_distance(q, &w[0], &w[1]) < bound))
}

/// The straight horizontal path from `p` along `u` out to the stopping distance from |u| (plus
/// `reach`), as a polyline for [`path_closes_in`].
fn straight_path(c: &CpParams, p: &Vec3, u: &Vec3, reach: f32) -> [Vec3; 2] {
    let speed = u.x.hypot(u.y);
    let d = if speed > 0.05 { Vec3::new(u.x / speed, u.y / speed, 0.0) } else { Vec3::zeros() };
    let a = Vec3::new(p.x, p.y, 0.0);
    [a, a + d * (reach + c.stopping_distance(speed))]
}

/// Filters one setpoint (`position`, `velocity`, `acceleration`, scene ENU) against the obstacle
/// points near the vehicle at `p` moving at `v`, and, with `scans` (sensor position, heading of
/// each recent cloud) and a sensor FOV set, against the unseen space ahead of the commanded
/// velocity. Returns the new (position, velocity, acceleration) and what was done. A non-finite
/// position passes unfiltered to the clamp after this, which holds; non-finite velocity or
/// acceleration feed-forwards become zero.
pub fn filter(c: &CpParams, p: Vec3, v: Vec3, sp: (Vec3, Vec3, Vec3), points: &[Vec3], scans: Option<&[(Vec3, f32)]>) -> ((Vec3, Vec3, Vec3), CpReport) {
    filter_along(c, p, v, sp, points, scans, None)
}

/// [`filter`] with the plan ahead of the setpoint: with `pass_by_tracked` set, passing by checks the
/// path PX4 flies onto it ([`tracked_path`]) instead of the straight lines.
pub fn filter_along(c: &CpParams, p: Vec3, v: Vec3, sp: (Vec3, Vec3, Vec3), points: &[Vec3], scans: Option<&[(Vec3, f32)]>, ahead: Option<&PlanAhead>) -> ((Vec3, Vec3, Vec3), CpReport) {
    let finite = |x: &Vec3| x.iter().all(|e| e.is_finite());
    // A non-finite position goes on to the clamp (which holds); non-finite feed-forwards are dropped.
    let (mut pos, mut vel, mut acc) = sp;
    if !finite(&vel) {
        vel = Vec3::zeros();
    }
    if !finite(&acc) {
        acc = Vec3::zeros();
    }
    let mut cons = if finite(&p) && finite(&v) && finite(&pos) { constraints(&p, points, reach(c, &p, &v, (&pos, &vel))) } else { vec![] };
    let mut report = CpReport { active: false, nearest: cons.first().map_or(f32::INFINITY, |x| x.dist) };
    let kp = c.position_gain.max(1e-3);
    if let Some(scans) = scans.filter(|_| c.limits_unseen()) {
        // The unseen frontier along the commanded horizontal velocity is one more plane.
        let u = vel + (pos - p) * kp;
        let uh = Vec3::new(u.x, u.y, 0.0);
        let speed = uh.norm();
        if finite(&p) && finite(&pos) && speed > SEEN_MIN_SPEED {
            let d = uh / speed;
            // Out to where the vehicle could still stop from this speed (past that the limit cannot
            // bind), but not within 1 m of the sensor's range: how fast to fly toward what it is
            // looking at is the planner's business, and the newest scan is up to 0.1 s behind.
            let need = c.radius + c.min_clearance + c.stopping_distance(speed);
            let s = seen_distance(&p, &d, scans, c.sensor_half_fov, c.sensor_range, need.min(c.sensor_range - 1.0));
            if s.is_finite() {
                cons.push(Plane { dist: s, n: d, points: vec![] });
            }
        }
    }
    let stop = c.radius + c.min_clearance;
    // Which planes limit: all, or (passing by) those without points (the unseen frontier) and those
    // with a point near the straight path ahead of the measured velocity or of the commanded one
    // (checked again after each correction, which can turn it toward another obstacle).
    let near_path = |pl: &Plane, u: &Vec3| match c.pass_by_margin {
        None => true,
        // (Within the stop distance is near every path: the path starts at the vehicle.)
        Some(m) => pl.points.is_empty() || path_comes_near(c, &p, u, &pl.points, stop + m.max(0.0)),
    };
    // Passing by along the tracked path: a plane limits when the vehicle is inside its stop
    // distance or the path onto the plan closes in on it; after a correction, also when the
    // straight line of the corrected command does (it may now point elsewhere than the plan).
    let tracked = match (c.pass_by_margin, ahead) {
        (Some(m), Some(a)) if c.pass_by_tracked && finite(&p) && finite(&v) => Some((tracked_path(c, &p, &v, a), stop + m.max(0.0))),
        _ => None,
    };
    let closes_in = |pl: &Plane, path: &[Vec3], reach: f32| pl.points.is_empty() || pl.dist < stop || path_closes_in(path, &pl.points, reach);
    let mut limits: Vec<bool> = cons.iter().map(|pl| match &tracked {
        Some((path, reach)) => closes_in(pl, path, *reach),
        None => near_path(pl, &v),
    }).collect();
    // Repeated until no plane has excess (a correction along one normal can raise the approach on a
    // plane at an obtuse angle to it); bounded, since each pass only removes approach.
    let mut bound = vec![false; cons.len()];
    let mut shifted = vec![0.0f32; cons.len()];
    let mut corrected = false;
    for _ in 0..MAX_PASSES {
        let mut changed = false;
        for (i, pl) in cons.iter().enumerate() {
            let u = vel + (pos - p) * kp;
            limits[i] = limits[i] || match &tracked {
                Some((_, reach)) => corrected && closes_in(pl, &straight_path(c, &p, &u, *reach), *reach),
                None => near_path(pl, &u),
            };
            if !limits[i] {
                continue;
            }
            let excess = u.dot(&pl.n) - approach_limit(c, pl.dist - stop);
            if excess > 1e-4 {
                let n = pl.n;
                bound[i] = true;
                changed = true;
                corrected = true;
                // From the velocity setpoint's approach first, then from the position (at most
                // max_shift per plane), and what the capped shift leaves from the velocity again.
                let from_vel = excess.min(vel.dot(&n).max(0.0));
                let shift = ((excess - from_vel) / kp).min((c.max_shift - shifted[i]).max(0.0));
                shifted[i] += shift;
                pos -= n * shift;
                vel -= n * (excess - kp * shift);
            }
        }
        if !changed {
            break;
        }
    }
    for (i, pl) in cons.iter().enumerate().filter(|(i, _)| limits[*i]) {
        let n = pl.n;
        // Braking acts on approach only: the push out is left to the velocity and position setpoint.
        let over = v.dot(&n) - approach_limit(c, pl.dist - stop).max(0.0);
        if over > 0.0 || bound[i] {
            // No feed-forward toward the obstacle, and braking when the vehicle itself is too fast.
            acc -= n * acc.dot(&n).max(0.0);
            acc -= n * (c.brake_gain * over.max(0.0));
        }
    }
    report.active = bound.iter().any(|b| *b) || acc != sp.2;
    ((pos, vel, acc), report)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> CpParams {
        CpParams { min_clearance: 0.25, radius: 0.25, range: 3.0, brake_accel: 3.0, delay_s: 0.3, position_gain: 0.95, brake_gain: 3.0, max_shift: 1.0, sensor_half_fov: 0.0, sensor_range: 8.0, push_speed: 0.0, pass_by_margin: None, pass_by_tracked: false, velocity_gain: 1.8 }
    }

    /// A wall of points at x = `x`, spanning y and z around the vehicle.
    fn wall(x: f32) -> Vec<Vec3> {
        let mut w = vec![];
        for i in -20..=20 {
            for k in -4..=4 {
                w.push(Vec3::new(x, i as f32 * 0.1, 2.5 + k as f32 * 0.1));
            }
        }
        w
    }

    #[test]
    fn stopping_speed_curve() {
        assert_eq!(allowed_approach_speed(0.0, 3.0, 0.3), 0.0);
        // v·τ + v²/(2a) = h at the returned speed.
        let v = allowed_approach_speed(1.0, 3.0, 0.3);
        assert!((v * 0.3 + v * v / 6.0 - 1.0).abs() < 1e-4, "{v}");
        assert_eq!(allowed_approach_speed(-0.15, 3.0, 0.3), 0.0, "inside the stop distance: no approach, no push");
        assert!(allowed_approach_speed(2.0, 3.0, 0.3) > v, "monotone");
    }

    #[test]
    fn open_space_and_motion_along_a_wall_pass_unchanged() {
        let sp = (Vec3::new(0.5, 0.0, 2.5), Vec3::new(3.0, 0.0, 0.0), Vec3::new(1.0, 0.0, 0.0));
        let (out, r) = filter(&params(), Vec3::new(0.0, 0.0, 2.5), Vec3::new(3.0, 0.0, 0.0), sp, &[], None);
        assert_eq!(out, sp);
        assert!(!r.active && r.nearest.is_infinite());
        // A wall 1 m to the side (y = 1): flying along it at 3 m/s is not limited.
        let side: Vec<Vec3> = wall(0.0).iter().map(|q| Vec3::new(q.y * 5.0, 1.0, q.z)).collect();
        let sp = (Vec3::new(0.3, 0.0, 2.5), Vec3::new(3.0, 0.0, 0.0), Vec3::zeros());
        let (out, r) = filter(&params(), Vec3::new(0.0, 0.0, 2.5), Vec3::new(3.0, 0.0, 0.0), sp, &side, None);
        assert!(!r.active, "{r:?}");
        assert_eq!(out, sp);
    }

    #[test]
    fn approach_toward_a_wall_is_limited_to_the_stopping_speed() {
        let c = params();
        let p = Vec3::new(0.0, 0.0, 2.5);
        let pts = wall(1.0);
        // Plan at 3 m/s straight into a wall 1 m ahead (0.5 m beyond the stop distance).
        let sp = (Vec3::new(0.3, 0.0, 2.5), Vec3::new(3.0, 0.0, 0.0), Vec3::new(2.0, 0.0, 0.0));
        let ((pos, vel, acc), r) = filter(&c, p, Vec3::new(0.5, 0.0, 0.0), sp, &pts, None);
        assert!(r.active && (r.nearest - 1.0).abs() < 1e-3);
        let allow = allowed_approach_speed(1.0 - 0.5, 3.0, 0.3);
        let u = vel + (pos - p) * c.position_gain;
        assert!(u.x <= allow + 1e-3, "commanded approach {u} > {allow}");
        assert!(acc.x <= 0.0, "no feed-forward into the wall: {acc}");
        assert!(vel.y.abs() < 1e-6 && pos.y.abs() < 1e-6, "nothing sideways");
    }

    #[test]
    fn fast_measured_approach_brakes_and_inside_the_stop_distance_stops_approaching() {
        let c = params();
        let p = Vec3::new(0.0, 0.0, 2.5);
        // Setpoint at the vehicle, but the vehicle itself flies at 3 m/s toward a wall 0.8 m ahead.
        let sp = (p, Vec3::zeros(), Vec3::zeros());
        let ((_, _, acc), r) = filter(&c, p, Vec3::new(3.0, 0.0, 0.0), sp, &wall(0.8), None);
        assert!(r.active && acc.x < -1.0, "brakes: {acc}");
        // 0.4 m from the wall (inside 0.5): a setpoint into it no longer approaches.
        let sp = (Vec3::new(0.2, 0.0, 2.5), Vec3::new(1.0, 0.0, 0.0), Vec3::zeros());
        let ((pos, vel, _), _) = filter(&c, p, Vec3::zeros(), sp, &wall(0.4), None);
        assert!((vel + (pos - p) * c.position_gain).x <= 1e-4, "stops approaching");
        // Far behind a plan that runs into the wall: the position moves back by at most max_shift.
        let sp = (Vec3::new(3.0, 0.0, 2.5), Vec3::new(1.0, 0.0, 0.0), Vec3::zeros());
        let ((pos, vel, _), _) = filter(&c, p, Vec3::zeros(), sp, &wall(1.0), None);
        assert!((3.0 - pos.x - c.max_shift).abs() < 1e-4, "{pos}");
        let allow = allowed_approach_speed(0.5, 3.0, 0.3);
        assert!(((vel + (pos - p) * c.position_gain).x - allow).abs() < 1e-3, "the velocity takes the rest: {vel}");
    }

    #[test]
    fn inside_the_stop_distance_the_push_out_is_bounded_and_ends_at_it() {
        let c = CpParams { push_speed: 0.3, ..params() };
        let p = Vec3::new(0.0, 0.0, 2.5);
        let hold = (p, Vec3::zeros(), Vec3::zeros());
        let u = |(pos, vel, _): (Vec3, Vec3, Vec3)| vel + (pos - p) * c.position_gain;
        // 0.4 m from the wall, 0.1 m inside the stop distance: pushed out at K_p·0.1.
        let (out, r) = filter(&c, p, Vec3::zeros(), hold, &wall(0.4), None);
        assert!(r.active);
        assert!((u(out).x + 0.095).abs() < 1e-3 && u(out).y.abs() < 1e-6, "{:?}", u(out));
        assert_eq!(out.2, Vec3::zeros(), "no acceleration while the vehicle does not approach");
        // Still creeping in at 0.5 m/s: braked.
        let (out, _) = filter(&c, p, Vec3::new(0.5, 0.0, 0.0), hold, &wall(0.4), None);
        assert!((out.2.x + c.brake_gain * 0.5).abs() < 1e-4, "{:?}", out.2);
        // Deep inside: at most push_speed.
        let (out, _) = filter(&c, p, Vec3::zeros(), hold, &wall(0.1), None);
        assert!((u(out).x + 0.3).abs() < 1e-3, "{:?}", u(out));
        // A setpoint that already leaves faster is not slowed; at the stop distance nothing pushes.
        let away = (Vec3::new(-0.5, 0.0, 2.5), Vec3::new(-1.0, 0.0, 0.0), Vec3::zeros());
        assert_eq!(filter(&c, p, Vec3::zeros(), away, &wall(0.4), None).0, away);
        let (out, r) = filter(&c, p, Vec3::zeros(), hold, &wall(0.5), None);
        assert!(!r.active && out == hold, "{out:?}");
        // Between two walls 0.8 m apart (narrower than two stop distances), off-centre: never
        // toward the nearer wall, never into the farther one faster than the push.
        let mut gap = wall(0.3);
        gap.extend(wall(-0.5));
        let (out, _) = filter(&c, p, Vec3::zeros(), hold, &gap, None);
        assert!((-0.3 - 1e-4..=1e-4).contains(&u(out).x), "{:?}", u(out));
        // push_speed 0: stops approaching, nothing more.
        let (out, r) = filter(&params(), p, Vec3::zeros(), hold, &wall(0.4), None);
        assert!(!r.active && out == hold);
    }

    #[test]
    fn passing_by_a_gaps_edges_is_not_limited_but_heading_at_one_is() {
        let c = CpParams { pass_by_margin: Some(0.25), ..params() };
        let p = Vec3::new(0.0, 0.0, 2.5);
        // A wall across at x = 1 with a 2 m gap (y in -1..1); its edges 1.41 m away at 45°.
        let gap: Vec<Vec3> = wall(1.0).iter().flat_map(|q| [Vec3::new(q.x, q.y + 3.0, q.z), Vec3::new(q.x, q.y - 3.0, q.z)]).filter(|q| q.y.abs() >= 1.0).collect();
        let through = (Vec3::new(0.2, 0.0, 2.5), Vec3::new(4.0, 0.0, 0.0), Vec3::new(1.0, 0.0, 0.0));
        let v = Vec3::new(4.0, 0.0, 0.0);
        let (out, r) = filter(&c, p, v, through, &gap, None);
        assert!(!r.active && out == through, "straight through the middle: {out:?}");
        let (out, r) = filter(&params(), p, v, through, &gap, None);
        assert!(r.active && out.1.x < 3.0, "every obstacle limits: {out:?}");
        // Toward an edge (its path within the stop distance + margin of it): limited.
        let at_edge = (Vec3::new(0.2, 0.15, 2.5), Vec3::new(4.0, 3.0, 0.0), Vec3::zeros());
        let (_, r) = filter(&c, p, Vec3::new(4.0, 3.0, 0.0), at_edge, &gap, None);
        assert!(r.active);
        // Commanded through the middle while the vehicle itself still flies at the edge: limited.
        let (out, r) = filter(&c, p, Vec3::new(2.0, 1.5, 0.0), through, &gap, None);
        assert!(r.active && out.2.y <= 0.0, "{out:?}");
        // A wall crossing the path 2 m ahead at 30° (its foot 1 m away, off the path; the rest of it
        // on the path): limited.
        let oblique: Vec<Vec3> = wall(0.0).iter().map(|q| Vec3::new(2.0 + q.y * 2.5 * 0.866, q.y * 2.5 * 0.5, q.z)).collect();
        let sp = (Vec3::new(0.2, 0.0, 2.5), Vec3::new(3.0, 0.0, 0.0), Vec3::zeros());
        let (_, r) = filter(&c, p, Vec3::new(3.0, 0.0, 0.0), sp, &oblique, None);
        assert!(r.active);
        // At 5 m/s toward a wall 5.5 m ahead: beyond the 3 m range, but within the distance the
        // vehicle needs to stop (0.75 + 6.2 m), so passing by brakes for it.
        let fast = (Vec3::new(0.3, 0.0, 2.5), Vec3::new(5.0, 0.0, 0.0), Vec3::zeros());
        let v5 = Vec3::new(5.0, 0.0, 0.0);
        assert!((c.range_at(5.0) - (0.75 + 1.5 + 25.0 / 6.0)).abs() < 1e-4);
        let ((_, vel, acc), r) = filter(&c, p, v5, fast, &wall(5.5), None);
        assert!(r.active && vel.x < 4.5 && acc.x < 0.0, "{vel} {acc}");
        let (out, r) = filter(&params(), p, v5, fast, &wall(5.5), None);
        assert!(!r.active && out == fast, "a fixed 3 m range does not see it");
        // Inside the stop distance an obstacle limits whatever the path: flying along a wall 0.4 m
        // away, the vehicle is still pushed out.
        let c = CpParams { push_speed: 0.3, ..c };
        let ((pos, vel, _), r) = filter(&c, p, Vec3::new(0.0, 2.0, 0.0), (Vec3::new(0.0, 0.2, 2.5), Vec3::new(0.0, 2.0, 0.0), Vec3::zeros()), &wall(0.4), None);
        assert!(r.active && (vel + (pos - p) * c.position_gain).x < -0.05, "{pos} {vel}");
    }

    /// A plan from `p0` at constant velocity `v` (samples every 0.05 s for `secs`).
    fn line_plan(p0: Vec3, v: Vec3, secs: f32) -> Vec<(Vec3, Vec3, Vec3)> {
        (0..=(secs / 0.05).round() as usize).map(|k| (p0 + v * (k as f32 * 0.05), v, Vec3::zeros())).collect()
    }

    /// A thin pole of points at (x, y).
    fn pole(x: f32, y: f32) -> Vec<Vec3> {
        (0..9).map(|k| Vec3::new(x, y, 2.0 + k as f32 * 0.125)).collect()
    }

    #[test]
    fn the_tracked_path_converges_onto_the_plan_after_the_delay() {
        let c = params();
        let p = Vec3::new(0.0, 0.0, 2.5);
        let plan = line_plan(Vec3::new(0.0, -0.5, 2.5), Vec3::new(2.0, 0.0, 0.0), 3.0);
        let path = tracked_path(&c, &p, &Vec3::new(2.0, 0.0, 0.0), &PlanAhead { dt: 0.05, samples: &plan });
        assert_eq!(path.len(), plan.len() + 1);
        assert!(path[6].y.abs() < 1e-6, "straight on through the delay: {}", path[6]);
        let end = path.last().unwrap();
        assert!(end.y < -0.4 && (end.x - 6.0).abs() < 0.3, "onto the plan: {end}");
    }

    #[test]
    fn passing_by_along_the_tracked_path() {
        let c = CpParams { pass_by_margin: Some(0.25), pass_by_tracked: true, ..params() };
        let straight = CpParams { pass_by_tracked: false, ..c };
        let p = Vec3::new(0.0, 0.0, 2.5);
        // The vehicle 0.35 m off a plan that passes a pole 0.8 m away; the pole 0.63 m from the
        // vehicle (inside the stop distance + margin, outside the stop distance), the vehicle
        // already turning back onto the plan.
        let plan = line_plan(Vec3::new(0.0, -0.35, 2.5), Vec3::new(2.0, 0.0, 0.0), 1.0);
        let ahead = PlanAhead { dt: 0.05, samples: &plan };
        let v = Vec3::new(2.0, -0.5, 0.0);
        let sp = plan[0];
        let (out, r) = filter_along(&c, p, v, sp, &pole(0.3, 0.55), None, Some(&ahead));
        assert!(!r.active && out == sp, "the path onto the plan opens away from the pole: {out:?}");
        let (_, r) = filter_along(&straight, p, v, sp, &pole(0.3, 0.55), None, Some(&ahead));
        assert!(r.active, "the straight lines start within the margin: limited");
        // The same plan with the pole on it, 1.2 m ahead: limited.
        let (out, r) = filter_along(&c, p, v, sp, &pole(1.2, -0.35), None, Some(&ahead));
        assert!(r.active && out.1.x < sp.1.x, "{out:?}");
        // Fast toward a pole while the plan turns away: the delay carries the vehicle near it.
        let away = line_plan(p, Vec3::new(0.0, -3.0, 0.0), 1.0);
        let (_, r) = filter_along(&c, p, Vec3::new(3.0, 0.0, 0.0), away[0], &pole(1.2, 0.3), None, Some(&PlanAhead { dt: 0.05, samples: &away }));
        assert!(r.active);
        // Inside the stop distance it limits whatever the path (here: pushed out).
        let c = CpParams { push_speed: 0.3, ..c };
        let hold = line_plan(p, Vec3::zeros(), 1.0);
        let (out, r) = filter_along(&c, p, Vec3::zeros(), hold[0], &pole(0.4, 0.0), None, Some(&PlanAhead { dt: 0.05, samples: &hold }));
        assert!(r.active && (out.1 + (out.0 - p) * c.position_gain).x < -0.05, "{out:?}");
        // Without the plan ahead: the straight lines.
        let (_, r) = filter_along(&c, p, v, sp, &pole(0.3, 0.55), None, None);
        assert!(r.active);
    }

    #[test]
    fn a_corner_holds_both_walls() {
        let c = params();
        let p = Vec3::new(0.0, 0.0, 2.5);
        let mut pts = wall(0.7);
        pts.extend(wall(0.0).iter().map(|q| Vec3::new(q.y * 3.0, 0.7, q.z)));
        let sp = (Vec3::new(0.5, 0.5, 2.5), Vec3::new(2.0, 2.0, 0.0), Vec3::zeros());
        let ((pos, vel, _), r) = filter(&c, p, Vec3::zeros(), sp, &pts, None);
        assert!(r.active);
        let u = vel + (pos - p) * c.position_gain;
        let allow = allowed_approach_speed(0.7 - 0.5, 3.0, 0.3);
        assert!(u.x <= allow + 0.05 && u.y <= allow + 0.05, "{u} vs {allow}");
    }

    #[test]
    fn a_tree_is_one_plane_and_two_trees_two() {
        let p = Vec3::new(0.0, 0.0, 2.5);
        let tree = |cx: f32, cy: f32, r: f32| -> Vec<Vec3> {
            (0..36).flat_map(|i| (0..5).map(move |k| {
                let a = i as f32 * std::f32::consts::TAU / 36.0;
                Vec3::new(cx + r * a.cos(), cy + r * a.sin(), 2.0 + k as f32 * 0.25)
            })).collect()
        };
        assert_eq!(constraints(&p, &tree(1.5, 0.3, 0.3), 3.0).len(), 1);
        let mut two = tree(1.5, 0.8, 0.3);
        two.extend(tree(1.5, -0.8, 0.3));
        let c = constraints(&p, &two, 3.0);
        assert_eq!(c.len(), 2, "{c:?}");
        assert!(c[0].n.y * c[1].n.y < 0.0, "one each side");
    }

    #[test]
    fn non_finite_input_passes_to_the_clamp() {
        let sp = (Vec3::new(f32::NAN, 0.0, 2.5), Vec3::zeros(), Vec3::zeros());
        let (out, r) = filter(&params(), Vec3::new(0.0, 0.0, 2.5), Vec3::zeros(), sp, &wall(0.6), None);
        assert!(out.0.x.is_nan() && !r.active);
        // A NaN velocity feed-forward is dropped and the position still filtered.
        let p = Vec3::new(0.0, 0.0, 2.5);
        let sp = (Vec3::new(0.5, 0.0, 2.5), Vec3::new(f32::NAN, 0.0, 0.0), Vec3::new(0.0, f32::INFINITY, 0.0));
        let ((pos, vel, acc), _) = filter(&params(), p, Vec3::zeros(), sp, &wall(0.6), None);
        assert!(vel.iter().chain(acc.iter()).chain(pos.iter()).all(|x| x.is_finite()), "{pos} {vel} {acc}");
        assert!((vel + (pos - p) * 0.95).x <= allowed_approach_speed(0.1, 3.0, 0.3) + 1e-4);
    }

    #[test]
    fn unseen_space_limits_the_commanded_speed_into_it() {
        let c = CpParams { sensor_half_fov: 45f32.to_radians(), ..params() };
        let p = Vec3::new(0.0, 0.0, 2.5);
        // Scans facing +x from here and 1 m back: ahead is seen out to the range; +y (90° off) is
        // not, from here alone.
        let scans = [(p, 0.0f32), (Vec3::new(-1.0, 0.0, 2.5), 0.0)];
        assert!(seen_distance(&p, &Vec3::x(), &scans, c.sensor_half_fov, 8.0, 7.0).is_infinite());
        assert_eq!(seen_distance(&p, &Vec3::y(), &scans[..1], c.sensor_half_fov, 8.0, 7.0), 0.0);
        // Beyond the sensor's range from every scan: not seen.
        let back = [(Vec3::new(-1.0, 0.0, 2.5), 0.0f32)];
        assert!((seen_distance(&p, &Vec3::x(), &back, c.sensor_half_fov, 3.0, 5.0) - 2.0).abs() < 1e-5);
        // Sideways from here, the scan 1 m back covered the first metre (within its 45°).
        let side_seen = seen_distance(&p, &Vec3::y(), &back, c.sensor_half_fov, 8.0, 5.0);
        assert!((0.75..=1.0).contains(&side_seen), "{side_seen}");
        // 30° off the heading: inside the half-FOV of the scan here.
        let d30 = Vec3::new(30f32.to_radians().cos(), 30f32.to_radians().sin(), 0.0);
        assert!(seen_distance(&p, &d30, &scans, c.sensor_half_fov, 8.0, 7.0).is_infinite());
        // Back along the way it came is seen (the earlier scans looked at it).
        let behind = [(Vec3::new(-4.0, 0.0, 2.5), 0.0f32)];
        assert!(seen_distance(&p, &(-Vec3::x()), &behind, c.sensor_half_fov, 8.0, 3.0).is_infinite());
        // Commanded sideways at 2 m/s into unseen space: no approach is left; ahead passes unchanged.
        let side = (Vec3::new(0.0, 0.2, 2.5), Vec3::new(0.0, 2.0, 0.0), Vec3::new(0.0, 1.0, 0.0));
        let here = [(p, 0.0f32)];
        let ((pos, vel, acc), r) = filter(&c, p, Vec3::new(0.0, 2.0, 0.0), side, &[], Some(&here));
        assert!(r.active && r.nearest.is_infinite(), "{r:?}");
        assert!((vel + (pos - p) * c.position_gain).y <= 1e-4 && acc.y < 0.0, "{pos} {vel} {acc}");
        let ahead = (Vec3::new(0.3, 0.0, 2.5), Vec3::new(3.0, 0.0, 0.0), Vec3::zeros());
        let (out, r) = filter(&c, p, Vec3::new(3.0, 0.0, 0.0), ahead, &[], Some(&scans));
        assert!(!r.active && out == ahead);
        // Off (no FOV set, or no scans given): nothing changes.
        let (out, _) = filter(&params(), p, Vec3::zeros(), side, &[], Some(&scans));
        assert_eq!(out, side);
        let (out, _) = filter(&c, p, Vec3::zeros(), side, &[], None);
        assert_eq!(out, side);
    }

    #[test]
    fn points_above_a_wall_close_by_limit_only_horizontal_motion() {
        let c = params();
        let p = Vec3::new(0.0, 0.0, 2.5);
        // Only the wall's upper rows, 0.6-0.9 m above the vehicle, 0.8 m ahead (elevation ~40°).
        let pts: Vec<Vec3> = wall(0.8).iter().map(|q| Vec3::new(q.x, q.y, q.z + 0.5 + 0.1 * (q.z - 2.1).max(0.0))).filter(|q| q.z > 3.1).collect();
        assert!(!pts.is_empty());
        let sp = (Vec3::new(0.3, 0.0, 2.5), Vec3::new(3.0, 0.0, 0.0), Vec3::zeros());
        let ((pos, vel, acc), r) = filter(&c, p, Vec3::new(3.0, 0.0, 0.0), sp, &pts, None);
        assert!(r.active && r.nearest > 0.8 && r.nearest < 1.3, "the point's own distance: {r:?}");
        assert!((vel + (pos - p) * c.position_gain).x <= allowed_approach_speed(r.nearest - 0.5, 3.0, 0.3) + 1e-3);
        assert!(vel.z == 0.0 && pos.z == 2.5 && acc.z == 0.0, "nothing vertical: {pos} {vel} {acc}");
        // A point straight overhead has no horizontal direction: it makes no plane.
        let (out, r) = filter(&c, p, Vec3::new(3.0, 0.0, 0.0), sp, &[Vec3::new(0.0, 0.0, 3.5)], None);
        assert!(!r.active && out == sp);
    }
}
