//! Every planner and predictor the binary can run, by name (one place to register a new one).
use anyhow::{anyhow, Result};
use fafp_core::flow::clearance::Geometry;
use fafp_core::flow::rsepss::RsepssConfig;
use fafp_core::flow::sampler::{CbfConfig, Safety, SamplerConfig, NOISE_SCALE};
use fafp_core::planners;
use fafp_core::predictor::ConstantVelocityPredictor;
use fafp_core::rollout::{Planner, Predictor};

/// Flow methods that differ from `flow-adapter` only in their safety mechanism (the paper's controlled
/// comparison: same network, predictor, noise, candidate budget and obstacle samples). They measure
/// clearance to the covering cylinders fitted to the obstacle samples (`Geometry::default()`);
/// `*-points` to the raw samples and `*-capsules` to capsule tiles (the obstacle-geometry
/// ablations, docs/BENCHMARKS.md).
/// `ours` and `flow-posthoc` run `RsepssConfig::fafp()` (segment scoring, neighbour spreading, paired
/// segment moves, prefix guard); `*-paper` runs the paper's point-only RSEPSS, `*-segments` /
/// `*-spread` one extension each, `*-segspread` both (an earlier `ours`), `*-unguarded` all but the guard,
/// `*-hold` a guard that holds instead of turning (the `ours` before the turning guard).
const SAFE_FLOW: [&str; 24] = [
    "ours", "flow-posthoc", "safeflow", "safeflowmatcher",
    "ours-points", "flow-posthoc-points", "safeflow-points", "safeflowmatcher-points",
    "ours-capsules", "flow-posthoc-capsules", "safeflow-capsules", "safeflowmatcher-capsules",
    "ours-paper", "flow-posthoc-paper", "ours-segments", "flow-posthoc-segments", "ours-spread", "flow-posthoc-spread",
    "ours-segspread", "flow-posthoc-segspread", "ours-unguarded", "flow-posthoc-unguarded",
    "ours-hold", "flow-posthoc-hold",
];

fn safety_of(name: &str) -> Option<(Safety, Geometry)> {
    let (name, rsepss) = if let Some(b) = name.strip_suffix("-paper") {
        (b, RsepssConfig::default())
    } else if let Some(b) = name.strip_suffix("-segments") {
        (b, RsepssConfig::segment_aware())
    } else if let Some(b) = name.strip_suffix("-spread") {
        (b, RsepssConfig::spreading())
    } else if let Some(b) = name.strip_suffix("-segspread") {
        (b, RsepssConfig::segments_spread())
    } else if let Some(b) = name.strip_suffix("-unguarded") {
        (b, RsepssConfig::unguarded())
    } else if let Some(b) = name.strip_suffix("-hold") {
        (b, RsepssConfig::holding())
    } else {
        (name, RsepssConfig::fafp())
    };
    let (base, geometry) = if let Some(b) = name.strip_suffix("-points") {
        (b, Geometry::Points)
    } else if let Some(b) = name.strip_suffix("-capsules") {
        (b, Geometry::Capsules)
    } else {
        (name, Geometry::default())
    };
    let safety = match base {
        "ours" => Some(Safety::Embedded(rsepss)),
        "flow-posthoc" => Some(Safety::PostHoc(rsepss)),
        "safeflow" => Some(Safety::SafeFlow(CbfConfig::default())),
        "safeflowmatcher" => Some(Safety::SafeFlowMatcher(CbfConfig::default())),
        _ => None,
    }?;
    Some((safety, geometry))
}

/// The geometry and clearance a method's safety mechanism enforces (for `bench --contacts`):
/// RSEPSS d_safe / CBF d_safe for the flow methods, the fitted cylinders + 0.9 m for Future-MPC;
/// methods without a safety mechanism are diagnosed against the default geometry and the RSEPSS d_safe.
pub fn safety_model(name: &str) -> (Geometry, f32) {
    match safety_of(name) {
        Some((Safety::Embedded(r) | Safety::PostHoc(r), g)) => (g, r.d_safe),
        Some((Safety::SafeFlow(c) | Safety::SafeFlowMatcher(c), g)) => (g, c.d_safe),
        _ if name == "future-mpc" => (Geometry::Cylinders, planners::future_mpc::FutureMpc::default().d_safe),
        _ => (Geometry::default(), RsepssConfig::default().d_safe),
    }
}

pub fn planner_names() -> Vec<&'static str> {
    let mut v = planners::NAMES.to_vec();
    v.extend(fafp_flow_net::PLANNER_NAMES);
    v.extend(SAFE_FLOW);
    v
}

/// A planner by name at the fixed sampler temperature [`NOISE_SCALE`].
pub fn make_planner(name: &str) -> Result<Box<dyn Planner>> {
    make_planner_with(name, NOISE_SCALE)
}

/// A planner by name, flow planners sampling at initial-noise temperature `noise_scale` (default
/// [`NOISE_SCALE`]; other values for `bench --noise-scale` and the DAgger driver; non-flow planners
/// ignore it).
pub fn make_planner_with(name: &str, noise_scale: f32) -> Result<Box<dyn Planner>> {
    if fafp_flow_net::PLANNER_NAMES.contains(&name) {
        // Learned flow planners: weights from $FAFP_WEIGHTS or weights/ (loaded once per process).
        let p = fafp_flow_net::FlowPlanner::load(name, &fafp_flow_net::weights_dir()).map_err(|e| anyhow!("method `{name}`: {e}"))?;
        return Ok(Box::new(p.with_noise_scale(noise_scale)));
    }
    if let Some((safety, geometry)) = safety_of(name) {
        let p = fafp_flow_net::FlowPlanner::load("flow-adapter", &fafp_flow_net::weights_dir())
            .map_err(|e| anyhow!("method `{name}`: {e}"))?
            .with_config(SamplerConfig { steps: 12, safety, geometry, noise_scale });
        return Ok(Box::new(p));
    }
    planners::make(name).ok_or_else(|| anyhow!("unknown method `{name}` (available: {})", planner_names().join(", ")))
}

/// The predictor every method shares by default (the paper: one target predictor for all methods):
/// the learned Mamba predictor.
pub const DEFAULT_PREDICTOR: &str = "learned";
pub const PREDICTOR_NAMES: [&str; 2] = ["learned", "constant-velocity"];

/// The benchmark's oracle "predictor": the rollout feeds the target's true future instead.
pub const ORACLE: &str = "oracle";

/// A predictor for the benchmark: any of [`PREDICTOR_NAMES`], or [`ORACLE`] (the rollout replaces
/// the predictor, so a placeholder is returned).
pub fn bench_predictor(name: &str) -> Result<Box<dyn Predictor>> {
    if name == ORACLE {
        return Ok(Box::new(ConstantVelocityPredictor::default()));
    }
    make_predictor_named(name).map_err(|e| anyhow!("{e} (the benchmark also takes `{ORACLE}`)"))
}

/// A predictor by name: `learned` (errors when its weights do not load) or `constant-velocity`.
pub fn make_predictor_named(name: &str) -> Result<Box<dyn Predictor>> {
    match name {
        "learned" => Ok(Box::new(fafp_predictor_net::predictor::default_shared().map_err(|e| anyhow!("predictor `learned`: {e}"))?)),
        "constant-velocity" => Ok(Box::new(ConstantVelocityPredictor::default())),
        _ => Err(anyhow!("unknown predictor `{name}` (available: {})", PREDICTOR_NAMES.join(", "))),
    }
}
