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
//!
//! Extensions, off in `RsepssConfig::default()` (the paper's) and on in `RsepssConfig::ours()`
//! (what `ours` runs): `segments` scores a point with the segment that reaches it, `spread` bends
//! the neighbours with a moved point, `pair` lifts a segment by moving both of its endpoints. All
//! keep step 4's monotonicity. `guard` is not part of the repair: the sampler runs
//! [`super::prefix_guard`] on the final trajectory, and with `guard_every_step` (as `ours` does) on
//! every step's repaired candidate too. See docs/results/benchmarks_history.md,
//! "Benchmark v1: where contacts come from, and FCITL tracking" and "Benchmark v1: the executable-prefix guard, and the paper suite with it".
use crate::safety::clearance::{chord_samples, Clearance, Points};
use fafp_types::speed_clearance::SpeedClearance;
use fafp_types::error::{CoreError, Result};
use serde::{Deserialize, Serialize};
use fafp_types::Vec3;

/// RSEPSS settings; in a method file every unnamed field is the paper's ([`RsepssConfig::default`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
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
    /// Also measure each prefix point's clearance along the segment that reaches it from the
    /// previous point (the anchor for the first), sampled ≤ `SEGMENT_STEP` apart; a point is then
    /// moved along the outward direction at the segment's worst sample. Our extension (the paper
    /// scores points only): at 7 m/s a 0.2 s step is 1.4 m, and chords between clear waypoints cut
    /// wall ends (`bench --contacts`, docs/results/benchmarks_history.md, "Benchmark v1: where contacts come from, and FCITL tracking"). False = the paper's points.
    pub segments: bool,
    /// When a point moves by Δ, also move its prefix neighbours j ± 1 by Δ/2 and j ± 2 by Δ/4 (each
    /// kept only if its own clearance does not drop), so a repaired prefix bends instead of jumping.
    /// Our extension, off in the paper's configuration.
    pub spread: bool,
    /// With `segments`: when a segment's worst sample lies inside it (parameter s < 1), move both of
    /// its endpoints — the previous point by (1−s)·c·u and the point by s·c·u, the minimum-norm move
    /// that lifts the sample by the missing clearance — instead of the end point alone (the anchor
    /// never moves). Each endpoint's hinge risk may not rise. Our extension.
    pub pair: bool,
    /// After the last sampling step, stop the prefix before the first segment whose chord comes
    /// closer than this to the model ([`super::prefix_guard`]). `None` = no guard (the paper).
    pub guard: Option<f32>,
    /// With `guard`: turn a stopped segment round the obstacle when some heading within ±80° keeps
    /// the bound, instead of holding ([`super::prefix_guard`]). Our extension.
    pub guard_turn: bool,
    /// With `guard` and embedded sampling: guard each step's repaired candidate too, so the flow
    /// state advances from a guarded candidate (the paper's embedding, extended to the guard), not
    /// only the final trajectory. Our extension.
    pub guard_every_step: bool,
    /// A repair move (of a point, a pair or a spread neighbour) is kept only if it leaves each of the
    /// prefix's steps it touches (the anchor's included) no longer than this (m) or than the step was:
    /// the repair never makes the executable prefix jump. `None` = unbounded (the paper). Embedded in
    /// every sampling step, an unbounded repair beside a tree moved the first waypoint 2 m per step
    /// and the network followed it, 4.6 m from the vehicle after 12 steps (`companion run` rejects
    /// such a plan; `bench --as-flown`). The Laplacian smoothing pass after it (weight 0.05) is not
    /// bounded. Our extension.
    pub max_step: Option<f32>,
    /// Unseen space is not free: with the planner given the fields of view its obstacle points
    /// were scanned in, every mechanism of this layer (repair, guard) also measures clearance to the
    /// edge of seen space, offset so that the repair's d_safe moves a point this far (m) inside it; the
    /// guard's lower bound then stops a chord d_safe − this − guard outside it
    /// ([`crate::safety::seen_space`]). `None`, or no views given (all-round sensing): obstacles
    /// only (the paper). Our extension.
    pub unseen_margin: Option<f32>,
    /// Each prefix point's d_safe and d_trigger grow with the speed it is flown at
    /// ([`SpeedClearance`]; the guard's bound does not). Set by `companion run`'s flight shaping
    /// (`[shaping]` `clearance_per_speed_s`), never by a method file's `[rsepss]`. `None`: the paper.
    #[serde(skip)]
    pub speed: Option<SpeedClearance>,
}

/// Sample spacing along a segment for `RsepssConfig::segments` (m).
pub const SEGMENT_STEP: f32 = 0.2;

impl Default for RsepssConfig {
    /// The paper's final configuration (Appendix "Implementation and Training Details").
    fn default() -> Self {
        RsepssConfig { k_corr: 8, d_safe: 0.60, d_trigger: 0.75, top_k: 3, iterations: 3, smooth_iterations: 1, smooth_weight: 0.05, step_cap: 0.80, segments: false, spread: false, pair: false, guard: None, guard_turn: false, guard_every_step: false, max_step: None, unseen_margin: None, speed: None }
    }
}

impl RsepssConfig {
    /// The paper's configuration with segment-aware clearance.
    pub fn segment_aware() -> Self {
        RsepssConfig { segments: true, ..Default::default() }
    }

    /// The paper's configuration with neighbour spreading.
    pub fn spreading() -> Self {
        RsepssConfig { spread: true, ..Default::default() }
    }

    /// What `ours` runs: the paper's numbers (K_corr 8, d_safe 0.60, d_trigger 0.75, top-3, 3
    /// iterations, smoothing 0.05, cap 0.80 m) with segment scoring, neighbour spreading, paired
    /// segment moves, the executable-prefix guard at [`GUARD_CLEARANCE`], turning stopped
    /// segments and embedded in every sampling step, and the prefix kept [`UNSEEN_MARGIN`] inside
    /// seen space. Each extension was chosen on episode seed 7, not the benchmark's 123
    /// (docs/results/benchmarks_history.md, "Benchmark v1: where contacts come from, and FCITL tracking", "Benchmark v1: the executable-prefix guard, and the paper suite with it" and "Benchmark v1: a prefix guard that turns round, and a faster suite (the shipped `ours`)").
    pub fn ours() -> Self {
        RsepssConfig { pair: true, guard: Some(GUARD_CLEARANCE), guard_turn: true, guard_every_step: true, unseen_margin: Some(UNSEEN_MARGIN), ..Self::segments_spread() }
    }

    /// [`RsepssConfig::ours`] with unseen space counted free, as obstacles-only repair does
    /// (`ours-unseen-free`).
    pub fn unseen_free() -> Self {
        RsepssConfig { unseen_margin: None, ..Self::ours() }
    }

    /// [`RsepssConfig::ours`] with the guard on the final trajectory only, holding a stopped
    /// segment instead of turning it (`ours-hold`).
    pub fn final_holding_guard() -> Self {
        RsepssConfig { guard_turn: false, guard_every_step: false, ..Self::ours() }
    }

    /// Segment scoring and neighbour spreading (`ours-segspread`).
    pub fn segments_spread() -> Self {
        RsepssConfig { segments: true, spread: true, ..Default::default() }
    }

    /// [`RsepssConfig::ours`] without the prefix guard.
    pub fn unguarded() -> Self {
        RsepssConfig { guard: None, ..Self::ours() }
    }

    /// Refuse values out of range: `Err((field, reason))`.
    pub fn validate(&self) -> std::result::Result<(), (&'static str, String)> {
        let pos = |f: &'static str, v: f32| if v.is_finite() && v > 0.0 { Ok(()) } else { Err((f, format!("must be a finite number > 0, got {v}"))) };
        let nonneg = |f: &'static str, v: f32| if v.is_finite() && v >= 0.0 { Ok(()) } else { Err((f, format!("must be a finite number >= 0, got {v}"))) };
        if self.k_corr == 0 {
            return Err(("k_corr", "must be >= 1".into()));
        }
        pos("d_safe", self.d_safe)?;
        pos("d_trigger", self.d_trigger)?;
        pos("step_cap", self.step_cap)?;
        nonneg("smooth_weight", self.smooth_weight)?;
        if let Some(g) = self.guard {
            pos("guard", g)?;
        }
        if let Some(m) = self.unseen_margin {
            nonneg("unseen_margin", m)?;
            if m > self.d_safe {
                return Err(("unseen_margin", format!("must be at most d_safe ({}), got {m}", self.d_safe)));
            }
        }
        if let Some(m) = self.max_step {
            pos("max_step", m)?;
        }
        if let Some(s) = &self.speed {
            s.validate()?;
        }
        Ok(())
    }
}

/// The prefix guard's clearance bound (m): half of d_safe. Chosen on episode seed 7 among
/// {0.15, 0.30, 0.45} with and without paired moves, by the stated rule (fewest `ours`
/// episodes with contact, ID + OOD; ties by mean STT@8).
pub const GUARD_CLEARANCE: f32 = 0.30;

/// How far inside seen space `ours`' repair moves its executable prefix (m): the UAV's radius (the
/// guard stops a chord more than 0.05 m outside). Chosen on
/// episode seed 7 between 0.25 and d_safe = 0.6 by the stated rule (CR lower in both splits, STT@8
/// at most 0.03 lower; then the fewest episodes with contact): 0.6 held the vehicle near its start
/// (STT@8 0.09), docs/results/unseen_space.
pub const UNSEEN_MARGIN: f32 = 0.25;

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
/// cylinders fitted to them ([`crate::safety::clearance::Geometry`], what the sampler uses by default).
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
    // d_safe of prefix point j (with the speed it is flown at, when `speed` is set); d_trigger
    // keeps its offset above it.
    // Nothing is allocated when `speed` is off: this runs at every sampling step.
    let extra = cfg.speed.map(|s| s.extra(&out[..k], anchor)).unwrap_or_default();
    let extra_j = |j: usize| extra.get(j).copied().unwrap_or(0.0);
    let d_safe = |j: usize| cfg.d_safe + extra_j(j);
    // (clearance, outward direction, segment parameter of the worst sample) of point j reached from
    // `prev`: the point alone, or with its incoming segment when `segments` is on.
    let worst = |prev: &Vec3, q: &Vec3| -> Option<(f32, Vec3, f32)> {
        let (d, u) = model.nearest(q)?;
        let mut best = (d, u, 1.0f32);
        if cfg.segments {
            for (i, n, p) in chord_samples(*prev, *q, SEGMENT_STEP).filter(|(i, n, _)| i < n) {
                if let Some((ds, us)) = model.nearest(&p) {
                    if ds < best.0 {
                        best = (ds, us, i as f32 / n as f32);
                    }
                }
            }
        }
        Some(best)
    };
    let prev_of = |out: &[Vec3], j: usize| if j == 0 { anchor } else { out[j - 1] };
    // Whether `out` with point j at `cand` keeps the steps into and out of j within `max_step` (or no
    // longer than they were).
    let steps_ok = |out: &[Vec3], j: usize, cand: &Vec3| match cfg.max_step {
        None => true,
        Some(m) => {
            let within = |a: &Vec3, old: &Vec3, new: &Vec3| (new - a).norm() <= m.max((old - a).norm()) + 1e-5;
            within(&prev_of(out, j), &out[j], cand) && out.get(j + 1).map_or(true, |b| within(b, &out[j], cand))
        }
    };
    let clear_j = |out: &[Vec3], j: usize| worst(&prev_of(out, j), &out[j]).map_or(f32::INFINITY, |w| w.0);
    let risk_j = |out: &[Vec3], j: usize| weight(j) * (cfg.d_trigger + extra_j(j) - clear_j(out, j)).max(0.0);
    rep.max_risk_before = (0..k).map(|j| risk_j(&out, j)).fold(0.0, f32::max);
    let mut moved = vec![false; k];
    for _ in 0..cfg.iterations {
        let scored: Vec<(f32, usize)> = (0..k).map(|j| (risk_j(&out, j), j)).collect();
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
            let prev = prev_of(&out, j);
            let Some((d, u, at)) = worst(&prev, &q) else { continue };
            if d >= d_safe(j) {
                continue;
            }
            if cfg.pair && cfg.segments && j > 0 && at < 1.0 {
                // Lift the sample at s by (d_safe − d): Δ_prev = (1−s)·c·u, Δ_q = s·c·u with
                // c = (d_safe − d) / ((1−s)² + s²), both scaled down together to the step cap.
                let (a, b) = (1.0 - at, at);
                let c = (d_safe(j) - d) / (a * a + b * b);
                let scale = (cfg.step_cap / (a.max(b) * c)).min(1.0);
                let (mut dp, mut dq) = (u * (a * c * scale), u * (b * c * scale));
                let hinge = |i: usize, p: &Vec3| (d_safe(i) - clearance(p)).max(0.0);
                let (hp, hq) = (hinge(j - 1, &prev), hinge(j, &q));
                for _ in 0..5 {
                    let (np, nq) = (prev + dp, q + dq);
                    let steps = cfg.max_step.is_none() || {
                        let mut t = out.clone();
                        let a = steps_ok(&t, j - 1, &np);
                        t[j - 1] = np;
                        a && steps_ok(&t, j, &nq)
                    };
                    if steps && hinge(j - 1, &np) <= hp && hinge(j, &nq) <= hq && worst(&np, &nq).map_or(true, |w| w.0 > d) {
                        out[j - 1] = np;
                        out[j] = nq;
                        moved[j - 1] = true;
                        moved[j] = true;
                        break;
                    }
                    dp *= 0.5;
                    dq *= 0.5;
                }
                continue;
            }
            // Moving the end point by η moves a segment sample at parameter s by s·η.
            let mut eta = ((d_safe(j) - d) / at.max(0.25)).min(cfg.step_cap);
            let d_point = clearance(&q);
            for _ in 0..5 {
                let cand = q + u * eta;
                let ok = clearance(&cand) >= d_point && (!cfg.segments || worst(&prev, &cand).map_or(true, |w| w.0 >= d)) && steps_ok(&out, j, &cand);
                if ok {
                    out[j] = cand;
                    moved[j] = true;
                    if cfg.spread {
                        let delta = cand - q;
                        for (c, w) in [(j.wrapping_sub(2), 0.25), (j.wrapping_sub(1), 0.5), (j + 1, 0.5), (j + 2, 0.25)] {
                            if c < k {
                                let n = out[c] + delta * w;
                                if clearance(&n) >= clearance(&out[c]) && steps_ok(&out, c, &n) {
                                    out[c] = n;
                                }
                            }
                        }
                    }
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
            let hinge = |q: &Vec3| (d_safe(j) - clearance(q)).max(0.0);
            if hinge(&cand) <= hinge(&prev[j]) {
                out[j] = cand;
            }
        }
    }
    rep.moved_points = moved.iter().filter(|m| **m).count();
    rep.max_risk_after = (0..k).map(|j| risk_j(&out, j)).fold(0.0, f32::max);
    Ok((out, rep))
}

#[cfg(test)]
mod tests {
    use super::*;
    use fafp_types::rng::Rng;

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
    fn a_fast_prefix_is_pushed_farther_than_a_slow_one() {
        // The same post 0.3 m off a line flown at 1 m/s (0.2 m steps) and at 5 m/s (1.0 m steps):
        // with 0.1 s per m/s above 1.5 m/s (at most 0.3 m), the slow line is repaired to d_safe, the
        // fast one to d_safe + 0.3 m.
        let speed = SpeedClearance { per_speed_s: 0.1, above_mps: 1.5, max_m: 0.3, slow_m: 0.0, slow_below_mps: 1.0, dt: 0.2 };
        let cfg = RsepssConfig { speed: Some(speed), ..Default::default() };
        let obs = [Vec3::new(1.0, 0.3, 0.0)];
        let line = |step: f32| (1..=64).map(|i| Vec3::new(step * i as f32, 0.0, 0.0)).collect::<Vec<_>>();
        let nearest = |t: &[Vec3]| t[..8].iter().map(|q| (q - obs[0]).norm()).fold(f32::INFINITY, f32::min);
        let slow = rsepss(&line(0.2), &obs, Vec3::zeros(), &cfg).unwrap().0;
        let slow_paper = rsepss(&line(0.2), &obs, Vec3::zeros(), &RsepssConfig::default()).unwrap().0;
        assert_eq!(slow, slow_paper, "below the threshold speed nothing changes");
        let fast = rsepss(&line(1.0), &obs, Vec3::zeros(), &cfg).unwrap().0;
        let fast_paper = rsepss(&line(1.0), &obs, Vec3::zeros(), &RsepssConfig::default()).unwrap().0;
        assert!((nearest(&fast_paper) - 0.6).abs() < 0.05, "{}", nearest(&fast_paper));
        assert!(nearest(&fast) >= 0.9 - 0.02, "fast prefix repaired to {}", nearest(&fast));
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
    fn bounded_steps_keep_a_prefix_that_starts_beside_a_tree_from_jumping() {
        // A slow prefix (0.2 m steps) from a start 0.35 m from a tree, repaired again and again as the
        // embedded sampler does: with max_step no step grows beyond it (but for the unbounded
        // smoothing pass's few cm), and no point's hinge risk rises.
        let tree: Vec<Vec3> = (0..24).map(|i| {
            let a = i as f32 * std::f32::consts::TAU / 24.0;
            Vec3::new(0.6 + 0.2 * a.cos(), 0.35 + 0.2 * a.sin(), 0.0)
        }).collect();
        let prefix: Vec<Vec3> = (1..=64).map(|i| Vec3::new(0.2 * i as f32, 0.0, 0.0)).collect();
        let cfg = RsepssConfig { max_step: Some(0.5), ..RsepssConfig::segments_spread() };
        let cfg = RsepssConfig { pair: true, ..cfg };
        let hinge = |q: &Vec3| (cfg.d_safe - tree.iter().map(|o| (q - o).norm()).fold(f32::INFINITY, f32::min)).max(0.0);
        let mut x = prefix.clone();
        for _ in 0..12 {
            let (r, _) = rsepss(&x, &tree, Vec3::zeros(), &cfg).unwrap();
            for (a, b) in r.iter().zip(&x).take(cfg.k_corr) {
                assert!(hinge(a) <= hinge(b) + 1e-4, "hinge rose: {a} from {b}");
            }
            x = r;
        }
        let mut prev = Vec3::zeros();
        for q in x.iter().take(cfg.k_corr + 1) {
            assert!((q - prev).norm() <= 0.55, "step {} m to {q}", (q - prev).norm());
            prev = *q;
        }
        assert!(x[..cfg.k_corr].iter().zip(&prefix).any(|(a, b)| a != b), "the repair still moves points");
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
        for cfg in [RsepssConfig::default(), RsepssConfig::segment_aware(), RsepssConfig::spreading(), RsepssConfig::segments_spread(), RsepssConfig::ours()] {
            monotone_against_fitted_shapes(&cfg);
        }
    }

    fn monotone_against_fitted_shapes(cfg: &RsepssConfig) {
        use crate::safety::clearance::{build, Geometry};
        let cfg = *cfg;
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

    /// A straight prefix whose waypoints keep clear of a trunk but whose chord crosses it: the
    /// paper's point scoring leaves it; segment scoring moves the end point until the chord clears,
    /// and every point's own hinge risk still never rises.
    #[test]
    fn segment_scoring_clears_a_chord_through_a_trunk() {
        use crate::safety::clearance::Cylinders;
        use crate::safety::cylinder_fit::Cylinder;
        let model = Cylinders(vec![Cylinder { cx: 1.0, cy: 0.0, r: 0.3, z0: f32::NEG_INFINITY, z1: 10.0 }]);
        // Steps of 2 m: q_1 = (2, 0.95) etc.; the chord from the anchor passes the trunk at ~0.5 m from its axis.
        let t: Vec<Vec3> = (1..=16).map(|i| Vec3::new(2.0 * i as f32, 0.95, 0.0)).collect();
        let chord = |out: &[Vec3]| {
            let (a, b) = (Vec3::zeros(), out[0]);
            (0..=50).map(|i| model.nearest(&(a + (b - a) * (i as f32 / 50.0))).unwrap().0).fold(f32::INFINITY, f32::min)
        };
        let paper = RsepssConfig::default();
        let (r, _) = rsepss_with(&t, &model, Vec3::zeros(), &paper).unwrap();
        assert!(chord(&r) < 0.2, "the paper's point scoring leaves the chord at {}", chord(&r));
        let cfg = RsepssConfig::segment_aware();
        let (r, rep) = rsepss_with(&t, &model, Vec3::zeros(), &cfg).unwrap();
        // Moving the end point along the sample's outward direction converges in a few steps; after
        // the paper's 3 iterations the chord is within 0.1 m of d_safe (measured 0.555 m).
        assert!(rep.triggered && chord(&r) >= cfg.d_safe - 0.1, "chord clearance {} after segment scoring", chord(&r));
        let h = |q: &Vec3| (cfg.d_safe - model.nearest(q).unwrap().0).max(0.0);
        for j in 0..cfg.k_corr {
            assert!(h(&r[j]) <= h(&t[j]) + 1e-5);
        }
        assert_eq!(&r[cfg.k_corr..], &t[cfg.k_corr..]);
    }
}
