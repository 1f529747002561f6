//! Stacking featurised observations into normalised batch tensors.
use crate::config::Config;
use crate::features::{Canon, RawFeatures, CTX_FEATS, POINT_FEATS, TOKEN_FEATS};
use crate::model::BatchInput;
use crate::stats::{normalise, Stats};
use candle_core::{Device, Result, Tensor};

/// One featurised observation.
pub struct Item<'a> {
    pub canon: &'a Canon,
    pub feats: &'a RawFeatures,
}

pub fn build(items: &[Item], cfg: &Config, stats: &Stats, dev: &Device) -> Result<BatchInput> {
    let b = items.len();
    let (l, h) = (cfg.history, cfg.horizon);
    let p = items.iter().map(|it| it.feats.n_points).max().unwrap_or(0).max(1);
    let mut tok = Vec::with_capacity(b * l * TOKEN_FEATS);
    let mut ctx = Vec::with_capacity(b * CTX_FEATS);
    let mut pts = vec![0.0f32; b * p * POINT_FEATS];
    let mut mask = vec![0.0f32; b * p];
    let mut base = Vec::with_capacity(b * h * 3);
    for (i, it) in items.iter().enumerate() {
        tok.extend(normalise(&it.feats.tokens, &stats.token_mean, &stats.token_std));
        ctx.extend(normalise(&it.feats.ctx, &stats.ctx_mean, &stats.ctx_std));
        let np = normalise(&it.feats.points, &stats.point_mean, &stats.point_std);
        let off = i * p * POINT_FEATS;
        pts[off..off + np.len()].copy_from_slice(&np);
        for m in mask[i * p..i * p + it.feats.n_points].iter_mut() {
            *m = 1.0;
        }
        base.extend(it.canon.base(h, cfg.dt));
    }
    Ok(BatchInput {
        tokens: Tensor::from_vec(tok, (b, l, TOKEN_FEATS), dev)?,
        ctx: Tensor::from_vec(ctx, (b, CTX_FEATS), dev)?,
        points: Tensor::from_vec(pts, (b, p, POINT_FEATS), dev)?,
        mask: Tensor::from_vec(mask, (b, p, 1), dev)?,
        base: Tensor::from_vec(base, (b, h, 3), dev)?,
    })
}
