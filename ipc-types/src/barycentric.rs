//! Barycentric Lagrange interpolation (Berrut & Trefethen, SIAM Review 46, 2004).
//!
//! The Lagrange polynomial `X(τ) = Σ L_i(τ) X(τ_i)` of eq. 13 in the second ("true") barycentric form:
//! `X(τ) = Σ_j (w_j/(τ-τ_j)) X_j / Σ_j w_j/(τ-τ_j)` with `w_j = 1/Π_{k≠j}(τ_j-τ_k)`. Evaluating it costs
//! O(n) and allocates nothing, so an autopilot may call it inside its control loop.

/// Nodes and barycentric weights of one interpolant.
#[derive(Debug, Clone, PartialEq)]
pub struct Barycentric {
    x: Vec<f64>,
    w: Vec<f64>,
}

impl Barycentric {
    /// Weights for the distinct nodes `x`. Returns `None` if two nodes coincide, a node is not finite,
    /// or there are no nodes.
    pub fn new(x: &[f64]) -> Option<Self> {
        if x.is_empty() || x.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let mut w = vec![1.0; x.len()];
        for j in 0..x.len() {
            for k in 0..x.len() {
                if j != k {
                    let d = x[j] - x[k];
                    if d == 0.0 {
                        return None;
                    }
                    w[j] /= d;
                }
            }
        }
        // Scale so the largest weight is 1: the form is invariant to a common factor, and this keeps
        // the products far from overflow for large node counts.
        let wmax = w.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        for v in &mut w {
            *v /= wmax;
        }
        Some(Self { x: x.to_vec(), w })
    }

    /// The node `x` lies on, within `SNAP`. Closer than that the derivative formula loses digits to
    /// cancellation, while snapping changes the value by at most |p'|·SNAP.
    fn node_at(&self, x: f64) -> Option<usize> {
        const SNAP: f64 = 1e-10;
        self.x.iter().position(|&xi| (xi - x).abs() <= SNAP * (1.0 + xi.abs()))
    }

    /// The nodes.
    pub fn nodes(&self) -> &[f64] {
        &self.x
    }

    /// Value and first derivative at `x` of the interpolant through `(nodes[j], f[j])`, each value a
    /// `D`-vector. `f.len()` must equal the number of nodes.
    pub fn eval_with_derivative<const D: usize>(&self, x: f64, f: &[[f64; D]]) -> ([f64; D], [f64; D]) {
        debug_assert_eq!(f.len(), self.x.len());
        if let Some(i) = self.node_at(x) {
            // At a node: value is f_i, derivative by the differentiation-matrix row
            // p'(x_i) = Σ_{j≠i} (w_j/w_i) (f_j - f_i)/(x_i - x_j).
            let mut d = [0.0; D];
            for j in 0..self.x.len() {
                if j != i {
                    let c = (self.w[j] / self.w[i]) / (self.x[i] - self.x[j]);
                    for m in 0..D {
                        d[m] += c * (f[j][m] - f[i][m]);
                    }
                }
            }
            return (f[i], d);
        }
        let mut num = [0.0; D];
        let mut den = 0.0;
        for j in 0..self.x.len() {
            let c = self.w[j] / (x - self.x[j]);
            den += c;
            for m in 0..D {
                num[m] += c * f[j][m];
            }
        }
        let mut p = [0.0; D];
        for m in 0..D {
            p[m] = num[m] / den;
        }
        // p'(x) = Σ_j w_j (p(x) - f_j)/(x - x_j)² / Σ_j w_j/(x - x_j)  (Schneider & Werner 1986).
        let mut dnum = [0.0; D];
        for j in 0..self.x.len() {
            let dx = x - self.x[j];
            let c = self.w[j] / (dx * dx);
            for m in 0..D {
                dnum[m] += c * (p[m] - f[j][m]);
            }
        }
        let mut d = [0.0; D];
        for m in 0..D {
            d[m] = dnum[m] / den;
        }
        (p, d)
    }

    /// Values at `x` of the interpolants through `(nodes[j], f[j])` and `(nodes[j], g[j])`, each
    /// the same, bit for bit, as [`Barycentric::eval`] gives it; the terms `w_j/(x − x_j)` are
    /// computed once for both (a position and a velocity at one time: half the divisions).
    pub fn eval_pair<const D: usize>(&self, x: f64, f: &[[f64; D]], g: &[[f64; D]]) -> ([f64; D], [f64; D]) {
        if let Some(i) = self.node_at(x) {
            return (f[i], g[i]);
        }
        let (mut nf, mut ng) = ([0.0; D], [0.0; D]);
        let mut den = 0.0;
        for j in 0..self.x.len() {
            let c = self.w[j] / (x - self.x[j]);
            den += c;
            for m in 0..D {
                nf[m] += c * f[j][m];
                ng[m] += c * g[j][m];
            }
        }
        (nf.map(|v| v / den), ng.map(|v| v / den))
    }

    /// Value at `x` of the interpolant through `(nodes[j], f[j])`.
    pub fn eval<const D: usize>(&self, x: f64, f: &[[f64; D]]) -> [f64; D] {
        if let Some(i) = self.node_at(x) {
            return f[i];
        }
        let mut num = [0.0; D];
        let mut den = 0.0;
        for j in 0..self.x.len() {
            let c = self.w[j] / (x - self.x[j]);
            den += c;
            for m in 0..D {
                num[m] += c * f[j][m];
            }
        }
        let mut p = [0.0; D];
        for m in 0..D {
            p[m] = num[m] / den;
        }
        p
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `eval_pair` gives each of its two interpolants bit for bit as `eval` does, between the
    /// nodes and on them.
    #[test]
    fn a_pair_evaluates_as_each_alone() {
        let x: Vec<f64> = (0..9).map(|k| -(std::f64::consts::PI * k as f64 / 8.0).cos()).collect();
        let b = Barycentric::new(&x).unwrap();
        let f: Vec<[f64; 3]> = x.iter().map(|&t| [t.sin(), t * t - 0.3, (2.0 * t).exp()]).collect();
        let g: Vec<[f64; 3]> = x.iter().map(|&t| [t.cos(), 1.0 / (2.0 + t), t.powi(5)]).collect();
        for t in (0..=400).map(|i| -1.0 + i as f64 / 200.0).chain(x.iter().copied()) {
            let (pf, pg) = b.eval_pair(t, &f, &g);
            assert_eq!((pf, pg), (b.eval(t, &f), b.eval(t, &g)), "at {t}");
        }
    }

    /// A polynomial of degree n-1 through n nodes is reproduced exactly, with its derivative.
    #[test]
    fn reproduces_polynomials_and_their_derivatives() {
        let x: Vec<f64> = (0..9).map(|k| -(std::f64::consts::PI * k as f64 / 8.0).cos()).collect();
        let b = Barycentric::new(&x).unwrap();
        let p = |t: f64| 1.0 - 2.0 * t + 0.5 * t.powi(3) - 0.25 * t.powi(8);
        let dp = |t: f64| -2.0 + 1.5 * t * t - 2.0 * t.powi(7);
        let f: Vec<[f64; 1]> = x.iter().map(|&t| [p(t)]).collect();
        for &t in &[-1.0, -0.73, -0.2, 0.0, 0.31, 0.9, 1.0, x[3]] {
            let (v, d) = b.eval_with_derivative(t, &f);
            assert!((v[0] - p(t)).abs() < 1e-12, "value at {t}");
            assert!((d[0] - dp(t)).abs() < 1e-10, "derivative at {t}: {} vs {}", d[0], dp(t));
            assert_eq!(b.eval(t, &f), v);
        }
    }

    #[test]
    fn rejects_repeated_or_non_finite_nodes() {
        assert!(Barycentric::new(&[0.0, 1.0, 1.0]).is_none());
        assert!(Barycentric::new(&[0.0, f64::NAN]).is_none());
        assert!(Barycentric::new(&[]).is_none());
    }
}
