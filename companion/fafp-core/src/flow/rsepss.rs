//! RSEPSS — Risk-Scored Executable-Prefix Safety Sampler (paper §"Embedded RSEPSS Sampling").
//!
//! A pure, total function with no trained parameters: given a clean candidate trajectory and the
//! local obstacle points, repair only its executable prefix.
//!
//! 1. prefix q_1..q_K (K = `k_corr`), clearances d_j = min_i ‖q_j − o_i‖;
//! 2. risk r_j = w_j [d_trig − d_j]_+ with w_j = 1 / (1 + (j−1)/4) (earlier points weigh more);
//! 3. if max r_j > 0: repair set = the `top_k` riskiest points plus their temporal neighbours (j ± 1);
//! 4. each selected point with d_j < d_safe moves along u_j, the outward direction from its nearest
//!    obstacle, by η = min(d_safe − d_j, `step_cap`); a move that would lower the point's clearance
//!    is halved (up to 4 times) and otherwise skipped — so a repaired point's hinge risk
//!    [d_safe − d]_+ never increases (the paper's monotonicity property, now unconditional);
//! 5. steps 1–4 repeat `iterations` times; then `smooth_iterations` Laplacian passes of weight
//!    `smooth_weight` over the prefix with the UAV position as the fixed previous point (start-point
//!    anchoring) and q_{K+1} as the fixed next point, each point's smoothing move kept only if it does
//!    not raise its hinge risk;
//! 6. points beyond the prefix are returned untouched. Non-finite input is rejected, not propagated.
use super::clearance::{Clearance, Points};
use crate::error::{CoreError, Result};
use crate::Vec3;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RsepssConfig {
    pub k_corr: usize,
    pub d_safe: f32,
    pub d_trigger: f32,
    pub top_k: usize,
    pub iterations: usize,
    pub smooth_iterations: usize,
    pub smooth_weight: f32,
    /// Largest move of one point in one projection (m).
    pub step_cap: f32,
}

impl Default for RsepssConfig {
    /// The paper's final configuration (Appendix "Implementation and Training Details").
    fn default() -> Self {
        RsepssConfig { k_corr: 8, d_safe: 0.60, d_trigger: 0.75, top_k: 3, iterations: 3, smooth_iterations: 1, smooth_weight: 0.05, step_cap: 0.80 }
    }
}

/// What one call did (for tests, logs and ablations).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RsepssReport {
    pub triggered: bool,
    pub moved_points: usize,
    pub max_risk_before: f32,
    pub max_risk_after: f32,
}

fn weight(j: usize) -> f32 {
    1.0 / (1.0 + j as f32 / 4.0)
}

fn finite(v: &Vec3) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// Distances d_j and directions u_j come from a [`Clearance`] model: obstacle points ([`rsepss`]) or the
/// cylinders fitted to them ([`super::clearance::Geometry`], what the sampler uses by default).
///
/// Repair the executable prefix of `traj` (ego frame, waypoints p_1..p_H) against `obstacles`;
/// `anchor` is the UAV position (ego origin). Returns the repaired trajectory and a report.
pub fn rsepss(traj: &[Vec3], obstacles: &[Vec3], anchor: Vec3, cfg: &RsepssConfig) -> Result<(Vec<Vec3>, RsepssReport)> {
    if !obstacles.iter().all(finite) {
        return Err(CoreError::InvalidInput("RSEPSS: non-finite obstacle point".into()));
    }
    rsepss_with(traj, &Points(obstacles), anchor, cfg)
}

/// [`rsepss`] against any obstacle geometry (distances and outward directions from `model`).
pub fn rsepss_with(traj: &[Vec3], model: &dyn Clearance, anchor: Vec3, cfg: &RsepssConfig) -> Result<(Vec<Vec3>, RsepssReport)> {
    if !traj.iter().all(finite) || !finite(&anchor) {
        return Err(CoreError::InvalidInput("RSEPSS: non-finite trajectory or anchor".into()));
    }
    let mut out = traj.to_vec();
    let mut rep = RsepssReport::default();
    let k = cfg.k_corr.min(out.len());
    let clearance = |q: &Vec3| model.nearest(q).map_or(f32::INFINITY, |(d, _)| d);
    if model.nearest(&anchor).is_none() || k == 0 {
        return Ok((out, rep));
    }
    let risk = |q: &Vec3, j: usize| weight(j) * (cfg.d_trigger - clearance(q)).max(0.0);
    rep.max_risk_before = (0..k).map(|j| risk(&out[j], j)).fold(0.0, f32::max);
    let mut moved = vec![false; k];
    for _ in 0..cfg.iterations {
        let scored: Vec<(f32, usize)> = (0..k).map(|j| (risk(&out[j], j), j)).collect();
        if scored.iter().all(|(r, _)| *r <= 0.0) {
            break;
        }
        rep.triggered = true;
        let mut order: Vec<(f32, usize)> = scored.iter().copied().filter(|(r, _)| *r > 0.0).collect();
        order.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        let mut sel: Vec<usize> = vec![];
        for &(_, j) in order.iter().take(cfg.top_k) {
            for c in [j.wrapping_sub(1), j, j + 1] {
                if c < k && !sel.contains(&c) {
                    sel.push(c);
                }
            }
        }
        sel.sort_unstable();
        for j in sel {
            let q = out[j];
            let Some((d, u)) = model.nearest(&q) else { continue };
            if d >= cfg.d_safe {
                continue;
            }
            let mut eta = (cfg.d_safe - d).min(cfg.step_cap);
            for _ in 0..5 {
                let cand = q + u * eta;
                if clearance(&cand) >= d {
                    out[j] = cand;
                    moved[j] = true;
                    break;
                }
                eta *= 0.5;
            }
        }
    }
    for _ in 0..cfg.smooth_iterations {
        let prev = out.clone();
        for j in 0..k {
            let before = if j == 0 { anchor } else { prev[j - 1] };
            let after = if j + 1 < prev.len() { prev[j + 1] } else { prev[j] };
            let cand = prev[j] + (before + after - prev[j] * 2.0) * cfg.smooth_weight;
            let hinge = |q: &Vec3| (cfg.d_safe - clearance(q)).max(0.0);
            if hinge(&cand) <= hinge(&prev[j]) {
                out[j] = cand;
            }
        }
    }
    rep.moved_points = moved.iter().filter(|m| **m).count();
    rep.max_risk_after = (0..k).map(|j| risk(&out[j], j)).fold(0.0, f32::max);
    Ok((out, rep))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    fn straight(h: usize) -> Vec<Vec3> {
        (1..=h).map(|i| Vec3::new(0.5 * i as f32, 0.0, 0.0)).collect()
    }

    #[test]
    fn clear_trajectory_is_untouched_except_smoothing_free_line() {
        let t = straight(64);
        let (r, rep) = rsepss(&t, &[Vec3::new(0.0, 5.0, 0.0)], Vec3::zeros(), &RsepssConfig::default()).unwrap();
        assert!(!rep.triggered);
        // A straight, evenly spaced line is a fixed point of Laplacian smoothing.
        for (a, b) in r.iter().zip(&t) {
            assert!((a - b).norm() < 1e-5);
        }
    }

    #[test]
    fn risky_prefix_point_is_pushed_to_the_safety_margin_and_suffix_untouched() {
        let t = straight(64);
        let obs = [Vec3::new(1.5, 0.3, 0.0)];
        let cfg = RsepssConfig::default();
        let (r, rep) = rsepss(&t, &obs, Vec3::zeros(), &cfg).unwrap();
        assert!(rep.triggered && rep.moved_points >= 1);
        let d = (r[2] - obs[0]).norm();
        assert!(d >= cfg.d_safe - 0.02, "repaired clearance {d}");
        assert!(rep.max_risk_after < rep.max_risk_before);
        for j in cfg.k_corr..64 {
            assert_eq!(r[j], t[j], "point {j} beyond K_corr changed");
        }
    }

    #[test]
    fn non_finite_input_is_rejected() {
        let mut t = straight(8);
        t[3].x = f32::NAN;
        assert!(rsepss(&t, &[Vec3::zeros()], Vec3::zeros(), &RsepssConfig::default()).is_err());
        assert!(rsepss(&straight(8), &[Vec3::new(f32::INFINITY, 0.0, 0.0)], Vec3::zeros(), &RsepssConfig::default()).is_err());
    }

    /// Property test over random scenes: the hinge risk [d_safe − d]_+ of every prefix point never
    /// increases, the start anchor is respected (the first point only moves toward safety or by
    /// smoothing toward the anchor), and the suffix is untouched.
    #[test]
    fn monotone_hinge_risk_on_random_scenes() {
        let cfg = RsepssConfig::default();
        let mut rng = Rng::new(7);
        for _ in 0..300 {
            let t: Vec<Vec3> = (1..=64).map(|i| Vec3::new(0.4 * i as f32 + 0.1 * rng.normal() as f32, 0.3 * rng.normal() as f32, 0.1 * rng.normal() as f32)).collect();
            let obs: Vec<Vec3> = (0..40).map(|_| Vec3::new(rng.uniform_f32(-1.0, 6.0), rng.uniform_f32(-2.0, 2.0), rng.uniform_f32(-1.0, 1.0))).collect();
            let (r, _) = rsepss(&t, &obs, Vec3::zeros(), &cfg).unwrap();
            for j in 0..cfg.k_corr {
                let h = |q: &Vec3| (cfg.d_safe - Points(&obs).nearest(q).unwrap().0).max(0.0);
                assert!(h(&r[j]) <= h(&t[j]) + 1e-5, "point {j}: {} > {}", h(&r[j]), h(&t[j]));
                assert!((r[j] - t[j]).norm() <= cfg.step_cap * cfg.iterations as f32 + 0.1);
            }
            assert_eq!(&r[cfg.k_corr..], &t[cfg.k_corr..]);
        }
    }

    /// The same properties against fitted cylinders and capsules (signed distance, negative
    /// inside), with trunks and a wall.
    #[test]
    fn monotone_hinge_risk_against_fitted_shapes() {
        use super::super::clearance::{build, Geometry};
        let cfg = RsepssConfig::default();
        let mut rng = Rng::new(11);
        for _ in 0..200 {
            let t: Vec<Vec3> = (1..=64).map(|i| Vec3::new(0.4 * i as f32 + 0.1 * rng.normal() as f32, 0.3 * rng.normal() as f32, 0.1 * rng.normal() as f32)).collect();
            let mut obs = vec![];
            for _ in 0..4 {
                let (cx, cy, r) = (rng.uniform_f32(0.0, 4.0), rng.uniform_f32(-1.5, 1.5), rng.uniform_f32(0.2, 0.5));
                for a in 0..8 {
                    for z in [-1.0f32, 0.0, 1.0] {
                        let th = a as f32 * std::f32::consts::FRAC_PI_4;
                        obs.push(Vec3::new(cx + r * th.cos(), cy + r * th.sin(), z));
                    }
                }
            }
            // A 0.3 m wall at a random angle.
            let (wx, wy, wa) = (rng.uniform_f32(0.0, 4.0), rng.uniform_f32(-1.5, 1.5), rng.uniform_f32(0.0, 3.14));
            for k in 0..20 {
                for side in [-0.15f32, 0.15] {
                    let s = k as f32 * 0.1 - 1.0;
                    obs.push(Vec3::new(wx + s * wa.cos() - side * wa.sin(), wy + s * wa.sin() + side * wa.cos(), 0.0));
                }
            }
            for geometry in [Geometry::Cylinders, Geometry::Capsules] {
                let model = build(&obs, -2.5, geometry);
                let (r, _) = rsepss_with(&t, model.as_ref(), Vec3::zeros(), &cfg).unwrap();
                let h = |q: &Vec3| (cfg.d_safe - model.nearest(q).unwrap().0).max(0.0);
                for j in 0..cfg.k_corr {
                    assert!(h(&r[j]) <= h(&t[j]) + 1e-5, "{geometry:?} point {j}: {} > {}", h(&r[j]), h(&t[j]));
                }
                assert_eq!(&r[cfg.k_corr..], &t[cfg.k_corr..]);
            }
        }
    }
}
