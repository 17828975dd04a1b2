//! Dense Cholesky factorisation and triangular solves on row-major storage, for the normal
//! matrices of [`super::kkt`] (tens of rows).
//!
//! Why our own: on matrices of 61 rows nalgebra's generic column operations (a view and a
//! bounds-checked `axpy` per column pair, and an adjoint solve by strided dot products) cost
//! about six instructions per multiply-add; here every inner loop runs over a contiguous row
//! prefix of the row-major lower factor `L` (`H = L Lᵀ`), whose upper triangle is neither read
//! nor written. (An outer-product form with `axpy`s along the rows cost a third more on paper10:
//! its inner loops are as short and twice as many.)

/// `a · b` over the shorter length, with four accumulators (the products summed in a fixed
/// order, so the result does not depend on the caller).
#[inline]
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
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

/// Factors the symmetric `n × n` matrix in `a` (row-major; its lower triangle is read) in place
/// into its lower Cholesky factor `L` (`a = L Lᵀ`), row by row
/// (`L_ij = (a_ij − L_i,<j · L_j,<j) / L_jj`, dot products of contiguous row prefixes), and
/// writes `1 / L_ii` to `inv_diag`. `false` where a pivot is not positive (the matrix is not
/// positive definite to working precision); `a` is then partly overwritten.
pub fn cholesky(a: &mut [f64], n: usize, inv_diag: &mut [f64]) -> bool {
    debug_assert!(a.len() >= n * n && inv_diag.len() >= n);
    for i in 0..n {
        let (done, rest) = a.split_at_mut(i * n);
        let row_i = &mut rest[..n];
        for j in 0..i {
            row_i[j] = (row_i[j] - dot(&row_i[..j], &done[j * n..j * n + j])) * inv_diag[j];
        }
        let pivot = row_i[i] - dot(&row_i[..i], &row_i[..i]);
        if !(pivot > 0.0 && pivot.is_finite()) {
            return false;
        }
        let d = pivot.sqrt();
        row_i[i] = d;
        inv_diag[i] = 1.0 / d;
    }
    true
}

/// `b ← L⁻¹ b` (forward substitution, by dot products along rows of `L`). The entries before
/// `b`'s first nonzero stay zero and are skipped (a column of `Aᵀ` is nonzero on one airframe's
/// variables only).
pub fn forward(l: &[f64], n: usize, inv_diag: &[f64], b: &mut [f64]) {
    let first = b[..n].iter().position(|v| *v != 0.0).unwrap_or(n);
    for i in first..n {
        b[i] = (b[i] - dot(&l[i * n..i * n + i], &b[..i])) * inv_diag[i];
    }
}

/// `b ← L⁻ᵀ b` (backward substitution, as an update of the entries above by each solved one, so
/// that it runs along rows of `L`).
pub fn backward(l: &[f64], n: usize, inv_diag: &[f64], b: &mut [f64]) {
    for i in (0..n).rev() {
        let xi = b[i] * inv_diag[i];
        b[i] = xi;
        for (bk, lik) in b[..i].iter_mut().zip(&l[i * n..i * n + i]) {
            *bk -= lik * xi;
        }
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
            let mut inv = vec![0.0; n];
            assert!(cholesky(&mut l, n, &mut inv), "n {n}");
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
            forward(&l, n, &inv, &mut x);
            backward(&l, n, &inv, &mut x);
            let xr = reference.solve(&DVector::from_column_slice(&b));
            for i in 0..n {
                let r: f64 = (0..n).map(|j| a[i * n + j] * x[j]).sum::<f64>() - b[i];
                assert!(r.abs() < 1e-10, "n {n}: residual {r} in row {i}");
                assert!((x[i] - xr[i]).abs() < 1e-10 * (1.0 + xr[i].abs()), "n {n}: x[{i}]");
            }
        }
    }

    /// A matrix that is not positive definite is refused: a negative pivot (an indefinite
    /// matrix), a zero one (singular), and a NaN entry.
    #[test]
    fn not_positive_definite_is_refused() {
        let mut inv = vec![0.0; 2];
        let mut indefinite = vec![1.0, 2.0, 2.0, 1.0];
        assert!(!cholesky(&mut indefinite, 2, &mut inv));
        let mut singular = vec![1.0, 1.0, 1.0, 1.0];
        assert!(!cholesky(&mut singular, 2, &mut inv));
        let mut nan = vec![1.0, 0.0, 0.0, f64::NAN];
        assert!(!cholesky(&mut nan, 2, &mut inv));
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
