//! Fixed-order f32 kernels shared by the learned models (the flow planner's and the target
//! predictor's fast inference paths).
//!
//! [`mm`] sums every element of a matmul in one fixed order with exact FMAs, vectorised only across
//! independent output columns, so it gives the same bits on every x86-64 CPU whatever its vector
//! width. A closed loop amplifies a last-bit difference into different episodes, so a benchmark
//! command gives the same numbers on any machine only if every matmul of a replan rounds the same.
//! [`multiversion!`] compiles a plain-loop body for AVX-512 / AVX2 / baseline and picks at run time.

/// Strided read-only matrix: element (i, j) at `i·rs + j·cs`.
#[derive(Clone, Copy)]
pub struct View<'a> {
    v: &'a [f32],
    rs: usize,
    cs: usize,
}

impl<'a> View<'a> {
    pub fn rows(v: &'a [f32], ld: usize) -> Self {
        View { v, rs: ld, cs: 1 }
    }
    /// Transpose of the row-major matrix `v` with row stride `ld`.
    pub fn t(v: &'a [f32], ld: usize) -> Self {
        View { v, rs: 1, cs: ld }
    }
    fn fits(&self, rows: usize, cols: usize) -> bool {
        self.v.len() > (rows - 1) * self.rs + (cols - 1) * self.cs
    }
}

/// `dst[m, n] = (acc ? dst : 0) + Σ_p (beta · a[m, p]) · b[p, n]`, dst row-major with row stride `ldd`.
///
/// Each sum runs in one fixed order, s ← fma(beta·a[i, p], b[p, j], s) for p = 0, 1, …, k−1, vectorised
/// only across independent output columns, so the result is bit-identical on every CPU whatever its
/// vector width. A blocked `gemm` is about 1.6× as fast here, but picks its kernel and blocking from the
/// CPU (AVX-512 or AVX2, cache sizes) and so rounds differently on different machines: in closed loop
/// that made one benchmark command give different episodes on two machines.
#[allow(clippy::too_many_arguments)]
pub fn mm(
    m: usize,
    n: usize,
    k: usize,
    dst: &mut [f32],
    ldd: usize,
    acc: bool,
    a: View,
    b: View,
    beta: f32,
) {
    if m == 0 || n == 0 {
        return;
    }
    // Internal invariants: a failure is a bug in this module, never bad input.
    assert!(k > 0, "empty inner dimension");
    assert!(m == 1 || ldd >= n, "dst rows overlap");
    assert!(dst.len() >= (m - 1) * ldd + n, "dst too short");
    assert!(a.fits(m, k) && b.fits(k, n), "operand too short");
    // One row: its stride is never used.
    let ldd = if m == 1 { n } else { ldd };
    PACKED.with(|bufs| {
        let (apack, bpack) = &mut *bufs.borrow_mut();
        // a in panels of MR rows, [panel][p][row] with beta applied and missing rows zero, so the
        // kernel reads it contiguously.
        let mr = MR;
        apack.clear();
        apack.resize(m.div_ceil(mr) * k * mr, 0.0);
        for (i, row) in (0..m).map(|i| (i, i * a.rs)) {
            let panel = &mut apack[(i / mr) * k * mr + i % mr..];
            if a.cs == 1 {
                for (d, x) in panel.iter_mut().step_by(mr).zip(&a.v[row..row + k]) {
                    *d = beta * x;
                }
            } else {
                for (p, d) in panel.iter_mut().step_by(mr).take(k).enumerate() {
                    *d = beta * a.v[row + p * a.cs];
                }
            }
        }
        if b.cs == 1 {
            mm_rows(m, n, k, dst, ldd, acc, apack, b.v, b.rs);
        } else {
            // b with strided columns (a transposed operand): packed row-major.
            bpack.clear();
            bpack.resize(k * n, 0.0);
            for (p, row) in bpack.chunks_exact_mut(n).enumerate() {
                for (j, d) in row.iter_mut().enumerate() {
                    *d = b.v[p * b.rs + j * b.cs];
                }
            }
            mm_rows(m, n, k, dst, ldd, acc, apack, bpack, n);
        }
    });
}

thread_local! {
    /// [`mm`]'s packed operands (a, and b when strided), reused so nothing allocates per sampling
    /// step after the first.
    #[allow(clippy::type_complexity)]
    static PACKED: std::cell::RefCell<(Vec<f32>, Vec<f32>)> = const { std::cell::RefCell::new((Vec::new(), Vec::new())) };
}

/// `multiversion!(pub name => body(x: &mut [f32]))` defines `name`, which runs `body` (an
/// `#[inline(always)]` fn of plain loops shaped to auto-vectorise) compiled for AVX-512F+FMA, AVX2+FMA or
/// baseline x86-64, picked at run time; doc comments before `name` go onto it. Rust never contracts `a * b + c` into an FMA and `mul_add` is exactly rounded on every
/// path, so every version gives the same bits.
#[macro_export]
macro_rules! multiversion {
    ($(#[$doc:meta])* $vis:vis $name:ident => $body:ident($($arg:ident: $ty:ty),*)) => {
        $(#[$doc])*
        $vis fn $name($($arg: $ty),*) {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx512f,fma")]
                unsafe fn v4($($arg: $ty),*) {
                    $body($($arg),*)
                }
                #[target_feature(enable = "avx2,fma")]
                unsafe fn v3($($arg: $ty),*) {
                    $body($($arg),*)
                }
                // SAFETY: each is called only on a CPU with the features it is compiled for.
                if std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("fma") {
                    return unsafe { v4($($arg),*) };
                }
                if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
                    return unsafe { v3($($arg),*) };
                }
            }
            $body($($arg),*)
        }
    };
}

/// Columns of one output tile of [`mm_rows_body`] (its sums live in registers).
const NR: usize = 32;
/// Rows of one output tile of [`mm_rows_body`], and of one panel of its packed `a`.
const MR: usize = 4;

/// [`mm`]'s kernel: `a` packed by [`mm`] (panels of [`MR`] rows, `[p][row]`, beta
/// applied), `b` with contiguous rows (row `p` at `b[p·ldb..p·ldb + n]`); tiles of [`MR`] rows ×
/// [`NR`] columns, each element summed over p = 0, 1, … in that order.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn mm_rows_body(m: usize, n: usize, k: usize, dst: &mut [f32], ldd: usize, acc: bool, apack: &[f32], b: &[f32], ldb: usize) {
    // Column panels outermost: one panel of b (k × NR) stays in L1 across all row panels.
    for j0 in (0..n).step_by(NR) {
        let nr = (n - j0).min(NR);
        for (panel, ap) in apack.chunks_exact(k * MR).enumerate() {
            let i0 = panel * MR;
            let mr = (m - i0).min(MR);
            let mut sum = [[0f32; NR]; MR];
            if nr == NR {
                for (p, c) in ap.chunks_exact(MR).enumerate() {
                    let bp: &[f32; NR] = b[p * ldb + j0..p * ldb + j0 + NR].try_into().expect("NR columns");
                    for (s, c) in sum.iter_mut().zip(c) {
                        for (s, x) in s.iter_mut().zip(bp) {
                            *s = c.mul_add(*x, *s);
                        }
                    }
                }
            } else {
                for (p, c) in ap.chunks_exact(MR).enumerate() {
                    let bp = &b[p * ldb + j0..p * ldb + j0 + nr];
                    for (s, c) in sum.iter_mut().zip(c) {
                        for (s, x) in s.iter_mut().zip(bp) {
                            *s = c.mul_add(*x, *s);
                        }
                    }
                }
            }
            for (r, s) in sum.iter().enumerate().take(mr) {
                let y = &mut dst[(i0 + r) * ldd + j0..][..nr];
                if acc {
                    y.iter_mut().zip(s).for_each(|(y, s)| *y += s);
                } else {
                    y.copy_from_slice(&s[..nr]);
                }
            }
        }
    }
}

multiversion!(
    /// The fixed-order matmul of [`mm`] on a `b` with contiguous rows.
    mm_rows => mm_rows_body(m: usize, n: usize, k: usize, dst: &mut [f32], ldd: usize, acc: bool, apack: &[f32], b: &[f32], ldb: usize)
);

#[cfg(test)]
mod tests {
    use super::{mm, View};

    /// Each element of `mm` is the p-ordered FMA sum (added onto dst when accumulating), whatever
    /// the operand layout and the vector width picked at run time: the same bits as a scalar loop.
    #[test]
    fn matmul_is_the_fixed_order_sum_bit_for_bit() {
        let mut seed = 7u32;
        let mut rnd = move || {
            seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (seed >> 8) as f32 / (1u32 << 24) as f32 - 0.5
        };
        for (m, n, k) in [(1, 5, 3), (4, 32, 16), (7, 45, 33), (64, 96, 128), (9, 16, 300)] {
            let a: Vec<f32> = (0..m * k).map(|_| rnd()).collect();
            let bt: Vec<f32> = (0..n * k).map(|_| rnd()).collect(); // b transposed, [n, k]
            let b: Vec<f32> = (0..k * n).map(|i| bt[(i % n) * k + i / n]).collect(); // [k, n]
            let init: Vec<f32> = (0..m * n).map(|_| rnd()).collect();
            for (acc, beta) in [(false, 1.0), (true, 1.0), (false, 0.25)] {
                let want: Vec<f32> = (0..m * n)
                    .map(|e| {
                        let (i, j) = (e / n, e % n);
                        let s = (0..k).fold(0f32, |s, p| (beta * a[i * k + p]).mul_add(b[p * n + j], s));
                        if acc { init[e] + s } else { s }
                    })
                    .collect();
                for bv in [View::rows(&b, n), View::t(&bt, k)] {
                    let mut got = init.clone();
                    mm(m, n, k, &mut got, n, acc, View::rows(&a, k), bv, beta);
                    assert!(got.iter().zip(&want).all(|(g, w)| g.to_bits() == w.to_bits()), "m {m} n {n} k {k} acc {acc} beta {beta}");
                }
            }
        }
    }

    /// The baseline body (what a CPU without AVX2/FMA runs: `mul_add` through software fmaf) gives
    /// the same bits as the version picked at run time.
    #[test]
    fn baseline_body_matches_the_dispatched_kernel() {
        let (m, n, k) = (6usize, 40usize, 70usize);
        let apack: Vec<f32> = (0..m.div_ceil(super::MR) * k * super::MR).map(|i| ((i * 37 % 101) as f32 - 50.0) * 0.013).collect();
        let b: Vec<f32> = (0..k * n).map(|i| ((i * 53 % 97) as f32 - 48.0) * 0.021).collect();
        let (mut base, mut picked) = (vec![0f32; m * n], vec![0f32; m * n]);
        super::mm_rows_body(m, n, k, &mut base, n, false, &apack, &b, n);
        super::mm_rows(m, n, k, &mut picked, n, false, &apack, &b, n);
        assert!(base.iter().zip(&picked).all(|(a, b)| a.to_bits() == b.to_bits()));
    }
}
