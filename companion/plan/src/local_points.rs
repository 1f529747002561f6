//! Local obstacle observation: crop a point cloud to R_obs around the UAV, express it in the ego
//! frame and sub-sample it to at most M points by farthest-point sampling (seeded with the nearest
//! point, so the closest surface is always present and coverage is even). The benchmark and flight
//! observe through the same functions.
use fafp_types::ego::EgoFrame;
use fafp_types::Vec3;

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

/// Ego-frame local obstacle points: crop to `r_obs`, transform, sample to `m`.
pub fn local_obstacles(index: &PointIndex, frame: &EgoFrame, r_obs: f32, m: usize) -> Vec<Vec3> {
    let local: Vec<Vec3> = index.within(&frame.origin, r_obs).iter().map(|p| frame.point_to_ego(p)).collect();
    farthest_point_sample(&local, m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use fafp_types::ego::EgoFrame;

    #[test]
    fn fast_sampling_matches_the_reference_bit_for_bit() {
        let mut rng = fafp_types::rng::Rng::new(11);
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

    #[test]
    fn fewer_points_than_m_are_all_kept() {
        let pts = vec![Vec3::new(1.0, 0.0, 0.0), Vec3::new(2.0, 0.0, 0.0)];
        assert_eq!(farthest_point_sample(&pts, 256).len(), 2);
        assert!(farthest_point_sample(&[], 4).is_empty());
    }
}
