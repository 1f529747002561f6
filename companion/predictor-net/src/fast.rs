//! Single-observation inference in plain loops over the checkpoint's weights: the same function as
//! `PredictorNet::forward` at batch 1 (a test holds them equal), without candle's per-op overhead,
//! which dominates at this size (≈ 60 small ops per Mamba layer and token). Every linear layer is one
//! call of the fixed-order matmul [`mm_panels`], so a prediction rounds the same on every x86-64 CPU.
//! `predict_time` (examples/) measures it.
use crate::config::Config;
use crate::error::{NetError, Result};
use crate::features::{Canon, RawFeatures, CTX_FEATS, POINT_FEATS, TOKEN_FEATS};
use crate::stats::{normalise, Stats};
use candle_core::Tensor;
use fafp_kernels::{mm_panels, Panels, View};
use std::collections::HashMap;

/// y = x Wᵀ + b with Wᵀ (`[in, out]`) packed once for the kernel.
struct Dense {
    wt: Panels,
    b: Option<Vec<f32>>,
    n_in: usize,
    n_out: usize,
}

impl Dense {
    fn apply(&self, x: &[f32], y: &mut Vec<f32>) {
        *y = self.rows(x, 1);
    }

    /// `rows` inputs (row-major, rows × n_in) → rows × n_out: one fixed-order matmul.
    fn rows(&self, x: &[f32], rows: usize) -> Vec<f32> {
        self.rows_strided(x, self.n_in, rows)
    }

    /// [`Self::rows`] on inputs whose rows start `ld` apart (the first n_in values of each are read).
    fn rows_strided(&self, x: &[f32], ld: usize, rows: usize) -> Vec<f32> {
        let n = self.n_out;
        let mut y = vec![0.0f32; rows * n];
        mm_panels(rows, &mut y, n, false, View::rows(x, ld), &self.wt, 1.0);
        if let Some(b) = &self.b {
            for r in y.chunks_exact_mut(n) {
                r.iter_mut().zip(b).for_each(|(v, c)| *v += c);
            }
        }
        y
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

/// ln(1 + y) for y in [0, 1] to a few ulp: Cephes `logf` on 1 + y reduced to [√½, √2), and y − y²/2
/// below 1e-4. Branch-free, so loops of it vectorise (libm's
/// `log1pf` was a sixth of a prediction).
#[inline(always)]
fn ln_1p_unit(y: f32) -> f32 {
    let z = 1.0 + y;
    let big = z > std::f32::consts::SQRT_2;
    let (m, e) = if big { (z * 0.5, 1.0f32) } else { (z, 0.0) };
    let x = m - 1.0;
    let x2 = x * x;
    let p = 7.037_683_6e-2_f32;
    let p = p * x - 1.151_461_1e-1;
    let p = p * x + 1.167_699_9e-1;
    let p = p * x - 1.242_014_1e-1;
    let p = p * x + 1.424_932_3e-1;
    let p = p * x - 1.666_805_8e-1;
    let p = p * x + 2.000_071_5e-1;
    let p = p * x - 2.499_999_4e-1;
    let p = p * x + 3.333_333e-1;
    let r = p * x * x2 + e * -2.121_944_4e-4 - 0.5 * x2 + x + e * 0.693_359_4;
    // 1 + y rounded away part of y; ln(z)·y/(z − 1) puts it back to first order (z − 1 is exact).
    if y < 1e-4 { y - 0.5 * y * y } else { r * (y / (z - 1.0)) }
}

/// softplus(x) = max(x, 0) + ln(1 + e^(−|x|)), stable for any x.
#[inline(always)]
fn softplus(x: f32) -> f32 {
    x.max(0.0) + ln_1p_unit(exp(-x.abs()))
}

/// The mixer's element-wise work between its projections, over L tokens of d_inner channels.
mod scan {
    use super::{exp, silu, softplus};
    use fafp_kernels::multiversion;

    /// Depthwise causal convolution over the tokens (zero padding before the first), then SiLU:
    /// `xz` is L × 2di (x then z), `w` is [kc, di], `u` gets L × di.
    #[inline(always)]
    fn conv_silu_body(l: usize, di: usize, kc: usize, xz: &[f32], w: &[f32], b: &[f32], u: &mut [f32]) {
        for t in 0..l {
            let ut = &mut u[t * di..(t + 1) * di];
            ut.copy_from_slice(&b[..di]);
            for k in 0..kc {
                // Tap k reads token t + k − (kc − 1).
                if let Some(src) = (t + k).checked_sub(kc - 1) {
                    let (wk, xs) = (&w[k * di..(k + 1) * di], &xz[src * 2 * di..src * 2 * di + di]);
                    for ((o, w), x) in ut.iter_mut().zip(wk).zip(xs) {
                        *o += w * x;
                    }
                }
            }
            ut.iter_mut().for_each(|v| *v = silu(*v));
        }
    }

    /// The selective scan: per token t and channel c, Δ = softplus(δ), h ← e^(Δ·A)·h + Δ·u·B and
    /// y = (C·h + D·u)·SiLU(z). `dbc` is L × (r + 2n) (Δ rank, B, C), `a` is [di, n], `h` is di × n
    /// state (zero on entry), `tmp` di × n scratch, `y` gets L × di.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn selective_scan_body(l: usize, di: usize, n: usize, r: usize, delta: &mut [f32], u: &[f32], dbc: &[f32], xz: &[f32], a: &[f32], d_skip: &[f32], h: &mut [f32], tmp: &mut [f32], y: &mut [f32]) {
        let w = r + 2 * n;
        delta.iter_mut().for_each(|v| *v = softplus(*v));
        for t in 0..l {
            let (bm, cm) = (&dbc[t * w + r..t * w + r + n], &dbc[t * w + r + n..t * w + w]);
            let (dt, ut) = (&delta[t * di..(t + 1) * di], &u[t * di..(t + 1) * di]);
            for ((tc, ac), d) in tmp.chunks_exact_mut(n).zip(a.chunks_exact(n)).zip(dt) {
                tc.iter_mut().zip(ac).for_each(|(e, a)| *e = exp(d * a));
            }
            for (((hc, tc), d), uc) in h.chunks_exact_mut(n).zip(tmp.chunks_exact(n)).zip(dt).zip(ut) {
                let du = d * uc;
                for ((h, e), b) in hc.iter_mut().zip(tc).zip(bm) {
                    *h = e * *h + du * b;
                }
            }
            let yt = &mut y[t * di..(t + 1) * di];
            for (c, yc) in yt.iter_mut().enumerate() {
                let s: f32 = h[c * n..(c + 1) * n].iter().zip(cm).map(|(a, b)| a * b).sum();
                *yc = (s + ut[c] * d_skip[c]) * silu(xz[t * 2 * di + di + c]);
            }
        }
    }

    multiversion!(
        /// [`conv_silu_body`], vectorised for the CPU.
        pub(super) conv_silu => conv_silu_body(l: usize, di: usize, kc: usize, xz: &[f32], w: &[f32], b: &[f32], u: &mut [f32])
    );
    multiversion!(
        /// [`selective_scan_body`], vectorised for the CPU.
        pub(super) selective_scan => selective_scan_body(l: usize, di: usize, n: usize, r: usize, delta: &mut [f32], u: &[f32], dbc: &[f32], xz: &[f32], a: &[f32], d_skip: &[f32], h: &mut [f32], tmp: &mut [f32], y: &mut [f32])
    );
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
            let wt = x.t()?.contiguous()?.flatten_all()?.to_vec1::<f32>()?;
            Ok(Dense { wt: Panels::new(View::rows(&wt, n_out), n_in, n_out), b: if bias { Some(get(&format!("{name}.bias"))?) } else { None }, n_in, n_out })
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
        let mut u = vec![0.0f32; l * di];
        scan::conv_silu(l, di, kc, &xz, &m.conv_w, &m.conv_b, &mut u);
        let dbc = m.x_proj.rows(&u, l); // L × (r + 2n)
        let w = r + 2 * n;
        let mut delta = m.dt_proj.rows_strided(&dbc, w, l); // L × di, from the first r columns of dbc
        let (mut h, mut tmp, mut y) = (vec![0.0f32; di * n], vec![0.0f32; di * n], vec![0.0f32; l * di]);
        debug_assert!(m.a.len() == di * n && dbc.len() == l * w);
        scan::selective_scan(l, di, n, r, &mut delta, &u, &dbc, &xz, &m.a, &m.d_skip, &mut h, &mut tmp, &mut y);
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
    fn ln_1p_matches_libm_on_the_unit_interval() {
        for i in 0..=200_000 {
            let y = i as f32 * 5e-6;
            let (a, b) = (super::ln_1p_unit(y) as f64, (y as f64).ln_1p());
            assert!((a - b).abs() <= 2e-7 * b.max(1e-30) + 1e-12, "ln_1p({y}) = {a}, want {b}");
        }
    }

    #[test]
    fn exp_matches_libm() {
        for i in -2000..=2000 {
            let x = i as f32 * 0.04;
            let (a, b) = (super::exp(x), x.exp());
            assert!(((a - b) / b).abs() < 1e-6, "exp({x}) = {a}, libm {b}");
        }
    }
}
