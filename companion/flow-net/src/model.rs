//! The conditional flow Transformer: trajectory tokens E_x(x) + E_t(λ) + E_pos; L blocks of
//! self-attention, cross-attention to condition tokens (obstacle, motion context, pooled futures),
//! feed-forward; head x̂1 = x_λ + D(H_L) (x-pred) or v̂ = D(H_L) (v-pred); optional gated future
//! adapter on the last block. One definition for training (`fused = false`) and inference.
use crate::config::{Config, Variant};
use crate::features::{aux_dim, fut_dim, hist_dim, OBS_DIM, UAV_DIM};
use crate::nn::{linear, sigmoid, Attn, Kv, Linear, Ln, Mlp};
use candle_core::{Device, Module, Result, Tensor};
use candle_nn::{Init, VarBuilder};

const TIME_FREQS: usize = 16;

#[derive(Clone, Debug)]
pub(crate) struct Block {
    pub(crate) ln1: Ln,
    pub(crate) sa: Attn,
    pub(crate) ln2: Ln,
    pub(crate) ln_c: Ln,
    pub(crate) xa: Attn,
    pub(crate) ln3: Ln,
    pub(crate) ff: Mlp,
}

impl Block {
    fn new(cfg: &Config, vb: VarBuilder) -> Result<Self> {
        let d = cfg.d_model;
        Ok(Block {
            ln1: Ln::new(d, vb.pp("ln1"))?,
            sa: Attn::new(d, cfg.heads, vb.pp("self_attn"))?,
            ln2: Ln::new(d, vb.pp("ln2"))?,
            ln_c: Ln::new(d, vb.pp("ln_cond"))?,
            xa: Attn::new(d, cfg.heads, vb.pp("cross_attn"))?,
            ln3: Ln::new(d, vb.pp("ln3"))?,
            ff: Mlp::new(d, d * cfg.ffn_mult, d, vb.pp("ffn"))?,
        })
    }

    fn forward(&self, h: &Tensor, cond: &Kv, fused: bool) -> Result<Tensor> {
        let x = self.ln1.forward(h, fused)?;
        let h = (h + self.sa.attend(&x, &self.sa.kv(&x)?, fused)?)?;
        let h = (&h + self.xa.attend(&self.ln2.forward(&h, fused)?, cond, fused)?)?;
        &h + self.ff.forward(&self.ln3.forward(&h, fused)?)?
    }
}

/// Gated future adapter: R = A(CrossAttn(LN(H), LN(Z_aux), LN(Z_aux))), H' = H + α·g·R,
/// g = σ(G(Pool(Z_aux))), α = α_max·tanh(a). Z_aux = learnable prefix (length P) ++ horizon-aligned
/// tokens of the most confident future.
#[derive(Clone, Debug)]
pub(crate) struct Adapter {
    pub(crate) aux: Mlp,
    pub(crate) aux_pos: Tensor,
    pub(crate) prefix: Tensor,
    pub(crate) ln_h: Ln,
    pub(crate) ln_z: Ln,
    pub(crate) xa: Attn,
    pub(crate) down: Linear,
    pub(crate) up: Linear,
    pub(crate) gate: Linear,
    pub(crate) alpha_raw: Tensor,
    pub(crate) alpha_max: f64,
}

/// Per-replan (or per-batch) condition: cross-attention K/V of every block and the adapter's.
#[derive(Clone, Debug)]
pub struct Cond {
    kv: Vec<Kv>,
    /// Embedding of the follow prior per trajectory token, [B, T, d]: tells each token where its
    /// normalised residual sits in the ego frame (obstacle tokens are in ego metres).
    traj_bias: Tensor,
    /// Adapter K/V and its residual scale α·g, [B, 1, 1].
    adapter: Option<(Kv, Tensor)>,
}

/// Batched condition inputs (see `features::CondFeatures`).
pub struct CondBatch {
    pub obs: Tensor,
    pub uav: Tensor,
    pub hist: Tensor,
    pub fut: Tensor,
    pub aux: Tensor,
    /// Follow prior / pos_scale, [B, T, 3·wpt].
    pub reference: Tensor,
}

#[derive(Clone, Debug)]
pub struct FlowNet {
    pub cfg: Config,
    pub variant: Variant,
    pub(crate) traj_in: Linear,
    pub(crate) ref_in: Mlp,
    pub(crate) traj_pos: Tensor,
    pub(crate) time: Mlp,
    pub(crate) freqs: Tensor,
    pub(crate) obs_pt: Mlp,
    pub(crate) uav: Mlp,
    pub(crate) hist: Mlp,
    pub(crate) fut: Mlp,
    pub(crate) cond_pos: Tensor,
    pub(crate) blocks: Vec<Block>,
    pub(crate) ln_f: Ln,
    pub(crate) head: Linear,
    pub(crate) adapter: Option<Adapter>,
}

fn emb(vb: &VarBuilder, shape: (usize, usize), name: &str) -> Result<Tensor> {
    vb.get_with_hints(
        shape,
        name,
        Init::Randn {
            mean: 0.0,
            stdev: 0.02,
        },
    )
}

impl FlowNet {
    pub fn new(cfg: &Config, variant: Variant, vb: VarBuilder) -> Result<Self> {
        cfg.validate()
            .map_err(|e| candle_core::Error::Msg(e.to_string()))?;
        let d = cfg.d_model;
        let w3 = 3 * cfg.waypoints_per_token();
        let freqs: Vec<f32> = (0..TIME_FREQS)
            .map(|i| std::f32::consts::PI * 2f32.powf(i as f32 / 2.0))
            .collect();
        let adapter = if variant == Variant::Adapter {
            let vb = vb.pp("adapter");
            Some(Adapter {
                aux: Mlp::new(aux_dim(cfg), d, d, vb.pp("aux"))?,
                aux_pos: emb(&vb, (cfg.traj_tokens, d), "aux_pos")?,
                prefix: emb(&vb, (cfg.adapter_prefix.max(1), d), "prefix")?,
                ln_h: Ln::new(d, vb.pp("ln_h"))?,
                ln_z: Ln::new(d, vb.pp("ln_z"))?,
                xa: Attn::new(d, cfg.heads, vb.pp("cross_attn"))?,
                down: linear(d, cfg.adapter_bottleneck, vb.pp("down"))?,
                up: linear(cfg.adapter_bottleneck, d, vb.pp("up"))?,
                gate: linear(d, 1, vb.pp("gate"))?,
                alpha_raw: vb.get_with_hints(1, "alpha_raw", Init::Const(0.5))?,
                alpha_max: cfg.adapter_alpha_max as f64,
            })
        } else {
            None
        };
        Ok(FlowNet {
            cfg: cfg.clone(),
            variant,
            traj_in: linear(w3, d, vb.pp("traj_in"))?,
            ref_in: Mlp::new(w3, d, d, vb.pp("ref_in"))?,
            traj_pos: emb(&vb, (cfg.traj_tokens, d), "traj_pos")?,
            time: Mlp::new(2 * TIME_FREQS, d, d, vb.pp("time"))?,
            freqs: Tensor::from_vec(freqs, (1, TIME_FREQS), &Device::Cpu)?,
            obs_pt: Mlp::new(OBS_DIM, cfg.point_hidden, d, vb.pp("obs"))?,
            uav: Mlp::new(UAV_DIM, d, d, vb.pp("uav"))?,
            hist: Mlp::new(hist_dim(cfg), d, d, vb.pp("hist"))?,
            fut: Mlp::new(fut_dim(cfg), d, d, vb.pp("fut"))?,
            cond_pos: emb(&vb, (cfg.cond_tokens(), d), "cond_pos")?,
            blocks: (0..cfg.layers)
                .map(|i| Block::new(cfg, vb.pp(format!("blocks.{i}"))))
                .collect::<Result<_>>()?,
            ln_f: Ln::new(d, vb.pp("ln_f"))?,
            head: linear(d, w3, vb.pp("head"))?,
            adapter,
        })
    }

    /// Condition tokens → per-block K/V (and the adapter's); computed once per replan.
    /// `future_keep` ([B,1,1] of 0/1) implements future dropout on the adapter during training.
    pub fn condition(
        &self,
        c: &CondBatch,
        future_keep: Option<&Tensor>,
        fused: bool,
    ) -> Result<Cond> {
        let cfg = &self.cfg;
        let (b, p, _) = c.obs.dims3()?;
        let d = cfg.d_model;
        let obs = self
            .obs_pt
            .forward(&c.obs)?
            .reshape((b, p / cfg.obs_group, cfg.obs_group, d))?
            .max(2)?;
        let uav = self.uav.forward(&c.uav)?.unsqueeze(1)?;
        let hist = self.hist.forward(&c.hist)?;
        let fut = self.fut.forward(&c.fut)?.mean(2)?;
        let z = Tensor::cat(&[obs, uav, hist, fut], 1)?.broadcast_add(&self.cond_pos)?;
        let kv = self
            .blocks
            .iter()
            .map(|blk| blk.xa.kv(&blk.ln_c.forward(&z, fused)?))
            .collect::<Result<Vec<_>>>()?;
        let adapter = match &self.adapter {
            None => None,
            Some(a) => {
                let za = self.adapter_tokens(a, &c.aux)?;
                let g = sigmoid(&a.gate.forward(&za.mean(1)?)?)?; // [B, 1]
                let alpha = (a.alpha_raw.tanh()? * a.alpha_max)?;
                let mut scale = g.broadcast_mul(&alpha)?.unsqueeze(2)?; // [B, 1, 1]
                if let Some(keep) = future_keep {
                    scale = (scale * keep)?;
                }
                let prefix = a.prefix.unsqueeze(0)?.repeat((b, 1, 1))?;
                let zf = a.ln_z.forward(&Tensor::cat(&[prefix, za], 1)?, fused)?;
                Some((a.xa.kv(&zf)?, scale))
            }
        };
        let traj_bias = self.ref_in.forward(&c.reference)?;
        Ok(Cond {
            kv,
            traj_bias,
            adapter,
        })
    }

    fn adapter_tokens(&self, a: &Adapter, aux: &Tensor) -> Result<Tensor> {
        a.aux.forward(aux)?.broadcast_add(&a.aux_pos)
    }

    /// Raw head output D(H_L) for normalised flow state `x` [B, T, 3·wpt] at times `lam` [B].
    pub fn head_out(&self, x: &Tensor, lam: &Tensor, cond: &Cond, fused: bool) -> Result<Tensor> {
        let ang = lam.unsqueeze(1)?.broadcast_mul(&self.freqs)?;
        let temb = self
            .time
            .forward(&Tensor::cat(&[ang.sin()?, ang.cos()?], 1)?)?
            .unsqueeze(1)?;
        let mut h = self
            .traj_in
            .forward(x)?
            .broadcast_add(&self.traj_pos)?
            .broadcast_add(&temb)?
            .add(&cond.traj_bias)?;
        for (blk, kv) in self.blocks.iter().zip(&cond.kv) {
            h = blk.forward(&h, kv, fused)?;
        }
        if let (Some(a), Some((kv, scale))) = (&self.adapter, &cond.adapter) {
            let r = a.xa.attend(&a.ln_h.forward(&h, fused)?, kv, fused)?;
            let r = a.up.forward(&a.down.forward(&r)?.gelu_erf()?)?;
            h = (h + r.broadcast_mul(scale)?)?;
        }
        self.head.forward(&self.ln_f.forward(&h, fused)?)
    }

    /// Predicted clean trajectory x̂1 (normalised) from x_λ.
    pub fn predict_x1(&self, x: &Tensor, lam: &Tensor, cond: &Cond, fused: bool) -> Result<Tensor> {
        let out = self.head_out(x, lam, cond, fused)?;
        match self.variant {
            Variant::Vpred => {
                let one_minus = lam.affine(-1.0, 1.0)?.reshape((lam.dim(0)?, 1, 1))?;
                x + out.broadcast_mul(&one_minus)?
            }
            _ => x + out,
        }
    }

    /// Training loss: x-pred ‖f(x_λ, λ, c) − x1‖², v-pred ‖v̂ − (x1 − x0)‖² (mean over elements).
    pub fn loss(
        &self,
        c: &CondBatch,
        x1: &Tensor,
        x0: &Tensor,
        lam: &Tensor,
        future_keep: Option<&Tensor>,
    ) -> Result<Tensor> {
        let b = lam.dim(0)?;
        let l3 = lam.reshape((b, 1, 1))?;
        let x = (x0.broadcast_mul(&l3.affine(-1.0, 1.0)?)? + x1.broadcast_mul(&l3)?)?;
        let cond = self.condition(c, future_keep, false)?;
        let out = self.head_out(&x, lam, &cond, false)?;
        let err = match self.variant {
            Variant::Vpred => (out - (x1 - x0)?)?,
            _ => ((x + out)? - x1)?,
        };
        err.sqr()?.mean_all()
    }

    /// Adapter residual scale α (for reports).
    pub fn adapter_alpha(&self) -> Result<Option<f32>> {
        match &self.adapter {
            None => Ok(None),
            Some(a) => Ok(Some(
                (a.alpha_raw.tanh()? * a.alpha_max)?.to_vec1::<f32>()?[0],
            )),
        }
    }
}

/// Whether a parameter name belongs to the adapter (the only part trained in the adapter stage).
pub fn is_adapter_param(name: &str) -> bool {
    name.starts_with("adapter.")
}
