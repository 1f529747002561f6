//! Layers written from candle primitives. `fused` selects candle's fused kernels (inference only:
//! they have no backward) or the composed ops that carry gradients (training).
use candle_core::{Module, Result, Tensor, D};
use candle_nn::{Init, VarBuilder};

/// Affine layer y = x Wᵀ + b that flattens leading dimensions to one 2-D matmul (candle's
/// `Linear` broadcasts W over the batch, whose backward then reduces a [B, in, out] gradient).
/// Parameter names and init match `candle_nn::linear`.
#[derive(Clone, Debug)]
pub struct Linear {
    wt: Tensor,
    pub(crate) b: Tensor,
    pub(crate) w: Tensor,
}

pub fn linear(i: usize, o: usize, vb: VarBuilder) -> Result<Linear> {
    let inner = candle_nn::linear(i, o, vb)?;
    let w = inner.weight().clone();
    let b = inner
        .bias()
        .cloned()
        .ok_or_else(|| candle_core::Error::Msg("linear without bias".into()))?;
    Ok(Linear { wt: w.t()?, b, w })
}

impl Module for Linear {
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let dims = x.dims().to_vec();
        let (i, o) = (dims[dims.len() - 1], self.w.dim(0)?);
        let rows = x.elem_count() / i.max(1);
        let y = x
            .reshape((rows, i))?
            .matmul(&self.wt)?
            .broadcast_add(&self.b)?;
        let mut out = dims;
        let last = out.len() - 1;
        out[last] = o;
        y.reshape(out)
    }
}

#[derive(Clone, Debug)]
pub struct Ln {
    pub(crate) w: Tensor,
    pub(crate) b: Tensor,
}

impl Ln {
    pub fn new(d: usize, vb: VarBuilder) -> Result<Self> {
        Ok(Ln {
            w: vb.get_with_hints(d, "weight", Init::Const(1.0))?,
            b: vb.get_with_hints(d, "bias", Init::Const(0.0))?,
        })
    }
    pub fn forward(&self, x: &Tensor, fused: bool) -> Result<Tensor> {
        if fused {
            candle_nn::ops::layer_norm(&x.contiguous()?, &self.w, &self.b, 1e-5)
        } else {
            candle_nn::ops::layer_norm_slow(x, &self.w, &self.b, 1e-5)
        }
    }
}

/// Two-layer MLP with erf-GELU.
#[derive(Clone, Debug)]
pub struct Mlp {
    pub(crate) a: Linear,
    pub(crate) b: Linear,
}

impl Mlp {
    pub fn new(i: usize, h: usize, o: usize, vb: VarBuilder) -> Result<Self> {
        Ok(Mlp {
            a: linear(i, h, vb.pp("0"))?,
            b: linear(h, o, vb.pp("1"))?,
        })
    }
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        self.b.forward(&self.a.forward(x)?.gelu_erf()?)
    }
}

/// Multi-head attention; keys/values can be computed once and reused (condition tokens).
#[derive(Clone, Debug)]
pub struct Attn {
    pub(crate) q: Linear,
    pub(crate) k: Linear,
    pub(crate) v: Linear,
    pub(crate) o: Linear,
    heads: usize,
}

/// Keys and values split into heads: [B, heads, N, d_head] each.
#[derive(Clone, Debug)]
pub struct Kv {
    pub k: Tensor,
    pub v: Tensor,
}

impl Attn {
    pub fn new(d: usize, heads: usize, vb: VarBuilder) -> Result<Self> {
        Ok(Attn {
            q: linear(d, d, vb.pp("q"))?,
            k: linear(d, d, vb.pp("k"))?,
            v: linear(d, d, vb.pp("v"))?,
            o: linear(d, d, vb.pp("o"))?,
            heads,
        })
    }

    fn split(&self, x: &Tensor) -> Result<Tensor> {
        let (b, t, d) = x.dims3()?;
        x.reshape((b, t, self.heads, d / self.heads))?
            .transpose(1, 2)?
            .contiguous()
    }

    pub fn kv(&self, z: &Tensor) -> Result<Kv> {
        Ok(Kv {
            k: self.split(&self.k.forward(z)?)?.t()?.contiguous()?,
            v: self.split(&self.v.forward(z)?)?,
        })
    }

    pub fn attend(&self, x: &Tensor, kv: &Kv, fused: bool) -> Result<Tensor> {
        let (b, t, d) = x.dims3()?;
        let scale = 1.0 / ((d / self.heads) as f64).sqrt();
        let q = (self.split(&self.q.forward(x)?)? * scale)?;
        let s = q.matmul(&kv.k)?;
        let p = if fused {
            candle_nn::ops::softmax_last_dim(&s)?
        } else {
            candle_nn::ops::softmax(&s, D::Minus1)?
        };
        let o = p.matmul(&kv.v)?.transpose(1, 2)?.reshape((b, t, d))?;
        self.o.forward(&o)
    }
}

/// Logistic function from differentiable primitives.
pub fn sigmoid(x: &Tensor) -> Result<Tensor> {
    (x.neg()?.exp()? + 1.0)?.recip()
}
