//! Chebyshev series of vector-valued polynomials on `[-1, 1]`: exact interpolation from values at
//! Chebyshev–Lobatto points, exact derivative and antiderivative, and evaluation without allocation.
//! (Trefethen, "Approximation Theory and Approximation Practice", ch. 3 and 19.) Written here rather
//! than taken from a crate: a trajectory needs the series' integral and four derivatives evaluated
//! together inside a control loop, a few dozen lines that no maintained crate offers in that form.

/// `Σ_n c_n T_n(x)`, each coefficient a `D`-vector.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Series<const D: usize> {
    c: Vec<[f64; D]>,
}

impl<const D: usize> Series<D> {
    /// The series of the polynomial of degree ≤ `n` through `f` at the `n + 1` Chebyshev–Lobatto
    /// points `cos(πj/n)`: exact when `f` is such a polynomial.
    pub(crate) fn interpolate(n: usize, f: impl Fn(f64) -> [f64; D]) -> Self {
        if n == 0 {
            return Self { c: vec![f(0.0)] };
        }
        let vals: Vec<[f64; D]> = (0..=n)
            .map(|j| f((std::f64::consts::PI * j as f64 / n as f64).cos()))
            .collect();
        let mut c = vec![[0.0; D]; n + 1];
        for (k, ck) in c.iter_mut().enumerate() {
            for (j, v) in vals.iter().enumerate() {
                let end = if j == 0 || j == n { 0.5 } else { 1.0 };
                let t = end * (std::f64::consts::PI * (j * k % (2 * n)) as f64 / n as f64).cos();
                for m in 0..D {
                    ck[m] += t * v[m];
                }
            }
            let s = if k == 0 || k == n {
                1.0 / n as f64
            } else {
                2.0 / n as f64
            };
            for m in 0..D {
                ck[m] *= s;
            }
        }
        Self { c }
    }

    /// Number of coefficients (degree + 1).
    pub(crate) fn len(&self) -> usize {
        self.c.len()
    }

    /// Coefficient `n` (zero beyond the degree).
    pub(crate) fn coef(&self, n: usize) -> [f64; D] {
        self.c.get(n).copied().unwrap_or([0.0; D])
    }

    /// The derivative `d/dx`: `c'_{n-1} = c'_{n+1} + 2n c_n`, `c'_0` halved.
    pub(crate) fn derivative(&self) -> Self {
        let n = self.c.len();
        if n <= 1 {
            return Self { c: vec![[0.0; D]] };
        }
        let mut d = vec![[0.0; D]; n + 1];
        for k in (1..n).rev() {
            for m in 0..D {
                d[k - 1][m] = d[k + 1][m] + 2.0 * k as f64 * self.c[k][m];
            }
        }
        for m in 0..D {
            d[0][m] *= 0.5;
        }
        d.truncate(n - 1);
        Self { c: d }
    }

    /// The antiderivative `F` with `F(-1) = at_minus_one`: `b_1 = c_0 - c_2/2`,
    /// `b_n = (c_{n-1} - c_{n+1}) / 2n` for `n ≥ 2`.
    pub(crate) fn integral(&self, at_minus_one: [f64; D]) -> Self {
        let n = self.c.len();
        let c = |k: usize| self.coef(k);
        let mut b = vec![[0.0; D]; n + 1];
        for k in 1..=n {
            let (lo, hi) = (c(k - 1), c(k + 1));
            for m in 0..D {
                b[k][m] = if k == 1 {
                    lo[m] - 0.5 * hi[m]
                } else {
                    (lo[m] - hi[m]) / (2.0 * k as f64)
                };
            }
        }
        // T_k(-1) = (-1)^k
        for m in 0..D {
            let s: f64 = (1..=n).map(|k| if k % 2 == 0 { b[k][m] } else { -b[k][m] }).sum();
            b[0][m] = at_minus_one[m] - s;
        }
        Self { c: b }
    }

    /// The series times `k`.
    pub(crate) fn scaled(mut self, k: f64) -> Self {
        for c in &mut self.c {
            for v in c.iter_mut() {
                *v *= k;
            }
        }
        self
    }

    /// Value at `x` (Clenshaw's recurrence).
    #[cfg(test)]
    pub(crate) fn eval(&self, x: f64) -> [f64; D] {
        let (mut b1, mut b2) = ([0.0; D], [0.0; D]);
        for c in self.c.iter().skip(1).rev() {
            let mut b = [0.0; D];
            for m in 0..D {
                b[m] = 2.0 * x * b1[m] - b2[m] + c[m];
            }
            b2 = b1;
            b1 = b;
        }
        let mut out = [0.0; D];
        for m in 0..D {
            out[m] = x * b1[m] - b2[m] + self.c[0][m];
        }
        out
    }
}

/// Several series evaluated together at one point: `T_n(x)` is computed once for all of them.
/// Coefficients are stored interleaved (`rows[n][q]` is coefficient n of series q) so that one pass
/// over `n` evaluates them all, without allocation.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Bundle<const D: usize, const Q: usize> {
    rows: Vec<[[f64; D]; Q]>,
}

impl<const D: usize, const Q: usize> Bundle<D, Q> {
    pub(crate) fn new(series: [&Series<D>; Q]) -> Self {
        let n = series.iter().map(|s| s.len()).max().unwrap_or(1);
        let rows = (0..n).map(|k| series.map(|s| s.coef(k))).collect();
        Self { rows }
    }

    /// The values of the first `q ≤ Q` series at `x ∈ [-1, 1]` (the others are left at zero).
    /// The forward recurrence `T_{n+1} = 2x T_n − T_{n−1}` is stable on `[-1, 1]`.
    pub(crate) fn eval(&self, x: f64, q: usize) -> [[f64; D]; Q] {
        let q = q.min(Q);
        let mut out = [[0.0; D]; Q];
        let (mut t_prev, mut t) = (1.0, x);
        for (k, row) in self.rows.iter().enumerate() {
            let tk = if k == 0 { 1.0 } else { t };
            for (o, r) in out.iter_mut().zip(row.iter()).take(q) {
                for m in 0..D {
                    o[m] += tk * r[m];
                }
            }
            if k >= 1 {
                let next = 2.0 * x * t - t_prev;
                t_prev = t;
                t = next;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(x: f64) -> f64 {
        1.0 - 2.0 * x + 0.5 * x.powi(3) - 0.25 * x.powi(8) + 0.1 * x.powi(11)
    }
    fn dp(x: f64) -> f64 {
        -2.0 + 1.5 * x * x - 2.0 * x.powi(7) + 1.1 * x.powi(10)
    }
    fn d2p(x: f64) -> f64 {
        3.0 * x - 14.0 * x.powi(6) + 11.0 * x.powi(9)
    }
    fn ip(x: f64) -> f64 {
        // ∫ p with value 0.7 at -1
        let f = |x: f64| x - x * x + 0.125 * x.powi(4) - x.powi(9) / 36.0 + 0.1 * x.powi(12) / 12.0;
        0.7 + f(x) - f(-1.0)
    }

    #[test]
    fn interpolates_differentiates_and_integrates_polynomials_exactly() {
        let s = Series::<2>::interpolate(11, |x| [p(x), 2.0 * p(x)]);
        let d = s.derivative();
        let dd = d.derivative();
        let i = s.integral([0.7, 1.4]);
        let b = Bundle::new([&i, &s, &d, &dd]);
        for &x in &[-1.0, -0.93, -0.4, 0.0, 0.17, 0.8, 1.0] {
            assert!((s.eval(x)[0] - p(x)).abs() < 1e-13, "value at {x}");
            assert!((d.eval(x)[0] - dp(x)).abs() < 1e-12, "derivative at {x}");
            assert!((dd.eval(x)[1] - 2.0 * d2p(x)).abs() < 1e-11, "second derivative at {x}");
            assert!((i.eval(x)[0] - ip(x)).abs() < 1e-13, "integral at {x}");
            let all = b.eval(x, 4);
            assert!((all[0][0] - ip(x)).abs() < 1e-13 && (all[1][0] - p(x)).abs() < 1e-13);
            assert!((all[2][1] - 2.0 * dp(x)).abs() < 1e-12 && (all[3][0] - d2p(x)).abs() < 1e-11);
            assert_eq!(b.eval(x, 2)[2], [0.0; 2]);
        }
        assert_eq!(i.len(), 13);
        assert_eq!(d.len(), 11);
        let c = Series::<1>::interpolate(0, |_| [3.0]);
        assert_eq!(c.derivative().eval(0.3), [0.0]);
        assert!((c.integral([1.0]).eval(1.0)[0] - 7.0).abs() < 1e-15);
        assert!((s.clone().scaled(2.0).eval(0.3)[0] - 2.0 * p(0.3)).abs() < 1e-13);
    }
}
