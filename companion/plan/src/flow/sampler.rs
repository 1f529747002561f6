//! The flow sampler: linear probability path x_λ = (1−λ)x0 + λx1 on a uniform 12-step schedule,
//! with the safety mechanism as the only thing that differs between methods.
//!
//! Step s (λ → λ'): x̂1 = f(x_λ, λ); then, by [`Safety`]:
//! - `None`: x̃1 = x̂1;
//! - `Embedded` (**ours**): x̃1 = RSEPSS(x̂1) at *every* step (then the prefix guard, with
//!   `guard_every_step`), and the next state is advanced from the repaired candidate:
//!   x_{λ'} = x_λ + (λ'−λ)/(1−λ)·(x̃1 − x_λ);
//! - `PostHoc`: plain sampling, RSEPSS once on the final trajectory;
//! - `SafeFlow` (flow-matching barrier functions): the flow velocity v = (x̂1 − x_λ)/(1−λ) is
//!   corrected per waypoint by the closed-form CBF-QP min ‖v'−v‖² s.t. ∇h·v' + α h ≥ 0 with
//!   h(x) = ‖x − o_nn‖ − d_safe (unit gradient), over the whole horizon, then x_{λ'} = x_λ + (λ'−λ) v';
//! - `SafeFlowMatcher` (prediction–correction): one-step prediction x = f(x0, 0), then
//!   `correction_steps` vanishing-time-scaled corrections x ← x + (1−λ_c)·(f(x, λ_c) − x) with
//!   λ_c = 1 − 0.25·(C+1−c)/(C+1) (0.81, 0.88, 0.94 for C = 3: where the state is nearly clean),
//!   each correction velocity u projected per waypoint onto the finite-time robust
//!   barrier ∇h·u ≥ −α·sign(h)|h|^ρ + β (ρ = 0.5, robustness margin β).
//!
//! Single-constraint QPs have the closed form v' = v + max(0, −(a·v + b))/‖a‖²·a with a = ∇h.
//!
//! Every safety mechanism measures clearance against the same [`Geometry`], built once per replan
//! from the shared obstacle samples (default: the cylinders fitted to them, see `clearance.rs`);
//! RSEPSS with `unseen_margin` adds the edge of the space the given views have seen
//! (`safety::seen_space`).
use crate::safety::clearance::{build, Clearance, Geometry};
use crate::safety::seen_space::SeenSpace;
use super::prefix_guard::guard_prefix;
use super::rsepss::{rsepss_with, RsepssConfig};
use super::selection::{Scorer, HIT_MARGIN};
use super::Denoiser;
use fafp_types::error::Result;
use fafp_types::rng::Rng;
use fafp_types::planner::{Planner, PlannerInput};
use fafp_types::Vec3;
use serde::{Deserialize, Serialize};

/// SafeFlowMatcher's correction window: corrections run at λ_c = 1 − w·(C+1−c)/(C+1), c = 1..C.
pub const SFM_WINDOW: f32 = 0.25;

/// Control-barrier parameters shared by the SafeFlow and SafeFlowMatcher baselines.
/// In a method file every unnamed field is the default.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CbfConfig {
    pub d_safe: f32,
    /// Class-K gain α.
    pub alpha: f32,
    /// SafeFlowMatcher: finite-time exponent ρ and robustness margin β.
    pub rho: f32,
    pub beta: f32,
    /// SafeFlowMatcher: number of correction steps after the one-step prediction.
    pub correction_steps: usize,
}

impl Default for CbfConfig {
    fn default() -> Self {
        CbfConfig { d_safe: 0.60, alpha: 4.0, rho: 0.5, beta: 0.05, correction_steps: 3 }
    }
}

impl CbfConfig {
    /// Refuse values out of range: `Err((field, reason))`.
    pub fn validate(&self) -> std::result::Result<(), (&'static str, String)> {
        for (f, v) in [("d_safe", self.d_safe), ("alpha", self.alpha), ("rho", self.rho)] {
            if !(v.is_finite() && v > 0.0) {
                return Err((f, format!("must be a finite number > 0, got {v}")));
            }
        }
        if !(self.beta.is_finite() && self.beta >= 0.0) {
            return Err(("beta", format!("must be a finite number >= 0, got {}", self.beta)));
        }
        Ok(())
    }
}

/// A flow sampler's safety layer; in a method file a `[safety]` table with `kind` and the layer's
/// settings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Safety {
    None,
    Embedded(RsepssConfig),
    PostHoc(RsepssConfig),
    #[serde(rename = "safeflow")]
    SafeFlow(CbfConfig),
    #[serde(rename = "safeflowmatcher")]
    SafeFlowMatcher(CbfConfig),
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SamplerConfig {
    pub steps: usize,
    pub safety: Safety,
    /// Obstacle geometry of the safety mechanism.
    pub geometry: Geometry,
    /// Temperature of the initial noise: x0 = mean + scale · std ⊙ ε in the normalised space.
    /// Default [`NOISE_SCALE`]; 1 is the textbook x0 ~ N(0, I) (`companion bench --noise-scale`).
    pub noise_scale: f32,
    /// Candidate budget: complete samples per replan, each from its own initial noise with the
    /// safety layer in the loop; the one [`super::selection`] scores lowest is returned. 1 (the
    /// default) is one sample from the fixed noise seed; candidate 0 is always that sample.
    pub candidates: usize,
}

/// The sampler's initial-noise temperature for every flow method (learned planners, `ours`, the
/// SafeFlow / SafeFlowMatcher adaptations). The paper fixes the noise seed but not the noise
/// distribution's scale; 0.25 was chosen among {1, 0.5, 0.25} on episode seed 7 (never the
/// benchmark's 123) as the value with the fewest `ours` contact episodes, ID + OOD
/// (docs/results/benchmarks_history.md, "Benchmark v1: sampler temperature, and the paper suite at S = 0.25").
pub const NOISE_SCALE: f32 = 0.25;
/// The textbook N(0, I) temperature, kept where reproducing earlier artefacts needs it (the DAgger
/// round behind the shipped weights drove the learner at this temperature).
pub const UNIT_NOISE_SCALE: f32 = 1.0;

impl Default for SamplerConfig {
    fn default() -> Self {
        SamplerConfig { steps: 12, safety: Safety::None, geometry: Geometry::default(), noise_scale: NOISE_SCALE, candidates: 1 }
    }
}

/// Deterministic initial noise x0 for one replan (noise seed × replan index), at temperature `scale`.
pub fn initial_noise(den: &dyn Denoiser, input: &PlannerInput, scale: f32) -> Vec<Vec3> {
    candidate_noise(den, input, scale, 0)
}

/// Initial noise of candidate `c` of a replan; candidate 0 is [`initial_noise`].
fn candidate_noise(den: &dyn Denoiser, input: &PlannerInput, scale: f32, c: usize) -> Vec<Vec3> {
    let mut rng = match c {
        0 => Rng::derive(input.noise_seed, &[0x464c_4f57, input.replan_index as u64]),
        _ => Rng::derive(input.noise_seed, &[0x464c_4f57, input.replan_index as u64, c as u64]),
    };
    let std: Vec<Vec3> = den.noise_std(input.horizon).iter().map(|s| s * scale).collect();
    den.noise_mean(input.horizon)
        .iter()
        .zip(&std)
        .map(|(m, s)| m + Vec3::new(s.x * rng.normal() as f32, s.y * rng.normal() as f32, s.z * rng.normal() as f32))
        .collect()
}

/// Closed-form single-constraint CBF projection of `v` at waypoint `x`: a·v' + b ≥ 0.
fn cbf_project(v: Vec3, a: Vec3, b: f32) -> Vec3 {
    let slack = a.dot(&v) + b;
    let n2 = a.norm_squared();
    if slack >= 0.0 || n2 < 1e-12 {
        v
    } else {
        v - a * (slack / n2)
    }
}

/// Distance barrier to the nearest obstacle: h = d − d_safe with unit gradient ∇h (the outward
/// direction). (The squared form ‖x − o‖² − d_safe² has a gradient that vanishes at o, and its
/// closed-form correction, ∝ 1/‖x − o‖, diverges for a waypoint on top of a point: seen as 50 m ADE
/// blow-ups.)
fn barrier(x: &Vec3, model: &dyn Clearance, d_safe: f32) -> Option<(f32, Vec3)> {
    model.nearest(x).map(|(d, g)| (d - d_safe, g))
}

/// SafeFlow: exponential barrier condition ∇h·v + α h ≥ 0 per waypoint (nearest obstacle).
fn safeflow_correct(x: &[Vec3], v: &[Vec3], model: &dyn Clearance, c: &CbfConfig) -> Vec<Vec3> {
    x.iter()
        .zip(v)
        .map(|(xj, vj)| match barrier(xj, model, c.d_safe) {
            Some((h, g)) => cbf_project(*vj, g, c.alpha * h),
            None => *vj,
        })
        .collect()
}

/// SafeFlowMatcher: finite-time robust barrier ∇h·u ≥ −α sign(h)|h|^ρ + β.
fn sfm_correct(x: &[Vec3], u: &[Vec3], model: &dyn Clearance, c: &CbfConfig) -> Vec<Vec3> {
    x.iter()
        .zip(u)
        .map(|(xj, uj)| match barrier(xj, model, c.d_safe) {
            Some((h, g)) => cbf_project(*uj, g, c.alpha * h.signum() * h.abs().powf(c.rho) - c.beta),
            None => *uj,
        })
        .collect()
}

impl SamplerConfig {
    /// The same configuration with the repair's steps bounded ([`RsepssConfig::max_step`]).
    pub fn with_max_step(mut self, max_step: f32) -> Self {
        if let Safety::Embedded(r) | Safety::PostHoc(r) = &mut self.safety {
            r.max_step = Some(max_step);
        }
        self
    }

    /// The repair's unseen-space margin (m), for the repairs that keep to seen space.
    pub fn unseen_margin(&self) -> Option<f32> {
        match self.safety {
            Safety::Embedded(r) | Safety::PostHoc(r) => r.unseen_margin,
            _ => None,
        }
    }

    /// The same configuration with the repair's clearances growing with speed ([`RsepssConfig::speed`]).
    pub fn with_speed_clearance(mut self, speed: Option<fafp_types::speed_clearance::SpeedClearance>) -> Self {
        if let Safety::Embedded(r) | Safety::PostHoc(r) = &mut self.safety {
            r.speed = speed;
        }
        self
    }

    /// The same configuration with `margin` (m) added to its safety distances.
    pub fn with_clearance_margin(mut self, margin: f32) -> Self {
        let m = margin.max(0.0);
        match &mut self.safety {
            Safety::None => {}
            Safety::Embedded(r) | Safety::PostHoc(r) => {
                r.d_safe += m;
                r.d_trigger += m;
                r.guard = r.guard.map(|d| d + m);
            }
            Safety::SafeFlow(c) | Safety::SafeFlowMatcher(c) => c.d_safe += m,
        }
        self
    }
}

/// Sample one trajectory (H ego waypoints), the best of `cfg.candidates`. The denoiser must already
/// be conditioned on `input`.
pub fn sample(den: &mut dyn Denoiser, input: &PlannerInput, cfg: &SamplerConfig) -> Result<Vec<Vec3>> {
    let obs = input.obstacles;
    if !obs.iter().all(|o| o.iter().all(|v| v.is_finite())) {
        return Err(fafp_types::error::CoreError::InvalidInput("sampler: non-finite obstacle point".into()));
    }
    let model = build(obs, -input.frame.origin.z, cfg.geometry);
    let anchor = input.uav.position;
    let seen = match cfg.safety {
        Safety::Embedded(r) | Safety::PostHoc(r) if !input.views.is_empty() => {
            r.unseen_margin.map(|m| SeenSpace::new(model.as_ref(), input.views, anchor, m, r.d_safe - m))
        }
        _ => None,
    };
    let obs: &dyn Clearance = match &seen {
        Some(s) => s,
        None => model.as_ref(),
    };
    let x0 = candidate_noise(den, input, cfg.noise_scale, 0);
    let first = sample_from(den, x0, obs, anchor, cfg)?;
    if cfg.candidates <= 1 {
        return Ok(first);
    }
    let (k, d_safe) = match cfg.safety {
        Safety::Embedded(r) | Safety::PostHoc(r) => (r.k_corr, r.d_safe),
        Safety::SafeFlow(c) | Safety::SafeFlowMatcher(c) => (input.k_exec, c.d_safe),
        Safety::None => (input.k_exec, RsepssConfig::default().d_safe),
    };
    let scorer = Scorer::new(input, obs, model.as_ref(), k, d_safe, fafp_types::protocol::DEFAULT_RADIUS_M + HIT_MARGIN);
    let mut best = (scorer.cost(&first), first);
    for c in 1..cfg.candidates {
        let x0 = candidate_noise(den, input, cfg.noise_scale, c);
        let x = sample_from(den, x0, obs, anchor, cfg)?;
        let j = scorer.cost(&x);
        if j < best.0 {
            best = (j, x);
        }
    }
    Ok(best.1)
}

/// One sample from initial noise `x`, with the safety layer measuring against `obs`.
fn sample_from(den: &mut dyn Denoiser, mut x: Vec<Vec3>, obs: &dyn Clearance, anchor: Vec3, cfg: &SamplerConfig) -> Result<Vec<Vec3>> {
    let steps = cfg.steps.max(1);
    if let Safety::SafeFlowMatcher(c) = cfg.safety {
        // Prediction from noise, then vanishing-time-scaled corrections under the robust barrier.
        x = den.predict_clean(&x, 0.0)?;
        let n = c.correction_steps;
        for k in 1..=n {
            // Corrections evaluate the field where the state is nearly clean (λ_c from 0.8 towards 1;
            // at small λ an x-pred network reads a clean state as mostly noise and amplifies it).
            let lam = 1.0 - SFM_WINDOW * (n + 1 - k) as f32 / (n + 1) as f32;
            let target = den.predict_clean(&x, lam)?;
            let u: Vec<Vec3> = target.iter().zip(&x).map(|(t, xi)| (t - xi) * (1.0 - lam)).collect();
            let u = sfm_correct(&x, &u, obs, &c);
            for (xi, ui) in x.iter_mut().zip(&u) {
                *xi += ui;
            }
        }
        return Ok(x);
    }
    for s in 0..steps {
        let lam = s as f32 / steps as f32;
        let lam_next = (s + 1) as f32 / steps as f32;
        let x1 = den.predict_clean(&x, lam)?;
        match cfg.safety {
            Safety::SafeFlow(c) => {
                let v: Vec<Vec3> = x1.iter().zip(&x).map(|(a, b)| (a - b) / (1.0 - lam)).collect();
                let v = safeflow_correct(&x, &v, obs, &c);
                for (xi, vi) in x.iter_mut().zip(&v) {
                    *xi += vi * (lam_next - lam);
                }
            }
            _ => {
                let x1 = match cfg.safety {
                    Safety::Embedded(r) => {
                        let repaired = rsepss_with(&x1, obs, anchor, &r)?.0;
                        match r.guard {
                            Some(d) if r.guard_every_step => guard_prefix(&repaired, obs, anchor, r.k_corr, d, r.guard_turn).0,
                            _ => repaired,
                        }
                    }
                    _ => x1,
                };
                let f = (lam_next - lam) / (1.0 - lam);
                for (xi, ti) in x.iter_mut().zip(&x1) {
                    *xi += (ti - *xi) * f;
                }
            }
        }
    }
    if let Safety::PostHoc(r) = cfg.safety {
        x = rsepss_with(&x, obs, anchor, &r)?.0;
    }
    if let Safety::Embedded(r) | Safety::PostHoc(r) = cfg.safety {
        if let Some(d) = r.guard {
            x = guard_prefix(&x, obs, anchor, r.k_corr, d, r.guard_turn).0;
        }
    }
    Ok(x)
}

/// A [`Planner`] from a denoiser and a sampler configuration.
pub struct FlowPlanner {
    pub name: String,
    pub denoiser: Box<dyn Denoiser>,
    pub config: SamplerConfig,
}

impl Planner for FlowPlanner {
    fn name(&self) -> &str {
        &self.name
    }

    fn plan(&mut self, input: &PlannerInput) -> Result<Vec<Vec3>> {
        self.denoiser.condition(input)?;
        sample(self.denoiser.as_mut(), input, &self.config)
    }

    fn set_clearance_margin(&mut self, margin: f32) {
        self.config = self.config.with_clearance_margin(margin);
    }

    fn set_max_step(&mut self, max_step: f32) {
        self.config = self.config.with_max_step(max_step);
    }

    fn set_speed_clearance(&mut self, speed: Option<fafp_types::speed_clearance::SpeedClearance>) {
        self.config = self.config.with_speed_clearance(speed);
    }

    fn unseen_margin(&self) -> Option<f32> {
        self.config.unseen_margin()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fafp_types::ego::EgoFrame;
    use fafp_types::vehicle::{Limits, UavState};
    use fafp_types::predictor::TargetFutures;
    use fafp_types::planner::SensorView;

    /// Dummy x-pred network: always predicts waypoint i (0-based) as `path(i)`, with noise `std`.
    struct Fixed {
        path: fn(usize) -> Vec3,
        std: Vec3,
    }
    impl Denoiser for Fixed {
        fn name(&self) -> &str {
            "fixed"
        }
        fn condition(&mut self, _: &PlannerInput) -> Result<()> {
            Ok(())
        }
        fn predict_clean(&mut self, x: &[Vec3], _lambda: f32) -> Result<Vec<Vec3>> {
            Ok((0..x.len()).map(self.path).collect())
        }
        fn noise_std(&self, horizon: usize) -> Vec<Vec3> {
            vec![self.std; horizon]
        }
    }

    /// A straight line along +x, 0.5 m per waypoint.
    fn line() -> Fixed {
        Fixed { path: |i| Vec3::new(0.5 * (i + 1) as f32, 0.0, 0.0), std: Vec3::new(1.0, 1.0, 0.3) }
    }

    /// Hovers for three waypoints, then leaps 2.4 m across x = 1.5.
    fn leap() -> Fixed {
        Fixed { path: |i| Vec3::new(if i < 3 { 0.2 * i as f32 } else { 2.8 + 0.5 * (i - 3) as f32 }, 0.0, 0.0), std: Vec3::new(0.1, 0.1, 0.05) }
    }

    fn with_input<R>(obs: &[Vec3], f: impl FnOnce(&PlannerInput) -> R) -> R {
        with_views(obs, &[], f)
    }

    fn with_views<R>(obs: &[Vec3], views: &[SensorView], f: impl FnOnce(&PlannerInput) -> R) -> R {
        let fut = TargetFutures::default();
        let hist = vec![Vec3::new(3.0, 0.0, 0.0); 16];
        let input = PlannerInput {
            frame: EgoFrame::new(Vec3::zeros(), 0.0),
            uav: UavState::default(),
            target_history: &hist,
            obstacles: obs,
            views,
            futures: &fut,
            dt: 0.2,
            horizon: 64,
            k_exec: 4,
            limits: Limits { max_speed: 4.0, max_accel: 5.0, z_min: -1.5, z_max: 3.5, altitude: 0.0 },
            replan_index: 0,
            noise_seed: 0,
        };
        f(&input)
    }

    /// Dummy network that returns the state it is given: a sample is its initial noise.
    struct Echo;
    impl Denoiser for Echo {
        fn name(&self) -> &str {
            "echo"
        }
        fn condition(&mut self, _: &PlannerInput) -> Result<()> {
            Ok(())
        }
        fn predict_clean(&mut self, x: &[Vec3], _lambda: f32) -> Result<Vec<Vec3>> {
            Ok(x.to_vec())
        }
        fn noise_std(&self, horizon: usize) -> Vec<Vec3> {
            vec![Vec3::new(2.0, 2.0, 0.1); horizon]
        }
    }

    #[test]
    fn a_candidate_budget_keeps_the_best_scoring_sample_and_one_is_the_fixed_seed() {
        with_input(&[], |inp| {
            let cfg = SamplerConfig { noise_scale: 1.0, ..SamplerConfig::default() };
            let single = sample(&mut Echo, inp, &cfg).unwrap();
            assert_eq!(single, initial_noise(&Echo, inp, 1.0), "one candidate is the fixed-seed sample");
            let model = build(&[], 0.0, cfg.geometry);
            let scorer = Scorer::new(inp, model.as_ref(), model.as_ref(), 8, 0.6, 0.3);
            let all: Vec<Vec<Vec3>> = (0..4).map(|c| candidate_noise(&Echo, inp, 1.0, c)).collect();
            let costs: Vec<f32> = all.iter().map(|t| scorer.cost(t)).collect();
            let best = (0..4).min_by(|a, b| costs[*a].total_cmp(&costs[*b])).unwrap();
            assert_ne!(best, 0, "this seed's first draw is not the best one, so the test can fail: {costs:?}");
            let chosen = sample(&mut Echo, inp, &SamplerConfig { candidates: 4, ..cfg }).unwrap();
            assert_eq!(chosen, all[best]);
        });
    }

    fn min_prefix_clearance(t: &[Vec3], obs: &[Vec3], k: usize) -> f32 {
        t.iter().take(k).map(|q| obs.iter().map(|o| (q - o).norm()).fold(f32::INFINITY, f32::min)).fold(f32::INFINITY, f32::min)
    }

    #[test]
    fn plain_sampler_reaches_the_clean_prediction() {
        let obs = [Vec3::new(1.5, 0.2, 0.0)];
        let t = with_input(&obs, |inp| sample(&mut line(), inp, &SamplerConfig::default()).unwrap());
        // The last step lands exactly on x̂1 (f = 1 at λ = 11/12 → 1).
        assert!((t[10] - Vec3::new(5.5, 0.0, 0.0)).norm() < 1e-4);
    }

    #[test]
    fn embedded_rsepss_clears_the_prefix_that_plain_sampling_hits() {
        let obs = [Vec3::new(1.5, 0.2, 0.0)];
        let plain = with_input(&obs, |inp| sample(&mut line(), inp, &SamplerConfig::default()).unwrap());
        let ours = with_input(&obs, |inp| sample(&mut line(), inp, &SamplerConfig { steps: 12, safety: Safety::Embedded(RsepssConfig::default()), geometry: Geometry::Points, noise_scale: 1.0, candidates: 1 }).unwrap());
        assert!(min_prefix_clearance(&plain, &obs, 8) < 0.3);
        assert!(min_prefix_clearance(&ours, &obs, 8) >= 0.55, "{}", min_prefix_clearance(&ours, &obs, 8));
    }

    /// A 0.3 m thick wall across the path at x = 1.5 (samples every 0.1 m, three heights).
    fn wall() -> Vec<Vec3> {
        let mut w = vec![];
        for i in 0..=60 {
            for x in [1.35f32, 1.65] {
                for z in [-0.5f32, 0.0, 0.5] {
                    w.push(Vec3::new(x, -3.0 + 0.1 * i as f32, z));
                }
            }
        }
        w
    }

    fn prefix_crosses_wall(t: &[Vec3], k: usize) -> bool {
        t.iter().take(k).any(|q| q.x > 1.35 - 0.2)
    }

    #[test]
    fn the_prefix_guard_stops_a_leap_through_a_wall_that_repair_alone_leaves() {
        let obs = wall();
        let run = |r: RsepssConfig| with_input(&obs, |inp| sample(&mut leap(), inp, &SamplerConfig { safety: Safety::Embedded(r), ..SamplerConfig::default() }).unwrap());
        let unguarded = run(RsepssConfig::unguarded());
        assert!(prefix_crosses_wall(&unguarded, 8), "repair alone keeps the leap: {:?}", &unguarded[..8]);
        let ours = run(RsepssConfig::ours());
        assert!(!prefix_crosses_wall(&ours, 8), "guarded prefix {:?}", &ours[..8]);
        // The guarded prefix stops short of the wall and holds; the suffix is the network's.
        assert!(ours[..8].iter().all(|q| q.x < 1.35 - 0.25));
        assert_eq!(&ours[8..], &unguarded[8..]);
    }

    #[test]
    fn ours_keeps_the_prefix_inside_the_views_it_is_given() {
        // The network sidesteps to the left, out of a 90° view facing +x; no obstacle anywhere.
        let mut left = Fixed { path: |i| Vec3::new(0.0, 0.5 * (i + 1) as f32, 0.0), std: Vec3::new(0.1, 0.1, 0.05) };
        let view = [SensorView { origin: Vec3::zeros(), heading: 0.0, half_fov: 45f32.to_radians(), range: 8.0, min_range: 0.0 }];
        let cfg = SamplerConfig { safety: Safety::Embedded(RsepssConfig::ours()), ..SamplerConfig::default() };
        let none = NoObstacles;
        let space = SeenSpace::new(&none, &view, Vec3::zeros(), 0.0, 0.0);
        let depth = |q: &Vec3| space.depth(q).0;
        let seen = with_views(&[], &view, |inp| sample(&mut left, inp, &cfg).unwrap());
        // The guard holds chords 0.3 m of reported clearance from the edge: 0.05 m outside at most.
        assert!(seen[..8].iter().all(|q| depth(q) >= -0.06), "{:?}", seen[..8].iter().map(depth).collect::<Vec<_>>());
        // Without views (or with unseen space free) the sidestep goes out of the view at once.
        let blind = with_input(&[], |inp| sample(&mut left, inp, &cfg).unwrap());
        assert!(depth(&blind[3]) < -1.0);
        let free = with_views(&[], &view, |inp| sample(&mut left, inp, &SamplerConfig { safety: Safety::Embedded(RsepssConfig::unseen_free()), ..cfg }).unwrap());
        assert_eq!(free, blind);
        // The suffix is the network's either way.
        assert_eq!(&seen[8..], &blind[8..]);
    }

    /// No obstacles.
    struct NoObstacles;
    impl Clearance for NoObstacles {
        fn nearest(&self, _: &Vec3) -> Option<(f32, Vec3)> {
            None
        }
    }

    #[test]
    fn cbf_projection_satisfies_its_constraint() {
        let mut rng = Rng::new(3);
        for _ in 0..1000 {
            let v = Vec3::new(rng.normal() as f32, rng.normal() as f32, rng.normal() as f32);
            let a = Vec3::new(rng.normal() as f32, rng.normal() as f32, rng.normal() as f32);
            let b = rng.normal() as f32;
            let w = cbf_project(v, a, b);
            assert!(a.dot(&w) + b >= -1e-4);
            if a.dot(&v) + b >= 0.0 {
                assert_eq!(w, v, "an inactive constraint must not change v");
            }
        }
    }

    #[test]
    fn baselines_run_and_stay_finite() {
        let obs = [Vec3::new(1.5, 0.2, 0.0), Vec3::new(3.0, -0.3, 0.0)];
        for safety in [Safety::SafeFlow(CbfConfig::default()), Safety::SafeFlowMatcher(CbfConfig::default()), Safety::PostHoc(RsepssConfig::default())] {
            let t = with_input(&obs, |inp| sample(&mut line(), inp, &SamplerConfig { steps: 12, safety, geometry: Geometry::Points, noise_scale: 1.0, candidates: 1 }).unwrap());
            assert_eq!(t.len(), 64);
            assert!(t.iter().all(|p| p.iter().all(|x| x.is_finite())));
        }
    }
}
