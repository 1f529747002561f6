//! Geometric path post-processing, as OMPL's PathSimplifier does after a planner: drop redundant
//! vertices, try random shortcuts, then round corners by Chaikin corner cutting — every new
//! segment is collision-checked against the space, and a corner whose cut would not be free is
//! kept as it is.
use super::space::{path_length, Space};
use fafp_types::rng::Rng;
use fafp_types::Vec3;

/// Greedy vertex reduction: from each kept vertex jump to the farthest later vertex it sees.
pub fn reduce_vertices(space: &Space, path: &[Vec3]) -> Vec<Vec3> {
    if path.len() <= 2 {
        return path.to_vec();
    }
    let mut out = vec![path[0]];
    let mut i = 0;
    while i < path.len() - 1 {
        let mut j = path.len() - 1;
        while j > i + 1 && !space.motion_valid(&path[i], &path[j]) {
            j -= 1;
        }
        out.push(path[j]);
        i = j;
    }
    out
}

/// Point at arc length `s` along `path`, with the index of the segment it lies on.
fn point_at(path: &[Vec3], s: f32) -> (usize, Vec3) {
    let mut acc = 0.0;
    for (k, w) in path.windows(2).enumerate() {
        let l = (w[1] - w[0]).norm();
        if acc + l >= s {
            let u = if l > 1e-9 { (s - acc) / l } else { 0.0 };
            return (k, w[0] + (w[1] - w[0]) * u);
        }
        acc += l;
    }
    (path.len().saturating_sub(2), *path.last().unwrap_or(&Vec3::zeros()))
}

/// Random shortcuts between two points anywhere on the path (not only vertices).
pub fn shortcut(space: &Space, path: &[Vec3], attempts: usize, rng: &mut Rng) -> Vec<Vec3> {
    let mut p = path.to_vec();
    for _ in 0..attempts {
        let len = path_length(&p);
        if p.len() < 3 || len < 1e-3 {
            break;
        }
        let (mut a, mut b) = (rng.f64() as f32 * len, rng.f64() as f32 * len);
        if a > b {
            std::mem::swap(&mut a, &mut b);
        }
        let (ia, pa) = point_at(&p, a);
        let (ib, pb) = point_at(&p, b);
        if ib <= ia || !space.motion_valid(&pa, &pb) {
            continue;
        }
        // Only accept a strict improvement (always true for a chord that skips a vertex).
        let mut q: Vec<Vec3> = p[..=ia].to_vec();
        q.push(pa);
        q.push(pb);
        q.extend_from_slice(&p[ib + 1..]);
        q.dedup_by(|x, y| (*x - *y).norm() < 1e-4);
        if path_length(&q) + 1e-4 < len {
            p = q;
        }
    }
    p
}

/// `iterations` rounds of Chaikin corner cutting (¼–¾ points); ends stay fixed, and a corner
/// whose cutting chord is not collision-free is kept.
pub fn chaikin(space: &Space, path: &[Vec3], iterations: usize) -> Vec<Vec3> {
    let mut p = path.to_vec();
    for _ in 0..iterations {
        if p.len() < 3 {
            break;
        }
        let mut q = vec![p[0]];
        for i in 1..p.len() - 1 {
            let (a, b, c) = (p[i - 1], p[i], p[i + 1]);
            let (r, s) = (b + (a - b) * 0.25, b + (c - b) * 0.25);
            if space.motion_valid(&r, &s) {
                q.push(r);
                q.push(s);
            } else {
                q.push(r);
                q.push(b);
                q.push(s);
            }
        }
        q.push(p[p.len() - 1]);
        q.dedup_by(|x, y| (*x - *y).norm() < 1e-4);
        p = q;
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_scenes::{assert_path_ok, start_goal, wall_field, CLEARANCE};

    #[test]
    fn shortcut_and_chaikin_stay_free_and_get_shorter() {
        let field = wall_field();
        let space = Space::new(&field, CLEARANCE, Vec3::new(-2.0, -8.0, 2.5), Vec3::new(12.0, 8.0, 2.5));
        let (s, g) = start_goal();
        // A zig-zag detour around the wall's +y end.
        let raw = vec![s, Vec3::new(1.0, 2.0, 2.5), Vec3::new(2.0, 4.0, 2.5), Vec3::new(3.0, 6.0, 2.5), Vec3::new(5.0, 5.5, 2.5), Vec3::new(7.0, 6.0, 2.5), Vec3::new(9.0, 2.0, 2.5), g];
        assert_path_ok(&field, &raw, &s, &g);
        let red = reduce_vertices(&space, &raw);
        let sc = shortcut(&space, &red, 50, &mut Rng::new(3));
        let sm = chaikin(&space, &sc, 3);
        for p in [&red, &sc, &sm] {
            assert_path_ok(&field, p, &s, &g);
        }
        assert!(path_length(&sc) <= path_length(&red) + 1e-4 && path_length(&red) <= path_length(&raw) + 1e-4);
        assert!(path_length(&sm) <= path_length(&sc) + 1e-4);
    }
}
