//! LG points, Gauss weights and the differentiation matrix (eq. 12, 16, 17; E19).

use planner::lg::LegendreGauss;

fn poly(c: &[f64], t: f64) -> f64 {
    c.iter().rev().fold(0.0, |a, &ci| a * t + ci)
}

fn dpoly(c: &[f64], t: f64) -> f64 {
    c.iter()
        .enumerate()
        .skip(1)
        .rev()
        .fold(0.0, |a, (i, &ci)| a * t + i as f64 * ci) // Horner on i·c_i
}

fn dpoly_direct(c: &[f64], t: f64) -> f64 {
    c.iter()
        .enumerate()
        .skip(1)
        .map(|(i, &ci)| i as f64 * ci * t.powi(i as i32 - 1))
        .sum()
}

fn coeffs(deg: usize, seed: u64) -> Vec<f64> {
    let mut r = planner::prng::SplitMix64::new(seed);
    (0..=deg).map(|_| r.uniform(-1.0, 1.0)).collect()
}

#[test]
fn differentiation_matrix_is_exact_up_to_degree_k() {
    for k in [3, 5, 10, 20, 40] {
        let lg = LegendreGauss::new(k).unwrap();
        for deg in 0..=k {
            let c = coeffs(deg, 100 + deg as u64);
            let vals: Vec<f64> = lg.support.iter().map(|&t| poly(&c, t)).collect();
            for (row, &tk) in lg.tau.iter().enumerate() {
                let d: f64 = lg.d[row].iter().zip(&vals).map(|(a, b)| a * b).sum();
                let ex = dpoly_direct(&c, tk);
                assert!(
                    (d - ex).abs() <= 1e-9 * (1.0 + ex.abs()) * k as f64,
                    "K={k} deg={deg} row={row}: {d} vs {ex}"
                );
            }
        }
        let _ = dpoly(&[0.0], 0.0);
    }
}

/// The position collocation at the start (E22) is assembled as `Σ_k L_k(−1) W_k`, the control
/// basis at −1 on the LG rows' derivatives: for every polynomial of degree ≤ K that is its
/// derivative at −1 (`Ṗ` has degree K−1 and the LG rows give it at K points), against the
/// derivative of its monomial form. For the Legendre polynomial `P_K`, zero at the LG points
/// (the part of `V − Ṗ` the LG rows alone cannot see), it gives `P'_K(−1) = (−1)^(K+1) K (K+1) / 2`.
#[test]
fn start_derivative_from_the_lg_rows_is_exact_up_to_degree_k() {
    for k in [2, 3, 5, 10, 20, 40] {
        let lg = LegendreGauss::new(k).unwrap();
        let at_start = lg.control_basis(-1.0);
        let start_derivative = |vals: &[f64]| -> f64 {
            (0..k)
                .map(|row| at_start[row] * lg.d[row].iter().zip(vals).map(|(a, b)| a * b).sum::<f64>())
                .sum()
        };
        for deg in 0..=k {
            let c = coeffs(deg, 300 + deg as u64);
            let vals: Vec<f64> = lg.support.iter().map(|&t| poly(&c, t)).collect();
            let d = start_derivative(&vals);
            let ex = dpoly_direct(&c, -1.0);
            assert!(
                (d - ex).abs() <= 1e-9 * (1.0 + ex.abs()) * (k * k) as f64,
                "K={k} deg={deg}: {d} vs {ex}"
            );
        }
        let pk: Vec<f64> = lg.support.iter().map(|&t| planner::lg::legendre(k, t).0).collect();
        let d = start_derivative(&pk);
        let ex = (-1f64).powi(k as i32 + 1) * (k * (k + 1)) as f64 / 2.0;
        assert!(
            (d - ex).abs() <= 1e-9 * ex.abs() * k as f64,
            "K={k}: P_K'(-1) {d} vs {ex}"
        );
    }
}

#[test]
fn differentiation_matrix_is_not_exact_beyond_degree_k() {
    // The support has K+1 points: t^(K+1) is not reproduced, so the test above can fail.
    let k = 6;
    let lg = LegendreGauss::new(k).unwrap();
    let vals: Vec<f64> = lg.support.iter().map(|&t| t.powi(k as i32 + 1)).collect();
    let err = lg
        .tau
        .iter()
        .enumerate()
        .map(|(row, &tk)| {
            (lg.d[row].iter().zip(&vals).map(|(a, b)| a * b).sum::<f64>() - (k as f64 + 1.0) * tk.powi(k as i32)).abs()
        })
        .fold(0.0, f64::max);
    assert!(err > 1e-3, "error {err}");
}

#[test]
fn gauss_weights_integrate_degree_2k_minus_1_exactly() {
    for k in [2, 5, 10, 20, 40] {
        let lg = LegendreGauss::new(k).unwrap();
        for deg in 0..2 * k {
            let q: f64 = lg.tau.iter().zip(&lg.w).map(|(&t, &w)| w * t.powi(deg as i32)).sum();
            let ex = if deg % 2 == 1 { 0.0 } else { 2.0 / (deg as f64 + 1.0) };
            assert!((q - ex).abs() < 1e-13, "K={k} deg={deg}: {q} vs {ex}");
        }
        // Degree 2K is not integrated exactly (the rule has degree of exactness 2K−1); the error
        // 2^(2K+1) (K!)^4 / ((2K+1) ((2K)!)^2) is above rounding for small K.
        if k <= 10 {
            let q: f64 = lg.tau.iter().zip(&lg.w).map(|(&t, &w)| w * t.powi(2 * k as i32)).sum();
            assert!((q - 2.0 / (2.0 * k as f64 + 1.0)).abs() > 1e-12, "K={k}");
        }
    }
}

#[test]
fn weights_match_eq_16() {
    let k = 12;
    let lg = LegendreGauss::new(k).unwrap();
    for (&t, &w) in lg.tau.iter().zip(&lg.w) {
        let (_, dp) = planner::lg::legendre(k, t);
        assert!((w - 2.0 / ((1.0 - t * t) * dp * dp)).abs() < 1e-15);
    }
}

#[test]
fn bases_interpolate() {
    let lg = LegendreGauss::new(8).unwrap();
    let c = coeffs(8, 7);
    let vals: Vec<f64> = lg.support.iter().map(|&t| poly(&c, t)).collect();
    for &t in &[-1.0, -0.77, 0.0, 0.3, 1.0] {
        let l = lg.state_basis(t);
        let v: f64 = l.iter().zip(&vals).map(|(a, b)| a * b).sum();
        assert!((v - poly(&c, t)).abs() < 1e-12);
    }
    let c = coeffs(7, 9);
    let vals: Vec<f64> = lg.tau.iter().map(|&t| poly(&c, t)).collect();
    let l = lg.control_basis(-1.0);
    let v: f64 = l.iter().zip(&vals).map(|(a, b)| a * b).sum();
    assert!((v - poly(&c, -1.0)).abs() < 1e-10);
}
