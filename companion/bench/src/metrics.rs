//! The paper's metrics (Appendix "Metric Definitions") and its stratified bootstrap.
//!
//! Per episode i with executed states t = 1..T: d_t = ‖p_uav − p_tar‖, h_t = dense hard collision,
//! ADE = mean d_t, FDE = d_T, CR = mean h_t, Smooth = RMS of the finite-difference jerk over
//! t = 4..T, STT@r = mean (1 − h_t)·1{d_t ≤ r}, STR@r = 1{Σh = 0}·1{d_T ≤ r}, Time = mean seconds per
//! replan. Group values are means over episodes; macro values are means over groups.
use fafp_types::rng::Rng;
use crate::rollout::EpisodeResult;
use serde::Serialize;

/// Metric keys, exactly as written to summary.json.
pub const KEYS: [&str; 7] = ["ADE", "FDE", "CR", "Smooth", "STT@8", "STR@8", "Time"];
/// Metrics that get bootstrap intervals in the paper's Table "Bootstrap uncertainty".
pub const CI_KEYS: [&str; 4] = ["FDE", "CR", "STT@8", "STR@8"];

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct EpisodeMetrics {
    pub ade: f64,
    pub fde: f64,
    pub cr: f64,
    pub smooth: f64,
    pub stt: f64,
    pub str_: f64,
    pub time: f64,
}

impl EpisodeMetrics {
    pub fn get(&self, key: &str) -> f64 {
        match key {
            "ADE" => self.ade,
            "FDE" => self.fde,
            "CR" => self.cr,
            "Smooth" => self.smooth,
            "STT@8" => self.stt,
            "STR@8" => self.str_,
            "Time" => self.time,
            _ => f64::NAN,
        }
    }
}

/// Jerk RMS of positions sampled every `dt` (t = 4..T in the paper's 1-based indexing).
pub fn jerk_rms(p: &[nalgebra::Vector3<f32>], dt: f64) -> f64 {
    if p.len() < 4 {
        return 0.0;
    }
    let p: Vec<nalgebra::Vector3<f64>> = p.iter().map(|x| x.cast::<f64>()).collect();
    let v: Vec<_> = p.windows(2).map(|w| (w[1] - w[0]) / dt).collect();
    let a: Vec<_> = v.windows(2).map(|w| (w[1] - w[0]) / dt).collect();
    let j: Vec<f64> = a.windows(2).map(|w| ((w[1] - w[0]) / dt).norm_squared()).collect();
    (j.iter().sum::<f64>() / j.len() as f64).sqrt()
}

/// Metrics of one executed episode with tracking tolerance `tol`.
pub fn episode_metrics(res: &EpisodeResult, dt: f32, tol: f32) -> EpisodeMetrics {
    let t = res.states.len();
    if t == 0 {
        return EpisodeMetrics::default();
    }
    let d: Vec<f64> = res.states.iter().zip(&res.target).map(|(a, b)| (a - b).norm() as f64).collect();
    let h: Vec<bool> = res.collisions.clone();
    let tol = tol as f64;
    let n = t as f64;
    let any_collision = h.iter().any(|x| *x);
    EpisodeMetrics {
        ade: d.iter().sum::<f64>() / n,
        fde: d[t - 1],
        cr: h.iter().filter(|x| **x).count() as f64 / n,
        smooth: jerk_rms(&res.states, dt as f64),
        stt: d.iter().zip(&h).filter(|(di, hi)| !**hi && **di <= tol).count() as f64 / n,
        str_: if !any_collision && d[t - 1] <= tol { 1.0 } else { 0.0 },
        time: if res.replan_seconds.is_empty() { 0.0 } else { res.replan_seconds.iter().sum::<f64>() / res.replan_seconds.len() as f64 },
    }
}

pub fn mean(x: &[f64]) -> f64 {
    if x.is_empty() {
        f64::NAN
    } else {
        x.iter().sum::<f64>() / x.len() as f64
    }
}

/// Bootstrap summary: point estimate, standard error and percentile 95 % interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Interval {
    pub mean: f64,
    pub se: f64,
    pub lo: f64,
    pub hi: f64,
}

/// Percentile (linear interpolation) of sorted data, q in [0, 1].
pub fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let pos = q * (sorted.len() - 1) as f64;
    let (i, f) = (pos.floor() as usize, pos - pos.floor());
    if i + 1 < sorted.len() {
        sorted[i] * (1.0 - f) + sorted[i + 1] * f
    } else {
        sorted[i]
    }
}

/// Stratified bootstrap of the macro average: each resample draws every group's episodes with
/// replacement (keeping group sizes), averages within groups, then across groups.
pub fn stratified_bootstrap(groups: &[Vec<f64>], resamples: usize, seed: u64) -> Interval {
    let point = mean(&groups.iter().map(|g| mean(g)).collect::<Vec<_>>());
    let mut rng = Rng::new(seed);
    let mut stats: Vec<f64> = (0..resamples)
        .map(|_| {
            let gm: Vec<f64> = groups
                .iter()
                .map(|g| {
                    let s: f64 = (0..g.len()).map(|_| g[rng.below(g.len())]).sum();
                    s / g.len() as f64
                })
                .collect();
            mean(&gm)
        })
        .collect();
    let m = mean(&stats);
    let se = (stats.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (stats.len().max(2) - 1) as f64).sqrt();
    stats.sort_by(|a, b| a.total_cmp(b));
    Interval { mean: point, se, lo: percentile(&stats, 0.025), hi: percentile(&stats, 0.975) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fafp_types::Vec3;

    fn episode(states: Vec<Vec3>, target: Vec<Vec3>, coll: Vec<bool>) -> EpisodeResult {
        EpisodeResult { states, target, collisions: coll, replan_seconds: vec![0.1, 0.3], ..Default::default() }
    }

    #[test]
    fn hand_computed_tracking_and_collision() {
        // Distances 3, 4, 10, 5; collision at state 2.
        let s = vec![Vec3::new(0.0, 0.0, 0.0); 4];
        let t = vec![Vec3::new(3.0, 0.0, 0.0), Vec3::new(0.0, 4.0, 0.0), Vec3::new(0.0, 0.0, 10.0), Vec3::new(3.0, 4.0, 0.0)];
        let m = episode_metrics(&episode(s, t, vec![false, true, false, false]), 0.2, 8.0);
        assert!((m.ade - 5.5).abs() < 1e-9);
        assert!((m.fde - 5.0).abs() < 1e-9);
        assert!((m.cr - 0.25).abs() < 1e-9);
        // safe & within 8 m: states 1 and 4 only
        assert!((m.stt - 0.5).abs() < 1e-9);
        assert_eq!(m.str_, 0.0, "a collision fails STR");
        assert!((m.time - 0.2).abs() < 1e-9);
    }

    #[test]
    fn str_needs_final_distance_within_tolerance() {
        let s = vec![Vec3::zeros(); 2];
        let ok = episode_metrics(&episode(s.clone(), vec![Vec3::new(9.0, 0.0, 0.0), Vec3::new(7.9, 0.0, 0.0)], vec![false; 2]), 0.2, 8.0);
        assert_eq!((ok.str_, ok.stt), (1.0, 0.5));
        let far = episode_metrics(&episode(s, vec![Vec3::zeros(), Vec3::new(8.1, 0.0, 0.0)], vec![false; 2]), 0.2, 8.0);
        assert_eq!(far.str_, 0.0);
    }

    #[test]
    fn jerk_of_a_cubic_is_constant() {
        // x(t) = t³ → jerk = 6 everywhere; finite differences of a cubic are exact.
        let dt = 0.2f32;
        let p: Vec<Vec3> = (0..10).map(|i| Vec3::new((i as f32 * dt).powi(3), 0.0, 0.0)).collect();
        assert!((jerk_rms(&p, dt as f64) - 6.0).abs() < 1e-3);
        // constant velocity: zero jerk
        let q: Vec<Vec3> = (0..10).map(|i| Vec3::new(i as f32, 0.0, 0.0)).collect();
        assert!(jerk_rms(&q, 0.2) < 1e-9);
    }

    #[test]
    fn bootstrap_of_constant_groups_is_exact() {
        let iv = stratified_bootstrap(&[vec![1.0; 10], vec![3.0; 5]], 1000, 0);
        assert_eq!((iv.mean, iv.lo, iv.hi), (2.0, 2.0, 2.0));
        assert!(iv.se < 1e-12);
    }

    #[test]
    fn bootstrap_se_matches_theory() {
        // One group of n Bernoulli(0.5)-like values: SE of the mean ≈ σ/√n = 0.5/√100 = 0.05.
        let g: Vec<f64> = (0..100).map(|i| (i % 2) as f64).collect();
        let iv = stratified_bootstrap(&[g], 10_000, 0);
        assert!((iv.mean - 0.5).abs() < 1e-12);
        assert!((iv.se - 0.05).abs() < 0.004, "se {}", iv.se);
        assert!((iv.lo - 0.40).abs() < 0.015 && (iv.hi - 0.60).abs() < 0.015, "{iv:?}");
    }

    #[test]
    fn percentile_interpolates() {
        let s = [0.0, 1.0, 2.0, 3.0, 4.0];
        assert_eq!(percentile(&s, 0.5), 2.0);
        assert!((percentile(&s, 0.125) - 0.5).abs() < 1e-12);
    }
}
