//! Single-observation inference in plain loops over the checkpoint's weights: the same function as
//! `PredictorNet::forward` at batch 1 (a test holds them equal), without candle's per-op overhead,
//! which dominates at this size (≈ 60 small ops per Mamba layer and token). Every linear layer over
//! a set of rows (points, tokens) is one `gemm` call. `predict_time` (examples/) measures it.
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
        *y = self.rows(x, 1);
    }

    /// `rows` inputs (row-major, rows × n_in) → rows × n_out: one gemm call for several rows (points,
    /// tokens), lane-split dot products for a single one.
    fn rows(&self, x: &[f32], rows: usize) -> Vec<f32> {
        let (k, n) = (self.n_in, self.n_out);
        assert!(x.len() >= rows * k && self.w.len() == n * k, "dense operand shapes");
        let mut y = vec![0.0f32; rows * n];
        if rows < GEMM_MIN_ROWS {
            for (xr, yr) in x.chunks_exact(k).zip(y.chunks_exact_mut(n)) {
                for (o, v) in yr.iter_mut().enumerate() {
                    *v = dot(&self.w[o * k..(o + 1) * k], xr);
                }
            }
        } else if rows > 0 {
            // SAFETY: y is rows × n (row-major), x rows × k (row-major), and Wᵀ is read as k × n from
            // the [n, k] row-major weight: every index gemm touches lies inside the three buffers
            // (asserted above), and y is a unique borrow.
            unsafe {
                gemm::gemm(rows, n, k, y.as_mut_ptr(), 1, n as isize, false, x.as_ptr(), 1, k as isize, self.w.as_ptr(), k as isize, 1, 1.0, 1.0, false, false, false, gemm::Parallelism::None);
            }
        }
        if let Some(b) = &self.b {
            for r in y.chunks_exact_mut(n) {
                r.iter_mut().zip(b).for_each(|(v, c)| *v += c);
            }
        }
        y
    }
}

/// Fewer rows than this (one) go through [`dot`] instead of gemm.
const GEMM_MIN_ROWS: usize = 2;

/// Dot product in 8 independent lanes, so the compiler can vectorise it (a single running sum
/// cannot be reordered).
fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for i in 0..8 {
            acc[i] += x[i] * y[i];
        }
    }
    acc.iter().sum::<f32>() + ra.iter().zip(rb).map(|(x, y)| x * y).sum::<f32>()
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

/// e^x to ≈ 2e-7 relative error for x in [−87, 88] (clamped outside): Cody–Waite reduction by
/// ln 2 (rounded with the 1.5·2²³ trick) and a degree-6 Taylor polynomial, no branches or libm, so
/// loops of it can vectorise; the scan evaluates e^(Δ·A) d_inner × N times per token.
#[inline(always)]
fn exp(x: f32) -> f32 {
    const MAGIC: f32 = 12_582_912.0;
    let x = x.clamp(-87.0, 88.0);
    let t = x * std::f32::consts::LOG2_E + MAGIC;
    let k = t - MAGIC;
    let r = x - k * 0.693_145_75 - k * 1.428_606_8e-6;
    let p = 1.0 + r * (1.0 + r * (0.5 + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0))))));
    // k sits in the low mantissa bits of t; integer ops only (an `as i32` cast would not vectorise).
    let kb = t.to_bits().wrapping_sub(MAGIC.to_bits());
    p * f32::from_bits(kb.wrapping_add(127) << 23)
}

fn silu(x: f32) -> f32 {
    x / (1.0 + exp(-x))
}

fn softplus(x: f32) -> f32 {
    x.max(0.0) + exp(-x.abs()).ln_1p()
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

    /// x: L × d (row-major) → L × d.
    fn mamba(&self, m: &Mixer, x: &[f32], l: usize) -> Vec<f32> {
        let (di, n, r, kc) = (self.cfg.d_inner(), self.cfg.d_state, self.cfg.dt_rank, self.cfg.d_conv);
        let xz = m.in_proj.rows(x, l); // L × 2di: x then z
        // Depthwise causal convolution (zero padding before the first token), SiLU.
        let mut u = vec![0.0f32; l * di];
        for t in 0..l {
            for c in 0..di {
                let mut s = m.conv_b[c];
                for k in 0..kc {
                    let src = t as isize + k as isize - (kc as isize - 1);
                    if src >= 0 {
                        s += m.conv_w[k * di + c] * xz[src as usize * 2 * di + c];
                    }
                }
                u[t * di + c] = silu(s);
            }
        }
        let dbc = m.x_proj.rows(&u, l); // L × (r + 2n)
        let w = r + 2 * n;
        let dr: Vec<f32> = (0..l).flat_map(|t| dbc[t * w..t * w + r].to_vec()).collect();
        let delta = m.dt_proj.rows(&dr, l); // L × di
        let mut h = vec![0.0f32; di * n];
        let mut y = vec![0.0f32; l * di];
        debug_assert!(m.a.len() == di * n && dbc.len() == l * w);
        for t in 0..l {
            let (bm, cm) = (&dbc[t * w + r..t * w + r + n], &dbc[t * w + r + n..t * w + w]);
            for c in 0..di {
                let d = softplus(delta[t * di + c]);
                let uc = u[t * di + c];
                let (hc, ac) = (&mut h[c * n..(c + 1) * n], &m.a[c * n..(c + 1) * n]);
                let du = d * uc;
                for j in 0..n {
                    hc[j] = exp(d * ac[j]) * hc[j] + du * bm[j];
                }
                let s: f32 = hc.iter().zip(cm).map(|(a, b)| a * b).sum();
                y[t * di + c] = (s + uc * m.d_skip[c]) * silu(xz[t * 2 * di + di + c]);
            }
        }
        m.out_proj.rows(&y, l)
    }

    /// → (canonical futures [K][H][3], logits [K]).
    pub fn forward(&self, canon: &Canon, f: &RawFeatures, stats: &Stats) -> (Vec<Vec<[f32; 3]>>, Vec<f32>) {
        let (k, hz, l) = (self.cfg.k, self.cfg.horizon, self.cfg.history);
        let tokens = normalise(&f.tokens, &stats.token_mean, &stats.token_std);
        let ctx_n = normalise(&f.ctx, &stats.ctx_mean, &stats.ctx_std);
        let pts = normalise(&f.points, &stats.point_mean, &stats.point_std);
        // PointNet with a max-pool over the real points (post-ReLU features are ≥ 0, as padding is).
        let mut scene = vec![0.0f32; self.pt2.n_out];
        let np = f.n_points.min(pts.len() / POINT_FEATS);
        let mut a = self.pt1.rows(&pts, np);
        a.iter_mut().for_each(|v| *v = v.max(0.0));
        for row in self.pt2.rows(&a, np).chunks_exact(self.pt2.n_out) {
            for (s, v) in scene.iter_mut().zip(row) {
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
        let d = self.cfg.d_model;
        debug_assert_eq!(tokens.len(), l * TOKEN_FEATS);
        let mut hs = self.tok.rows(&tokens, l); // L × d
        for row in hs.chunks_exact_mut(d) {
            row.iter_mut().zip(&ctx).for_each(|(v, c)| *v += c);
        }
        for layer in &self.layers {
            let normed: Vec<f32> = hs.chunks_exact(d).flat_map(|v| rms_norm(v, &layer.norm)).collect();
            let mixed = self.mamba(&layer.mixer, &normed, l);
            hs.iter_mut().zip(mixed).for_each(|(v, m)| *v += m);
        }
        let mut last = rms_norm(&hs[(l - 1) * d..l * d], &self.norm_f);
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

#[cfg(test)]
mod tests {
    #[test]
    fn exp_matches_libm() {
        for i in -2000..=2000 {
            let x = i as f32 * 0.04;
            let (a, b) = (super::exp(x), x.exp());
            assert!(((a - b) / b).abs() < 1e-6, "exp({x}) = {a}, libm {b}");
        }
    }
}
