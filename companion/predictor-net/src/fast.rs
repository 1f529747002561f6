//! Single-observation inference in plain loops over the checkpoint's weights: the same function as
//! `PredictorNet::forward` at batch 1 (a test holds them equal), without candle's per-op overhead,
//! which dominates at this size (≈ 60 small ops per Mamba layer and token).
use crate::config::Config;
use crate::error::{NetError, Result};
use crate::features::{Canon, RawFeatures, CTX_FEATS, POINT_FEATS, TOKEN_FEATS};
use crate::stats::{normalise, Stats};
use candle_core::Tensor;
use std::collections::HashMap;

/// y = W x + b with W stored [out, in] row-major (torch/candle layout).
struct Dense {
    w: Vec<f32>,
    b: Option<Vec<f32>>,
    n_in: usize,
    n_out: usize,
}

impl Dense {
    fn apply(&self, x: &[f32], y: &mut Vec<f32>) {
        y.clear();
        for o in 0..self.n_out {
            let row = &self.w[o * self.n_in..(o + 1) * self.n_in];
            let mut s = self.b.as_ref().map_or(0.0, |b| b[o]);
            for (w, v) in row.iter().zip(x) {
                s += w * v;
            }
            y.push(s);
        }
    }
}

struct Mixer {
    in_proj: Dense,
    conv_w: Vec<f32>, // [kc, di]
    conv_b: Vec<f32>,
    x_proj: Dense,
    dt_proj: Dense,
    a: Vec<f32>, // −exp(A_log), [di, n]
    d_skip: Vec<f32>,
    out_proj: Dense,
}

struct Layer {
    norm: Vec<f32>,
    mixer: Mixer,
}

pub struct FastNet {
    cfg: Config,
    tok: Dense,
    pt1: Dense,
    pt2: Dense,
    ctx1: Dense,
    ctx2: Dense,
    layers: Vec<Layer>,
    norm_f: Vec<f32>,
    head1: Dense,
    traj: Dense,
    logit: Dense,
    res_scale: Vec<f32>,
}

fn silu(x: f32) -> f32 {
    x / (1.0 + (-x).exp())
}

fn softplus(x: f32) -> f32 {
    x.max(0.0) + (-x.abs()).exp().ln_1p()
}

fn rms_norm(x: &[f32], w: &[f32]) -> Vec<f32> {
    let ms = x.iter().map(|v| v * v).sum::<f32>() / x.len() as f32;
    let r = 1.0 / (ms + 1e-5).sqrt();
    x.iter().zip(w).map(|(v, g)| v * r * g).collect()
}

impl FastNet {
    /// From the (already shape-checked) tensors of a checkpoint.
    pub fn new(cfg: &Config, stats: &Stats, t: &HashMap<String, Tensor>) -> Result<FastNet> {
        let get = |name: &str| -> Result<Vec<f32>> {
            let x = t.get(name).ok_or_else(|| NetError::Input(format!("missing tensor `{name}`")))?;
            Ok(x.flatten_all()?.to_vec1::<f32>()?)
        };
        let dense = |name: &str, bias: bool| -> Result<Dense> {
            let x = t.get(&format!("{name}.weight")).ok_or_else(|| NetError::Input(format!("missing tensor `{name}.weight`")))?;
            let (n_out, n_in) = x.dims2()?;
            Ok(Dense { w: x.flatten_all()?.to_vec1::<f32>()?, b: if bias { Some(get(&format!("{name}.bias"))?) } else { None }, n_in, n_out })
        };
        let layers = (0..cfg.n_layers)
            .map(|i| {
                let p = format!("layers.{i}");
                let m = format!("{p}.mixer");
                Ok(Layer {
                    norm: get(&format!("{p}.norm.weight"))?,
                    mixer: Mixer {
                        in_proj: dense(&format!("{m}.in_proj"), false)?,
                        conv_w: get(&format!("{m}.conv.weight"))?,
                        conv_b: get(&format!("{m}.conv.bias"))?,
                        x_proj: dense(&format!("{m}.x_proj"), false)?,
                        dt_proj: dense(&format!("{m}.dt_proj"), true)?,
                        a: get(&format!("{m}.A_log"))?.iter().map(|v| -v.exp()).collect(),
                        d_skip: get(&format!("{m}.D"))?,
                        out_proj: dense(&format!("{m}.out_proj"), false)?,
                    },
                })
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(FastNet {
            cfg: cfg.clone(),
            tok: dense("embed.token", true)?,
            pt1: dense("scene.pt1", true)?,
            pt2: dense("scene.pt2", true)?,
            ctx1: dense("context.fc1", true)?,
            ctx2: dense("context.fc2", true)?,
            layers,
            norm_f: get("norm_f.weight")?,
            head1: dense("head.fc1", true)?,
            traj: dense("head.traj", true)?,
            logit: dense("head.logit", true)?,
            res_scale: stats.residual_scale.clone(),
        })
    }

    fn mamba(&self, m: &Mixer, x: &[Vec<f32>]) -> Vec<Vec<f32>> {
        let (di, n, r, kc) = (self.cfg.d_inner(), self.cfg.d_state, self.cfg.dt_rank, self.cfg.d_conv);
        let l = x.len();
        let mut buf = vec![];
        let xz: Vec<Vec<f32>> = x.iter().map(|v| {
            m.in_proj.apply(v, &mut buf);
            buf.clone()
        }).collect();
        let mut h = vec![0.0f32; di * n];
        let mut out = Vec::with_capacity(l);
        let (mut dbc, mut delta, mut y) = (vec![], vec![], vec![]);
        for t in 0..l {
            // Depthwise causal convolution (zero padding before the first token), SiLU.
            let u: Vec<f32> = (0..di).map(|c| {
                let mut s = m.conv_b[c];
                for k in 0..kc {
                    let src = t as isize + k as isize - (kc as isize - 1);
                    if src >= 0 {
                        s += m.conv_w[k * di + c] * xz[src as usize][c];
                    }
                }
                silu(s)
            }).collect();
            m.x_proj.apply(&u, &mut dbc);
            m.dt_proj.apply(&dbc[..r], &mut delta);
            let (bm, cm) = (&dbc[r..r + n], &dbc[r + n..r + 2 * n]);
            let mut yt = vec![0.0f32; di];
            for c in 0..di {
                let d = softplus(delta[c]);
                let mut s = 0.0;
                for j in 0..n {
                    let hv = &mut h[c * n + j];
                    *hv = (d * m.a[c * n + j]).exp() * *hv + d * u[c] * bm[j];
                    s += *hv * cm[j];
                }
                yt[c] = (s + u[c] * m.d_skip[c]) * silu(xz[t][di + c]);
            }
            m.out_proj.apply(&yt, &mut y);
            out.push(y.clone());
        }
        out
    }

    /// → (canonical futures [K][H][3], logits [K]).
    pub fn forward(&self, canon: &Canon, f: &RawFeatures, stats: &Stats) -> (Vec<Vec<[f32; 3]>>, Vec<f32>) {
        let (k, hz, l) = (self.cfg.k, self.cfg.horizon, self.cfg.history);
        let tokens = normalise(&f.tokens, &stats.token_mean, &stats.token_std);
        let ctx_n = normalise(&f.ctx, &stats.ctx_mean, &stats.ctx_std);
        let pts = normalise(&f.points, &stats.point_mean, &stats.point_std);
        // PointNet with a max-pool over the real points (post-ReLU features are ≥ 0, as padding is).
        let mut scene = vec![0.0f32; self.pt2.n_out];
        let (mut a, mut b) = (vec![], vec![]);
        for p in pts.chunks_exact(POINT_FEATS).take(f.n_points) {
            self.pt1.apply(p, &mut a);
            a.iter_mut().for_each(|v| *v = v.max(0.0));
            self.pt2.apply(&a, &mut b);
            for (s, v) in scene.iter_mut().zip(&b) {
                *s = s.max(v.max(0.0));
            }
        }
        let mut ctx_in = ctx_n;
        debug_assert_eq!(ctx_in.len(), CTX_FEATS);
        ctx_in.extend_from_slice(&scene);
        self.ctx1.apply(&ctx_in, &mut a);
        a.iter_mut().for_each(|v| *v = silu(*v));
        let mut ctx = vec![];
        self.ctx2.apply(&a, &mut ctx);
        let mut hs: Vec<Vec<f32>> = tokens.chunks_exact(TOKEN_FEATS).take(l).map(|t| {
            let mut e = vec![];
            self.tok.apply(t, &mut e);
            e.iter_mut().zip(&ctx).for_each(|(v, c)| *v += c);
            e
        }).collect();
        for layer in &self.layers {
            let normed: Vec<Vec<f32>> = hs.iter().map(|v| rms_norm(v, &layer.norm)).collect();
            let mixed = self.mamba(&layer.mixer, &normed);
            for (h, m) in hs.iter_mut().zip(mixed) {
                h.iter_mut().zip(m).for_each(|(v, d)| *v += d);
            }
        }
        let mut last = rms_norm(&hs[l - 1], &self.norm_f);
        last.extend_from_slice(&ctx);
        self.head1.apply(&last, &mut a);
        a.iter_mut().for_each(|v| *v = silu(*v));
        let (mut res, mut logits) = (vec![], vec![]);
        self.traj.apply(&a, &mut res);
        self.logit.apply(&a, &mut logits);
        let base = canon.base(hz, self.cfg.dt);
        let fut = (0..k)
            .map(|j| (0..hz).map(|i| {
                let o = (j * hz + i) * 3;
                let s = self.res_scale[i];
                [res[o] * s + base[i * 3], res[o + 1] * s + base[i * 3 + 1], res[o + 2] * s + base[i * 3 + 2]]
            }).collect())
            .collect();
        (fut, logits)
    }
}
