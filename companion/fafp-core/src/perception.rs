//! Local obstacle observation: crop the scene's surface cloud to R_obs around the UAV, express it in
//! the ego frame and sub-sample it to at most M points by farthest-point sampling (seeded with the
//! nearest point, so the closest surface is always present and coverage is even).
//!
//! What the planner is given is chosen by the mission's `[sensing]`: the exact all-round surface
//! cloud (v1), or a forward lidar cast against the true geometry with a short scan memory
//! ([`Sensor`]).
use crate::ego::EgoFrame;
use crate::geometry::ObstacleField;
use crate::mission::{Mission, Sensing, SensingModel};
use crate::Vec3;
use std::collections::VecDeque;

/// 2-D grid index over a static point cloud.
pub struct PointIndex {
    origin: [f32; 2],
    cell: f32,
    nx: usize,
    ny: usize,
    cells: Vec<Vec<Vec3>>,
}

impl PointIndex {
    pub fn new(points: &[[f32; 3]]) -> Self {
        let cell = 2.0f32;
        let (mut lo, mut hi) = ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]);
        for p in points {
            lo = [lo[0].min(p[0]), lo[1].min(p[1])];
            hi = [hi[0].max(p[0]), hi[1].max(p[1])];
        }
        if points.is_empty() {
            lo = [0.0; 2];
            hi = [1.0; 2];
        }
        let nx = (((hi[0] - lo[0]) / cell).floor() as usize) + 1;
        let ny = (((hi[1] - lo[1]) / cell).floor() as usize) + 1;
        let mut cells = vec![Vec::new(); nx * ny];
        for p in points {
            let (ix, iy) = (((p[0] - lo[0]) / cell) as usize, ((p[1] - lo[1]) / cell) as usize);
            cells[iy.min(ny - 1) * nx + ix.min(nx - 1)].push(Vec3::from(*p));
        }
        PointIndex { origin: lo, cell, nx, ny, cells }
    }

    /// All points within `radius` (3-D) of `c`.
    pub fn within(&self, c: &Vec3, radius: f32) -> Vec<Vec3> {
        let mut out = vec![];
        let x0 = ((c.x - radius - self.origin[0]) / self.cell).floor().max(0.0) as usize;
        let y0 = ((c.y - radius - self.origin[1]) / self.cell).floor().max(0.0) as usize;
        let x1 = ((c.x + radius - self.origin[0]) / self.cell).floor();
        let y1 = ((c.y + radius - self.origin[1]) / self.cell).floor();
        if x1 < 0.0 || y1 < 0.0 {
            return out;
        }
        let (x1, y1) = ((x1 as usize).min(self.nx - 1), (y1 as usize).min(self.ny - 1));
        let r2 = radius * radius;
        for iy in y0..=y1 {
            for ix in x0..=x1 {
                out.extend(self.cells[iy * self.nx + ix].iter().filter(|p| (*p - c).norm_squared() <= r2));
            }
        }
        out
    }
}

/// Farthest-point sampling of at most `m` points, starting from the point nearest the origin; ties
/// go to the last point (the order of `Iterator::max_by`).
pub fn farthest_point_sample(points: &[Vec3], m: usize) -> Vec<Vec3> {
    if points.len() <= m {
        return points.to_vec();
    }
    let start = points
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.norm_squared().total_cmp(&b.1.norm_squared()))
        .map(|(i, _)| i)
        .unwrap_or(0);
    // Coordinates apart, so the distance update vectorises (the per-replan hot loop: M × N).
    let (xs, ys, zs): (Vec<f32>, Vec<f32>, Vec<f32>) = (points.iter().map(|p| p.x).collect(), points.iter().map(|p| p.y).collect(), points.iter().map(|p| p.z).collect());
    let mut d2 = vec![f32::INFINITY; points.len()];
    let mut out = Vec::with_capacity(m);
    let mut next = start;
    for _ in 0..m {
        let q = points[next];
        out.push(q);
        if out.len() == m {
            break;
        }
        next = update_and_argmax(&mut d2, &xs, &ys, &zs, q);
    }
    out
}

const LANES: usize = 8;

/// d2[j] ← min(d2[j], |p_j − q|²) and the index of the last maximum of the result, in 8 lanes
/// (each lane keeps its own last maximum; the overall last maximum is the largest index among the
/// lanes that hold the maximum value), so both halves vectorise.
fn update_and_argmax(d2: &mut [f32], xs: &[f32], ys: &[f32], zs: &[f32], q: Vec3) -> usize {
    let mut bv = [f32::NEG_INFINITY; LANES];
    let mut bi = [0u32; LANES];
    let n = d2.len() / LANES * LANES;
    // Same arithmetic as (p − q).norm_squared(): dx² + dy² + dz², left to right.
    let dist = |j: usize| {
        let (dx, dy, dz) = (xs[j] - q.x, ys[j] - q.y, zs[j] - q.z);
        dx * dx + dy * dy + dz * dz
    };
    let chunks = d2[..n].chunks_exact_mut(LANES).zip(xs.chunks_exact(LANES)).zip(ys.chunks_exact(LANES)).zip(zs.chunks_exact(LANES));
    for (c, (((d, x), y), z)) in chunks.enumerate() {
        let (d, x, y, z): (&mut [f32; LANES], &[f32; LANES], &[f32; LANES], &[f32; LANES]) = match (d.try_into(), x.try_into(), y.try_into(), z.try_into()) {
            (Ok(d), Ok(x), Ok(y), Ok(z)) => (d, x, y, z),
            _ => unreachable!("chunks_exact yields LANES elements"),
        };
        let base = (c * LANES) as u32;
        for l in 0..LANES {
            let (dx, dy, dz) = (x[l] - q.x, y[l] - q.y, z[l] - q.z);
            let e = dx * dx + dy * dy + dz * dz;
            let v = if e < d[l] { e } else { d[l] };
            d[l] = v;
            let better = v >= bv[l];
            bv[l] = if better { v } else { bv[l] };
            bi[l] = if better { base + l as u32 } else { bi[l] };
        }
    }
    let (mut best, mut idx) = (f32::NEG_INFINITY, 0usize);
    for l in 0..LANES {
        if bv[l] > best || (bv[l] == best && bi[l] as usize > idx) {
            (best, idx) = (bv[l], bi[l] as usize);
        }
    }
    for j in n..d2.len() {
        let d = dist(j);
        d2[j] = if d < d2[j] { d } else { d2[j] };
        if d2[j] >= best {
            (best, idx) = (d2[j], j);
        }
    }
    idx
}

/// The straightforward farthest-point sampling, kept to pin [`farthest_point_sample`] to it.
#[cfg(test)]
fn farthest_point_sample_reference(points: &[Vec3], m: usize) -> Vec<Vec3> {
    if points.len() <= m {
        return points.to_vec();
    }
    let start = points.iter().enumerate().min_by(|a, b| a.1.norm_squared().total_cmp(&b.1.norm_squared())).map(|(i, _)| i).unwrap_or(0);
    let mut d2: Vec<f32> = points.iter().map(|p| (p - points[start]).norm_squared()).collect();
    let mut out = vec![points[start]];
    for _ in 1..m {
        let (i, _) = d2.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).unwrap_or((0, &0.0));
        let q = points[i];
        out.push(q);
        for (dj, p) in d2.iter_mut().zip(points) {
            let d = (p - q).norm_squared();
            if d < *dj {
                *dj = d;
            }
        }
    }
    out
}

/// One lidar scan from `origin` with heading `yaw` (world frame): for every beam of the
/// `sensing` grid (azimuth across `hfov_deg` centred on the heading, elevation across `vfov_deg`),
/// the first hit on the true geometry closer than `range`. Points in beam order (elevation-major).
pub fn lidar_scan(field: &ObstacleField, origin: &Vec3, yaw: f32, sensing: &Sensing, range: f32) -> Vec<Vec3> {
    let (h, v) = (sensing.h_beams, sensing.v_beams);
    let hf = sensing.hfov_deg.to_radians();
    // A full circle has no duplicate beam at ±180°.
    let az_step = if sensing.hfov_deg >= 360.0 { hf / h as f32 } else { hf / (h - 1) as f32 };
    let az: Vec<f32> = (0..h).map(|i| -0.5 * hf + i as f32 * az_step).collect();
    let (e0, e1) = (sensing.vfov_deg[0].to_radians(), sensing.vfov_deg[1].to_radians());
    let el: Vec<f32> = (0..v).map(|j| e0 + (e1 - e0) * j as f32 / (v - 1) as f32).collect();
    let dirs: Vec<Vec3> = el
        .iter()
        .flat_map(|e| az.iter().map(move |a| Vec3::new(e.cos() * (yaw + a).cos(), e.cos() * (yaw + a).sin(), e.sin())))
        .collect();
    let mut best = vec![range; h * v];
    let wrap = |a: f32| (a + std::f32::consts::PI).rem_euclid(std::f32::consts::TAU) - std::f32::consts::PI;
    for i in field.near(origin, range) {
        let (cx, cy, r) = field.footprint_circle(i);
        let d = (cx - origin.x).hypot(cy - origin.y);
        // Only beams whose azimuth passes the shape's bounding circle can hit it.
        let (centre, half) = if d <= r { (0.0, std::f32::consts::PI) } else { (wrap((cy - origin.y).atan2(cx - origin.x) - yaw), (r / d).asin() + 1e-3) };
        for (ia, a) in az.iter().enumerate() {
            if wrap(a - centre).abs() > half {
                continue;
            }
            for j in 0..v {
                let k = j * h + ia;
                if let Some(t) = field.cast_ray_on(i, origin, &dirs[k], best[k]) {
                    if t < best[k] {
                        best[k] = t;
                    }
                }
            }
        }
    }
    best.iter().zip(&dirs).filter(|(t, _)| **t < range).map(|(t, d)| origin + d * *t).collect()
}

/// The benchmark's obstacle sensing over one episode: the all-round surface cloud, or lidar scans
/// (one per replan) remembered for `memory_s`.
pub struct Sensor {
    sensing: Sensing,
    range: f32,
    /// (time, hit points as PointIndex takes them).
    scans: VecDeque<(f32, Vec<[f32; 3]>)>,
    current: Option<PointIndex>,
}

impl Sensor {
    pub fn new(mission: &Mission) -> Self {
        Sensor { sensing: mission.sensing.clone(), range: mission.rollout.r_obs, scans: VecDeque::new(), current: None }
    }

    /// The points a replan at time `t` from `origin` facing `yaw` observes, as an index: `cloud`
    /// itself for the all-round model, else the remembered scans including a new one.
    pub fn sense<'a>(&'a mut self, cloud: &'a PointIndex, field: &ObstacleField, t: f32, origin: &Vec3, yaw: f32) -> &'a PointIndex {
        match self.sensing.model {
            SensingModel::AllRound => cloud,
            SensingModel::Lidar => {
                let scan = lidar_scan(field, origin, yaw, &self.sensing, self.range);
                self.scans.push_back((t, scan.iter().map(|p| [p.x, p.y, p.z]).collect()));
                while self.scans.front().is_some_and(|(s, _)| t - s > self.sensing.memory_s + 1e-4) {
                    self.scans.pop_front();
                }
                let pts: Vec<[f32; 3]> = self.scans.iter().flat_map(|(_, s)| s.iter().copied()).collect();
                self.current.insert(PointIndex::new(&pts))
            }
        }
    }
}

/// Ego-frame local obstacle points: crop to `r_obs`, transform, sample to `m`.
pub fn local_obstacles(index: &PointIndex, frame: &EgoFrame, r_obs: f32, m: usize) -> Vec<Vec3> {
    let local: Vec<Vec3> = index.within(&frame.origin, r_obs).iter().map(|p| frame.point_to_ego(p)).collect();
    farthest_point_sample(&local, m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_sampling_matches_the_reference_bit_for_bit() {
        let mut rng = crate::rng::Rng::new(11);
        for n in [1usize, 50, 257, 3000] {
            // Points on a coarse lattice as well, so equal distances (ties) occur.
            let pts: Vec<Vec3> = (0..n)
                .map(|i| if i % 3 == 0 { Vec3::new((i % 7) as f32, (i % 5) as f32, 1.0) } else { Vec3::new(rng.uniform_f32(-8.0, 8.0), rng.uniform_f32(-8.0, 8.0), rng.uniform_f32(-2.0, 3.0)) })
                .collect();
            for m in [1usize, 16, 256] {
                assert_eq!(farthest_point_sample(&pts, m), farthest_point_sample_reference(&pts, m), "n {n} m {m}");
            }
        }
    }

    #[test]
    fn crop_radius_and_sample_count() {
        let pts: Vec<[f32; 3]> = (0..2000).map(|i| [(i % 50) as f32 * 0.5, (i / 50) as f32 * 0.5, 2.0]).collect();
        let idx = PointIndex::new(&pts);
        let frame = EgoFrame::new(Vec3::new(10.0, 10.0, 2.0), 0.3);
        let all = idx.within(&frame.origin, 8.0);
        let brute = pts.iter().filter(|p| (Vec3::from(**p) - frame.origin).norm() <= 8.0).count();
        assert_eq!(all.len(), brute);
        let local = local_obstacles(&idx, &frame, 8.0, 256);
        assert_eq!(local.len(), 256);
        assert!(local.iter().all(|p| p.norm() <= 8.0 + 1e-4));
        // nearest point kept
        let nearest = all.iter().map(|p| (p - frame.origin).norm()).fold(f32::INFINITY, f32::min);
        assert!((local[0].norm() - nearest).abs() < 1e-4);
    }

    fn tree(x: f32, y: f32, r: f32) -> crate::geometry::Obstacle {
        crate::geometry::Obstacle::Cylinder { center: [x, y], radius: r, z_min: 0.0, z_max: 8.0 }
    }

    #[test]
    fn lidar_sees_the_first_surface_in_its_field_of_view_only() {
        let sensing = Sensing { model: SensingModel::Lidar, ..Sensing::default() };
        // A near tree straight ahead hides a far one right behind it; a tree behind the sensor and
        // one beyond the range are not seen.
        let field = ObstacleField::new(&[tree(3.0, 0.0, 0.5), tree(6.0, 0.0, 0.3), tree(-3.0, 0.0, 0.5), tree(0.0, 9.5, 0.5)]);
        let o = Vec3::new(0.0, 0.0, 2.5);
        let pts = lidar_scan(&field, &o, 0.0, &sensing, 8.0);
        assert!(!pts.is_empty() && pts.len() <= 64 * 8);
        for p in &pts {
            assert!(field.distance(p, 1.0) < 1e-3, "{p:?} is not on a surface");
            assert!((p - o).norm() < 8.0 && p.x > 0.0, "{p:?}");
            let on_far = ((p.x - 6.0).powi(2) + p.y.powi(2)).sqrt() < 0.31;
            assert!(!on_far, "the occluded tree was hit at {p:?}");
        }
        // Turned around, the sensor sees the tree behind instead.
        let back = lidar_scan(&field, &o, std::f32::consts::PI, &sensing, 8.0);
        assert!(!back.is_empty() && back.iter().all(|p| p.x < 0.0));
    }

    #[test]
    fn sensor_remembers_scans_for_memory_s() {
        let text = format!("{}{}", crate::mission::tests::MIN, "[sensing]\nmodel = \"lidar\"\nmemory_s = 1.0\n");
        let m = Mission::from_toml(&text).unwrap();
        let field = ObstacleField::new(&[tree(3.0, 0.0, 0.5), tree(-3.0, 0.0, 0.5)]);
        let cloud = PointIndex::new(&[]);
        let mut s = Sensor::new(&m);
        let o = Vec3::new(0.0, 0.0, 2.5);
        let n_front = s.sense(&cloud, &field, 0.0, &o, 0.0).within(&o, 8.0).len();
        // 0.8 s later, facing back: both trees are in memory.
        let both = s.sense(&cloud, &field, 0.8, &o, std::f32::consts::PI).within(&o, 8.0);
        assert!(both.iter().any(|p| p.x > 0.0) && both.iter().any(|p| p.x < 0.0) && both.len() > n_front);
        // 1.6 s: the first scan is forgotten.
        let later = s.sense(&cloud, &field, 1.6, &o, std::f32::consts::PI).within(&o, 8.0);
        assert!(later.iter().all(|p| p.x < 0.0), "a scan older than memory_s was kept");
        // The all-round model hands back the scene cloud itself.
        let mut all = Sensor::new(&Mission::from_toml(crate::mission::tests::MIN).unwrap());
        let full = PointIndex::new(&[[1.0, 0.0, 2.5]]);
        assert_eq!(all.sense(&full, &field, 0.0, &o, 0.0).within(&o, 8.0).len(), 1);
    }

    #[test]
    fn fewer_points_than_m_are_all_kept() {
        let pts = vec![Vec3::new(1.0, 0.0, 0.0), Vec3::new(2.0, 0.0, 0.0)];
        assert_eq!(farthest_point_sample(&pts, 256).len(), 2);
        assert!(farthest_point_sample(&[], 4).is_empty());
    }
}
