//! True obstacle geometry and hard-collision queries.
//!
//! Obstacles are parry3d shapes (vertical cylinders, yaw-rotated boxes, spheres); a uniform 2-D grid
//! over their footprints is the broad phase. Distances are to the obstacle *surface* (0 inside).
use fafp_types::Vec3;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use parry3d::query::{PointQuery, Ray, RayCast};
use parry3d::shape::{Ball, Cuboid, Cylinder};
use serde::{Deserialize, Serialize};

/// One obstacle primitive, in the scene (ENU) frame. Serialised exactly as docs/INTERFACES.md shows.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Obstacle {
    /// Vertical cylinder (tree trunk, pole) from `z_min` to `z_max`.
    Cylinder { center: [f32; 2], radius: f32, z_min: f32, z_max: f32 },
    /// Box rotated by `yaw` about +z (walls are long thin boxes).
    Box { center: [f32; 3], half_extents: [f32; 3], yaw: f32 },
    /// Sphere (irregular blobs are unions of spheres).
    Sphere { center: [f32; 3], radius: f32 },
}

impl Obstacle {
    /// Axis-aligned footprint (min_x, min_y, max_x, max_y).
    pub fn footprint(&self) -> [f32; 4] {
        match *self {
            Obstacle::Cylinder { center, radius, .. } => {
                [center[0] - radius, center[1] - radius, center[0] + radius, center[1] + radius]
            }
            Obstacle::Box { center, half_extents, yaw } => {
                let (s, c) = yaw.sin_cos();
                let ex = (c * half_extents[0]).abs() + (s * half_extents[1]).abs();
                let ey = (s * half_extents[0]).abs() + (c * half_extents[1]).abs();
                [center[0] - ex, center[1] - ey, center[0] + ex, center[1] + ey]
            }
            Obstacle::Sphere { center, radius } => {
                [center[0] - radius, center[1] - radius, center[0] + radius, center[1] + radius]
            }
        }
    }

    /// Vertical extent (z_min, z_max).
    pub fn z_range(&self) -> (f32, f32) {
        match *self {
            Obstacle::Cylinder { z_min, z_max, .. } => (z_min, z_max),
            Obstacle::Box { center, half_extents, .. } => (center[2] - half_extents[2], center[2] + half_extents[2]),
            Obstacle::Sphere { center, radius } => (center[2] - radius, center[2] + radius),
        }
    }

    /// All fields finite and sizes positive.
    pub fn is_valid(&self) -> bool {
        let fin = |v: &[f32]| v.iter().all(|x| x.is_finite());
        match self {
            Obstacle::Cylinder { center, radius, z_min, z_max } => {
                fin(center) && radius.is_finite() && *radius > 0.0 && z_min.is_finite() && z_max > z_min
            }
            Obstacle::Box { center, half_extents, yaw } => {
                fin(center) && fin(half_extents) && half_extents.iter().all(|h| *h > 0.0) && yaw.is_finite()
            }
            Obstacle::Sphere { center, radius } => fin(center) && radius.is_finite() && *radius > 0.0,
        }
    }
}

enum ShapeKind {
    Cylinder(Cylinder),
    Cuboid(Cuboid),
    Ball(Ball),
}

struct PlacedShape {
    iso: Isometry3<f32>,
    shape: ShapeKind,
}

impl PlacedShape {
    fn from_obstacle(o: &Obstacle) -> Self {
        match *o {
            Obstacle::Cylinder { center, radius, z_min, z_max } => {
                // parry's cylinder axis is +y: rotate it onto +z.
                let rot = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f32::consts::FRAC_PI_2);
                let t = Translation3::new(center[0], center[1], 0.5 * (z_min + z_max));
                PlacedShape { iso: Isometry3::from_parts(t, rot), shape: ShapeKind::Cylinder(Cylinder::new(0.5 * (z_max - z_min), radius)) }
            }
            Obstacle::Box { center, half_extents, yaw } => {
                let rot = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw);
                let t = Translation3::new(center[0], center[1], center[2]);
                PlacedShape { iso: Isometry3::from_parts(t, rot), shape: ShapeKind::Cuboid(Cuboid::new(Vector3::from(half_extents))) }
            }
            Obstacle::Sphere { center, radius } => PlacedShape {
                iso: Isometry3::translation(center[0], center[1], center[2]),
                shape: ShapeKind::Ball(Ball::new(radius)),
            },
        }
    }

    fn distance(&self, p: &Point3<f32>) -> f32 {
        match &self.shape {
            ShapeKind::Cylinder(s) => s.distance_to_point(&self.iso, p, true),
            ShapeKind::Cuboid(s) => s.distance_to_point(&self.iso, p, true),
            ShapeKind::Ball(s) => s.distance_to_point(&self.iso, p, true),
        }
    }

    fn cast_ray(&self, ray: &Ray, max: f32) -> Option<f32> {
        match &self.shape {
            ShapeKind::Cylinder(s) => s.cast_ray(&self.iso, ray, max, true),
            ShapeKind::Cuboid(s) => s.cast_ray(&self.iso, ray, max, true),
            ShapeKind::Ball(s) => s.cast_ray(&self.iso, ray, max, true),
        }
    }
}

/// Obstacle set with a 2-D grid broad phase for distance queries.
pub struct ObstacleField {
    shapes: Vec<PlacedShape>,
    origin: [f32; 2],
    cell: f32,
    nx: usize,
    ny: usize,
    cells: Vec<Vec<u32>>,
    /// Each shape's horizontal bounding box [x0, y0, x1, y1]: the distance to it is a lower bound
    /// on the distance to the shape, so most exact queries are skipped.
    footprints: Vec<[f32; 4]>,
    /// Upper bound on any obstacle's footprint half-size, for the search radius.
    max_half: f32,
}

impl ObstacleField {
    pub fn new(obstacles: &[Obstacle]) -> Self {
        let cell = 2.0f32;
        let mut lo = [f32::INFINITY; 2];
        let mut hi = [f32::NEG_INFINITY; 2];
        let mut max_half = 0.0f32;
        for o in obstacles {
            let f = o.footprint();
            lo = [lo[0].min(f[0]), lo[1].min(f[1])];
            hi = [hi[0].max(f[2]), hi[1].max(f[3])];
            max_half = max_half.max(0.5 * (f[2] - f[0])).max(0.5 * (f[3] - f[1]));
        }
        if obstacles.is_empty() {
            lo = [0.0, 0.0];
            hi = [1.0, 1.0];
        }
        let nx = (((hi[0] - lo[0]) / cell).ceil() as usize).max(1);
        let ny = (((hi[1] - lo[1]) / cell).ceil() as usize).max(1);
        let mut cells = vec![Vec::new(); nx * ny];
        for (i, o) in obstacles.iter().enumerate() {
            let f = o.footprint();
            let (x0, y0) = (((f[0] - lo[0]) / cell) as usize, ((f[1] - lo[1]) / cell) as usize);
            let (x1, y1) = ((((f[2] - lo[0]) / cell) as usize).min(nx - 1), (((f[3] - lo[1]) / cell) as usize).min(ny - 1));
            for cy in y0..=y1 {
                for cx in x0..=x1 {
                    cells[cy * nx + cx].push(i as u32);
                }
            }
        }
        let footprints = obstacles.iter().map(Obstacle::footprint).collect();
        ObstacleField { shapes: obstacles.iter().map(PlacedShape::from_obstacle).collect(), origin: lo, cell, nx, ny, cells, footprints, max_half }
    }

    pub fn len(&self) -> usize {
        self.shapes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.shapes.is_empty()
    }

    /// Grid cells (x0, y0, x1, y1, inclusive) covering the square of half-size `r` around `p`; None
    /// when it misses the grid.
    fn cell_range(&self, p: &Vec3, r: f32) -> Option<(usize, usize, usize, usize)> {
        let cx0 = ((p.x - r - self.origin[0]) / self.cell).floor();
        let cy0 = ((p.y - r - self.origin[1]) / self.cell).floor();
        let cx1 = ((p.x + r - self.origin[0]) / self.cell).floor();
        let cy1 = ((p.y + r - self.origin[1]) / self.cell).floor();
        if cx1 < 0.0 || cy1 < 0.0 || cx0 >= self.nx as f32 || cy0 >= self.ny as f32 {
            return None;
        }
        Some((cx0.max(0.0) as usize, cy0.max(0.0) as usize, (cx1 as usize).min(self.nx - 1), (cy1 as usize).min(self.ny - 1)))
    }

    /// Distance from `p` to the nearest obstacle surface, searched within `max_dist` (returns
    /// `max_dist` when nothing is closer). 0 inside an obstacle.
    pub fn distance(&self, p: &Vec3, max_dist: f32) -> f32 {
        let mut best = max_dist;
        let pt = Point3::from(*p);
        let Some((cx0, cy0, cx1, cy1)) = self.cell_range(p, max_dist) else { return best };
        for cy in cy0..=cy1 {
            for cx in cx0..=cx1 {
                // A shape in several cells is measured once per cell: the minimum is the same.
                for &i in &self.cells[cy * self.nx + cx] {
                    let f = &self.footprints[i as usize];
                    let (gx, gy) = ((f[0] - p.x).max(p.x - f[2]).max(0.0), (f[1] - p.y).max(p.y - f[3]).max(0.0));
                    // (best ≥ 0; the 1e-4 keeps the bound below the exact distance through f32 rounding.)
                    if gx * gx + gy * gy >= (best + 1e-4) * (best + 1e-4) {
                        continue;
                    }
                    let d = self.shapes[i as usize].distance(&pt);
                    if d < best {
                        best = d;
                    }
                }
            }
        }
        best
    }

    /// Clearance search radius that is always large enough to find an obstacle touching a
    /// sphere of `radius` around a point.
    pub fn search_radius(&self, radius: f32) -> f32 {
        radius + 1e-3
    }

    /// True when a sphere of `radius` at `p` intersects an obstacle.
    pub fn collides(&self, p: &Vec3, radius: f32) -> bool {
        self.distance(p, self.search_radius(radius)) < radius
    }

    /// Dense hard-collision check of the straight segment a→b with a sphere of `radius`,
    /// sampled at most `step` metres apart (both ends included).
    pub fn segment_collides(&self, a: &Vec3, b: &Vec3, radius: f32, step: f32) -> bool {
        let len = (b - a).norm();
        let n = ((len / step).ceil() as usize).max(1);
        (0..=n).any(|k| {
            let s = k as f32 / n as f32;
            self.collides(&(a + (b - a) * s), radius)
        })
    }

    pub fn max_half_extent(&self) -> f32 {
        self.max_half
    }

    /// Indices (ascending, each once) of the shapes whose footprint box comes within `radius` of
    /// `p` horizontally.
    pub fn near(&self, p: &Vec3, radius: f32) -> Vec<usize> {
        let r = radius;
        let Some((cx0, cy0, cx1, cy1)) = self.cell_range(p, r) else { return vec![] };
        let mut out: Vec<usize> = vec![];
        for cy in cy0..=cy1 {
            for cx in cx0..=cx1 {
                for &i in &self.cells[cy * self.nx + cx] {
                    let f = &self.footprints[i as usize];
                    let (gx, gy) = ((f[0] - p.x).max(p.x - f[2]).max(0.0), (f[1] - p.y).max(p.y - f[3]).max(0.0));
                    if gx * gx + gy * gy <= r * r {
                        out.push(i as usize);
                    }
                }
            }
        }
        out.sort_unstable();
        out.dedup();
        out
    }

    /// Horizontal bounding circle (centre x, centre y, radius) of shape `i`'s footprint.
    pub fn footprint_circle(&self, i: usize) -> (f32, f32, f32) {
        let f = &self.footprints[i];
        let (hx, hy) = (0.5 * (f[2] - f[0]), 0.5 * (f[3] - f[1]));
        (0.5 * (f[0] + f[2]), 0.5 * (f[1] + f[3]), hx.hypot(hy))
    }

    /// Distance along the unit vector `dir` from `o` to the first surface of shape `i`, if closer
    /// than `max` (0 when `o` is inside it).
    pub fn cast_ray_on(&self, i: usize, o: &Vec3, dir: &Vec3, max: f32) -> Option<f32> {
        self.shapes[i].cast_ray(&Ray::new(Point3::from(*o), *dir), max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field() -> ObstacleField {
        ObstacleField::new(&[
            Obstacle::Cylinder { center: [0.0, 0.0], radius: 0.5, z_min: 0.0, z_max: 10.0 },
            Obstacle::Box { center: [10.0, 0.0, 1.0], half_extents: [2.0, 0.25, 1.0], yaw: std::f32::consts::FRAC_PI_2 },
            Obstacle::Sphere { center: [0.0, 10.0, 3.0], radius: 1.0 },
        ])
    }

    #[test]
    fn cylinder_distance_is_radial_and_vertical() {
        let f = field();
        assert!((f.distance(&Vec3::new(2.0, 0.0, 5.0), 5.0) - 1.5).abs() < 1e-4);
        assert_eq!(f.distance(&Vec3::new(0.2, 0.0, 5.0), 5.0), 0.0);
        // above the top cap: vertical distance
        assert!((f.distance(&Vec3::new(0.0, 0.0, 11.0), 5.0) - 1.0).abs() < 1e-4);
    }

    #[test]
    fn box_rotated_by_yaw() {
        let f = field();
        // yaw 90°: the 2 m half-length now runs along y; 0.25 m half-thickness along x.
        assert!((f.distance(&Vec3::new(11.0, 0.0, 1.0), 5.0) - 0.75).abs() < 1e-4);
        assert!((f.distance(&Vec3::new(10.0, 3.0, 1.0), 5.0) - 1.0).abs() < 1e-4);
    }

    #[test]
    fn sphere_and_far_points() {
        let f = field();
        assert!((f.distance(&Vec3::new(0.0, 10.0, 5.0), 5.0) - 1.0).abs() < 1e-4);
        assert_eq!(f.distance(&Vec3::new(100.0, 100.0, 0.0), 3.0), 3.0);
    }

    #[test]
    fn segment_check_catches_a_pass_through() {
        let f = field();
        // Endpoints clear, the middle passes through the trunk.
        let (a, b) = (Vec3::new(-3.0, 0.0, 2.0), Vec3::new(3.0, 0.0, 2.0));
        assert!(!f.collides(&a, 0.25) && !f.collides(&b, 0.25));
        assert!(f.segment_collides(&a, &b, 0.25, 0.05));
        assert!(!f.segment_collides(&Vec3::new(-3.0, 1.0, 2.0), &Vec3::new(3.0, 1.0, 2.0), 0.25, 0.05));
    }
}
