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

/// The right operand of [`mm_panels`], packed once: column panels of [`NR`] columns, each `[p][NR]`
/// contiguous (zero past column n), so the kernel streams it in order. Pack a weight matrix at load.
#[derive(Clone, Debug)]
pub struct Panels {
    data: Vec<f32>,
    k: usize,
    n: usize,
}

impl Panels {
    /// `b` as a k × n matrix.
    pub fn new(b: View, k: usize, n: usize) -> Panels {
        let mut p = Panels { data: Vec::new(), k: 0, n: 0 };
        p.repack(b, k, n);
        p
    }

    fn repack(&mut self, b: View, k: usize, n: usize) {
        assert!(k > 0 && n > 0 && b.fits(k, n), "operand too short");
        (self.k, self.n) = (k, n);
        self.data.clear();
        self.data.resize(n.div_ceil(NR) * k * NR, 0.0);
        for (jp, panel) in self.data.chunks_exact_mut(k * NR).enumerate() {
            let j0 = jp * NR;
            let nr = (n - j0).min(NR);
            for (p, row) in panel.chunks_exact_mut(NR).enumerate() {
                if b.cs == 1 {
                    row[..nr].copy_from_slice(&b.v[p * b.rs + j0..p * b.rs + j0 + nr]);
                } else {
                    for (j, d) in row[..nr].iter_mut().enumerate() {
                        *d = b.v[p * b.rs + (j0 + j) * b.cs];
                    }
                }
            }
        }
    }
}

/// `dst[m, n] = (acc ? dst : 0) + Σ_p (beta · a[m, p]) · b[p, n]`, dst row-major with row stride `ldd`.
///
/// Each sum runs in one fixed order, s ← fma(beta·a[i, p], b[p, j], s) for p = 0, 1, …, k−1, vectorised
/// only across independent output columns, so the result is bit-identical on every CPU whatever its
/// vector width. A blocked `gemm` picks its kernel and blocking from the CPU (AVX-512 or AVX2, cache
/// sizes) and so rounds differently on different machines: in closed loop that made one benchmark
/// command give different episodes on two machines. `b` is packed on every call; a constant `b` (a
/// weight) is better packed once into [`Panels`] for [`mm_panels`].
#[allow(clippy::too_many_arguments)]
pub fn mm(m: usize, n: usize, k: usize, dst: &mut [f32], ldd: usize, acc: bool, a: View, b: View, beta: f32) {
    if m == 0 || n == 0 {
        return;
    }
    SCRATCH.with(|s| {
        let (apack, bpack) = &mut *s.borrow_mut();
        bpack.repack(b, k, n);
        mm_with(m, dst, ldd, acc, a, bpack, beta, apack);
    });
}

/// [`mm`] with `b` packed beforehand.
pub fn mm_panels(m: usize, dst: &mut [f32], ldd: usize, acc: bool, a: View, b: &Panels, beta: f32) {
    if m == 0 {
        return;
    }
    SCRATCH.with(|s| mm_with(m, dst, ldd, acc, a, b, beta, &mut s.borrow_mut().0));
}

#[allow(clippy::too_many_arguments)]
fn mm_with(m: usize, dst: &mut [f32], ldd: usize, acc: bool, a: View, b: &Panels, beta: f32, apack: &mut Vec<f32>) {
    let (k, n) = (b.k, b.n);
    // Internal invariants: a failure is a bug in the caller, never bad input.
    assert!(k > 0, "empty inner dimension");
    assert!(m == 1 || ldd >= n, "dst rows overlap");
    assert!(dst.len() >= (m - 1) * ldd + n, "dst too short");
    assert!(a.fits(m, k), "operand too short");
    // One row: its stride is never used.
    let ldd = if m == 1 { n } else { ldd };
    // Row-major a is read in place (1·x = x exactly); otherwise packed row-major with beta applied.
    let (av, lda) = if a.cs == 1 && beta == 1.0 {
        (a.v, if m == 1 { k } else { a.rs })
    } else {
        apack.clear();
        apack.extend((0..m).flat_map(|i| (0..k).map(move |p| beta * a.v[i * a.rs + p * a.cs])));
        (&apack[..], k)
    };
    assert!(av.len() >= (m - 1) * lda + k, "operand too short");
    mm_kernel(m, n, k, dst, ldd, acc, av, lda, &b.data);
}

thread_local! {
    /// [`mm`]'s packed operands (a when strided or scaled, b), reused so nothing allocates per
    /// sampling step after the first.
    static SCRATCH: std::cell::RefCell<(Vec<f32>, Panels)> = const { std::cell::RefCell::new((Vec::new(), Panels { data: Vec::new(), k: 0, n: 0 })) };
}

/// `multiversion!(pub name => body(x: &mut [f32]))` defines `name`, which runs `body` (an
/// `#[inline(always)]` fn of plain loops shaped to auto-vectorise) compiled for AVX-512F+FMA, AVX2+FMA or
/// baseline x86-64, picked at run time; doc comments before `name` go onto it. Rust never contracts `a * b + c` into an FMA and `mul_add` is exactly rounded on every
/// path, so every version gives the same bits.
#[macro_export]
macro_rules! multiversion {
    ($(#[$doc:meta])* $vis:vis $name:ident => $body:ident($($arg:ident: $ty:ty),*)) => {
        $(#[$doc])*
        #[allow(clippy::too_many_arguments)]
        $vis fn $name($($arg: $ty),*) {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx512f,fma")]
                #[allow(clippy::too_many_arguments)]
                unsafe fn v4($($arg: $ty),*) {
                    $body($($arg),*)
                }
                #[target_feature(enable = "avx2,fma")]
                #[allow(clippy::too_many_arguments)]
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

/// Columns of one output tile (its sums live in registers), and of one [`Panels`] panel.
const NR: usize = 32;
/// Rows of one full output tile.
const MR: usize = 4;

/// [`mm`]'s kernel: `a` row-major with row stride `lda`, `panels` as [`Panels`] lays them out; per
/// column panel, tiles of [`MR`] rows (then 3, 2 or 1 for the rest) × [`NR`] columns, each element
/// summed over p = 0, 1, … in that order.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn mm_kernel_body(m: usize, n: usize, k: usize, dst: &mut [f32], ldd: usize, acc: bool, a: &[f32], lda: usize, panels: &[f32]) {
    // Column panels outermost: one panel of b (k × NR) stays in L1 across all row tiles.
    for (jp, bp) in panels.chunks_exact(k * NR).enumerate() {
        let out = Out { j0: jp * NR, nr: (n - jp * NR).min(NR), ldd, acc };
        let mut i0 = 0;
        while m - i0 >= MR {
            tile::<MR>(i0, k, a, lda, bp, dst, &out);
            i0 += MR;
        }
        match m - i0 {
            3 => tile::<3>(i0, k, a, lda, bp, dst, &out),
            2 => tile::<2>(i0, k, a, lda, bp, dst, &out),
            1 => tile::<1>(i0, k, a, lda, bp, dst, &out),
            _ => {}
        }
    }
}

/// Where a tile's sums go: columns j0..j0 + nr of dst (row stride ldd), added or stored.
struct Out {
    j0: usize,
    nr: usize,
    ldd: usize,
    acc: bool,
}

/// Rows i0..i0 + R of the output in one column panel `bp` (k × NR).
#[inline(always)]
fn tile<const R: usize>(i0: usize, k: usize, a: &[f32], lda: usize, bp: &[f32], dst: &mut [f32], o: &Out) {
    let rows: [&[f32]; R] = std::array::from_fn(|r| &a[(i0 + r) * lda..(i0 + r) * lda + k]);
    let bp = &bp[..k * NR];
    let mut sum = [[0f32; NR]; R];
    for p in 0..k {
        let b: &[f32; NR] = bp[p * NR..p * NR + NR].try_into().expect("NR columns");
        for (s, row) in sum.iter_mut().zip(&rows) {
            let c = row[p];
            for (s, x) in s.iter_mut().zip(b) {
                *s = c.mul_add(*x, *s);
            }
        }
    }
    for (r, s) in sum.iter().enumerate() {
        let y = &mut dst[(i0 + r) * o.ldd + o.j0..][..o.nr];
        if o.acc {
            y.iter_mut().zip(s).for_each(|(y, s)| *y += s);
        } else {
            y.copy_from_slice(&s[..o.nr]);
        }
    }
}

multiversion!(
    /// [`mm_kernel_body`] compiled for the CPU.
    mm_kernel => mm_kernel_body(m: usize, n: usize, k: usize, dst: &mut [f32], ldd: usize, acc: bool, a: &[f32], lda: usize, panels: &[f32])
);

#[cfg(test)]
mod tests {
    use super::{mm, mm_panels, Panels, View};

    /// Each element of `mm` is the p-ordered FMA sum (added onto dst when accumulating), whatever
    /// the operand layout and the vector width picked at run time: the same bits as a scalar loop.
    #[test]
    fn matmul_is_the_fixed_order_sum_bit_for_bit() {
        let mut seed = 7u32;
        let mut rnd = move || {
            seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (seed >> 8) as f32 / (1u32 << 24) as f32 - 0.5
        };
        for (m, n, k) in [(1, 5, 3), (2, 33, 7), (3, 64, 5), (4, 32, 16), (7, 45, 33), (64, 96, 128), (9, 16, 300)] {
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
                let at: Vec<f32> = (0..k * m).map(|i| a[(i % m) * k + i / m]).collect(); // a transposed, [k, m]
                for (av, bv) in [(View::rows(&a, k), View::rows(&b, n)), (View::rows(&a, k), View::t(&bt, k)), (View::t(&at, m), View::rows(&b, n))] {
                    let mut got = init.clone();
                    mm(m, n, k, &mut got, n, acc, av, bv, beta);
                    assert!(got.iter().zip(&want).all(|(g, w)| g.to_bits() == w.to_bits()), "m {m} n {n} k {k} acc {acc} beta {beta}");
                    let mut got = init.clone();
                    mm_panels(m, &mut got, n, acc, av, &Panels::new(bv, k, n), beta);
                    assert!(got.iter().zip(&want).all(|(g, w)| g.to_bits() == w.to_bits()), "panels: m {m} n {n} k {k} acc {acc} beta {beta}");
                }
            }
        }
    }

    /// The baseline body (what a CPU without AVX2/FMA runs: `mul_add` through software fmaf) gives
    /// the same bits as the version picked at run time.
    #[test]
    fn baseline_body_matches_the_dispatched_kernel() {
        let (m, n, k) = (6usize, 40usize, 70usize);
        let a: Vec<f32> = (0..m * k).map(|i| ((i * 37 % 101) as f32 - 50.0) * 0.013).collect();
        let b: Vec<f32> = (0..k * n).map(|i| ((i * 53 % 97) as f32 - 48.0) * 0.021).collect();
        let p = Panels::new(View::rows(&b, n), k, n);
        let (mut base, mut picked) = (vec![0f32; m * n], vec![0f32; m * n]);
        super::mm_kernel_body(m, n, k, &mut base, n, false, &a, k, &p.data);
        super::mm_kernel(m, n, k, &mut picked, n, false, &a, k, &p.data);
        assert!(base.iter().zip(&picked).all(|(a, b)| a.to_bits() == b.to_bits()));
    }
}
