//! The finite-time nonlinearities of section III.B: `sig^a(x) = |x|^a sgn(x)` per component, `sign`,
//! and the regularised `sig½` of E11.

use nalgebra::Vector3;

/// `sig½(x) = |x|^½ sgn(x)` per component (eq. 22).
pub fn sig_half(x: &Vector3<f64>) -> Vector3<f64> {
    x.map(|v| v.abs().sqrt().copysign(v))
}

/// `sign(x)` per component with `sign(0) = 0`.
pub fn sign(x: &Vector3<f64>) -> Vector3<f64> {
    x.map(|v| {
        if v > 0.0 {
            1.0
        } else if v < 0.0 {
            -1.0
        } else {
            0.0
        }
    })
}

/// Regularised `sign`: `x / (|x| + ε)` per component, continuous for `ε > 0` (slope `1/ε` at 0);
/// `ε = 0` gives [`sign`].
pub fn sign_reg(x: &Vector3<f64>, eps: f64) -> Vector3<f64> {
    if eps == 0.0 {
        return sign(x);
    }
    x.map(|v| v / (v.abs() + eps))
}

/// Regularised `sig½`: `x / sqrt(|x| + ε)` per component (E11). Equals `sig½` for `|x| ≫ ε` and is
/// linear with slope `ε^-½` near zero, so its derivative exists everywhere.
pub fn sig_half_reg(x: &Vector3<f64>, eps: f64) -> Vector3<f64> {
    // v = 0 explicitly, so that ε = 0 (the exact sig½) gives 0 rather than 0/0.
    x.map(|v| if v == 0.0 { 0.0 } else { v / (v.abs() + eps).sqrt() })
}

/// Exact derivative of [`sig_half_reg`] per component: `(|x|/2 + ε) / (|x| + ε)^{3/2}` (E11).
pub fn sig_half_reg_deriv(x: &Vector3<f64>, eps: f64) -> Vector3<f64> {
    x.map(|v| {
        let a = v.abs() + eps;
        (0.5 * v.abs() + eps) / (a * a.sqrt())
    })
}

/// `x / ‖x‖^p`, continuous at `x = 0` (value 0) for `0 < p < 1`; for `p = 1` returns 0 at `x = 0`.
pub fn unit_pow(x: &Vector3<f64>, p: f64) -> Vector3<f64> {
    let n = x.norm();
    if n == 0.0 {
        Vector3::zeros()
    } else {
        x / n.powf(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn regularised_sig_half_and_its_derivative() {
        let eps = 1e-3;
        for &v in &[-2.0, -0.01, -1e-5, 0.0, 3e-4, 0.5] {
            let x = Vector3::new(v, 0.0, 0.0);
            let h = 1e-9;
            let fd = (sig_half_reg(&Vector3::new(v + h, 0.0, 0.0), eps)[0]
                - sig_half_reg(&Vector3::new(v - h, 0.0, 0.0), eps)[0])
                / (2.0 * h);
            assert!(
                (fd - sig_half_reg_deriv(&x, eps)[0]).abs() < 1e-4 * (1.0 + fd.abs()),
                "at {v}"
            );
        }
        let big = Vector3::new(4.0, -9.0, 0.0);
        assert!((sig_half(&big) - Vector3::new(2.0, -3.0, 0.0)).norm() < 1e-15);
        assert!((sig_half_reg(&big, 1e-9) - sig_half(&big)).norm() < 1e-8);
        assert_eq!(sign(&Vector3::new(-0.1, 0.0, 2.0)), Vector3::new(-1.0, 0.0, 1.0));
        let v = Vector3::new(-0.1, 0.0, 2e-3);
        assert_eq!(sign_reg(&v, 0.0), sign(&v));
        assert!((sign_reg(&v, 1e-3) - Vector3::new(-0.1 / 0.101, 0.0, 2.0 / 3.0)).norm() < 1e-15);
    }
}
