//! Unseen space is not free: the edge of what the sensor has looked at, as one more surface the
//! safety layer keeps clear of.
//!
//! With a forward lidar (benchmark v2: 90°, 8 m, the scans of the last 2.4 s) most of `ours`' contacts
//! were with surfaces no scan had shown: plans turned or sidestepped out of every remembered field
//! of view (`bench --contacts`, docs/BENCHMARKS.md). [`SeenSpace`] wraps an obstacle model so that a
//! point's clearance is also bounded by how deep inside seen space it lies: the signed horizontal
//! distance to the edge of the union of the views (each a sector: origin, heading, half-FOV, range)
//! and of a disc of radius `margin` about the vehicle (where it is, is free), plus `offset`. With
//! `offset = d_safe − margin` (what the sampler uses) RSEPSS, which moves points to d_safe, moves them
//! `margin` inside seen space, and the prefix guard, which stops chords below its own bound (0.3 m),
//! stops a chord that leaves seen space by more than d_safe − margin − 0.3 (0.05 m for `ours`). The union's depth is taken as the deepest single view's, a lower bound of the true depth.
//! Occlusion inside a view is not modelled: space just behind a seen surface is near its samples.
use crate::safety::clearance::Clearance;
use fafp_types::planner::SensorView;
use fafp_types::Vec3;
use std::f32::consts::PI;

/// An obstacle model with the edge of seen space as one more surface (see the module notes).
pub struct SeenSpace<'a> {
    inner: &'a dyn Clearance,
    sectors: Vec<Sector>,
    /// The vehicle's position: a disc of radius `margin` about it counts as seen.
    vehicle: Vec3,
    margin: f32,
    offset: f32,
}

/// Closest point to `q` on the segment from `o` along unit `e` between `from` and `len` (horizontal).
fn on_edge(q: [f32; 2], o: [f32; 2], e: [f32; 2], from: f32, len: f32) -> [f32; 2] {
    let t = ((q[0] - o[0]) * e[0] + (q[1] - o[1]) * e[1]).clamp(from.min(len), len);
    [o[0] + e[0] * t, o[1] + e[1] * t]
}

fn dist(a: [f32; 2], b: [f32; 2]) -> f32 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// Unit vector from `a` to `b`, or `fallback` when they coincide.
fn unit(a: [f32; 2], b: [f32; 2], fallback: [f32; 2]) -> [f32; 2] {
    let d = dist(a, b);
    if d > 1e-6 { [(b[0] - a[0]) / d, (b[1] - a[1]) / d] } else { fallback }
}

fn direction(angle: f32) -> [f32; 2] {
    [angle.cos(), angle.sin()]
}

/// One view's horizontal sector with its directions worked out once: a replan measures clearance
/// thousands of times against the same views.
struct Sector {
    o: [f32; 2],
    heading: f32,
    half_fov: f32,
    range: f32,
    min_range: f32,
    axis: [f32; 2],
    /// Unit directions of the edges at heading ± half_fov.
    left: [f32; 2],
    right: [f32; 2],
}

impl Sector {
    fn new(v: &SensorView) -> Self {
        Sector {
            o: [v.origin.x, v.origin.y],
            heading: v.heading,
            half_fov: v.half_fov,
            range: v.range,
            min_range: v.min_range.max(0.0),
            axis: direction(v.heading),
            left: direction(v.heading + v.half_fov),
            right: direction(v.heading - v.half_fov),
        }
    }

    /// Signed depth of `q` in the sector (negative outside) and the direction it grows in.
    fn depth(&self, q: [f32; 2]) -> (f32, [f32; 2]) {
        let (o, axis) = (self.o, self.axis);
        let r = dist(q, o);
        let inward = unit(q, o, axis);
        // Nearer than the view reached at this height: the near arc, depth growing away from the origin.
        let near_arc = |far: (f32, [f32; 2])| {
            let near = (r - self.min_range, [-inward[0], -inward[1]]);
            if self.min_range > 0.0 && near.0 < far.0 { near } else { far }
        };
        // All-round: 0.5 · 360° in radians may round a hair below π.
        if self.half_fov >= PI - 1e-4 {
            return near_arc((self.range - r, inward));
        }
        let theta = ((q[1] - o[1]).atan2(q[0] - o[0]) - self.heading + PI).rem_euclid(2.0 * PI) - PI;
        let within_angle = r < 1e-6 || theta.abs() <= self.half_fov;
        let (cl, cr) = (on_edge(q, o, self.left, self.min_range, self.range), on_edge(q, o, self.right, self.min_range, self.range));
        let c = if dist(q, cl) <= dist(q, cr) { cl } else { cr };
        if within_angle && r <= self.range {
            // Inside the angle: the nearest of the two edges and the arcs; depth grows away from it.
            let d_edge = dist(q, c);
            near_arc(if self.range - r < d_edge { (self.range - r, inward) } else { (d_edge, unit(c, q, axis)) })
        } else if within_angle {
            (self.range - r, inward)
        } else {
            (-dist(q, c), unit(q, c, inward))
        }
    }
}

/// Signed depth of `q` in the view's sector (negative outside) and the direction it grows in.
pub fn view_depth(q: [f32; 2], v: &SensorView) -> (f32, [f32; 2]) {
    Sector::new(v).depth(q)
}

impl<'a> SeenSpace<'a> {
    /// `inner` with the edge of the union of `views` and of the disc of radius `margin` about
    /// `vehicle`, measured as depth + `offset` (see the module notes).
    pub fn new(inner: &'a dyn Clearance, views: &[SensorView], vehicle: Vec3, margin: f32, offset: f32) -> Self {
        SeenSpace { inner, sectors: views.iter().map(Sector::new).collect(), vehicle, margin, offset }
    }

    /// Signed depth of `q` in seen space (the deepest view, or the disc about the vehicle) and the
    /// horizontal direction it grows in.
    pub fn depth(&self, q: &Vec3) -> (f32, Vec3) {
        let p = [q.x, q.y];
        let a = [self.vehicle.x, self.vehicle.y];
        let disc = (self.margin - dist(p, a), unit(p, a, [1.0, 0.0]));
        // A sector's depth is at most its range less the distance to its origin, so a sector whose
        // bound does not beat the deepest so far is skipped (the same result, fewer trig calls: shaping
        // asks this for every waypoint of every smoothing step).
        let (d, u) = self.sectors.iter().fold(disc, |best, s| {
            if s.range - dist(p, s.o) <= best.0 {
                return best;
            }
            let x = s.depth(p);
            if x.0 > best.0 { x } else { best }
        });
        (d, Vec3::new(u[0], u[1], 0.0))
    }
}

impl Clearance for SeenSpace<'_> {
    fn nearest(&self, q: &Vec3) -> Option<(f32, Vec3)> {
        let (d, u) = self.depth(q);
        let seen = (d + self.offset, u);
        Some(match self.inner.nearest(q) {
            Some(o) if o.0 <= seen.0 => o,
            _ => seen,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::safety::clearance::Points;

    fn ahead() -> SensorView {
        SensorView { origin: Vec3::zeros(), heading: 0.0, half_fov: 45f32.to_radians(), range: 8.0, min_range: 0.0 }
    }

    #[test]
    fn depth_inside_and_outside_a_sector() {
        let v = ahead();
        // On the axis 4 m out: the edges are 4·sin 45° away.
        let (d, u) = view_depth([4.0, 0.0], &v);
        assert!((d - 4.0 * 45f32.to_radians().sin()).abs() < 1e-4, "{d}");
        assert!(u[0].abs() < 1e-4 || u[1].abs() > 0.5, "{u:?}");
        // Near the far arc the arc binds and depth grows back toward the origin.
        let (d, u) = view_depth([7.5, 0.0], &v);
        assert!((d - 0.5).abs() < 1e-4 && u[0] < -0.99, "{d} {u:?}");
        // Straight to the side of the origin: outside by the distance to the left edge's ray.
        let (d, u) = view_depth([0.0, 2.0], &v);
        assert!((d + 2.0 * 45f32.to_radians().sin()).abs() < 1e-4, "{d}");
        assert!(u[0] > 0.0 && u[1] < 0.0, "points back into the sector: {u:?}");
        // Behind: as far outside as from the apex.
        assert!((view_depth([-3.0, 0.0], &v).0 + 3.0).abs() < 1e-4);
        // An all-round view is a disc.
        let all = SensorView { half_fov: PI, ..v };
        assert!((view_depth([-3.0, 0.0], &all).0 - 5.0).abs() < 1e-4);
    }

    #[test]
    fn a_view_from_another_height_starts_where_it_reaches_this_one() {
        let v = SensorView { min_range: 2.0, ..ahead() };
        // Nearer than 2 m on the axis: outside by the distance to the near arc, growing outward.
        let (d, u) = view_depth([1.5, 0.0], &v);
        assert!((d + 0.5).abs() < 1e-5 && u[0] > 0.99, "{d} {u:?}");
        let (d, u) = view_depth([2.3, 0.0], &v);
        assert!((d - 0.3).abs() < 1e-5 && u[0] > 0.99, "just beyond it: {d} {u:?}");
        // An all-round view from another height is an annulus.
        let ring = SensorView { half_fov: PI, ..v };
        assert!((view_depth([-1.0, 0.0], &ring).0 + 1.0).abs() < 1e-5);
        // Farther out the sector is as without it.
        assert_eq!(view_depth([5.0, 0.5], &v), view_depth([5.0, 0.5], &ahead()));
        // Outside the angle far from the apex the edges bind as before; near it, the edges begin at 2 m.
        assert_eq!(view_depth([3.0, 4.0], &v), view_depth([3.0, 4.0], &ahead()));
        let (d, _) = view_depth([0.0, 0.5], &v);
        let edge_start = [2.0 * 45f32.to_radians().cos(), 2.0 * 45f32.to_radians().sin()];
        assert!((d + (0.0f32 - edge_start[0]).hypot(0.5 - edge_start[1])).abs() < 1e-5, "{d}");
    }

    #[test]
    fn the_deepest_view_and_the_vehicle_disc_count() {
        let views = [ahead(), SensorView { origin: Vec3::new(0.0, 0.0, 0.0), heading: PI / 2.0, ..ahead() }];
        let none = Points(&[]);
        let s = SeenSpace::new(&none, &views, Vec3::zeros(), 0.25, 0.35);
        // Beside the vehicle to the left: the second view covers it.
        assert!(s.depth(&Vec3::new(0.0, 3.0, 0.0)).0 > 2.0);
        // Right behind is seen by neither, but the vehicle's own spot is.
        assert!(s.depth(&Vec3::new(-3.0, 0.0, 0.0)).0 < -2.0);
        assert!((s.depth(&Vec3::zeros()).0 - 0.25).abs() < 1e-4);
        // As a clearance: depth + offset, unless an obstacle is nearer.
        let (d, _) = s.nearest(&Vec3::new(-3.0, 0.0, 2.0)).unwrap();
        assert!((d - (0.35 - 3.0 * 45f32.to_radians().sin())).abs() < 1e-4, "{d}");
        let tree = [Vec3::new(4.0, 0.3, 0.0)];
        let near = Points(&tree);
        let s = SeenSpace::new(&near, &views, Vec3::zeros(), 0.25, 0.35);
        let (d, u) = s.nearest(&Vec3::new(4.0, 0.0, 0.0)).unwrap();
        assert!((d - 0.3).abs() < 1e-4 && u.y < -0.99, "the obstacle is nearer: {d} {u:?}");
    }

    #[test]
    fn depth_grows_along_its_direction() {
        // A small step along the reported direction raises the depth (what the repair relies on).
        let v = ahead();
        for q in [[2.0, 1.5], [0.5, 2.0], [-1.0, -1.0], [7.0, 1.0], [9.0, 0.5], [3.0, -2.9]] {
            let (d, u) = view_depth(q, &v);
            let (d2, _) = view_depth([q[0] + 0.01 * u[0], q[1] + 0.01 * u[1]], &v);
            assert!(d2 > d, "{q:?}: {d} -> {d2}");
        }
    }
}
