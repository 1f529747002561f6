//! Normalisation statistics, fitted on the training split and stored with the weights.
use crate::features::{RawFeatures, CTX_FEATS, POINT_FEATS, TOKEN_FEATS};
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stats {
    pub token_mean: Vec<f32>,
    pub token_std: Vec<f32>,
    pub ctx_mean: Vec<f32>,
    pub ctx_std: Vec<f32>,
    pub point_mean: Vec<f32>,
    pub point_std: Vec<f32>,
    /// Per horizon step: RMS horizontal distance of the true future from constant velocity (m);
    /// the head's residual outputs are multiplied by it.
    pub residual_scale: Vec<f32>,
}

struct Acc {
    n: f64,
    s: Vec<f64>,
    s2: Vec<f64>,
}

impl Acc {
    fn new(d: usize) -> Self {
        Acc { n: 0.0, s: vec![0.0; d], s2: vec![0.0; d] }
    }
    fn add_rows(&mut self, x: &[f32], d: usize) {
        for row in x.chunks_exact(d) {
            self.n += 1.0;
            for (j, v) in row.iter().enumerate() {
                self.s[j] += *v as f64;
                self.s2[j] += (*v as f64) * (*v as f64);
            }
        }
    }
    fn finish(&self) -> (Vec<f32>, Vec<f32>) {
        let n = self.n.max(1.0);
        let mean: Vec<f64> = self.s.iter().map(|s| s / n).collect();
        let std = self.s2.iter().zip(&mean).map(|(s2, m)| ((s2 / n - m * m).max(0.0).sqrt().max(1e-3)) as f32).collect();
        (mean.into_iter().map(|m| m as f32).collect(), std)
    }
}

impl Stats {
    /// Identity statistics (tests, untrained models).
    pub fn identity(horizon: usize) -> Self {
        Stats {
            token_mean: vec![0.0; TOKEN_FEATS],
            token_std: vec![1.0; TOKEN_FEATS],
            ctx_mean: vec![0.0; CTX_FEATS],
            ctx_std: vec![1.0; CTX_FEATS],
            point_mean: vec![0.0; POINT_FEATS],
            point_std: vec![1.0; POINT_FEATS],
            residual_scale: vec![1.0; horizon],
        }
    }

    /// Fit on raw features and the matching canonical residuals (true future − CV base, H×3 each).
    pub fn fit<'a>(items: impl Iterator<Item = (&'a RawFeatures, Vec<f32>)>, horizon: usize) -> Self {
        let (mut t, mut c, mut p) = (Acc::new(TOKEN_FEATS), Acc::new(CTX_FEATS), Acc::new(POINT_FEATS));
        let mut r2 = vec![0.0f64; horizon];
        let mut n = 0.0f64;
        for (f, res) in items {
            t.add_rows(&f.tokens, TOKEN_FEATS);
            c.add_rows(&f.ctx, CTX_FEATS);
            p.add_rows(&f.points, POINT_FEATS);
            for (i, r) in res.chunks_exact(3).take(horizon).enumerate() {
                r2[i] += (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]) as f64;
            }
            n += 1.0;
        }
        let (token_mean, token_std) = t.finish();
        let (ctx_mean, ctx_std) = c.finish();
        let (point_mean, point_std) = p.finish();
        let residual_scale = r2.iter().map(|s| ((s / n.max(1.0)).sqrt() as f32).max(0.05)).collect();
        Stats { token_mean, token_std, ctx_mean, ctx_std, point_mean, point_std, residual_scale }
    }

    pub fn is_consistent(&self, horizon: usize) -> bool {
        let ok = |m: &Vec<f32>, s: &Vec<f32>, d: usize| m.len() == d && s.len() == d && m.iter().chain(s).all(|x| x.is_finite()) && s.iter().all(|x| *x > 0.0);
        ok(&self.token_mean, &self.token_std, TOKEN_FEATS)
            && ok(&self.ctx_mean, &self.ctx_std, CTX_FEATS)
            && ok(&self.point_mean, &self.point_std, POINT_FEATS)
            && self.residual_scale.len() == horizon
            && self.residual_scale.iter().all(|x| x.is_finite() && *x > 0.0)
    }
}

/// Features whose training spread is below this are constant in the data (e.g. every z component:
/// the expert data is flown at the target's altitude); they are fed as 0 so that an unseen value at
/// inference (a UAV above the target in closed loop) cannot be amplified by a floored std.
pub const DEGENERATE_STD: f32 = 0.01;
/// Normalised features are clipped to ±this (out-of-distribution robustness).
pub const CLIP: f32 = 6.0;

pub(crate) fn normalise(x: &[f32], mean: &[f32], std: &[f32]) -> Vec<f32> {
    let d = mean.len();
    x.iter()
        .enumerate()
        .map(|(i, v)| if std[i % d] < DEGENERATE_STD { 0.0 } else { ((v - mean[i % d]) / std[i % d]).clamp(-CLIP, CLIP) })
        .collect()
}
