//! The target-motion predictor network: history-token embedding fused with a PointNet scene
//! encoding and the UAV state, a Mamba backbone over the L history tokens, and a head that emits K
//! residual trajectories on constant-velocity extrapolation plus K confidence logits.
use crate::config::Config;
use crate::features::{CTX_FEATS, POINT_FEATS, TOKEN_FEATS};
use crate::mamba::{MambaBlock, RmsNorm};
use crate::stats::Stats;
use candle_core::{Module, Result, Tensor, D};
use candle_nn::{linear, Linear, VarBuilder};

/// Model inputs for a batch (all normalised except `base`, which is in metres).
pub struct BatchInput {
    /// [B, L, TOKEN_FEATS] (the relative timestamp is the last feature).
    pub tokens: Tensor,
    /// [B, CTX_FEATS].
    pub ctx: Tensor,
    /// [B, P, POINT_FEATS].
    pub points: Tensor,
    /// [B, P, 1]: 1 for a real point, 0 for padding.
    pub mask: Tensor,
    /// [B, H, 3]: constant-velocity extrapolation in the canonical frame.
    pub base: Tensor,
}

struct Layer {
    norm: RmsNorm,
    mixer: MambaBlock,
}

pub struct PredictorNet {
    cfg: Config,
    tok_embed: Linear,
    pt1: Linear,
    pt2: Linear,
    ctx1: Linear,
    ctx2: Linear,
    layers: Vec<Layer>,
    norm_f: RmsNorm,
    head1: Linear,
    head_traj: Linear,
    head_logit: Linear,
    /// [1, 1, H, 1] residual scale (m), from the statistics.
    res_scale: Tensor,
}

impl PredictorNet {
    pub fn new(cfg: &Config, stats: &Stats, vb: VarBuilder) -> Result<Self> {
        let d = cfg.d_model;
        let layers = (0..cfg.n_layers)
            .map(|i| {
                let v = vb.pp(format!("layers.{i}"));
                Ok(Layer { norm: RmsNorm::new(d, v.pp("norm"))?, mixer: MambaBlock::new(cfg, v.pp("mixer"))? })
            })
            .collect::<Result<Vec<_>>>()?;
        let head_traj = {
            let v = vb.pp("head.traj");
            let w = v.get_with_hints((cfg.k * cfg.horizon * 3, cfg.d_head), "weight", candle_nn::Init::Randn { mean: 0.0, stdev: 0.01 })?;
            let b = v.get_with_hints(cfg.k * cfg.horizon * 3, "bias", candle_nn::Init::Const(0.0))?;
            Linear::new(w, Some(b))
        };
        let dev = vb.device();
        let h = cfg.horizon;
        let res_scale = Tensor::from_vec(stats.residual_scale.clone(), (1, 1, h, 1), dev)?;
        Ok(PredictorNet {
            cfg: cfg.clone(),
            tok_embed: linear(TOKEN_FEATS, d, vb.pp("embed.token"))?,
            pt1: linear(POINT_FEATS, cfg.d_point, vb.pp("scene.pt1"))?,
            pt2: linear(cfg.d_point, cfg.d_point, vb.pp("scene.pt2"))?,
            ctx1: linear(CTX_FEATS + cfg.d_point, d, vb.pp("context.fc1"))?,
            ctx2: linear(d, d, vb.pp("context.fc2"))?,
            layers,
            norm_f: RmsNorm::new(d, vb.pp("norm_f"))?,
            head1: linear(2 * d, cfg.d_head, vb.pp("head.fc1"))?,
            head_traj,
            head_logit: linear(cfg.d_head, cfg.k, vb.pp("head.logit"))?,
            res_scale,
        })
    }

    pub fn config(&self) -> &Config {
        &self.cfg
    }

    /// → (canonical futures [B, K, H, 3], logits [B, K]).
    pub fn forward(&self, x: &BatchInput) -> Result<(Tensor, Tensor)> {
        let (b, _l, _) = x.tokens.dims3()?;
        let (k, h) = (self.cfg.k, self.cfg.horizon);
        // Scene: PointNet with a masked max-pool (features are ≥ 0 after ReLU, so padding → 0).
        let p = self.pt2.forward(&self.pt1.forward(&x.points)?.relu()?)?.relu()?;
        let scene = p.broadcast_mul(&x.mask)?.max(1)?; // [B, d_point]
        let ctx_in = Tensor::cat(&[&x.ctx, &scene], D::Minus1)?;
        let ctx = self.ctx2.forward(&self.ctx1.forward(&ctx_in)?.silu()?)?; // [B, d]
        // History tokens fused with the context, then the Mamba backbone.
        let mut hs = self.tok_embed.forward(&x.tokens)?.broadcast_add(&ctx.unsqueeze(1)?)?;
        for layer in &self.layers {
            hs = (&hs + layer.mixer.forward(&layer.norm.forward(&hs)?)?)?;
        }
        let hs = self.norm_f.forward(&hs)?;
        let last = hs.narrow(1, hs.dim(1)? - 1, 1)?.squeeze(1)?;
        let z = self.head1.forward(&Tensor::cat(&[&last, &ctx], D::Minus1)?)?.silu()?;
        let res = self.head_traj.forward(&z)?.reshape((b, k, h, 3))?;
        // Residuals grow with the horizon; the statistics give their scale per step.
        let res = res.broadcast_mul(&self.res_scale)?;
        let fut = res.broadcast_add(&x.base.unsqueeze(1)?)?;
        let logits = self.head_logit.forward(&z)?;
        Ok((fut, logits))
    }
}
