//! Single-sample inference for [`FlowNet`] without per-op overhead: the weights are copied once into
//! plain row-major buffers, every matmul is one call of a fixed-order kernel that rounds the same on
//! every x86-64 CPU ([`mm`]), and layer norm / softmax / erf-GELU are hand-written loops. At the
//! compact size candle spends most of a replan dispatching and allocating small tensors; this path
//! computes the same function (pinned to the candle model by `tests/fast_parity.rs`) in about a third
//! of the time.
//!
//! Layouts: activations are `[rows, width]` row-major; a linear layer keeps Wᵀ (`[in, out]`) packed
//! once into the kernel's column panels; attention heads are column slices of width d/heads.
use crate::config::{Config, Variant};
use crate::error::{FlowNetError, Result};
use crate::features::{aux_dim, fut_dim, hist_dim, CondFeatures, OBS_DIM, UAV_DIM};
use crate::model::FlowNet;
use crate::nn;
use candle_core::Tensor;
use fafp_kernels::{mm, mm_panels, Panels, View};
use std::sync::Mutex;

fn to_vec(t: &Tensor) -> Result<Vec<f32>> {
    Ok(t.contiguous()?.flatten_all()?.to_vec1::<f32>()?)
}

/// y = x Wᵀ + b with Wᵀ (`[i, o]`) packed for the kernel.
#[derive(Clone, Debug)]
struct Lin {
    wt: Panels,
    b: Vec<f32>,
    i: usize,
    o: usize,
}

impl Lin {
    fn new(l: &nn::Linear) -> Result<Self> {
        Lin::cat(&[l])
    }

    /// Several layers on the same input side by side along the output axis (one GEMM for Q|K|V).
    fn cat(parts: &[&nn::Linear]) -> Result<Self> {
        let mut ts = Vec::with_capacity(parts.len());
        let mut b = vec![];
        let mut i = None;
        for l in parts {
            let (o, li) = l.w.dims2()?;
            if i.is_some_and(|i| i != li) {
                return Err(FlowNetError::Config(
                    "concatenated layers differ in input width".into(),
                ));
            }
            i = Some(li);
            ts.push((o, to_vec(&l.w.t()?)?));
            b.extend(to_vec(&l.b)?);
        }
        let i = i.unwrap_or(0);
        let o: usize = ts.iter().map(|(o, _)| o).sum();
        let mut wt = Vec::with_capacity(i * o);
        for r in 0..i {
            for (po, t) in &ts {
                wt.extend_from_slice(&t[r * po..(r + 1) * po]);
            }
        }
        Ok(Lin { wt: Panels::new(View::rows(&wt, o), i, o), b, i, o })
    }

    /// `y[rows, o] (+)= x[rows, i] Wᵀ + b`; `acc` adds onto y (residual connections).
    fn fwd(&self, rows: usize, x: &[f32], y: &mut [f32], acc: bool) {
        let y = &mut y[..rows * self.o];
        for yr in y.chunks_exact_mut(self.o) {
            if acc {
                yr.iter_mut().zip(&self.b).for_each(|(y, b)| *y += b);
            } else {
                yr.copy_from_slice(&self.b);
            }
        }
        mm_panels(rows, y, self.o, true, View::rows(x, self.i), &self.wt, 1.0);
    }

    fn run(&self, rows: usize, x: &[f32]) -> Vec<f32> {
        let mut y = vec![0f32; rows * self.o];
        self.fwd(rows, x, &mut y, false);
        y
    }
}

#[derive(Clone, Debug)]
struct Norm {
    w: Vec<f32>,
    b: Vec<f32>,
}

impl Norm {
    fn new(l: &nn::Ln) -> Result<Self> {
        Ok(Norm {
            w: to_vec(&l.w)?,
            b: to_vec(&l.b)?,
        })
    }
    fn fwd(&self, rows: usize, x: &[f32], y: &mut [f32]) {
        kern::layer_norm(rows, x, y, &self.w, &self.b);
    }
}

#[derive(Clone, Debug)]
struct Ffn {
    a: Lin,
    b: Lin,
}

impl Ffn {
    fn new(m: &nn::Mlp) -> Result<Self> {
        Ok(Ffn {
            a: Lin::new(&m.a)?,
            b: Lin::new(&m.b)?,
        })
    }
    /// `y (+)= b(gelu(a(x)))` with `hid` as the hidden buffer.
    fn fwd(&self, rows: usize, x: &[f32], hid: &mut [f32], y: &mut [f32], acc: bool) {
        let hid = &mut hid[..rows * self.a.o];
        self.a.fwd(rows, x, hid, false);
        kern::gelu(hid);
        self.b.fwd(rows, hid, y, acc);
    }
    fn run(&self, rows: usize, x: &[f32]) -> Vec<f32> {
        let mut hid = vec![0f32; rows * self.a.o];
        let mut y = vec![0f32; rows * self.b.o];
        self.fwd(rows, x, &mut hid, &mut y, false);
        y
    }
}

/// Cross-attention weights: Q and O on the trajectory side, K|V (one GEMM) on the condition side.
#[derive(Clone, Debug)]
struct Cross {
    q: Lin,
    kv: Lin,
    o: Lin,
}

impl Cross {
    fn new(a: &nn::Attn) -> Result<Self> {
        Ok(Cross {
            q: Lin::new(&a.q)?,
            kv: Lin::cat(&[&a.k, &a.v])?,
            o: Lin::new(&a.o)?,
        })
    }
}

#[derive(Clone, Debug)]
struct Block {
    ln1: Norm,
    qkv: Lin,
    so: Lin,
    ln2: Norm,
    ln_c: Norm,
    xa: Cross,
    ln3: Norm,
    ff: Ffn,
}

#[derive(Clone, Debug)]
struct Adapter {
    aux: Ffn,
    aux_pos: Vec<f32>,
    prefix: Vec<f32>,
    prefix_len: usize,
    ln_h: Norm,
    ln_z: Norm,
    xa: Cross,
    down: Lin,
    up: Lin,
    gate: Lin,
    /// α = α_max·tanh(a), fixed at inference.
    alpha: f32,
}

/// The per-replan condition of a [`FastNet`] (batch 1).
#[derive(Clone, Debug)]
pub struct FastCond {
    /// Per block: cross-attention keys | values of the condition tokens, `[n, 2d]`.
    kv: Vec<Vec<f32>>,
    n: usize,
    /// Embedded follow prior added to every trajectory token, `[T, d]`.
    traj_bias: Vec<f32>,
    /// Adapter keys | values `[na, 2d]`, na, and the residual scale α·g.
    adapter: Option<(Vec<f32>, usize, f32)>,
}

impl FastCond {
    /// Adapter residual scale α·g of this condition (None without an adapter).
    pub fn adapter_scale(&self) -> Option<f32> {
        self.adapter.as_ref().map(|a| a.2)
    }
}

/// Work buffers of one `predict_x1` evaluation; sized for a net once, reused afterwards.
#[derive(Clone, Debug, Default)]
pub struct FastScratch {
    h: Vec<f32>,
    x: Vec<f32>,
    qkv: Vec<f32>,
    att: Vec<f32>,
    s: Vec<f32>,
    f: Vec<f32>,
    r: Vec<f32>,
    tin: Vec<f32>,
    tf: Vec<f32>,
    temb: Vec<f32>,
}

impl FastScratch {
    /// Resize for `net` (a no-op, without allocation, when already sized for it).
    fn fit(&mut self, net: &FastNet) {
        let (t, d) = (net.t, net.d);
        let keys = net.n_cond.max(net.n_adapter).max(t);
        let hid = net.blocks[0]
            .ff
            .a
            .o
            .max(net.adapter.as_ref().map_or(0, |a| a.down.o));
        self.h.resize(t * d, 0.0);
        self.x.resize(t * d, 0.0);
        self.qkv.resize(t * 3 * d, 0.0);
        self.att.resize(t * d, 0.0);
        self.s.resize(t * keys, 0.0);
        self.f.resize(t * hid, 0.0);
        self.r.resize(t * d, 0.0);
        self.tin.resize(net.freqs.len() * 2, 0.0);
        self.tf.resize(net.time.a.o, 0.0);
        self.temb.resize(d, 0.0);
    }
}

/// [`FlowNet`] (any variant) as plain buffers, for single-sample inference.
#[derive(Debug)]
pub struct FastNet {
    cfg: Config,
    variant: Variant,
    d: usize,
    heads: usize,
    t: usize,
    w3: usize,
    n_cond: usize,
    n_adapter: usize,
    traj_in: Lin,
    ref_in: Ffn,
    traj_pos: Vec<f32>,
    time: Ffn,
    freqs: Vec<f32>,
    obs_pt: Ffn,
    uav: Ffn,
    hist: Ffn,
    fut: Ffn,
    cond_pos: Vec<f32>,
    blocks: Vec<Block>,
    ln_f: Norm,
    head: Lin,
    adapter: Option<Adapter>,
    /// Scratch for [`FastNet::predict_x1`]; a caller that finds it busy uses a fresh one.
    scratch: Mutex<FastScratch>,
}

impl FastNet {
    /// Copy `net`'s weights (the candle model is not referenced afterwards).
    pub fn new(net: &FlowNet) -> Result<Self> {
        let cfg = net.cfg.clone();
        cfg.validate()?;
        let d = cfg.d_model;
        let blocks = net
            .blocks
            .iter()
            .map(|b| {
                Ok(Block {
                    ln1: Norm::new(&b.ln1)?,
                    qkv: Lin::cat(&[&b.sa.q, &b.sa.k, &b.sa.v])?,
                    so: Lin::new(&b.sa.o)?,
                    ln2: Norm::new(&b.ln2)?,
                    ln_c: Norm::new(&b.ln_c)?,
                    xa: Cross::new(&b.xa)?,
                    ln3: Norm::new(&b.ln3)?,
                    ff: Ffn::new(&b.ff)?,
                })
            })
            .collect::<Result<Vec<_>>>()?;
        let adapter = match &net.adapter {
            None => None,
            Some(a) => {
                let prefix = to_vec(&a.prefix)?;
                let alpha_raw = to_vec(&a.alpha_raw)?;
                let alpha_raw = *alpha_raw
                    .first()
                    .ok_or_else(|| FlowNetError::Config("adapter alpha_raw is empty".into()))?;
                Some(Adapter {
                    aux: Ffn::new(&a.aux)?,
                    aux_pos: to_vec(&a.aux_pos)?,
                    prefix_len: prefix.len() / d,
                    prefix,
                    ln_h: Norm::new(&a.ln_h)?,
                    ln_z: Norm::new(&a.ln_z)?,
                    xa: Cross::new(&a.xa)?,
                    down: Lin::new(&a.down)?,
                    up: Lin::new(&a.up)?,
                    gate: Lin::new(&a.gate)?,
                    alpha: alpha_raw.tanh() * a.alpha_max as f32,
                })
            }
        };
        let fast = FastNet {
            variant: net.variant,
            d,
            heads: cfg.heads,
            t: cfg.traj_tokens,
            w3: 3 * cfg.waypoints_per_token(),
            n_cond: cfg.cond_tokens(),
            n_adapter: adapter
                .as_ref()
                .map_or(0, |a| a.prefix_len + cfg.traj_tokens),
            traj_in: Lin::new(&net.traj_in)?,
            ref_in: Ffn::new(&net.ref_in)?,
            traj_pos: to_vec(&net.traj_pos)?,
            time: Ffn::new(&net.time)?,
            freqs: to_vec(&net.freqs)?,
            obs_pt: Ffn::new(&net.obs_pt)?,
            uav: Ffn::new(&net.uav)?,
            hist: Ffn::new(&net.hist)?,
            fut: Ffn::new(&net.fut)?,
            cond_pos: to_vec(&net.cond_pos)?,
            blocks,
            ln_f: Norm::new(&net.ln_f)?,
            head: Lin::new(&net.head)?,
            adapter,
            scratch: Mutex::new(FastScratch::default()),
            cfg,
        };
        if let Ok(mut s) = fast.scratch.lock() {
            s.fit(&fast);
        }
        Ok(fast)
    }

    pub fn variant(&self) -> Variant {
        self.variant
    }

    /// Values per flow state: traj_tokens × 3·waypoints_per_token.
    pub fn state_len(&self) -> usize {
        self.t * self.w3
    }

    /// A scratch sized for this net, for [`FastNet::predict_x1_with`].
    pub fn scratch(&self) -> FastScratch {
        let mut s = FastScratch::default();
        s.fit(self);
        s
    }

    fn check_features(&self, c: &CondFeatures) -> Result<()> {
        let cfg = &self.cfg;
        let parts: [(&str, &[f32], usize); 6] = [
            ("obs", &c.obs, cfg.obs_points * OBS_DIM),
            ("uav", &c.uav, UAV_DIM),
            ("hist", &c.hist, cfg.history_tokens() * hist_dim(cfg)),
            ("fut", &c.fut, cfg.futures * cfg.traj_tokens * fut_dim(cfg)),
            ("aux", &c.aux, cfg.traj_tokens * aux_dim(cfg)),
            ("reference", &c.reference, cfg.horizon * 3),
        ];
        for (name, v, n) in parts {
            if v.len() != n {
                return Err(FlowNetError::Input(format!(
                    "condition feature `{name}` has {} values, expected {n}",
                    v.len()
                )));
            }
            if !v.iter().all(|x| x.is_finite()) {
                return Err(FlowNetError::Input(format!(
                    "condition feature `{name}` is not finite"
                )));
            }
        }
        Ok(())
    }

    /// Per-block cross-attention K/V (and the adapter's) of one sample: `FlowNet::condition` at
    /// batch 1 without future dropout.
    pub fn condition(&self, c: &CondFeatures) -> Result<FastCond> {
        self.check_features(c)?;
        let cfg = &self.cfg;
        let (d, t) = (self.d, self.t);
        // Condition tokens: max-pooled obstacle groups, UAV, history chunks, futures (mean over T).
        let mut z = Vec::with_capacity(self.n_cond * d);
        let pts = self.obs_pt.run(cfg.obs_points, &c.obs);
        for group in pts.chunks_exact(cfg.obs_group * d) {
            let mut m = group[..d].to_vec();
            for row in group.chunks_exact(d).skip(1) {
                m.iter_mut().zip(row).for_each(|(m, v)| *m = m.max(*v));
            }
            z.extend(m);
        }
        z.extend(self.uav.run(1, &c.uav));
        z.extend(self.hist.run(cfg.history_tokens(), &c.hist));
        let fut = self.fut.run(cfg.futures * t, &c.fut);
        for k in fut.chunks_exact(t * d) {
            z.extend(mean_rows(k, d));
        }
        z.iter_mut().zip(&self.cond_pos).for_each(|(z, p)| *z += p);
        let n = self.n_cond;
        let mut zn = vec![0f32; n * d];
        let kv = self
            .blocks
            .iter()
            .map(|b| {
                b.ln_c.fwd(n, &z, &mut zn);
                b.xa.kv.run(n, &zn)
            })
            .collect();
        let adapter = self.adapter.as_ref().map(|a| {
            let mut za = a.aux.run(t, &c.aux);
            za.iter_mut().zip(&a.aux_pos).for_each(|(z, p)| *z += p);
            let g = a.gate.run(1, &mean_rows(&za, d))[0];
            let scale = a.alpha / (1.0 + (-g).exp());
            let na = a.prefix_len + t;
            let zf = [a.prefix.as_slice(), &za].concat();
            let mut zn = vec![0f32; na * d];
            a.ln_z.fwd(na, &zf, &mut zn);
            (a.xa.kv.run(na, &zn), na, scale)
        });
        // The network sees the prior in pos_scale units, like `batch::cond_batch` feeds it.
        let reference: Vec<f32> = c.reference.iter().map(|x| x / cfg.pos_scale).collect();
        let traj_bias = self.ref_in.run(t, &reference);
        Ok(FastCond {
            kv,
            n,
            traj_bias,
            adapter,
        })
    }

    /// x̂1 (normalised, `[T, 3·wpt]` row-major) from the normalised flow state `xn` at time
    /// `lambda` into `out`; `FlowNet::predict_x1` at batch 1. Allocation-free after the first call
    /// (the net's own scratch; a concurrent caller gets a temporary one).
    pub fn predict_x1(
        &self,
        cond: &FastCond,
        xn: &[f32],
        lambda: f32,
        out: &mut [f32],
    ) -> Result<()> {
        match self.scratch.try_lock() {
            Ok(mut s) => self.predict_x1_with(cond, xn, lambda, out, &mut s),
            // A panic elsewhere cannot leave the buffers in a state that matters: all are overwritten.
            Err(std::sync::TryLockError::Poisoned(p)) => {
                self.predict_x1_with(cond, xn, lambda, out, &mut p.into_inner())
            }
            Err(std::sync::TryLockError::WouldBlock) => {
                self.predict_x1_with(cond, xn, lambda, out, &mut self.scratch())
            }
        }
    }

    /// [`FastNet::predict_x1`] on caller-owned scratch (e.g. one per thread).
    pub fn predict_x1_with(
        &self,
        cond: &FastCond,
        xn: &[f32],
        lambda: f32,
        out: &mut [f32],
        s: &mut FastScratch,
    ) -> Result<()> {
        let (d, t) = (self.d, self.t);
        let len = self.state_len();
        if xn.len() != len || out.len() != len {
            return Err(FlowNetError::Input(format!(
                "flow state has {} values and output {}, expected {len}",
                xn.len(),
                out.len()
            )));
        }
        if !lambda.is_finite() || !xn.iter().all(|v| v.is_finite()) {
            return Err(FlowNetError::Input("flow state or λ not finite".into()));
        }
        if cond.n != self.n_cond
            || cond.kv.len() != self.blocks.len()
            || cond.traj_bias.len() != t * d
            || cond.adapter.is_some() != self.adapter.is_some()
        {
            return Err(FlowNetError::Input(
                "condition was computed by a different network".into(),
            ));
        }
        s.fit(self);
        // Time embedding MLP([sin λω, cos λω]).
        let nf = self.freqs.len();
        for (i, w) in self.freqs.iter().enumerate() {
            let a = lambda * w;
            s.tin[i] = a.sin();
            s.tin[nf + i] = a.cos();
        }
        self.time.fwd(1, &s.tin, &mut s.tf, &mut s.temb, false);
        // H0 = E_x(x) + E_pos + E_t(λ) + E_ref(prior), in candle's summation order.
        self.traj_in.fwd(t, xn, &mut s.h, false);
        for (r, h) in s.h.chunks_exact_mut(d).enumerate() {
            let pos = &self.traj_pos[r * d..(r + 1) * d];
            let bias = &cond.traj_bias[r * d..(r + 1) * d];
            for (((h, p), e), b) in h.iter_mut().zip(pos).zip(&s.temb).zip(bias) {
                *h = *h + p + e + b;
            }
        }
        for (b, kv) in self.blocks.iter().zip(&cond.kv) {
            b.ln1.fwd(t, &s.h, &mut s.x);
            b.qkv.fwd(t, &s.x, &mut s.qkv, false);
            let (q, k, v) = (&s.qkv[..], &s.qkv[d..], &s.qkv[2 * d..]);
            self.attend(
                t,
                t,
                (q, 3 * d),
                (k, 3 * d),
                (v, 3 * d),
                &mut s.s,
                &mut s.att,
            );
            b.so.fwd(t, &s.att, &mut s.h, true);

            b.ln2.fwd(t, &s.h, &mut s.x);
            self.cross_attend(t, self.n_cond, &b.xa, kv, s);
            b.xa.o.fwd(t, &s.att, &mut s.h, true);

            b.ln3.fwd(t, &s.h, &mut s.x);
            b.ff.fwd(t, &s.x, &mut s.f, &mut s.h, true);
        }
        if let (Some(a), Some((kv, na, scale))) = (&self.adapter, &cond.adapter) {
            a.ln_h.fwd(t, &s.h, &mut s.x);
            self.cross_attend(t, *na, &a.xa, kv, s);
            a.xa.o.fwd(t, &s.att, &mut s.r, false);
            let hid = &mut s.f[..t * a.down.o];
            a.down.fwd(t, &s.r, hid, false);
            kern::gelu(hid);
            a.up.fwd(t, hid, &mut s.x, false);
            s.h.iter_mut().zip(&s.x).for_each(|(h, r)| *h += r * scale);
        }
        self.ln_f.fwd(t, &s.h, &mut s.x);
        self.head.fwd(t, &s.x, out, false);
        let k = match self.variant {
            Variant::Vpred => 1.0 - lambda,
            _ => 1.0,
        };
        out.iter_mut().zip(xn).for_each(|(o, x)| *o = x + *o * k);
        if !out.iter().all(|v| v.is_finite()) {
            return Err(FlowNetError::Input(
                "network produced a non-finite output".into(),
            ));
        }
        Ok(())
    }

    /// Multi-head attention core: `o[t, d] = concat_h softmax(q_h k_hᵀ / √dh) v_h` for queries
    /// `q[t]` and `n` keys/values, each given as (buffer, row stride) with heads as column slices.
    #[allow(clippy::too_many_arguments)]
    /// Cross-attention of the `t` normalised rows in `s.x` over `n` conditioning tokens whose keys and
    /// values `kv` holds interleaved (row stride 2·d): the query projection, then attention into `s.att`
    /// (the caller applies the output projection where its result goes).
    fn cross_attend(&self, t: usize, n: usize, xa: &Cross, kv: &[f32], s: &mut FastScratch) {
        let d = self.d;
        xa.q.fwd(t, &s.x, &mut s.qkv, false);
        self.attend(t, n, (&s.qkv, d), (&kv[..], 2 * d), (&kv[d..], 2 * d), &mut s.s, &mut s.att);
    }

    fn attend(
        &self,
        t: usize,
        n: usize,
        (q, ldq): (&[f32], usize),
        (k, ldk): (&[f32], usize),
        (v, ldv): (&[f32], usize),
        s: &mut [f32],
        o: &mut [f32],
    ) {
        let dh = self.d / self.heads;
        let scale = 1.0 / (dh as f32).sqrt();
        let s = &mut s[..t * n];
        for h in 0..self.heads {
            let c = h * dh;
            // Scores transposed, [n keys, t queries]: the softmax over keys then runs down the
            // columns, one vector op per key, instead of horizontal reductions along short rows.
            let (kh, qt) = (View::rows(&k[c..], ldk), View::t(&q[c..], ldq));
            mm(n, t, dh, s, t, false, kh, qt, scale);
            kern::softmax_cols(t, s);
            // Writes only this head's columns of `o`.
            let (p, vh) = (View::t(s, t), View::rows(&v[c..], ldv));
            mm(t, dh, n, &mut o[c..], self.d, false, p, vh, 1.0);
        }
    }
}

/// Mean of the rows of a `[rows, d]` block.
fn mean_rows(x: &[f32], d: usize) -> Vec<f32> {
    let rows = x.len() / d;
    let mut m = vec![0f32; d];
    for r in x.chunks_exact(d) {
        m.iter_mut().zip(r).for_each(|(m, v)| *m += v);
    }
    let inv = 1.0 / rows.max(1) as f32;
    m.iter_mut().for_each(|m| *m *= inv);
    m
}

/// Element-wise kernels: plain loops shaped to auto-vectorise, each compiled for AVX-512, AVX2 and
/// baseline x86-64 by [`fafp_kernels::multiversion`] (bit-identical results on every path).
mod kern {
    use fafp_kernels::multiversion;

    const LANES: usize = 16;

    /// erf to |error| < 5e-7 (rational minimax on [-4, 4], as in Eigen / XLA; |erf| rounds to 1
    /// beyond). Vectorises, unlike libm's branchy `erff`.
    #[inline(always)]
    pub(super) fn erf(x: f32) -> f32 {
        let x = x.clamp(-4.0, 4.0);
        let x2 = x * x;
        let p = -2.726_142_3e-10_f32;
        let p = p * x2 + 2.770_681_4e-8;
        let p = p * x2 + -2.101_024e-6;
        let p = p * x2 + -5.692_506_4e-5;
        let p = p * x2 + -7.349_906_3e-4;
        let p = p * x2 + -2.954_6e-3;
        let p = p * x2 + -1.609_603_3e-2;
        let q = -1.456_607_2e-5_f32;
        let q = q * x2 + -2.133_740_6e-4;
        let q = q * x2 + -1.682_827e-3;
        let q = q * x2 + -7.373_329e-3;
        let q = q * x2 + -1.426_473_9e-2;
        x * p / q
    }

    /// eˣ (Cephes `expf`: 2ⁿ·p(r), |r| ≤ ln2/2, ~1 ulp), inputs clamped to [-87, 88].
    #[inline(always)]
    pub(super) fn exp(x: f32) -> f32 {
        // Adding 1.5·2²³ rounds to an integer that then sits in the low mantissa bits.
        const MAGIC: f32 = 12_582_912.0;
        let x = x.clamp(-87.0, 88.0);
        let t = x * std::f32::consts::LOG2_E + MAGIC;
        let n = t - MAGIC;
        let r = x - n * 0.693_359_4 - n * -2.121_944_4e-4;
        let p = 1.987_569_1e-4_f32;
        let p = p * r + 1.398_199_9e-3;
        let p = p * r + 8.333_452e-3;
        let p = p * r + 4.166_579_6e-2;
        let p = p * r + 1.666_666_5e-1;
        let p = p * r + 0.5;
        let p = p * r * r + r + 1.0;
        let e = (t.to_bits() as i32 - MAGIC.to_bits() as i32 + 127) << 23;
        p * f32::from_bits(e as u32)
    }

    /// Lane-parallel sum (a serial float sum does not vectorise).
    #[inline(always)]
    fn sum(x: &[f32]) -> f32 {
        let mut acc = [0f32; LANES];
        let mut it = x.chunks_exact(LANES);
        for c in &mut it {
            acc.iter_mut().zip(c).for_each(|(a, v)| *a += v);
        }
        it.remainder().iter().sum::<f32>() + acc.iter().sum::<f32>()
    }

    #[inline(always)]
    fn gelu_body(x: &mut [f32]) {
        for v in x {
            *v = (erf(*v * std::f32::consts::FRAC_1_SQRT_2) + 1.0) * 0.5 * *v;
        }
    }

    /// Softmax down each column of the row-major `[_, t]` matrix `s`, LANES columns at a time.
    #[inline(always)]
    fn softmax_cols_body(t: usize, s: &mut [f32]) {
        let mut c0 = 0;
        while c0 < t {
            let w = LANES.min(t - c0);
            let mut m = [f32::NEG_INFINITY; LANES];
            for row in s.chunks_exact(t) {
                let row = &row[c0..c0 + w];
                m.iter_mut()
                    .zip(row)
                    .for_each(|(m, &v)| *m = if v > *m { v } else { *m });
            }
            let mut z = [0f32; LANES];
            for row in s.chunks_exact_mut(t) {
                let row = &mut row[c0..c0 + w];
                for ((v, m), z) in row.iter_mut().zip(&m).zip(&mut z) {
                    *v = exp(*v - m);
                    *z += *v;
                }
            }
            let inv = z.map(|z| 1.0 / z);
            for row in s.chunks_exact_mut(t) {
                let row = &mut row[c0..c0 + w];
                row.iter_mut().zip(&inv).for_each(|(v, i)| *v *= i);
            }
            c0 += w;
        }
    }

    /// Two-pass layer norm (eps 1e-5) of `rows` rows of width `w.len()`.
    #[inline(always)]
    fn layer_norm_body(rows: usize, x: &[f32], y: &mut [f32], w: &[f32], b: &[f32]) {
        let d = w.len();
        for (xr, yr) in x.chunks_exact(d).zip(y.chunks_exact_mut(d)).take(rows) {
            let mean = sum(xr) / d as f32;
            for (y, x) in yr.iter_mut().zip(xr) {
                *y = x - mean;
            }
            let mut acc = [0f32; LANES];
            let mut it = yr.chunks_exact(LANES);
            for c in &mut it {
                acc.iter_mut().zip(c).for_each(|(a, v)| *a += v * v);
            }
            let ss = it.remainder().iter().map(|v| v * v).sum::<f32>() + acc.iter().sum::<f32>();
            let inv = 1.0 / (ss / d as f32 + 1e-5).sqrt();
            for ((y, w), b) in yr.iter_mut().zip(w).zip(b) {
                *y = *y * inv * w + b;
            }
        }
    }

    multiversion!(
        /// In-place erf-GELU, x·(1 + erf(x/√2))/2.
        pub(super) gelu => gelu_body(x: &mut [f32])
    );
    multiversion!(
        /// In-place softmax down each column of a row-major matrix with `t` columns.
        pub(super) softmax_cols => softmax_cols_body(t: usize, s: &mut [f32])
    );
    multiversion!(
        /// `y = LN(x)·w + b` row-wise.
        pub(super) layer_norm => layer_norm_body(rows: usize, x: &[f32], y: &mut [f32], w: &[f32], b: &[f32])
    );
}

#[cfg(test)]
mod tests {
    use super::kern;

    #[test]
    fn erf_matches_f64_reference() {
        let mut worst = 0f64;
        for i in -600_000..=600_000 {
            let x = i as f32 * 1e-5;
            let e = (kern::erf(x) as f64 - erf_f64(x as f64)).abs();
            worst = worst.max(e);
        }
        assert!(worst < 1e-6, "max |erf error| {worst:e}");
    }

    #[test]
    fn exp_is_within_a_few_ulp() {
        // Softmax only feeds x ≤ 0; below the clamp the result stays tiny and positive.
        assert!(kern::exp(-1e4) > 0.0 && kern::exp(-1e4) < 1e-37);
        for i in -86_000..=2_000 {
            let x = i as f32 * 1e-3;
            let (a, b) = (kern::exp(x) as f64, (x as f64).exp());
            assert!(((a - b) / b).abs() < 3e-7, "exp({x}) = {a}, want {b}");
        }
    }

    /// erf in f64 by its Taylor series (|x| ≤ 3) or the continued fraction of erfc.
    fn erf_f64(x: f64) -> f64 {
        let a = x.abs();
        let r = if a < 3.0 {
            let (mut term, mut sum, mut k) = (a, a, 0.0);
            while term.abs() > 1e-17 * sum.abs() {
                k += 1.0;
                term *= -a * a / k;
                sum += term / (2.0 * k + 1.0);
            }
            sum * 2.0 / std::f64::consts::PI.sqrt()
        } else {
            // erfc = e^{-a²}/√π · 1/(a + ½/(a + 1/(a + 3/2/(a + …)))), evaluated bottom-up.
            let mut f = a;
            for n in (1..60).rev() {
                f = a + (n as f64 / 2.0) / f;
            }
            1.0 - (-a * a).exp() / (std::f64::consts::PI.sqrt() * f)
        };
        r.copysign(x)
    }
}
