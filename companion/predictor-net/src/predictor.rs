//! The learned predictor behind `fafp_types::predictor::Predictor`.
use crate::batch::{build, Item};
use crate::checkpoint::{load_checked, Meta};
use crate::error::{NetError, Result};
use crate::fast::FastNet;
use crate::features::{extract, Canon, RawFeatures};
use crate::model::PredictorNet;
use candle_core::Device;
use fafp_types::error::CoreError;
use fafp_types::predictor::{Predictor, PredictorInput, TargetFutures};
use fafp_types::Vec3;
use std::path::{Path, PathBuf};

pub const NAME: &str = "learned";

/// Mamba predictor loaded from a checkpoint. Inference is `&self` (plain weights, immutable), so it
/// is `Send + Sync`; it runs [`FastNet`], the candle network's batch-1 twin.
pub struct LearnedPredictor {
    net: PredictorNet,
    fast: FastNet,
    meta: Meta,
    dev: Device,
}

/// `$FAFP_WEIGHTS` if set, else `weights/` at the repository root.
pub fn weights_dir() -> PathBuf {
    match std::env::var_os("FAFP_WEIGHTS") {
        Some(d) if !d.is_empty() => PathBuf::from(d),
        _ => Path::new(env!("CARGO_MANIFEST_DIR")).join("../../weights"),
    }
}

/// The default checkpoint stem: `<weights dir>/predictor`.
pub fn default_stem() -> PathBuf {
    weights_dir().join("predictor")
}

impl LearnedPredictor {
    pub fn load(stem: &Path) -> Result<Self> {
        let dev = Device::Cpu;
        let (tensors, meta) = load_checked(stem, &dev)?;
        let fast = FastNet::new(&meta.config, &meta.stats, &tensors)?;
        let net = PredictorNet::new(&meta.config, &meta.stats, candle_nn::VarBuilder::from_tensors(tensors, candle_core::DType::F32, &dev))?;
        Ok(LearnedPredictor { net, fast, meta, dev })
    }

    /// The candle network's output for one observation (canonical futures [K][H][3], logits): the
    /// reference the fast path is tested against.
    pub fn forward_candle(&self, canon: &Canon, feats: &RawFeatures) -> Result<(Vec<Vec<[f32; 3]>>, Vec<f32>)> {
        let batch = build(&[Item { canon, feats }], &self.meta.config, &self.meta.stats, &self.dev)?;
        let (fut, logits) = self.net.forward(&batch)?;
        let fut = fut.squeeze(0)?.to_vec3::<f32>()?;
        let fut = fut.iter().map(|h| h.iter().map(|p| [p[0], p[1], p[2]]).collect()).collect();
        Ok((fut, logits.squeeze(0)?.to_vec1::<f32>()?))
    }

    /// The fast path's output for one observation (same layout as [`Self::forward_candle`]).
    pub fn forward_fast(&self, canon: &Canon, feats: &RawFeatures) -> (Vec<Vec<[f32; 3]>>, Vec<f32>) {
        self.fast.forward(canon, feats, &self.meta.stats)
    }

    pub fn meta(&self) -> &Meta {
        &self.meta
    }

    /// Predict; errors in this crate's type.
    pub fn predict_net(&self, input: &PredictorInput) -> Result<TargetFutures> {
        let cfg = &self.meta.config;
        if (input.dt - cfg.dt).abs() > 1e-4 {
            return Err(NetError::Input(format!("dt {} but the model was trained at {}", input.dt, cfg.dt)));
        }
        if input.horizon > cfg.horizon || input.horizon == 0 || input.k == 0 {
            return Err(NetError::Input(format!("horizon {} / k {} not in 1..={} / 1..", input.horizon, input.k, cfg.horizon)));
        }
        let (canon, feats) = extract(input.target_history, input.obstacles, &input.uav.velocity, &input.uav.acceleration, cfg.history, cfg.dt, cfg.max_points)?;
        let (fut, logits) = self.forward_fast(&canon, &feats); // [K][H][3], [K]
        if !logits.iter().chain(fut.iter().flatten().flatten()).all(|x| x.is_finite()) {
            return Err(NetError::Input("non-finite prediction".into()));
        }
        // Most confident first; K hypotheses of which the top `input.k` are returned.
        let mut order: Vec<usize> = (0..logits.len()).collect();
        order.sort_by(|a, b| logits[*b].total_cmp(&logits[*a]));
        let n = input.k.min(order.len());
        let mut out = TargetFutures { hypotheses: Vec::with_capacity(input.k), logits: Vec::with_capacity(input.k) };
        for i in 0..input.k {
            // More hypotheses requested than the model has: repeat the ranking cyclically.
            let j = order[i % n.max(1)];
            let hyp: Vec<Vec3> = fut[j].iter().take(input.horizon).map(|p| canon.point_out(&Vec3::new(p[0], p[1], p[2]))).collect();
            out.hypotheses.push(hyp);
            out.logits.push(if i < n { logits[j] } else { logits[j] - 10.0 * (i / n) as f32 });
        }
        Ok(out)
    }
}

impl Predictor for LearnedPredictor {
    fn name(&self) -> &str {
        NAME
    }

    fn predict(&self, input: &PredictorInput) -> fafp_types::error::Result<TargetFutures> {
        self.predict_net(input).map_err(|e| CoreError::InvalidInput(format!("learned predictor: {e}")))
    }
}

/// Load the shipped predictor from `weights/` (or `$FAFP_WEIGHTS`).
pub fn load_default() -> Result<LearnedPredictor> {
    LearnedPredictor::load(&default_stem())
}

/// A cheap handle on one process-wide loaded predictor (weights are read once).
#[derive(Clone)]
pub struct SharedPredictor(pub std::sync::Arc<LearnedPredictor>);

impl Predictor for SharedPredictor {
    fn name(&self) -> &str {
        NAME
    }

    fn predict(&self, input: &PredictorInput) -> fafp_types::error::Result<TargetFutures> {
        self.0.predict(input)
    }
}

/// The default predictor, loaded once per process; the error (as text) is cached too.
pub fn default_shared() -> std::result::Result<SharedPredictor, String> {
    static CELL: std::sync::OnceLock<std::result::Result<std::sync::Arc<LearnedPredictor>, String>> = std::sync::OnceLock::new();
    CELL.get_or_init(|| load_default().map(std::sync::Arc::new).map_err(|e| e.to_string())).clone().map(SharedPredictor)
}
