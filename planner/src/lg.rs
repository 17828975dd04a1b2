//! Legendre-Gauss points, Gauss weights and the Gauss pseudospectral differentiation matrix
//! (paper eq. 12, 16, 17; ERRATA E19).
//!
//! The state is approximated by the degree-K Lagrange polynomial through the support points
//! `τ_0 = -1, τ_1..τ_K` (the K LG points, eq. 13), the control by the degree-(K-1) polynomial through
//! the K LG points (eq. 14). The differentiation matrix `D` (K × (K+1)) maps the state values at the
//! K+1 support points to the derivative of the state polynomial at the K LG points (Benson et al.,
//! GPM). The printed eq. 17 has a wrong diagonal entry (E19); here `D` is built from barycentric
//! weights, `D_ki = (w_i / w_k) / (τ_k - τ_i)` for `i ≠ k` and `D_kk = -Σ_{i≠k} D_ki`, which is
//! exact for every polynomial of degree ≤ K.

/// Legendre polynomial `P_K(τ)` and its derivative `P'_K(τ)` by the three-term recurrence (eq. 12).
pub fn legendre(k: usize, tau: f64) -> (f64, f64) {
    if k == 0 {
        return (1.0, 0.0);
    }
    let (mut p0, mut p1) = (1.0, tau);
    for n in 2..=k {
        let nf = n as f64;
        let p2 = ((2.0 * nf - 1.0) * tau * p1 - (nf - 1.0) * p0) / nf;
        p0 = p1;
        p1 = p2;
    }
    // P'_K = K (τ P_K - P_{K-1}) / (τ² - 1), valid inside (-1, 1) where the LG points lie.
    let kf = k as f64;
    let dp = if (tau * tau - 1.0).abs() < 1e-300 {
        0.5 * kf * (kf + 1.0) * tau.signum().powi(k as i32 + 1)
    } else {
        kf * (tau * p1 - p0) / (tau * tau - 1.0)
    };
    (p1, dp)
}

/// Barycentric weights `w_j = 1 / Π_{m≠j} (τ_j - τ_m)`, scaled so the largest is 1.
pub fn barycentric_weights(nodes: &[f64]) -> Vec<f64> {
    let mut w = vec![1.0; nodes.len()];
    for j in 0..nodes.len() {
        for m in 0..nodes.len() {
            if j != m {
                w[j] /= nodes[j] - nodes[m];
            }
        }
    }
    let wmax = w.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
    w.iter().map(|v| v / wmax).collect()
}

/// Values `L_j(τ)` of the Lagrange basis through `nodes` (barycentric weights `bw`) at `τ`.
pub fn lagrange_basis(nodes: &[f64], bw: &[f64], tau: f64) -> Vec<f64> {
    let mut l = vec![0.0; nodes.len()];
    lagrange_basis_into(nodes, bw, tau, &mut l);
    l
}

/// [`lagrange_basis`] into `out` (`nodes.len()` entries), allocating nothing: the dense check's
/// local searches evaluate it 42 times per search, thousands of times per check.
pub fn lagrange_basis_into(nodes: &[f64], bw: &[f64], tau: f64, out: &mut [f64]) {
    if let Some(i) = nodes.iter().position(|&x| x == tau) {
        out.iter_mut().for_each(|v| *v = 0.0);
        out[i] = 1.0;
        return;
    }
    // The barycentric terms, then normalised in place.
    for ((o, &x), &w) in out.iter_mut().zip(nodes).zip(bw) {
        *o = w / (tau - x);
    }
    let s: f64 = out.iter().sum();
    out.iter_mut().for_each(|v| *v /= s);
}

/// The Legendre-Gauss collocation data for K points.
#[derive(Debug, Clone)]
pub struct LegendreGauss {
    /// Number of LG points K.
    pub k: usize,
    /// The K LG points `τ_1..τ_K` (roots of `P_K`, eq. 12), increasing.
    pub tau: Vec<f64>,
    /// Gauss weights `w_k = 2 / ((1 - τ_k²) P'_K(τ_k)²)` (eq. 16).
    pub w: Vec<f64>,
    /// State support points `τ_0 = -1, τ_1..τ_K` (eq. 13).
    pub support: Vec<f64>,
    /// Barycentric weights of the state support points.
    pub support_bw: Vec<f64>,
    /// Barycentric weights of the control support points (the LG points, eq. 14).
    pub control_bw: Vec<f64>,
    /// Differentiation matrix, row-major K × (K+1): `D[k][i] = L̇_i(τ_k)` (eq. 17, E19).
    pub d: Vec<Vec<f64>>,
}

/// Why LG data cannot be built.
#[derive(Debug, Clone, PartialEq)]
pub enum LgError {
    /// K must be in `1..=MAX_K`.
    BadK { k: usize },
}

impl std::fmt::Display for LgError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::BadK { k } => write!(f, "number of LG points k = {k} is outside 2..={}", LegendreGauss::MAX_K),
        }
    }
}

impl std::error::Error for LgError {}

impl LegendreGauss {
    /// Largest K supported (barycentric forms stay accurate far beyond this; the NLP grows as K²).
    pub const MAX_K: usize = 120;

    /// LG points by Newton's method on `P_K`, with weights and the differentiation matrix.
    pub fn new(k: usize) -> Result<Self, LgError> {
        if !(2..=Self::MAX_K).contains(&k) {
            return Err(LgError::BadK { k });
        }
        let kf = k as f64;
        let mut tau = Vec::with_capacity(k);
        for i in 1..=k {
            // Initial guess (Tricomi): cos(π (i - 1/4) / (K + 1/2)), descending, negate for ascending.
            let mut x = -(std::f64::consts::PI * (i as f64 - 0.25) / (kf + 0.5)).cos();
            for _ in 0..100 {
                let (p, dp) = legendre(k, x);
                let dx = p / dp;
                x -= dx;
                if dx.abs() < 1e-16 {
                    break;
                }
            }
            tau.push(x);
        }
        let w: Vec<f64> = tau
            .iter()
            .map(|&x| {
                let (_, dp) = legendre(k, x);
                2.0 / ((1.0 - x * x) * dp * dp)
            })
            .collect();
        let mut support = vec![-1.0];
        support.extend(&tau);
        let support_bw = barycentric_weights(&support);
        let control_bw = barycentric_weights(&tau);
        let mut d = vec![vec![0.0; k + 1]; k];
        for (row, dk) in d.iter_mut().enumerate() {
            let kk = row + 1;
            let mut diag = 0.0;
            for i in 0..=k {
                if i != kk {
                    let v = (support_bw[i] / support_bw[kk]) / (support[kk] - support[i]);
                    dk[i] = v;
                    diag -= v;
                }
            }
            dk[kk] = diag;
        }
        Ok(Self {
            k,
            tau,
            w,
            support,
            support_bw,
            control_bw,
            d,
        })
    }

    /// State basis `L_i(τ)`, i = 0..K over the support points (eq. 13).
    pub fn state_basis(&self, tau: f64) -> Vec<f64> {
        lagrange_basis(&self.support, &self.support_bw, tau)
    }

    /// Control basis over the K LG points at `τ` (eq. 14); at τ = -1 it extrapolates (E17).
    pub fn control_basis(&self, tau: f64) -> Vec<f64> {
        lagrange_basis(&self.tau, &self.control_bw, tau)
    }

    /// [`LegendreGauss::control_basis`] into `out` (K entries), allocating nothing.
    pub fn control_basis_into(&self, tau: f64, out: &mut [f64]) {
        lagrange_basis_into(&self.tau, &self.control_bw, tau, out)
    }

    /// Physical time of `τ` on `[t0, tf]` (inverse of eq. 11).
    pub fn time(tau: f64, t0: f64, tf: f64) -> f64 {
        0.5 * (tf - t0) * tau + 0.5 * (tf + t0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_are_roots_and_symmetric() {
        for k in [2, 5, 10, 20, 40] {
            let lg = LegendreGauss::new(k).unwrap();
            for (i, &x) in lg.tau.iter().enumerate() {
                assert!(legendre(k, x).0.abs() < 1e-13, "K={k} i={i}");
                assert!((x + lg.tau[k - 1 - i]).abs() < 1e-14);
            }
            assert!(lg.tau.windows(2).all(|p| p[1] > p[0]));
            assert!((lg.w.iter().sum::<f64>() - 2.0).abs() < 1e-13);
        }
    }

    #[test]
    fn rejects_bad_k() {
        assert_eq!(LegendreGauss::new(1).unwrap_err(), LgError::BadK { k: 1 });
        assert!(LegendreGauss::new(LegendreGauss::MAX_K + 1).is_err());
    }
}
