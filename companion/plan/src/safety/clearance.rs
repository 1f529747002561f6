//! The obstacle geometry the safety mechanisms (RSEPSS and the CBF baselines) measure clearance
//! against, built once per replan from the same local obstacle samples every method receives.
//!
//! - [`Geometry::Points`]: distance to the nearest sample point. With M = 256 farthest-point samples
//!   over an 8 m crop a tree's ring at flight height holds only a handful of points, so a waypoint
//!   0.6 m from every sample can still be inside the trunk (measured: `ours` touched an obstacle in
//!   51 of 60 `fcitl_id_forest_medium` bench episodes with points, see docs/BENCHMARKS.md).
//! - [`Geometry::Cylinders`] (the default): signed distance to the vertical cylinders fitted to the samples
//!   ([`crate::safety::cylinder_fit`], the geometry Future-MPC plans against; covering radii
//!   over-approximate the surface), negative inside, with the outward surface normal. A wall is
//!   tiled by 1 m cylinders whose radius reaches ≈ 0.35 m beyond a 0.3 m wall's face.
//! - [`Geometry::Capsules`] (`ours-capsules`): the same pieces, each covered by the tighter of
//!   its cylinder and a capsule along its principal axis, so a wall tile is as thick as the wall's
//!   samples. With the shipped network the covering cylinders track better at no contact cost on
//!   episode seed 7 (docs/results/benchmarks_history.md, "Benchmark v1: the compact network retrained from scratch on DAgger round 2"): the extra 0.35 m off a wall face keeps plans
//!   away from wall ends.
use crate::safety::cylinder_fit::{fit_capsules, fit_cylinders, Capsule, Cylinder};
use fafp_types::Vec3;

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Geometry {
    Points,
    #[default]
    Cylinders,
    Capsules,
}

impl Geometry {
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "points" => Some(Geometry::Points),
            "cylinders" => Some(Geometry::Cylinders),
            "capsules" => Some(Geometry::Capsules),
            _ => None,
        }
    }
}

/// Clearance of a point: (signed distance to the nearest obstacle, unit direction away from it).
pub trait Clearance {
    /// `None` when there are no obstacles.
    fn nearest(&self, q: &Vec3) -> Option<(f32, Vec3)>;
}

pub struct Points<'a>(pub &'a [Vec3]);

impl Clearance for Points<'_> {
    fn nearest(&self, q: &Vec3) -> Option<(f32, Vec3)> {
        let o = self.0.iter().min_by(|a, b| (q - *a).norm_squared().total_cmp(&(q - *b).norm_squared()))?;
        let d = q - o;
        let n = d.norm();
        // On the point itself any direction is outward; take +x so corrections stay finite.
        Some((n, if n > 1e-6 { d / n } else { Vec3::x() }))
    }
}

pub struct Cylinders(pub Vec<Cylinder>);

/// Signed distance to one cylinder (negative inside) and the outward unit direction.
fn cylinder_sd(c: &Cylinder, q: &Vec3) -> (f32, Vec3) {
    let (dx, dy) = (q.x - c.cx, q.y - c.cy);
    let rho = dx.hypot(dy);
    let radial = if rho > 1e-6 { Vec3::new(dx / rho, dy / rho, 0.0) } else { Vec3::x() };
    let dr = rho - c.r;
    let dz = (c.z0 - q.z).max(q.z - c.z1);
    if dz <= 0.0 {
        // Within the vertical extent: the side is nearest unless the cap is (inside only).
        if dr < 0.0 && -dz < -dr {
            let up = if q.z - c.z1 > c.z0 - q.z { Vec3::z() } else { -Vec3::z() };
            return (dz, up);
        }
        return (dr, radial);
    }
    if dr <= 0.0 {
        return (dz, if q.z > c.z1 { Vec3::z() } else { -Vec3::z() });
    }
    let n = (dr * dr + dz * dz).sqrt();
    let vz = if q.z > c.z1 { dz } else { -dz };
    (n, (radial * dr + Vec3::new(0.0, 0.0, vz)) / n)
}

impl Clearance for Cylinders {
    fn nearest(&self, q: &Vec3) -> Option<(f32, Vec3)> {
        self.0.iter().map(|c| cylinder_sd(c, q)).min_by(|a, b| a.0.total_cmp(&b.0))
    }
}

pub struct Capsules(pub Vec<Capsule>);

impl Clearance for Capsules {
    fn nearest(&self, q: &Vec3) -> Option<(f32, Vec3)> {
        // A capsule's surface near q is the cylinder around q's nearest axis point.
        self.0.iter().map(|c| cylinder_sd(&c.local_cylinder(q), q)).min_by(|a, b| a.0.total_cmp(&b.0))
    }
}

/// The samples along the chord a → b spaced at most `step` apart, as (i, n, point) with the point
/// at parameter i/n, i = 1..=n, n = ⌈|b − a| / step⌉ (at least 1: the end point, also for a = b).
/// One walk for RSEPSS's segment scoring (interior samples, i < n) and the prefix guard (all).
pub fn chord_samples(a: Vec3, b: Vec3, step: f32) -> impl Iterator<Item = (usize, usize, Vec3)> {
    let n = ((b - a).norm() / step).ceil().max(1.0) as usize;
    (1..=n).map(move |i| (i, n, a + (b - a) * (i as f32 / n as f32)))
}

/// The clearance model of `geometry` over `obstacles` (ego frame; `ground_z` = ground height there).
pub fn build<'a>(obstacles: &'a [Vec3], ground_z: f32, geometry: Geometry) -> Box<dyn Clearance + 'a> {
    match geometry {
        Geometry::Points => Box::new(Points(obstacles)),
        Geometry::Cylinders => Box::new(Cylinders(fit_cylinders(obstacles, ground_z))),
        Geometry::Capsules => Box::new(Capsules(fit_capsules(obstacles, ground_z))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cylinder_signed_distance_and_normal() {
        let c = Cylinder { cx: 0.0, cy: 0.0, r: 1.0, z0: f32::NEG_INFINITY, z1: 3.0 };
        let (d, n) = cylinder_sd(&c, &Vec3::new(2.0, 0.0, 1.0));
        assert!((d - 1.0).abs() < 1e-6 && (n - Vec3::x()).norm() < 1e-6);
        let (d, n) = cylinder_sd(&c, &Vec3::new(0.0, 0.5, 1.0));
        assert!((d + 0.5).abs() < 1e-6 && (n - Vec3::y()).norm() < 1e-6, "inside: negative, outward");
        let (d, n) = cylinder_sd(&c, &Vec3::new(0.0, 0.2, 3.5));
        assert!((d - 0.5).abs() < 1e-6 && (n - Vec3::z()).norm() < 1e-6, "above the top");
        let (d, n) = cylinder_sd(&c, &Vec3::new(0.0, 0.2, 2.9));
        assert!((d + 0.1).abs() < 1e-6 && (n - Vec3::z()).norm() < 1e-6, "just under the top: out through it");
        let (d, n) = cylinder_sd(&c, &Vec3::new(4.0, 0.0, 7.0));
        assert!((d - 5.0).abs() < 1e-5 && (n - Vec3::new(0.6, 0.0, 0.8)).norm() < 1e-5, "corner");
    }

    #[test]
    fn the_normal_is_the_gradient_of_the_distance() {
        let cyls = [
            Cylinder { cx: 0.0, cy: 0.0, r: 0.5, z0: f32::NEG_INFINITY, z1: 2.0 },
            Cylinder { cx: 3.0, cy: 1.0, r: 0.8, z0: 1.0, z1: 4.0 },
        ];
        let mut rng = fafp_types::rng::Rng::new(3);
        for c in cyls {
            let one = Cylinders(vec![c]);
            for _ in 0..500 {
                let q = Vec3::new(rng.uniform_f32(-2.0, 5.0), rng.uniform_f32(-2.0, 3.0), rng.uniform_f32(-1.0, 6.0));
                let (d, n) = one.nearest(&q).unwrap();
                let (d2, _) = one.nearest(&(q + n * 1e-2)).unwrap();
                assert!(d2 >= d + 0.5e-2, "a step along the normal must raise clearance: {d} -> {d2} at {q:?}");
            }
        }
    }

    #[test]
    fn the_capsule_normal_is_the_gradient_of_the_distance() {
        let one = Capsules(vec![Capsule { a: [0.0, 0.0], b: [2.0, 1.0], r: 0.2, z0: f32::NEG_INFINITY, z1: 3.0 }]);
        let mut rng = fafp_types::rng::Rng::new(5);
        for _ in 0..500 {
            let q = Vec3::new(rng.uniform_f32(-2.0, 4.0), rng.uniform_f32(-2.0, 3.0), rng.uniform_f32(-1.0, 5.0));
            let (d, n) = one.nearest(&q).unwrap();
            let (d2, _) = one.nearest(&(q + n * 1e-2)).unwrap();
            assert!(d2 >= d + 0.5e-2, "a step along the normal must raise clearance: {d} -> {d2} at {q:?}");
        }
        let (d, n) = one.nearest(&Vec3::new(1.0, 1.5, 1.0)).unwrap();
        // Distance from (1, 1.5) to the line through (0,0)-(2,1) is 2/sqrt(5) ≈ 0.894.
        assert!((d - (0.894 - 0.2)).abs() < 1e-3 && n.y > 0.8, "{d} {n:?}");
    }

    #[test]
    fn empty_obstacles_have_no_nearest() {
        assert!(Points(&[]).nearest(&Vec3::zeros()).is_none());
        assert!(build(&[], -2.0, Geometry::Cylinders).nearest(&Vec3::zeros()).is_none());
        assert!(build(&[], -2.0, Geometry::Capsules).nearest(&Vec3::zeros()).is_none());
    }
}
