//! Dense Cholesky factorisation and triangular solves on row-major storage, for the normal
//! matrices of [`super::kkt`] (tens to a couple of hundred rows).
//!
//! Why our own: on matrices of 61 rows nalgebra's generic column operations (a view and a
//! bounds-checked `axpy` per column pair, and an adjoint solve by strided dot products) cost
//! about six instructions per multiply-add; here every inner loop is a dot product over
//! contiguous row prefixes of the row-major lower factor `L` (`H = L Lᵀ`, whose upper triangle
//! is neither read nor written), starting where the rows' envelopes do, and runs on AVX2 and FMA
//! where the CPU has them. (An outer-product form with `axpy`s along the rows cost a third more on
//! paper10: its inner loops are as short and twice as many.)

/// `a · b` over the shorter length, with four accumulators (the products summed in a fixed
/// order, so the result does not depend on the caller); with AVX2 and FMA where the CPU has them
/// (fused multiply-adds: the last bits differ from the portable sum).
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if fma::available() {
        // SAFETY: the CPU has AVX2 and FMA (checked at run time).
        return unsafe { fma::dot(a, b) };
    }
    dot_portable(a, b)
}

/// [`dot`] in baseline x86-64 (SSE2) or any other target's instructions.
#[inline(always)]
fn dot_portable(a: &[f64], b: &[f64]) -> f64 {
    let len = a.len().min(b.len());
    let (a, b) = (&a[..len], &b[..len]);
    let mut acc = [0.0; 4];
    let mut ca = a.chunks_exact(4);
    let mut cb = b.chunks_exact(4);
    for (x, y) in (&mut ca).zip(&mut cb) {
        acc[0] += x[0] * y[0];
        acc[1] += x[1] * y[1];
        acc[2] += x[2] * y[2];
        acc[3] += x[3] * y[3];
    }
    let mut tail = 0.0;
    for (x, y) in ca.remainder().iter().zip(cb.remainder()) {
        tail += x * y;
    }
    (acc[0] + acc[2]) + (acc[1] + acc[3]) + tail
}

/// The runs `[from, to)` of `row` that hold its nonzero entries, in order, each starting and
/// ending on a nonzero, with gaps of fewer than `gap` zeros kept inside a run: `gap` 1 gives the
/// maximal runs of consecutive nonzeros, `row.len()` the one span from the first to the last.
pub fn nonzero_runs(row: &[f64], gap: usize) -> impl Iterator<Item = (usize, usize)> + '_ {
    let mut j = 0;
    std::iter::from_fn(move || {
        let from = j + row[j..].iter().position(|v| *v != 0.0)?;
        if from + gap >= row.len() {
            // Every later nonzero joins this run: its end is the last nonzero.
            j = row.iter().rposition(|v| *v != 0.0).unwrap_or(from) + 1;
            return Some((from, j));
        }
        let (mut to, mut at) = (from + 1, from + 1);
        while at < row.len() && at < to + gap {
            if row[at] != 0.0 {
                to = at + 1;
            }
            at += 1;
        }
        j = to;
        Some((from, to))
    })
}

/// Factors the symmetric `n × n` matrix in `a` (row-major; its lower triangle is read) in place
/// into its lower Cholesky factor `L` (`a = L Lᵀ`), row by row
/// (`L_ij = (a_ij − L_i,<j · L_j,<j) / L_jj`, dot products of contiguous row prefixes), and
/// writes `1 / L_ii` to `inv_diag`. A row's entries before its first nonzero stay zero in `L`
/// (the factor keeps the matrix's envelope), so each dot product starts at the later of its two
/// rows' first nonzeros: the normal matrices' axis blocks couple only at a node's own entry
/// unless points between the nodes couple them. `first` is scratch space (`n` entries). `false`
/// where a pivot is not positive (the matrix is not positive definite to working precision);
/// `a` is then partly overwritten.
pub fn cholesky(a: &mut [f64], n: usize, inv_diag: &mut [f64], first: &mut [usize]) -> bool {
    #[cfg(target_arch = "x86_64")]
    if fma::available() {
        // SAFETY: as in `dot`.
        return unsafe { fma::cholesky(a, n, inv_diag, first) };
    }
    cholesky_with(a, n, inv_diag, first, dot_portable)
}

/// [`cholesky`] with the dot product `dot`.
#[inline(always)]
fn cholesky_with(
    a: &mut [f64],
    n: usize,
    inv_diag: &mut [f64],
    first: &mut [usize],
    dot: impl Fn(&[f64], &[f64]) -> f64,
) -> bool {
    debug_assert!(a.len() >= n * n && inv_diag.len() >= n && first.len() >= n);
    for i in 0..n {
        first[i] = a[i * n..i * n + i].iter().position(|v| *v != 0.0).unwrap_or(i);
    }
    for i in 0..n {
        let (done, rest) = a.split_at_mut(i * n);
        let row_i = &mut rest[..n];
        let fi = first[i];
        for j in fi..i {
            let f = fi.max(first[j]);
            row_i[j] = (row_i[j] - dot(&row_i[f..j], &done[j * n + f..j * n + j])) * inv_diag[j];
        }
        let pivot = row_i[i] - dot(&row_i[fi..i], &row_i[fi..i]);
        if !(pivot > 0.0 && pivot.is_finite()) {
            return false;
        }
        let d = pivot.sqrt();
        row_i[i] = d;
        inv_diag[i] = 1.0 / d;
    }
    true
}

/// `b ← L⁻¹ b` (forward substitution, by dot products along rows of `L`), `first` the rows'
/// first nonzero columns ([`cholesky`]'s). The entries before `b`'s first nonzero stay zero
/// and are skipped (a column of `Aᵀ` is nonzero on one airframe's variables only).
pub fn forward(l: &[f64], n: usize, inv_diag: &[f64], first: &[usize], b: &mut [f64]) {
    forward_skipping(l, n, inv_diag, first, b, false)
}

/// [`forward`], and with `skip` every later row whose own entry is zero and whose envelope starts
/// after the last nonzero solved so far is skipped too (its entry stays zero): a column of `Aᵀ`
/// or a separation row is nonzero on one or two airframes' variables and `σ`, and of a coupled
/// program's block-diagonal factor only those blocks and the rows after them that reach back
/// are solved. (Without `skip` the loop has no test: on a short, dense `b` it costs more than it
/// skips.)
pub fn forward_skipping(l: &[f64], n: usize, inv_diag: &[f64], first: &[usize], b: &mut [f64], skip: bool) {
    #[cfg(target_arch = "x86_64")]
    if fma::available() {
        // SAFETY: as in `dot`.
        return unsafe { fma::forward(l, n, inv_diag, first, b, skip) };
    }
    forward_with(l, n, inv_diag, first, b, skip, dot_portable)
}

/// [`forward_skipping`] with the dot product `dot`.
#[inline(always)]
fn forward_with(
    l: &[f64],
    n: usize,
    inv_diag: &[f64],
    first: &[usize],
    b: &mut [f64],
    skip: bool,
    dot: impl Fn(&[f64], &[f64]) -> f64,
) {
    let start = b[..n].iter().position(|v| *v != 0.0).unwrap_or(n);
    if !skip {
        for i in start..n {
            let f = first[i].max(start);
            b[i] = (b[i] - dot(&l[i * n + f..i * n + i], &b[f..i])) * inv_diag[i];
        }
        return;
    }
    let mut last = start;
    for i in start..n {
        if b[i] == 0.0 && first[i] > last {
            continue;
        }
        let f = first[i].max(start);
        b[i] = (b[i] - dot(&l[i * n + f..i * n + i], &b[f..i])) * inv_diag[i];
        if b[i] != 0.0 {
            last = i;
        }
    }
}

/// `b ← L⁻ᵀ b` (backward substitution, as an update of the entries above by each solved one, so
/// that it runs along rows of `L`, from their first nonzeros `first`).
pub fn backward(l: &[f64], n: usize, inv_diag: &[f64], first: &[usize], b: &mut [f64]) {
    for i in (0..n).rev() {
        let xi = b[i] * inv_diag[i];
        b[i] = xi;
        let f = first[i];
        for (bk, lik) in b[f..i].iter_mut().zip(&l[i * n + f..i * n + i]) {
            *bk -= lik * xi;
        }
    }
}

/// The kernels compiled for AVX2 and FMA, chosen at run time (the planner's binaries are built
/// for baseline x86-64, and this machine kind has both: a 256-bit fused multiply-add does four
/// of the factorisation's multiply-adds in one instruction where SSE2 needs four for two).
#[cfg(target_arch = "x86_64")]
mod fma {
    use std::arch::x86_64::*;

    /// Whether the CPU has AVX2 and FMA (cached by the standard library after the first call).
    #[inline]
    pub fn available() -> bool {
        is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")
    }

    /// [`super::dot`] with two 256-bit accumulators.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn dot(a: &[f64], b: &[f64]) -> f64 {
        let len = a.len().min(b.len());
        let (pa, pb) = (a.as_ptr(), b.as_ptr());
        let (mut acc0, mut acc1) = (_mm256_setzero_pd(), _mm256_setzero_pd());
        let mut i = 0;
        // SAFETY (loads): `i + 8 ≤ len` (`i + 4 ≤ len` below), both slices hold `len` entries.
        while i + 8 <= len {
            acc0 = _mm256_fmadd_pd(_mm256_loadu_pd(pa.add(i)), _mm256_loadu_pd(pb.add(i)), acc0);
            acc1 = _mm256_fmadd_pd(_mm256_loadu_pd(pa.add(i + 4)), _mm256_loadu_pd(pb.add(i + 4)), acc1);
            i += 8;
        }
        if i + 4 <= len {
            acc0 = _mm256_fmadd_pd(_mm256_loadu_pd(pa.add(i)), _mm256_loadu_pd(pb.add(i)), acc0);
            i += 4;
        }
        let acc = _mm256_add_pd(acc0, acc1);
        let pair = _mm_add_pd(_mm256_castpd256_pd128(acc), _mm256_extractf128_pd::<1>(acc));
        let mut sum = _mm_cvtsd_f64(_mm_add_sd(pair, _mm_unpackhi_pd(pair, pair)));
        while i < len {
            sum = a[i].mul_add(b[i], sum);
            i += 1;
        }
        sum
    }

    /// [`super::cholesky`] on these kernels.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn cholesky(a: &mut [f64], n: usize, inv_diag: &mut [f64], first: &mut [usize]) -> bool {
        // SAFETY: this function runs only where `dot`'s features are present.
        super::cholesky_with(a, n, inv_diag, first, |x, y| unsafe { dot(x, y) })
    }

    /// [`super::forward_skipping`] on these kernels.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn forward(l: &[f64], n: usize, inv_diag: &[f64], first: &[usize], b: &mut [f64], skip: bool) {
        // SAFETY: as in `cholesky`.
        super::forward_with(l, n, inv_diag, first, b, skip, |x, y| unsafe { dot(x, y) })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::prng::SplitMix64;
    use nalgebra::{DMatrix, DVector};

    /// A random symmetric positive definite matrix `B Bᵀ + n I / 10`, row-major.
    fn spd(rng: &mut SplitMix64, n: usize) -> Vec<f64> {
        let b: Vec<f64> = (0..n * n).map(|_| rng.uniform(-1.0, 1.0)).collect();
        let mut a = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                a[i * n + j] = (0..n).map(|k| b[i * n + k] * b[j * n + k]).sum::<f64>();
            }
            a[i * n + i] += 0.1 * n as f64;
        }
        a
    }

    /// The factor, and both solves, agree with nalgebra's Cholesky on random SPD matrices of the
    /// sizes the interior-point method meets (1-61 rows, and 200) to 1e-12 relative, and
    /// `L⁻ᵀ L⁻¹ b` solves `A x = b` to 1e-10.
    #[test]
    fn factor_and_solves_match_nalgebra() {
        let mut rng = SplitMix64::new(5);
        for &n in &[1usize, 2, 3, 4, 5, 7, 8, 14, 31, 61, 200] {
            let a = spd(&mut rng, n);
            let mut l = a.clone();
            let (mut inv, mut first) = (vec![0.0; n], vec![0; n]);
            assert!(cholesky(&mut l, n, &mut inv, &mut first), "n {n}");
            let reference = nalgebra::Cholesky::new(DMatrix::from_row_slice(n, n, &a)).expect("SPD");
            let lr = reference.l();
            let scale = lr.amax();
            for i in 0..n {
                for j in 0..=i {
                    let e = (l[i * n + j] - lr[(i, j)]).abs() / scale;
                    assert!(e < 1e-12, "n {n}: L[{i}][{j}] {} against {}", l[i * n + j], lr[(i, j)]);
                }
            }
            let b: Vec<f64> = (0..n).map(|_| rng.uniform(-1.0, 1.0)).collect();
            let mut x = b.clone();
            forward(&l, n, &inv, &first, &mut x);
            backward(&l, n, &inv, &first, &mut x);
            let xr = reference.solve(&DVector::from_column_slice(&b));
            for i in 0..n {
                let r: f64 = (0..n).map(|j| a[i * n + j] * x[j]).sum::<f64>() - b[i];
                assert!(r.abs() < 1e-10, "n {n}: residual {r} in row {i}");
                assert!((x[i] - xr[i]).abs() < 1e-10 * (1.0 + xr[i].abs()), "n {n}: x[{i}]");
            }
        }
    }

    /// The portable kernels, which run where the CPU lacks AVX2 or FMA, agree with those this
    /// CPU runs (the fused ones here if it has them) on random SPD matrices to 1e-12 relative,
    /// and their dot products on random vectors of every length up to 70 to 1e-14.
    #[test]
    fn portable_and_fused_kernels_agree() {
        let mut rng = SplitMix64::new(9);
        for len in 0..70 {
            let a: Vec<f64> = (0..len).map(|_| rng.uniform(-1.0, 1.0)).collect();
            let b: Vec<f64> = (0..len).map(|_| rng.uniform(-1.0, 1.0)).collect();
            let scale: f64 = a.iter().zip(&b).map(|(x, y)| (x * y).abs()).sum::<f64>().max(1e-300);
            assert!(
                (dot(&a, &b) - dot_portable(&a, &b)).abs() <= 1e-14 * scale,
                "length {len}"
            );
        }
        for &n in &[3usize, 17, 61, 190] {
            let a = spd(&mut rng, n);
            let (mut l1, mut l2) = (a.clone(), a.clone());
            let (mut inv1, mut inv2, mut first) = (vec![0.0; n], vec![0.0; n], vec![0; n]);
            assert!(cholesky(&mut l1, n, &mut inv1, &mut first));
            assert!(cholesky_with(&mut l2, n, &mut inv2, &mut first, dot_portable));
            let scale = l2.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
            for i in 0..n {
                for j in 0..=i {
                    assert!(
                        (l1[i * n + j] - l2[i * n + j]).abs() <= 1e-12 * scale,
                        "n {n}: L[{i}][{j}]"
                    );
                }
            }
            let b: Vec<f64> = (0..n).map(|_| rng.uniform(-1.0, 1.0)).collect();
            let (mut x1, mut x2) = (b.clone(), b.clone());
            forward(&l1, n, &inv1, &first, &mut x1);
            forward_with(&l2, n, &inv2, &first, &mut x2, false, dot_portable);
            for i in 0..n {
                assert!((x1[i] - x2[i]).abs() <= 1e-10 * (1.0 + x2[i].abs()), "n {n}: y[{i}]");
            }
        }
    }

    /// A block-diagonal SPD matrix with a dense last row and column (a coupled program's normal
    /// matrix: the airframes' blocks, then σ), whose factor keeps the envelope: it matches
    /// nalgebra's to 1e-12, and `L⁻ᵀ L⁻¹ b` solves the system to 1e-10.
    #[test]
    fn an_arrow_matrix_keeps_its_envelope() {
        let mut rng = SplitMix64::new(21);
        let (blocks, size) = (3, 12);
        let n = blocks * size + 1;
        let mut a = vec![0.0; n * n];
        for b in 0..blocks {
            let blk = spd(&mut rng, size);
            for i in 0..size {
                for j in 0..size {
                    a[(b * size + i) * n + b * size + j] = blk[i * size + j];
                }
            }
        }
        for j in 0..n - 1 {
            let v = rng.uniform(-0.3, 0.3);
            a[(n - 1) * n + j] = v;
            a[j * n + n - 1] = v;
        }
        a[(n - 1) * n + n - 1] = 10.0;
        let mut l = a.clone();
        let (mut inv, mut first) = (vec![0.0; n], vec![0; n]);
        assert!(cholesky(&mut l, n, &mut inv, &mut first));
        assert_eq!(first[size], size, "the second block's first row starts at its block");
        let lr = nalgebra::Cholesky::new(DMatrix::from_row_slice(n, n, &a))
            .expect("SPD")
            .l();
        for i in 0..n {
            for j in 0..=i {
                assert!((l[i * n + j] - lr[(i, j)]).abs() < 1e-12 * lr.amax(), "L[{i}][{j}]");
            }
        }
        let b: Vec<f64> = (0..n).map(|_| rng.uniform(-1.0, 1.0)).collect();
        let mut x = b.clone();
        forward(&l, n, &inv, &first, &mut x);
        backward(&l, n, &inv, &first, &mut x);
        for i in 0..n {
            let r: f64 = (0..n).map(|j| a[i * n + j] * x[j]).sum::<f64>() - b[i];
            assert!(r.abs() < 1e-10, "residual {r} in row {i}");
        }
        // A right-hand side on the middle block alone (the forward solve skips the last block's
        // rows): `L⁻¹ b` is nalgebra's, zero on the first and last blocks, nonzero on the last row.
        let mut b = vec![0.0; n];
        for v in &mut b[size..2 * size] {
            *v = rng.uniform(-1.0, 1.0);
        }
        let mut x = b.clone();
        forward_skipping(&l, n, &inv, &first, &mut x, true);
        let xr = lr
            .solve_lower_triangular(&DVector::from_column_slice(&b))
            .expect("nonsingular");
        for i in 0..n {
            assert!((x[i] - xr[i]).abs() < 1e-12 * (1.0 + xr[i].abs()), "L⁻¹ b at {i}");
        }
        assert!(x[..size].iter().chain(&x[2 * size..n - 1]).all(|v| *v == 0.0));
        assert!(x[n - 1] != 0.0);
    }

    /// A matrix that is not positive definite is refused: a negative pivot (an indefinite
    /// matrix), a zero one (singular), and a NaN entry.
    #[test]
    fn not_positive_definite_is_refused() {
        let (mut inv, mut first) = (vec![0.0; 2], vec![0; 2]);
        let mut indefinite = vec![1.0, 2.0, 2.0, 1.0];
        assert!(!cholesky(&mut indefinite, 2, &mut inv, &mut first));
        let mut singular = vec![1.0, 1.0, 1.0, 1.0];
        assert!(!cholesky(&mut singular, 2, &mut inv, &mut first));
        let mut nan = vec![1.0, 0.0, 0.0, f64::NAN];
        assert!(!cholesky(&mut nan, 2, &mut inv, &mut first));
    }

    /// `dot` sums every product, whatever the length's remainder by four.
    #[test]
    fn dot_covers_every_length() {
        for len in 0..13 {
            let a: Vec<f64> = (0..len).map(|i| (i + 1) as f64).collect();
            let b: Vec<f64> = (0..len).map(|i| 2.0 * i as f64 - 3.0).collect();
            let want: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
            assert_eq!(dot(&a, &b), want, "length {len}");
        }
    }
}
