//! Rotation and Euler-rate kinematics (eq. 1-2 with E1 and E3).

use nalgebra::{Matrix3, Vector3};

/// `e3 = [0, 0, 1]ᵀ`, the NED down axis.
pub fn e3() -> Vector3<f64> {
    Vector3::new(0.0, 0.0, 1.0)
}

/// Body-to-NED rotation `R = Rz(ψ) Ry(θ) Rx(φ)` (eq. 2 with the misprinted (2,2) entry corrected, E1).
pub fn rotation(theta: &Vector3<f64>) -> Matrix3<f64> {
    let (sf, cf) = theta[0].sin_cos();
    let (st, ct) = theta[1].sin_cos();
    let (sp, cp) = theta[2].sin_cos();
    Matrix3::new(
        ct * cp,
        sf * st * cp - cf * sp,
        cf * st * cp + sf * sp,
        ct * sp,
        sf * st * sp + cf * cp,
        cf * st * sp - sf * cp,
        -st,
        sf * ct,
        cf * ct,
    )
}

/// The thrust axis `R e3` alone (the third column of eq. 2), cheaper than the full matrix.
pub fn thrust_axis(theta: &Vector3<f64>) -> Vector3<f64> {
    let (sf, cf) = theta[0].sin_cos();
    let (st, ct) = theta[1].sin_cos();
    let (sp, cp) = theta[2].sin_cos();
    Vector3::new(cf * st * cp + sf * sp, cf * st * sp - sf * cp, cf * ct)
}

/// Euler-rate matrix `Π(Θ)` of `Θ̇ = Π Ω` for ZYX angles (E3). Singular at `θ = ±90°`.
pub fn euler_rate(theta: &Vector3<f64>) -> Matrix3<f64> {
    let (sf, cf) = theta[0].sin_cos();
    let (st, ct) = theta[1].sin_cos();
    let tt = st / ct;
    Matrix3::new(1.0, sf * tt, cf * tt, 0.0, cf, -sf, 0.0, sf / ct, cf / ct)
}

/// `Π(Θ)⁻¹`, in closed form: `Ω = Π⁻¹ Θ̇`.
pub fn euler_rate_inv(theta: &Vector3<f64>) -> Matrix3<f64> {
    let (sf, cf) = theta[0].sin_cos();
    let (st, ct) = theta[1].sin_cos();
    Matrix3::new(1.0, 0.0, -st, 0.0, cf, sf * ct, 0.0, -sf, cf * ct)
}

/// Time derivative `Π̇ = ∂Π/∂φ φ̇ + ∂Π/∂θ θ̇` along `Θ̇` (E3, used in place of the misprinted `Π̈` of
/// eq. 29-30, E10).
pub fn euler_rate_dot(theta: &Vector3<f64>, theta_dot: &Vector3<f64>) -> Matrix3<f64> {
    let (sf, cf) = theta[0].sin_cos();
    let (st, ct) = theta[1].sin_cos();
    let (fd, td) = (theta_dot[0], theta_dot[1]);
    let tt = st / ct;
    let sec2 = 1.0 / (ct * ct);
    let sec_tan = st / (ct * ct);
    Matrix3::new(
        0.0,
        cf * tt * fd + sf * sec2 * td,
        -sf * tt * fd + cf * sec2 * td,
        0.0,
        -sf * fd,
        -cf * fd,
        0.0,
        cf / ct * fd + sf * sec_tan * td,
        -sf / ct * fd + cf * sec_tan * td,
    )
}

/// Skew matrix `S(a)` with `S(a) b = a × b` (E3).
pub fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a[2], a[1], a[2], 0.0, -a[0], -a[1], a[0], 0.0)
}

/// Tilt of the thrust axis from vertical (rad): `acos(cos φ cos θ)`.
pub fn tilt(theta: &Vector3<f64>) -> f64 {
    (theta[0].cos() * theta[1].cos()).clamp(-1.0, 1.0).acos()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn angles() -> Vec<Vector3<f64>> {
        vec![
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(0.3, -0.2, 1.1),
            Vector3::new(-0.4, 0.43, -2.9),
            Vector3::new(0.05, 1.2, 0.7),
        ]
    }

    fn rx(a: f64) -> Matrix3<f64> {
        Matrix3::new(1.0, 0.0, 0.0, 0.0, a.cos(), -a.sin(), 0.0, a.sin(), a.cos())
    }
    fn ry(a: f64) -> Matrix3<f64> {
        Matrix3::new(a.cos(), 0.0, a.sin(), 0.0, 1.0, 0.0, -a.sin(), 0.0, a.cos())
    }
    fn rz(a: f64) -> Matrix3<f64> {
        Matrix3::new(a.cos(), -a.sin(), 0.0, a.sin(), a.cos(), 0.0, 0.0, 0.0, 1.0)
    }

    #[test]
    fn rotation_is_zyx_orthonormal_and_proper() {
        for th in angles() {
            let r = rotation(&th);
            assert!((r - rz(th[2]) * ry(th[1]) * rx(th[0])).norm() < 1e-14);
            assert!((r.transpose() * r - Matrix3::identity()).norm() < 1e-14);
            assert!((r.determinant() - 1.0).abs() < 1e-14);
            assert!((thrust_axis(&th) - r * e3()).norm() < 1e-15);
        }
    }

    /// `Θ̇ = Π Ω` checked against finite differences of `R`: `Ṙ = R S(Ω)` for body rates.
    #[test]
    fn euler_rate_matches_rotation_kinematics() {
        let omega = Vector3::new(0.4, -0.7, 0.25);
        for th in angles() {
            let pi = euler_rate(&th);
            let h = 1e-6;
            let thd = pi * omega;
            let r_dot_fd = (rotation(&(th + thd * h)) - rotation(&(th - thd * h))) / (2.0 * h);
            let r_dot = rotation(&th) * skew(&omega);
            assert!((r_dot_fd - r_dot).norm() < 1e-8, "Π wrong at {th:?}");
            assert!((euler_rate_inv(&th) * pi - Matrix3::identity()).norm() < 1e-12);
            assert!((pi.try_inverse().unwrap() - euler_rate_inv(&th)).norm() < 1e-10);
        }
    }

    #[test]
    fn euler_rate_dot_matches_finite_difference() {
        let thd = Vector3::new(0.3, -0.6, 0.9);
        for th in angles() {
            let h = 1e-6;
            let fd = (euler_rate(&(th + thd * h)) - euler_rate(&(th - thd * h))) / (2.0 * h);
            assert!((fd - euler_rate_dot(&th, &thd)).norm() < 1e-7, "Π̇ wrong at {th:?}");
        }
    }

    #[test]
    fn skew_is_cross_product_and_tilt_is_angle_from_vertical() {
        let a = Vector3::new(1.0, -2.0, 0.5);
        let b = Vector3::new(-0.3, 0.7, 2.0);
        assert!((skew(&a) * b - a.cross(&b)).norm() < 1e-15);
        for th in angles() {
            let c = thrust_axis(&th).dot(&e3());
            assert!((tilt(&th) - c.acos()).abs() < 1e-12);
        }
    }
}
