//! The planning space shared by the four sampling planners: an axis-aligned box (a box with zero
//! z extent is the altitude-held plane) whose valid states keep `clearance` from every obstacle
//! surface of the true [`ObstacleField`].
use fafp_bench::geometry::ObstacleField;
use fafp_types::rng::Rng;
use fafp_types::Vec3;

/// Distance queries look this far beyond the clearance: enough for sphere tracing to take long
/// steps in open space without scanning many grid cells of the field.
const TRACE_LOOKAHEAD: f32 = 1.5;

pub struct Space<'a> {
    pub field: &'a ObstacleField,
    /// Obstacle-surface distance every state keeps (m): UAV radius + safety margin.
    pub clearance: f32,
    pub lo: Vec3,
    pub hi: Vec3,
    /// Smallest sphere-tracing step (m); motion checks resolve obstacles thinner than this poorly,
    /// which is why expert trajectories are re-checked densely at the end.
    pub min_step: f32,
}

impl<'a> Space<'a> {
    pub fn new(field: &'a ObstacleField, clearance: f32, lo: Vec3, hi: Vec3) -> Self {
        Space { field, clearance, lo, hi, min_step: 0.05 }
    }

    /// True when the box has no height: planning happens in the plane z = lo.z.
    pub fn is_flat(&self) -> bool {
        self.hi.z - self.lo.z < 1e-4
    }

    /// Dimension of the sampled space (2 for the altitude-held plane, else 3).
    pub fn dim(&self) -> usize {
        if self.is_flat() {
            2
        } else {
            3
        }
    }

    /// Lebesgue measure of the box in its own dimension (area when flat).
    pub fn measure(&self) -> f32 {
        let e = self.hi - self.lo;
        if self.is_flat() {
            e.x * e.y
        } else {
            e.x * e.y * e.z
        }
    }

    pub fn contains(&self, p: &Vec3) -> bool {
        (0..3).all(|i| p[i] >= self.lo[i] - 1e-4 && p[i] <= self.hi[i] + 1e-4)
    }

    fn clearance_at(&self, p: &Vec3) -> f32 {
        self.field.distance(p, self.clearance + TRACE_LOOKAHEAD)
    }

    pub fn is_valid(&self, p: &Vec3) -> bool {
        self.contains(p) && self.clearance_at(p) >= self.clearance
    }

    /// Straight-line motion check by sphere tracing: the field distance is 1-Lipschitz, so a point
    /// with surface distance d has a free ball of radius d − clearance around it to step through.
    pub fn motion_valid(&self, a: &Vec3, b: &Vec3) -> bool {
        if !self.contains(a) || !self.contains(b) {
            return false;
        }
        let len = (b - a).norm();
        if len < 1e-6 {
            return self.clearance_at(a) >= self.clearance;
        }
        let dir = (b - a) / len;
        let mut s = 0.0f32;
        loop {
            let p = a + dir * s.min(len);
            let d = self.clearance_at(&p);
            if d < self.clearance {
                return false;
            }
            if s >= len {
                return true;
            }
            s += (d - self.clearance).max(self.min_step);
        }
    }

    /// Uniform sample of the box (not checked for validity).
    pub fn sample_uniform(&self, rng: &mut Rng) -> Vec3 {
        let u = |rng: &mut Rng, i: usize| self.lo[i] + (self.hi[i] - self.lo[i]) * rng.f64() as f32;
        let (x, y) = (u(rng, 0), u(rng, 1));
        let z = if self.is_flat() { self.lo.z } else { u(rng, 2) };
        Vec3::new(x, y, z)
    }

    /// Uniform sample of the informed set {x : |x−a| + |x−b| ≤ c_best} ∩ box (Gammell et al. 2014:
    /// a prolate hyperspheroid with foci a, b). Falls back to the box when `c_best` is infinite or
    /// the ellipsoid rarely intersects the box.
    pub fn sample_informed(&self, a: &Vec3, b: &Vec3, c_best: f32, rng: &mut Rng) -> Vec3 {
        let c_min = (b - a).norm();
        if !c_best.is_finite() || c_min < 1e-6 || c_best <= c_min {
            return self.sample_uniform(rng);
        }
        if informed_measure(c_best, c_min, self.dim()) >= self.measure() {
            return self.sample_uniform(rng);
        }
        let e1 = (b - a) / c_min;
        let e2 = if self.is_flat() || e1.xy().norm() > 1e-3 { Vec3::new(-e1.y, e1.x, 0.0).normalize() } else { Vec3::x() };
        let e3 = e1.cross(&e2);
        let r1 = 0.5 * c_best;
        let r2 = 0.5 * (c_best * c_best - c_min * c_min).sqrt();
        let centre = 0.5 * (a + b);
        for _ in 0..64 {
            let u = unit_ball(rng, self.dim());
            let mut p = centre + e1 * (r1 * u.x) + e2 * (r2 * u.y) + e3 * (r2 * u.z);
            if self.is_flat() {
                p.z = self.lo.z;
            }
            if self.contains(&p) {
                return p;
            }
        }
        self.sample_uniform(rng)
    }
}

/// Measure of the informed set (area of the ellipse in 2-D, volume of the spheroid in 3-D).
pub fn informed_measure(c_best: f32, c_min: f32, dim: usize) -> f32 {
    if !c_best.is_finite() {
        return f32::INFINITY;
    }
    let r1 = 0.5 * c_best;
    let r2 = 0.5 * (c_best * c_best - c_min * c_min).max(0.0).sqrt();
    if dim == 2 {
        std::f32::consts::PI * r1 * r2
    } else {
        4.0 / 3.0 * std::f32::consts::PI * r1 * r2 * r2
    }
}

/// Volume of the unit ball ζ_d.
pub fn unit_ball_measure(dim: usize) -> f32 {
    if dim == 2 {
        std::f32::consts::PI
    } else {
        4.0 / 3.0 * std::f32::consts::PI
    }
}

/// Uniform point in the unit ball of dimension `dim` (z = 0 when 2), by rejection.
fn unit_ball(rng: &mut Rng, dim: usize) -> Vec3 {
    loop {
        let x = rng.uniform_f32(-1.0, 1.0);
        let y = rng.uniform_f32(-1.0, 1.0);
        let z = if dim == 3 { rng.uniform_f32(-1.0, 1.0) } else { 0.0 };
        if x * x + y * y + z * z <= 1.0 {
            return Vec3::new(x, y, z);
        }
    }
}

/// Index of the point of `pts` nearest to `p` (linear scan: trees here hold at most a few thousand
/// nodes, where a scan beats maintaining a k-d tree under insertion).
pub fn nearest(pts: &[Vec3], p: &Vec3) -> usize {
    let mut best = (0usize, f32::INFINITY);
    for (i, q) in pts.iter().enumerate() {
        let d = (q - p).norm_squared();
        if d < best.1 {
            best = (i, d);
        }
    }
    best.0
}

/// Indices of the points of `pts` within `r` of `p`.
pub fn within(pts: &[Vec3], p: &Vec3, r: f32) -> Vec<usize> {
    let r2 = r * r;
    pts.iter().enumerate().filter(|(_, q)| (*q - p).norm_squared() <= r2).map(|(i, _)| i).collect()
}

/// Move from `from` toward `to` by at most `eta`.
pub fn steer(from: &Vec3, to: &Vec3, eta: f32) -> Vec3 {
    let d = to - from;
    let n = d.norm();
    if n <= eta {
        *to
    } else {
        from + d * (eta / n)
    }
}

/// Length of a polyline.
pub fn path_length(path: &[Vec3]) -> f32 {
    path.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
}
