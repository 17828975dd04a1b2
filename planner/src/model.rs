//! The particle model of eq. 4 in the NED frame (ERRATA E2, E16).
//!
//! `Ṗ = V`, `V̇ = g e3 + R(Θ) e3 T` with `R e3 = [cφ sθ cψ + sφ sψ, cφ sθ sψ − sφ cψ, cφ cθ]` (the third
//! column of the ZYX rotation of eq. 2 with E1) and thrust `T ∈ [-2g, 0]` (negative is up).

/// Gravity (m/s², Table 1).
pub const G: f64 = 9.81;

/// `r(Θ) = R(Θ) e3`, its Jacobian `∂r/∂Θ` (row c, column angle) and Hessians `∂²r_c/∂Θ²`.
#[derive(Debug, Clone, Copy)]
pub struct ThrustAxis {
    /// `R e3`.
    pub r: [f64; 3],
    /// `dr[c][a] = ∂r_c/∂Θ_a`.
    pub dr: [[f64; 3]; 3],
    /// `d2r[c][a][b] = ∂²r_c/∂Θ_a∂Θ_b`.
    pub d2r: [[[f64; 3]; 3]; 3],
}

impl ThrustAxis {
    /// Evaluates `R e3` and its first and second derivatives at `Θ = [φ, θ, ψ]`.
    pub fn new(theta: [f64; 3]) -> Self {
        let (sf, cf) = theta[0].sin_cos();
        let (st, ct) = theta[1].sin_cos();
        let (sp, cp) = theta[2].sin_cos();
        let r1 = cf * st * cp + sf * sp;
        let r2 = cf * st * sp - sf * cp;
        let r3 = cf * ct;
        let dr = [
            [-sf * st * cp + cf * sp, cf * ct * cp, -cf * st * sp + sf * cp],
            [-sf * st * sp - cf * cp, cf * ct * sp, cf * st * cp + sf * sp],
            [-sf * ct, -cf * st, 0.0],
        ];
        let d2r = [
            [
                [-r1, -sf * ct * cp, sf * st * sp + cf * cp],
                [-sf * ct * cp, -cf * st * cp, -cf * ct * sp],
                [sf * st * sp + cf * cp, -cf * ct * sp, -r1],
            ],
            [
                [-r2, -sf * ct * sp, -sf * st * cp + cf * sp],
                [-sf * ct * sp, -cf * st * sp, cf * ct * cp],
                [-sf * st * cp + cf * sp, cf * ct * cp, -r2],
            ],
            [[-cf * ct, sf * st, 0.0], [sf * st, -cf * ct, 0.0], [0.0, 0.0, 0.0]],
        ];
        Self {
            r: [r1, r2, r3],
            dr,
            d2r,
        }
    }
}

/// Right-hand side `f(X, U)` of eq. 4: `[V, g e3 + R e3 T]`.
pub fn dynamics(v: [f64; 3], theta: [f64; 3], thrust: f64) -> [f64; 6] {
    let r = ThrustAxis::new(theta).r;
    [v[0], v[1], v[2], r[0] * thrust, r[1] * thrust, G + r[2] * thrust]
}

/// Acceleration `V̇ = g e3 + R e3 T` (eq. 4).
pub fn acceleration(theta: [f64; 3], thrust: f64) -> [f64; 3] {
    let f = dynamics([0.0; 3], theta, thrust);
    [f[3], f[4], f[5]]
}

/// Controls `[φ, θ, ψ = 0, T]` that produce the acceleration `a` (inverse of eq. 4 at zero yaw), used
/// for initial guesses. The result is not clipped to the bounds.
pub fn controls_for(a: [f64; 3]) -> [f64; 4] {
    let f = [a[0], a[1], a[2] - G];
    let n = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt().max(1e-9);
    // r = f / T with T = -‖f‖ ; at ψ = 0: r = [cφ sθ, -sφ, cφ cθ].
    let r = [-f[0] / n, -f[1] / n, -f[2] / n];
    let phi = (-r[1]).clamp(-1.0, 1.0).asin();
    let theta = r[0].atan2(r[2]);
    [phi, theta, 0.0, -n]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivatives_match_finite_differences() {
        let th = [0.2, -0.31, 0.17];
        let a = ThrustAxis::new(th);
        let h = 1e-6;
        for j in 0..3 {
            let mut p = th;
            let mut m = th;
            p[j] += h;
            m[j] -= h;
            let (ap, am) = (ThrustAxis::new(p), ThrustAxis::new(m));
            for c in 0..3 {
                let fd = (ap.r[c] - am.r[c]) / (2.0 * h);
                assert!((fd - a.dr[c][j]).abs() < 1e-8, "dr[{c}][{j}]");
                for b in 0..3 {
                    let fd2 = (ap.dr[c][b] - am.dr[c][b]) / (2.0 * h);
                    assert!((fd2 - a.d2r[c][j][b]).abs() < 1e-7, "d2r[{c}][{j}][{b}]");
                }
            }
        }
    }

    #[test]
    fn hover_and_inverse() {
        assert_eq!(acceleration([0.0; 3], -G), [0.0, 0.0, 0.0]);
        let a = [1.2, -0.7, 0.4];
        let u = controls_for(a);
        let back = acceleration([u[0], u[1], u[2]], u[3]);
        for c in 0..3 {
            assert!((back[c] - a[c]).abs() < 1e-12);
        }
    }
}
