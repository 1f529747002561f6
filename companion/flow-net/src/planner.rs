//! Inference: the trained network as a [`Denoiser`] (condition tokens' K/V computed once per
//! replan) and as `flow-*` [`Planner`]s (fixed noise seed from the input, 12 steps, no safety).
//! Futures come from `PlannerInput::futures`, i.e. from whichever predictor the caller runs.
use crate::batch::{cond_batch, denormalise, normalise};
use crate::checkpoint::Model;
use crate::fast::{FastCond, FastNet, FastScratch};
use crate::config::Variant;
use crate::error::{FlowNetError, Result};
use crate::features::{build, RawCondition};
use crate::model::Cond;
use candle_core::{Device, Tensor};
use fafp_plan::flow::sampler::{sample, SamplerConfig};
use fafp_plan::flow::Denoiser;
use fafp_types::planner::{Planner, PlannerInput};
use fafp_types::Vec3;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock};

/// Sampling steps per replan (the paper's fixed-evaluation runner).
pub const STEPS: usize = 12;

/// The weights folder: `$FAFP_WEIGHTS`, else `./weights`, else the repository's `weights/`.
pub fn weights_dir() -> PathBuf {
    if let Some(p) = std::env::var_os("FAFP_WEIGHTS") {
        return PathBuf::from(p);
    }
    let local = PathBuf::from("weights");
    if local.is_dir() {
        return local;
    }
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../weights")
}

/// File of a planner's weights: `flow-base` → `<dir>/flow-base.safetensors`.
pub fn weights_file(dir: &Path, planner: &str) -> PathBuf {
    dir.join(format!("{planner}.safetensors"))
}

/// A loaded network: the candle model (training definition) and its fast inference copy.
#[derive(Clone)]
pub struct Loaded {
    pub model: Arc<Model>,
    pub fast: Arc<FastNet>,
}

impl Loaded {
    pub fn new(model: Arc<Model>) -> Result<Self> {
        let fast = Arc::new(FastNet::new(&model.net)?);
        Ok(Loaded { model, fast })
    }
}

static CACHE: OnceLock<Mutex<HashMap<PathBuf, Loaded>>> = OnceLock::new();

/// Load (once per process and path) a model and its fast inference copy.
pub fn load_cached(path: &Path, variant: Variant) -> Result<Loaded> {
    let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
    if let Some(m) = cache.lock().ok().and_then(|c| c.get(path).cloned()) {
        if m.model.net.variant == variant {
            return Ok(m);
        }
    }
    let m = Loaded::new(Arc::new(Model::load(path, Some(variant))?))?;
    if let Ok(mut c) = cache.lock() {
        c.insert(path.to_path_buf(), m.clone());
    }
    Ok(m)
}

/// Which forward pass serves `predict_clean`: the hand-fused one (default) or candle's (the
/// training definition, kept for parity checks; `tests/fast_parity.rs` pins the two within 1e-4).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Backend {
    Fast,
    Candle,
}

pub struct FlowDenoiser {
    name: String,
    model: Arc<Model>,
    fast: Arc<FastNet>,
    backend: Backend,
    scratch: FastScratch,
    fast_cond: Option<FastCond>,
    cond: Option<Cond>,
    /// This replan's normalisation centre (H × 3, m; the follow prior).
    centre: Vec<f32>,
}

fn a3(v: &Vec3) -> [f32; 3] {
    [v.x, v.y, v.z]
}

impl FlowDenoiser {
    pub fn new(name: &str, loaded: Loaded) -> Self {
        FlowDenoiser {
            name: name.into(),
            scratch: loaded.fast.scratch(),
            model: loaded.model,
            fast: loaded.fast,
            backend: Backend::Fast,
            fast_cond: None,
            cond: None,
            centre: vec![],
        }
    }

    pub fn with_backend(mut self, backend: Backend) -> Self {
        self.backend = backend;
        self
    }

    /// Load `flow-base` | `flow-adapter` | `flow-vpred` weights from `dir` (see [`weights_dir`]),
    /// e.g. to box it into `fafp_plan::flow::sampler::FlowPlanner` with a safety mechanism.
    pub fn load(name: &str, dir: &Path) -> Result<Self> {
        let variant = variant_of(name)
            .ok_or_else(|| FlowNetError::Config(format!("unknown flow planner `{name}`")))?;
        Ok(FlowDenoiser::new(
            name,
            load_cached(&weights_file(dir, name), variant)?,
        ))
    }

    pub fn model(&self) -> &Model {
        &self.model
    }

    fn condition_impl(&mut self, input: &PlannerInput) -> Result<()> {
        let cfg = &self.model.net.cfg;
        if input.horizon != cfg.horizon {
            return Err(FlowNetError::Input(format!(
                "horizon {} but the network was trained for {}",
                input.horizon, cfg.horizon
            )));
        }
        let hist: Vec<[f32; 3]> = input.target_history.iter().map(a3).collect();
        let obs: Vec<[f32; 3]> = input.obstacles.iter().map(a3).collect();
        let futures: Vec<Vec<[f32; 3]>> = input
            .futures
            .hypotheses
            .iter()
            .map(|h| h.iter().map(a3).collect())
            .collect();
        let u = &input.uav;
        let raw = RawCondition {
            uav: [a3(&u.position), a3(&u.velocity), a3(&u.acceleration)],
            band: [
                input.limits.z_min,
                input.limits.z_max,
                input.limits.altitude,
            ],
            max_speed: input.limits.max_speed,
            max_accel: input.limits.max_accel,
            dt: input.dt,
            history: &hist,
            obstacles: &obs,
            futures: &futures,
            logits: &input.futures.logits,
        };
        let f = build(cfg, &raw)?;
        match self.backend {
            Backend::Fast => self.fast_cond = Some(self.fast.condition(&f)?),
            Backend::Candle => {
                let cb = cond_batch(cfg, &[&f])?;
                self.cond = Some(self.model.net.condition(&cb, None, true)?);
            }
        }
        self.centre = f.reference;
        Ok(())
    }

    fn predict_impl(&mut self, x: &[Vec3], lambda: f32) -> Result<Vec<Vec3>> {
        let cfg = &self.model.net.cfg;
        if x.len() != cfg.horizon
            || !x.iter().all(|p| p.iter().all(|v| v.is_finite()))
            || !lambda.is_finite()
        {
            return Err(FlowNetError::Input(format!(
                "flow state must be {} finite waypoints and λ finite",
                cfg.horizon
            )));
        }
        let flat: Vec<f32> = x.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
        let xn = normalise(&self.model.norm, &self.centre, &flat);
        let not_conditioned = || FlowNetError::Input("predict_clean before condition".into());
        let out = match self.backend {
            Backend::Fast => {
                let cond = self.fast_cond.as_ref().ok_or_else(not_conditioned)?;
                let mut out = vec![0f32; xn.len()];
                self.fast
                    .predict_x1_with(cond, &xn, lambda, &mut out, &mut self.scratch)?;
                out
            }
            Backend::Candle => {
                let cond = self.cond.as_ref().ok_or_else(not_conditioned)?;
                let xt = Tensor::from_vec(
                    xn,
                    (1, cfg.traj_tokens, 3 * cfg.waypoints_per_token()),
                    &Device::Cpu,
                )?;
                let lam = Tensor::new(&[lambda], &Device::Cpu)?;
                self.model
                    .net
                    .predict_x1(&xt, &lam, cond, true)?
                    .flatten_all()?
                    .to_vec1::<f32>()?
            }
        };
        let m = denormalise(&self.model.norm, &self.centre, &out);
        if !m.iter().all(|v| v.is_finite()) {
            return Err(FlowNetError::Input(
                "network produced a non-finite trajectory".into(),
            ));
        }
        Ok(m.chunks(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect())
    }
}

impl Denoiser for FlowDenoiser {
    fn name(&self) -> &str {
        &self.name
    }
    fn condition(&mut self, input: &PlannerInput) -> fafp_types::Result<()> {
        Ok(self.condition_impl(input)?)
    }
    fn predict_clean(&mut self, x: &[Vec3], lambda: f32) -> fafp_types::Result<Vec<Vec3>> {
        Ok(self.predict_impl(x, lambda)?)
    }
    fn noise_std(&self, horizon: usize) -> Vec<Vec3> {
        let s = &self.model.norm.std;
        (0..horizon)
            .map(|k| {
                s.get(k)
                    .or(s.last())
                    .map(|p| Vec3::new(p[0], p[1], p[2]))
                    .unwrap_or_else(|| Vec3::repeat(1.0))
            })
            .collect()
    }
    /// Follow prior of the current condition + mean residual.
    fn noise_mean(&self, horizon: usize) -> Vec<Vec3> {
        let m = &self.model.norm.mean;
        (0..horizon)
            .map(|k| {
                let c = self
                    .centre
                    .get(3 * k..3 * k + 3)
                    .map(|c| Vec3::new(c[0], c[1], c[2]))
                    .unwrap_or_else(Vec3::zeros);
                c + m
                    .get(k)
                    .or(m.last())
                    .map(|p| Vec3::new(p[0], p[1], p[2]))
                    .unwrap_or_else(Vec3::zeros)
            })
            .collect()
    }
}

/// `flow-base` | `flow-adapter` | `flow-vpred`: network + `fafp_plan::flow::sampler` (12 steps,
/// fixed noise seed from the input, no safety mechanism by default).
pub struct FlowPlanner {
    den: FlowDenoiser,
    config: SamplerConfig,
}

pub const PLANNER_NAMES: [&str; 3] = ["flow-base", "flow-adapter", "flow-vpred"];

pub fn variant_of(name: &str) -> Option<Variant> {
    match name {
        "flow-base" => Some(Variant::Base),
        "flow-adapter" => Some(Variant::Adapter),
        "flow-vpred" => Some(Variant::Vpred),
        _ => None,
    }
}

impl FlowPlanner {
    /// Load `name`'s weights from `dir` (see [`weights_dir`]); 12 steps, no safety.
    pub fn load(name: &str, dir: &Path) -> Result<Self> {
        Ok(FlowPlanner {
            den: FlowDenoiser::load(name, dir)?,
            config: SamplerConfig {
                steps: STEPS,
                ..SamplerConfig::default()
            },
        })
    }

    pub fn from_model(name: &str, model: Arc<Model>) -> Result<Self> {
        Ok(FlowPlanner {
            den: FlowDenoiser::new(name, Loaded::new(model)?),
            config: SamplerConfig {
                steps: STEPS,
                ..SamplerConfig::default()
            },
        })
    }

    /// The same sampler with the initial noise at temperature `scale` (see `SamplerConfig::noise_scale`).
    pub fn with_noise_scale(mut self, scale: f32) -> Self {
        self.config.noise_scale = scale;
        self
    }

    /// Same network with another sampler configuration (e.g. embedded RSEPSS).
    pub fn with_config(mut self, config: SamplerConfig) -> Self {
        self.config = config;
        self
    }

    pub fn denoiser(&mut self) -> &mut FlowDenoiser {
        &mut self.den
    }
}

impl Planner for FlowPlanner {
    fn name(&self) -> &str {
        &self.den.name
    }
    fn plan(&mut self, input: &PlannerInput) -> fafp_types::Result<Vec<Vec3>> {
        self.den.condition(input)?;
        sample(&mut self.den, input, &self.config)
    }
    fn set_clearance_margin(&mut self, margin: f32) {
        self.config = self.config.with_clearance_margin(margin);
    }
    fn set_max_step(&mut self, max_step: f32) {
        self.config = self.config.with_max_step(max_step);
    }

    fn unseen_margin(&self) -> Option<f32> {
        self.config.unseen_margin()
    }
}
