//! Mamba-style selective state-space block (Gu & Dao 2023), written from differentiable candle ops.
//!
//! in_proj → (x, z); x → depthwise causal conv → SiLU → x_proj → (Δ_raw, B, C);
//! Δ = softplus(dt_proj(Δ_raw)); A = −exp(A_log) (diagonal); discretised h_t = exp(ΔA)·h_{t−1} + ΔB·x,
//! y_t = C·h_t + D·x (sequential scan over L); output = out_proj(y · SiLU(z)).
use crate::config::Config;
use candle_core::{Module, Result, Tensor, D};
use candle_nn::{linear, linear_no_bias, Linear, VarBuilder};

/// RMSNorm from plain ops (candle's fused `rms_norm` has no backward).
pub struct RmsNorm {
    weight: Tensor,
}

impl RmsNorm {
    pub fn new(d: usize, vb: VarBuilder) -> Result<Self> {
        Ok(RmsNorm { weight: vb.get_with_hints(d, "weight", candle_nn::Init::Const(1.0))? })
    }
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let ms = x.sqr()?.mean_keepdim(D::Minus1)?;
        x.broadcast_div(&(ms + 1e-5)?.sqrt()?)?.broadcast_mul(&self.weight)
    }
}

/// Numerically stable softplus: relu(x) + log(1 + exp(−|x|)).
pub fn softplus(x: &Tensor) -> Result<Tensor> {
    x.relu()? + (x.abs()?.neg()?.exp()? + 1.0)?.log()?
}

pub struct MambaBlock {
    in_proj: Linear,
    conv_w: Tensor,
    conv_b: Tensor,
    x_proj: Linear,
    dt_proj: Linear,
    a_log: Tensor,
    d_skip: Tensor,
    out_proj: Linear,
    d_inner: usize,
    d_state: usize,
    dt_rank: usize,
    d_conv: usize,
}

impl MambaBlock {
    pub fn new(cfg: &Config, vb: VarBuilder) -> Result<Self> {
        let (d, di, n, r, kc) = (cfg.d_model, cfg.d_inner(), cfg.d_state, cfg.dt_rank, cfg.d_conv);
        let bound = 1.0 / (kc as f64).sqrt();
        Ok(MambaBlock {
            in_proj: linear_no_bias(d, 2 * di, vb.pp("in_proj"))?,
            conv_w: vb.get_with_hints((kc, di), "conv.weight", candle_nn::Init::Uniform { lo: -bound, up: bound })?,
            conv_b: vb.get_with_hints(di, "conv.bias", candle_nn::Init::Const(0.0))?,
            x_proj: linear_no_bias(di, r + 2 * n, vb.pp("x_proj"))?,
            dt_proj: linear(r, di, vb.pp("dt_proj"))?,
            // Overwritten with the S4D-real init (A_n = n) by `init::mamba_init` when training.
            a_log: vb.get_with_hints((di, n), "A_log", candle_nn::Init::Const(0.0))?,
            d_skip: vb.get_with_hints(di, "D", candle_nn::Init::Const(1.0))?,
            out_proj: linear_no_bias(di, d, vb.pp("out_proj"))?,
            d_inner: di,
            d_state: n,
            dt_rank: r,
            d_conv: kc,
        })
    }

    /// x: [B, L, d] → [B, L, d].
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let (b, l, _) = x.dims3()?;
        let (di, n, r, kc) = (self.d_inner, self.d_state, self.dt_rank, self.d_conv);
        let xz = self.in_proj.forward(x)?;
        let xi = xz.narrow(D::Minus1, 0, di)?;
        let z = xz.narrow(D::Minus1, di, di)?;
        // Depthwise causal convolution over time.
        let pad = Tensor::zeros((b, kc - 1, di), x.dtype(), x.device())?;
        let xp = Tensor::cat(&[&pad, &xi], 1)?;
        let mut u = self.conv_b.reshape((1, 1, di))?.broadcast_as((b, l, di))?.contiguous()?;
        for k in 0..kc {
            let w = self.conv_w.narrow(0, k, 1)?.reshape((1, 1, di))?;
            u = (u + xp.narrow(1, k, l)?.broadcast_mul(&w)?)?;
        }
        let u = u.silu()?;
        let dbc = self.x_proj.forward(&u)?;
        let dt_raw = dbc.narrow(D::Minus1, 0, r)?;
        let bm = dbc.narrow(D::Minus1, r, n)?;
        let cm = dbc.narrow(D::Minus1, r + n, n)?;
        let delta = softplus(&self.dt_proj.forward(&dt_raw)?)?; // [B, L, di]
        let a = self.a_log.exp()?.neg()?; // [di, N]
        let da = delta.unsqueeze(3)?.broadcast_mul(&a.reshape((1, 1, di, n))?)?.exp()?; // [B, L, di, N]
        let dbu = (&delta * &u)?.unsqueeze(3)?.broadcast_mul(&bm.unsqueeze(2)?)?; // [B, L, di, N]
        let mut h = Tensor::zeros((b, di, n), x.dtype(), x.device())?;
        let mut ys = Vec::with_capacity(l);
        for t in 0..l {
            h = ((da.narrow(1, t, 1)?.squeeze(1)? * &h)? + dbu.narrow(1, t, 1)?.squeeze(1)?)?;
            let ct = cm.narrow(1, t, 1)?; // [B, 1, N]
            ys.push(h.broadcast_mul(&ct)?.sum(D::Minus1)?); // [B, di]
        }
        let y = Tensor::stack(&ys, 1)?; // [B, L, di]
        let y = (y + u.broadcast_mul(&self.d_skip.reshape((1, 1, di))?)?)?;
        let y = (y * z.silu()?)?;
        self.out_proj.forward(&y)
    }
}
