//! Target route generation: a clearance-weighted A* through the obstacle field, smoothed and
//! time-parameterised with turn slow-downs. A route that cannot be found or smoothed within the
//! clearance is a *skip* of that generator candidate (the paper skips one such case).
use fafp_types::error::{CoreError, Result};
use crate::geometry::ObstacleField;
use crate::mission::Agility;
use fafp_types::rng::Rng;
use fafp_types::Vec3;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// 2-D clearance grid at the target altitude.
pub struct ClearanceGrid {
    pub origin: [f32; 2],
    pub res: f32,
    pub nx: usize,
    pub ny: usize,
    pub clr: Vec<f32>,
}

/// Clearances are searched this far (m); larger values read as this cap.
const CLR_CAP: f32 = 3.0;

impl ClearanceGrid {
    pub fn new(field: &ObstacleField, lo: [f32; 2], hi: [f32; 2], res: f32, z: f32) -> Self {
        let nx = ((hi[0] - lo[0]) / res).ceil() as usize + 1;
        let ny = ((hi[1] - lo[1]) / res).ceil() as usize + 1;
        let mut clr = vec![0.0; nx * ny];
        for iy in 0..ny {
            for ix in 0..nx {
                let p = Vec3::new(lo[0] + ix as f32 * res, lo[1] + iy as f32 * res, z);
                clr[iy * nx + ix] = field.distance(&p, CLR_CAP);
            }
        }
        ClearanceGrid { origin: lo, res, nx, ny, clr }
    }

    fn cell_of(&self, x: f32, y: f32) -> Option<(usize, usize)> {
        let ix = ((x - self.origin[0]) / self.res).round();
        let iy = ((y - self.origin[1]) / self.res).round();
        if ix < 0.0 || iy < 0.0 || ix as usize >= self.nx || iy as usize >= self.ny {
            None
        } else {
            Some((ix as usize, iy as usize))
        }
    }

    fn pos(&self, ix: usize, iy: usize) -> [f32; 2] {
        [self.origin[0] + ix as f32 * self.res, self.origin[1] + iy as f32 * self.res]
    }
}

#[derive(PartialEq)]
struct Node(f32, usize);
impl Eq for Node {}
impl PartialOrd for Node {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Node {
    fn cmp(&self, o: &Self) -> Ordering {
        o.0.total_cmp(&self.0).then(o.1.cmp(&self.1))
    }
}

/// A* from `a` to `b` over cells with clearance >= `min_clr`; the step cost grows as clearance
/// falls below `comfort` so routes prefer open corridors without hugging the centre of every gap.
fn astar(g: &ClearanceGrid, a: [f32; 2], b: [f32; 2], min_clr: f32, comfort: f32) -> Option<Vec<[f32; 2]>> {
    let (sx, sy) = g.cell_of(a[0], a[1])?;
    let (gx, gy) = g.cell_of(b[0], b[1])?;
    let idx = |x: usize, y: usize| y * g.nx + x;
    let (s, goal) = (idx(sx, sy), idx(gx, gy));
    if g.clr[s] < min_clr || g.clr[goal] < min_clr {
        return None;
    }
    let n = g.nx * g.ny;
    let mut cost = vec![f32::INFINITY; n];
    let mut prev = vec![usize::MAX; n];
    let mut heap = BinaryHeap::new();
    let h = |i: usize| {
        let (x, y) = (i % g.nx, i / g.nx);
        (((x as f32 - gx as f32).powi(2) + (y as f32 - gy as f32).powi(2)).sqrt()) * g.res
    };
    cost[s] = 0.0;
    heap.push(Node(h(s), s));
    const NB: [(i32, i32, f32); 8] = [
        (1, 0, 1.0), (-1, 0, 1.0), (0, 1, 1.0), (0, -1, 1.0),
        (1, 1, std::f32::consts::SQRT_2), (1, -1, std::f32::consts::SQRT_2),
        (-1, 1, std::f32::consts::SQRT_2), (-1, -1, std::f32::consts::SQRT_2),
    ];
    while let Some(Node(_, i)) = heap.pop() {
        if i == goal {
            let mut path = vec![];
            let mut c = i;
            while c != usize::MAX {
                path.push(g.pos(c % g.nx, c / g.nx));
                c = prev[c];
            }
            path.reverse();
            return Some(path);
        }
        let (x, y) = ((i % g.nx) as i32, (i / g.nx) as i32);
        for (dx, dy, l) in NB {
            let (nx, ny) = (x + dx, y + dy);
            if nx < 0 || ny < 0 || nx as usize >= g.nx || ny as usize >= g.ny {
                continue;
            }
            let j = idx(nx as usize, ny as usize);
            let c = g.clr[j];
            if c < min_clr {
                continue;
            }
            let penalty = 1.0 + 3.0 * ((comfort - c).max(0.0) / comfort);
            let nc = cost[i] + l * g.res * penalty;
            if nc < cost[j] {
                cost[j] = nc;
                prev[j] = i;
                heap.push(Node(nc + h(j), j));
            }
        }
    }
    None
}

/// Resample a polyline at uniform arc-length spacing `ds`.
pub fn resample(pts: &[[f32; 2]], ds: f32) -> Vec<[f32; 2]> {
    if pts.len() < 2 {
        return pts.to_vec();
    }
    let mut out = vec![pts[0]];
    let mut carry = 0.0f32;
    for w in pts.windows(2) {
        let (a, b) = (w[0], w[1]);
        let seg = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        if seg <= 1e-9 {
            continue;
        }
        let mut s = ds - carry;
        while s <= seg {
            let u = s / seg;
            out.push([a[0] + (b[0] - a[0]) * u, a[1] + (b[1] - a[1]) * u]);
            s += ds;
        }
        carry = seg - (s - ds);
    }
    let last = *pts.last().unwrap_or(&pts[0]);
    if out.last().map(|p| (p[0] - last[0]).abs() + (p[1] - last[1]).abs() > 1e-4).unwrap_or(true) {
        out.push(last);
    }
    out
}

fn clearance_at(field: &ObstacleField, p: [f32; 2], z: f32) -> f32 {
    field.distance(&Vec3::new(p[0], p[1], z), CLR_CAP)
}

/// Move `p` up the clearance gradient by `(want − clearance).min(max_step)` when it is closer than
/// `want`; false when it is clear or the gradient vanishes (deep inside an obstacle).
fn push_out(field: &ObstacleField, p: &mut [f32; 2], z: f32, want: f32, max_step: f32) -> bool {
    let c = clearance_at(field, *p, z);
    if c >= want {
        return false;
    }
    let e = 0.05;
    let gx = clearance_at(field, [p[0] + e, p[1]], z) - clearance_at(field, [p[0] - e, p[1]], z);
    let gy = clearance_at(field, [p[0], p[1] + e], z) - clearance_at(field, [p[0], p[1] - e], z);
    let gn = (gx * gx + gy * gy).sqrt();
    if gn <= 1e-6 {
        return false;
    }
    let step = (want - c).min(max_step);
    p[0] += step * gx / gn;
    p[1] += step * gy / gn;
    true
}

/// Point `i` moved 0.3 of the way along the discrete Laplacian of its neighbours.
fn laplacian_step(pts: &[[f32; 2]], i: usize) -> [f32; 2] {
    let lap = [pts[i - 1][0] + pts[i + 1][0] - 2.0 * pts[i][0], pts[i - 1][1] + pts[i + 1][1] - 2.0 * pts[i][1]];
    [pts[i][0] + 0.3 * lap[0], pts[i][1] + 0.3 * lap[1]]
}

/// Laplacian smoothing with an obstacle push-back; endpoints fixed.
fn smooth(field: &ObstacleField, pts: &mut [[f32; 2]], z: f32, want: f32) {
    let n = pts.len();
    if n < 3 {
        return;
    }
    for it in 0..120 {
        for i in 1..n - 1 {
            pts[i] = laplacian_step(pts, i);
        }
        if it % 2 == 0 {
            for p in pts.iter_mut().take(n - 1).skip(1) {
                push_out(field, p, z, want, 0.1);
            }
        }
    }
}

/// Laplacian smoothing that never moves a point closer than `floor` to an obstacle (a move that
/// would is not taken); endpoints fixed. The route search's cells all clear `floor`, so the
/// smoothed route does too at its samples.
fn smooth_within(field: &ObstacleField, pts: &mut [[f32; 2]], z: f32, floor: f32) {
    let n = pts.len();
    if n < 3 {
        return;
    }
    for _ in 0..120 {
        for i in 1..n - 1 {
            let q = laplacian_step(pts, i);
            if clearance_at(field, q, z) >= floor.min(clearance_at(field, pts[i], z)) {
                pts[i] = q;
            }
        }
    }
}

/// Move every point closer than `want` to an obstacle out along the clearance gradient (up to 40
/// passes of ≤ 5 cm): smoothing cuts corners of boxes and walls that the route search kept clear of.
fn push_clear(field: &ObstacleField, pts: &mut [[f32; 2]], z: f32, want: f32) {
    for _ in 0..40 {
        let mut moved = false;
        for p in pts.iter_mut() {
            moved |= push_out(field, p, z, want, 0.05);
        }
        if !moved {
            break;
        }
    }
}

/// The cell with the largest clearance within `radius` of `p` (p itself when outside the grid).
fn open_cell_near(grid: &ClearanceGrid, p: [f32; 2], radius: f32) -> [f32; 2] {
    let Some((ix, iy)) = grid.cell_of(p[0], p[1]) else { return p };
    let mut best = (grid.clr[iy * grid.nx + ix], p);
    let r = (radius / grid.res) as i32;
    for dy in -r..=r {
        for dx in -r..=r {
            let (cx, cy) = (ix as i32 + dx, iy as i32 + dy);
            if cx >= 0 && cy >= 0 && (cx as usize) < grid.nx && (cy as usize) < grid.ny && dx * dx + dy * dy <= r * r {
                let c = grid.clr[cy as usize * grid.nx + cx as usize];
                if c > best.0 {
                    best = (c, grid.pos(cx as usize, cy as usize));
                }
            }
        }
    }
    best.1
}

/// The agile target's speed events along its route (arc length s in metres).
struct Events {
    /// (s, dwell seconds).
    stops: Vec<(f32, f32)>,
    /// (s start, s end, factor).
    sprints: Vec<(f32, f32, f32)>,
}

impl Events {
    /// Event counts are the expected number over `length` rounded stochastically; positions are
    /// uniform along the route.
    fn draw(a: &Agility, length: f32, rng: &mut Rng) -> Events {
        let count = |rate: f32, rng: &mut Rng| (rate * length / 100.0 + rng.uniform_f32(0.0, 1.0)).floor() as usize;
        let n_stops = count(a.stops_per_100m, rng);
        let mut stops: Vec<(f32, f32)> = (0..n_stops).map(|_| (rng.uniform_f32(0.0, length), rng.uniform_f32(a.stop_s[0], a.stop_s[1]))).collect();
        stops.sort_by(|x, y| x.0.total_cmp(&y.0));
        let n_sprints = count(a.sprints_per_100m, rng);
        let sprints = (0..n_sprints)
            .map(|_| {
                let s0 = rng.uniform_f32(0.0, length);
                (s0, s0 + rng.uniform_f32(a.sprint_length_m[0], a.sprint_length_m[1]), rng.uniform_f32(a.sprint_factor[0], a.sprint_factor[1]))
            })
            .collect();
        Events { stops, sprints }
    }

    fn sprint_factor(&self, s: f32) -> f32 {
        self.sprints.iter().filter(|(a, b, _)| s >= *a && s <= *b).map(|x| x.2).fold(1.0, f32::max)
    }
}

/// A time-parameterised target route.
pub struct TimedRoute {
    /// Positions sampled every `dt` starting at time `t_start` (relative to the path origin).
    pub positions: Vec<Vec3>,
    pub velocities: Vec<Vec3>,
}

pub struct RouteSpec {
    pub start: [f32; 2],
    pub end_x: f32,
    pub half_width: f32,
    pub leg_length: f32,
    pub lateral_spread: f32,
    pub clearance: f32,
    pub altitude: f32,
    pub speed: f32,
    pub max_lateral_accel: f32,
    pub max_longitudinal_accel: f32,
    pub comfort: f32,
    pub speed_wave: f32,
    pub agility: Option<Agility>,
    /// Push the smoothed route back out to the clearance where smoothing cut in (else: skip).
    pub repair: bool,
    /// Lowest x a doubling-back waypoint may take.
    pub min_x: f32,
    pub dt: f32,
    /// Samples needed from the path origin.
    pub samples: usize,
}

/// Generate the target route: waypoints with random lateral offsets, A* legs, smoothing, clearance
/// check, then a speed profile (nominal speed with a slow ±10 % variation, limited by lateral
/// acceleration in turns and by 1 m/s² along the path).
pub fn generate(field: &ObstacleField, grid: &ClearanceGrid, spec: &RouteSpec, rng: &mut Rng) -> Result<TimedRoute> {
    let mut wps = vec![spec.start];
    let mut x = spec.start[0];
    let mut went_back = false;
    while x < spec.end_x {
        // An agile target sometimes doubles back (never twice in a row, so the route always ends).
        let back = match &spec.agility {
            Some(a) => {
                let b = !went_back && wps.len() > 1 && rng.f64() < a.double_back as f64;
                if b {
                    x = (x - rng.uniform_f32(a.double_back_m[0], a.double_back_m[1])).max(spec.min_x);
                }
                b
            }
            None => false,
        };
        went_back = back;
        if !back {
            x = (x + spec.leg_length * rng.uniform_f32(0.8, 1.2)).min(spec.end_x);
        }
        let y = rng.uniform_f32(-1.0, 1.0) * spec.lateral_spread * spec.half_width;
        wps.push([x, y]);
    }
    let comfort = spec.clearance + spec.comfort;
    let mut path: Vec<[f32; 2]> = vec![];
    // Blocked waypoints (and the start) move to the most open cell within 2 m.
    for w in wps.iter_mut() {
        *w = open_cell_near(grid, *w, 2.0);
    }
    for w in wps.windows(2) {
        let (a, b) = (w[0], w[1]);
        let a = path.last().copied().unwrap_or(a);
        let leg = astar(grid, a, b, spec.clearance + 0.15, comfort)
            .ok_or_else(|| CoreError::TargetPath(format!("no route between ({:.1},{:.1}) and ({:.1},{:.1})", a[0], a[1], b[0], b[1])))?;
        path.extend(leg.into_iter().skip(if path.is_empty() { 0 } else { 1 }));
    }
    let mut pts = resample(&path, 0.5);
    if spec.repair {
        smooth_within(field, &mut pts, spec.altitude, spec.clearance + 0.1);
    } else {
        smooth(field, &mut pts, spec.altitude, spec.clearance + 0.3);
    }
    let mut fine = resample(&pts, 0.1);
    if spec.repair {
        push_clear(field, &mut fine, spec.altitude, spec.clearance + 0.05);
    }
    if let Some(p) = fine.iter().find(|p| clearance_at(field, **p, spec.altitude) < spec.clearance) {
        return Err(CoreError::TargetPath(format!("smoothed route too close to an obstacle near ({:.1},{:.1})", p[0], p[1])));
    }
    // Speed profile along `fine` (spacing 0.1 m).
    let n = fine.len();
    let ds = 0.1f32;
    let phase = rng.uniform_f32(0.0, std::f32::consts::TAU);
    let period = rng.uniform_f32(20.0, 40.0);
    let length = (n - 1) as f32 * ds;
    let events = spec.agility.as_ref().map(|a| Events::draw(a, length, rng));
    let mut v: Vec<f32> = (0..n)
        .map(|i| {
            let s = i as f32 * ds;
            let mut nominal = spec.speed * (1.0 + spec.speed_wave * (std::f32::consts::TAU * s / period + phase).sin());
            if let (Some(e), Some(a)) = (&events, &spec.agility) {
                nominal = (nominal * e.sprint_factor(s)).min(a.max_speed);
            }
            let (a, b) = (fine[i.saturating_sub(5)], fine[(i + 5).min(n - 1)]);
            let c = fine[i];
            let h1 = (c[1] - a[1]).atan2(c[0] - a[0]);
            let h2 = (b[1] - c[1]).atan2(b[0] - c[0]);
            let mut dh = (h2 - h1).abs();
            if dh > std::f32::consts::PI {
                dh = std::f32::consts::TAU - dh;
            }
            let kappa = dh / (10.0 * ds);
            if kappa > 1e-4 {
                nominal.min((spec.max_lateral_accel / kappa).sqrt()).max(0.3 * spec.speed)
            } else {
                nominal
            }
        })
        .collect();
    if let Some(e) = &events {
        // Decelerate into each stop and accelerate out of it at the along-path limit.
        for (s_stop, _) in &e.stops {
            for (i, vi) in v.iter_mut().enumerate() {
                *vi = vi.min((2.0 * spec.max_longitudinal_accel * (i as f32 * ds - s_stop).abs()).sqrt());
            }
        }
    }
    let a_long = spec.max_longitudinal_accel;
    for i in 1..n {
        v[i] = v[i].min((v[i - 1] * v[i - 1] + 2.0 * a_long * ds).sqrt());
    }
    for i in (0..n - 1).rev() {
        v[i] = v[i].min((v[i + 1] * v[i + 1] + 2.0 * a_long * ds).sqrt());
    }
    // Arc-length → time, then sample at dt.
    let mut t = vec![0.0f32; n];
    for i in 1..n {
        t[i] = t[i - 1] + 2.0 * ds / (v[i] + v[i - 1]).max(1e-3);
        // A stop between samples i-1 and i holds the target there for its dwell time.
        if let Some(e) = &events {
            for (s_stop, dwell) in &e.stops {
                if *s_stop > (i - 1) as f32 * ds && *s_stop <= i as f32 * ds {
                    t[i] += dwell;
                }
            }
        }
    }
    let t_total = t[n - 1];
    let needed = (spec.samples as f32 - 1.0) * spec.dt;
    if t_total < needed {
        return Err(CoreError::TargetPath(format!("route lasts {t_total:.1} s, episode needs {needed:.1} s")));
    }
    let mut positions = Vec::with_capacity(spec.samples);
    let mut j = 0usize;
    for k in 0..spec.samples {
        let tk = k as f32 * spec.dt;
        while j + 1 < n - 1 && t[j + 1] < tk {
            j += 1;
        }
        let u = ((tk - t[j]) / (t[j + 1] - t[j]).max(1e-6)).clamp(0.0, 1.0);
        let p = [fine[j][0] + (fine[j + 1][0] - fine[j][0]) * u, fine[j][1] + (fine[j + 1][1] - fine[j][1]) * u];
        positions.push(Vec3::new(p[0], p[1], spec.altitude));
    }
    let velocities = (0..positions.len())
        .map(|k| {
            let (a, b) = (k.saturating_sub(1), (k + 1).min(positions.len() - 1));
            (positions[b] - positions[a]) / ((b - a) as f32 * spec.dt)
        })
        .collect();
    Ok(TimedRoute { positions, velocities })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resample_spacing() {
        let r = resample(&[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]], 0.25);
        assert_eq!(r.len(), 9);
        for w in r.windows(2) {
            let d = ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt();
            assert!(d <= 0.2501, "{d}");
        }
    }
}
