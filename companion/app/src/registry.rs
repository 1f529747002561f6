//! Every planner and predictor the binary can run: methods by preset name or method file
//! (`fafp_plan::method`), predictors by name (one place to register a new one).
use anyhow::{anyhow, Context, Result};
use fafp_plan::method::{Method, FLOW};
use fafp_plan::planners;
use fafp_plan::predictor::ConstantVelocityPredictor;
use fafp_types::planner::Planner;
use fafp_types::predictor::Predictor;

/// A method by preset name ([`Method::preset`]: `ours`, `future-mpc`, the ablations …) or by method
/// file (a path ending in `.toml`, [`Method::from_toml`]).
pub fn method(name: &str) -> Result<Method> {
    if name.ends_with(".toml") {
        let text = std::fs::read_to_string(name).with_context(|| format!("reading method file {name}"))?;
        return Method::from_toml(&text).map_err(|e| anyhow!("method file {name}: {e}"));
    }
    Method::preset(name).ok_or_else(|| anyhow!("unknown method `{name}` (presets: {}; or a method file, *.toml)", Method::preset_names().join(", ")))
}

/// The whole method `companion run` flies with `cfg`: its `planner` (preset or file) with the plan
/// shaping of the method file's `[shaping]`, taken into `cfg.planning` (refused when the config sets
/// shaping keys too), or else of `cfg.planning`.
pub fn flown_method(cfg: &mut fafp_runtime::config::CompanionConfig) -> Result<Method> {
    let mut m = method(&cfg.planner)?;
    if let Some(s) = m.shaping {
        cfg.planning.take_method_shaping(s).with_context(|| format!("planner {}", cfg.planner))?;
    }
    m.shaping = Some(cfg.planning.flight_shaping());
    Ok(m)
}

/// A planner by preset name or method file, as the method says.
pub fn make_planner(name: &str) -> Result<Box<dyn Planner>> {
    make_planner_with(name, None)
}

/// [`make_planner`], a flow method sampling at initial-noise temperature `noise_scale` instead of
/// its own (`bench --noise-scale`, the DAgger driver; other planners ignore it).
pub fn make_planner_with(name: &str, noise_scale: Option<f32>) -> Result<Box<dyn Planner>> {
    build(&method_with(name, noise_scale)?).with_context(|| format!("method `{name}`"))
}

/// [`method`], a flow method sampling at `noise_scale` when given.
pub fn method_with(name: &str, noise_scale: Option<f32>) -> Result<Method> {
    let m = method(name)?;
    Ok(match noise_scale {
        Some(s) => m.with_noise_scale(s),
        None => m,
    })
}

/// The planner a method describes (flow networks' weights from $FAFP_WEIGHTS or weights/, loaded
/// once per process).
pub fn build(m: &Method) -> Result<Box<dyn Planner>> {
    m.validate().map_err(|e| anyhow!(e))?;
    if m.planner == FLOW {
        let (Some(network), Some(sampler)) = (m.network, m.sampler()) else { return Err(anyhow!("flow method without a network")) };
        let p = fafp_flow_net::FlowPlanner::load(network.weights_name(), &fafp_flow_net::weights_dir()).map_err(|e| anyhow!("{e}"))?;
        return Ok(Box::new(p.with_config(sampler)));
    }
    planners::make(&m.planner).ok_or_else(|| anyhow!("planner `{}` is not built in", m.planner))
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
