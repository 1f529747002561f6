//! Fit vertical cylinders to local obstacle points (the geometry Future-MPC plans against).
//!
//! Points are binned on a 0.5 m horizontal grid and grouped into 8-connected components. A compact
//! component (≤ 1.4 m across) becomes one covering cylinder; an elongated one (walls, merged rows)
//! is cut into 1 m tiles, each covered by its own cylinder. Covering radii over-approximate the true
//! surface, which is the conservative side for clearance.
use fafp_types::Vec3;
use std::collections::HashMap;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cylinder {
    pub cx: f32,
    pub cy: f32,
    pub r: f32,
    /// Vertical extent; `z0 = -inf` for obstacles standing on the ground.
    pub z0: f32,
    pub z1: f32,
}

impl Cylinder {
    /// Distance from `p` to the cylinder surface (0 inside).
    pub fn distance(&self, p: &Vec3) -> f32 {
        let rho = ((p.x - self.cx).powi(2) + (p.y - self.cy).powi(2)).sqrt();
        let dr = (rho - self.r).max(0.0);
        let dz = (self.z0 - p.z).max(p.z - self.z1).max(0.0);
        (dr * dr + dz * dz).sqrt()
    }
}

fn cover(points: &[Vec3], ground_z: f32) -> Cylinder {
    let n = points.len() as f32;
    let (cx, cy) = (points.iter().map(|p| p.x).sum::<f32>() / n, points.iter().map(|p| p.y).sum::<f32>() / n);
    let r = points.iter().map(|p| ((p.x - cx).powi(2) + (p.y - cy).powi(2)).sqrt()).fold(0.0, f32::max).max(0.1);
    let z0 = points.iter().map(|p| p.z).fold(f32::INFINITY, f32::min) - 0.3;
    let z1 = points.iter().map(|p| p.z).fold(f32::NEG_INFINITY, f32::max) + 0.3;
    Cylinder { cx, cy, r, z0: if z0 < ground_z + 0.5 { f32::NEG_INFINITY } else { z0 }, z1 }
}

/// Groups of points of one obstacle: 8-connected components of a 0.5 m grid, in a deterministic
/// order. Elongated components (> 1.4 m across: walls, merged rows) come cut into 1 m grid tiles.
fn pieces(points: &[Vec3]) -> Vec<Vec<Vec3>> {
    const CELL: f32 = 0.5;
    let key = |p: &Vec3| ((p.x / CELL).floor() as i32, (p.y / CELL).floor() as i32);
    let mut cells: HashMap<(i32, i32), Vec<usize>> = HashMap::new();
    for (i, p) in points.iter().enumerate() {
        cells.entry(key(p)).or_default().push(i);
    }
    // Deterministic component order: sort cell keys.
    let mut keys: Vec<(i32, i32)> = cells.keys().copied().collect();
    keys.sort_unstable();
    let mut seen: HashMap<(i32, i32), bool> = HashMap::new();
    let mut out = vec![];
    for k in keys {
        if seen.contains_key(&k) {
            continue;
        }
        let mut stack = vec![k];
        seen.insert(k, true);
        let mut comp: Vec<usize> = vec![];
        while let Some(c) = stack.pop() {
            comp.extend(&cells[&c]);
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let nb = (c.0 + dx, c.1 + dy);
                    if cells.contains_key(&nb) && !seen.contains_key(&nb) {
                        seen.insert(nb, true);
                        stack.push(nb);
                    }
                }
            }
        }
        comp.sort_unstable();
        let pts: Vec<Vec3> = comp.iter().map(|&i| points[i]).collect();
        let (mut lo, mut hi) = ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]);
        for p in &pts {
            lo = [lo[0].min(p.x), lo[1].min(p.y)];
            hi = [hi[0].max(p.x), hi[1].max(p.y)];
        }
        if (hi[0] - lo[0]).hypot(hi[1] - lo[1]) <= 1.4 {
            out.push(pts);
        } else {
            let mut tiles: HashMap<(i32, i32), Vec<Vec3>> = HashMap::new();
            for p in &pts {
                tiles.entry((p.x.floor() as i32, p.y.floor() as i32)).or_default().push(*p);
            }
            let mut tk: Vec<_> = tiles.keys().copied().collect();
            tk.sort_unstable();
            out.extend(tk.into_iter().filter_map(|t| tiles.remove(&t)));
        }
    }
    out
}

/// Cylinders covering `points`; `ground_z` is the ground height in the points' frame.
pub fn fit_cylinders(points: &[Vec3], ground_z: f32) -> Vec<Cylinder> {
    pieces(points).iter().map(|p| cover(p, ground_z)).collect()
}

/// A vertical capsule: every point within `r` of the horizontal segment a–b, over [z0, z1]. A
/// cylinder is the capsule with a = b.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Capsule {
    pub a: [f32; 2],
    pub b: [f32; 2],
    pub r: f32,
    pub z0: f32,
    pub z1: f32,
}

impl Capsule {
    /// The point of the segment nearest to `p` (horizontally).
    pub fn nearest_axis_point(&self, p: &Vec3) -> [f32; 2] {
        let (ux, uy) = (self.b[0] - self.a[0], self.b[1] - self.a[1]);
        let l2 = ux * ux + uy * uy;
        let t = if l2 < 1e-12 { 0.0 } else { (((p.x - self.a[0]) * ux + (p.y - self.a[1]) * uy) / l2).clamp(0.0, 1.0) };
        [self.a[0] + t * ux, self.a[1] + t * uy]
    }

    /// The cylinder of radius r around the axis point nearest to `p`: the capsule's surface near `p`.
    pub fn local_cylinder(&self, p: &Vec3) -> Cylinder {
        let [cx, cy] = self.nearest_axis_point(p);
        Cylinder { cx, cy, r: self.r, z0: self.z0, z1: self.z1 }
    }
}

/// The tighter cover of one piece: its covering cylinder, or a capsule along the points' principal
/// axis with the largest distance to that axis as radius (a wall tile: its own thickness, where
/// the covering circle of a 1 m tile reaches ≈ 0.35 m beyond a 0.3 m wall and closes gaps).
fn cover_capsule(points: &[Vec3], ground_z: f32) -> Capsule {
    let cyl = cover(points, ground_z);
    let n = points.len() as f32;
    let (sxx, syy, sxy) = points.iter().fold((0.0, 0.0, 0.0), |(a, b, c), p| {
        let (dx, dy) = (p.x - cyl.cx, p.y - cyl.cy);
        (a + dx * dx / n, b + dy * dy / n, c + dx * dy / n)
    });
    let th = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let (ux, uy) = (th.cos(), th.sin());
    let proj = |p: &Vec3| (p.x - cyl.cx) * ux + (p.y - cyl.cy) * uy;
    let (s0, s1) = points.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), p| (lo.min(proj(p)), hi.max(proj(p))));
    let mut cap = Capsule { a: [cyl.cx + ux * s0, cyl.cy + uy * s0], b: [cyl.cx + ux * s1, cyl.cy + uy * s1], r: 0.0, z0: cyl.z0, z1: cyl.z1 };
    cap.r = points.iter().map(|p| {
        let [qx, qy] = cap.nearest_axis_point(p);
        (p.x - qx).hypot(p.y - qy)
    }).fold(0.0, f32::max).max(0.1);
    let capsule_area = 2.0 * cap.r * (s1 - s0) + std::f32::consts::PI * cap.r * cap.r;
    if capsule_area < std::f32::consts::PI * cyl.r * cyl.r {
        cap
    } else {
        Capsule { a: [cyl.cx, cyl.cy], b: [cyl.cx, cyl.cy], r: cyl.r, z0: cyl.z0, z1: cyl.z1 }
    }
}

/// Capsules covering `points`: the same pieces as [`fit_cylinders`], each with the tighter of its
/// covering cylinder and a principal-axis capsule.
pub fn fit_capsules(points: &[Vec3], ground_z: f32) -> Vec<Capsule> {
    pieces(points).iter().map(|p| cover_capsule(p, ground_z)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_tree_one_cylinder() {
        let pts: Vec<Vec3> = (0..24).map(|i| {
            let a = i as f32 * 0.5;
            Vec3::new(3.0 + 0.4 * a.cos(), -1.0 + 0.4 * a.sin(), (i % 6) as f32 - 2.0)
        }).collect();
        let c = fit_cylinders(&pts, -2.5);
        assert_eq!(c.len(), 1);
        assert!((c[0].cx - 3.0).abs() < 0.1 && (c[0].cy + 1.0).abs() < 0.1);
        assert!(c[0].r >= 0.39 && c[0].r < 0.5);
        assert_eq!(c[0].z0, f32::NEG_INFINITY);
        // covers every point
        assert!(pts.iter().all(|p| c[0].distance(p) == 0.0));
    }

    #[test]
    fn a_wall_becomes_tiles_that_cover_it() {
        let pts: Vec<Vec3> = (0..60).map(|i| Vec3::new(i as f32 * 0.1, 2.0, 0.0)).collect();
        let c = fit_cylinders(&pts, -3.0);
        assert!(c.len() >= 5, "{}", c.len());
        for p in &pts {
            assert!(c.iter().any(|cy| cy.distance(p) == 0.0));
        }
    }

    #[test]
    fn floating_blob_keeps_its_bottom() {
        let pts = vec![Vec3::new(0.0, 0.0, 3.0), Vec3::new(0.3, 0.0, 3.5)];
        let c = fit_cylinders(&pts, -2.5);
        assert!(c[0].z0 > 2.0);
        assert!(c[0].distance(&Vec3::new(0.1, 0.0, 0.0)) > 2.0);
    }

    #[test]
    fn a_wall_becomes_thin_capsules_and_a_tree_stays_a_cylinder() {
        // A 0.3 m thick wall along x: two rows of samples at y = 1.85 and 2.15.
        let pts: Vec<Vec3> = (0..60).flat_map(|i| [Vec3::new(i as f32 * 0.1, 1.85, 0.0), Vec3::new(i as f32 * 0.1 + 0.05, 2.15, 0.0)]).collect();
        let caps = fit_capsules(&pts, -3.0);
        let cyls = fit_cylinders(&pts, -3.0);
        assert_eq!(caps.len(), cyls.len());
        for p in &pts {
            assert!(caps.iter().any(|c| c.local_cylinder(p).distance(p) <= 1e-5), "covered: {p:?}");
        }
        // 0.5 m off the wall's face (y = 2.65) is free of every capsule but inside the tile cylinders.
        let q = Vec3::new(2.5, 2.65, 0.0);
        let d_cap = caps.iter().map(|c| c.local_cylinder(&q).distance(&q)).fold(f32::INFINITY, f32::min);
        let d_cyl = cyls.iter().map(|c| c.distance(&q)).fold(f32::INFINITY, f32::min);
        assert!(d_cap > 0.3 && d_cyl < 0.2, "capsules {d_cap}, cylinders {d_cyl}");
        // A trunk's ring: one piece, and the cover stays its cylinder.
        let ring: Vec<Vec3> = (0..24).map(|i| { let a = i as f32 * 0.26; Vec3::new(0.4 * a.cos(), 0.4 * a.sin(), 0.0) }).collect();
        let c = fit_capsules(&ring, -3.0);
        assert_eq!(c.len(), 1);
        assert!(c[0].a == c[0].b && c[0].r < 0.45);
    }
}
