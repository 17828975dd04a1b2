//! The analytic sparse Jacobians of the transcription match central finite differences.

use planner::lg::LegendreGauss;
use planner::nlp::{Nlp, Triplets};
use planner::prng::SplitMix64;
use planner::transcription::{Limits, PointConstraint, Start, Transcription};

fn problem_starting(start: Start) -> (Transcription, Vec<f64>) {
    let lg = LegendreGauss::new(6).unwrap();
    let starts = vec![[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [0.0, 10.0, -2.0]];
    let goals = vec![[20.0, 20.0, -5.0], [5.0, 25.0, 0.0], [25.0, 5.0, -1.0]];
    let lim = Limits {
        xy: 300.0,
        alt_max: 300.0,
        speed: 10.0,
        tilt: 25f64.to_radians(),
        yaw: 25f64.to_radians(),
        thrust_min: -19.62,
        thrust_max: 0.0,
        tf_min: 0.01,
        tf_max: 100.0,
    };
    let mut tr = Transcription::new(lg, starts, goals, lim, 5.0, 1e-3);
    tr.start = start;
    tr.band = 1e6; // every node pair in the working set
    let mut rng = SplitMix64::new(42);
    let n = tr.n();
    let mut x: Vec<f64> = (0..n)
        .map(|j| {
            let (l, u) = (tr.lower()[j].max(-30.0), tr.upper()[j].min(30.0));
            rng.uniform(l, u)
        })
        .collect();
    let isig = tr.isig();
    x[isig] = 40.0;
    let b0 = tr.lg.state_basis(0.37);
    let bc = tr.lg.control_basis(-1.0);
    tr.add_points(vec![
        PointConstraint::Separation {
            i: 0,
            j: 2,
            tau: 0.37,
            basis: b0.clone(),
        },
        PointConstraint::State {
            i: 1,
            comp: 4,
            tau: 0.37,
            basis: b0.clone(),
            upper: true,
            limit: 10.0,
        },
        PointConstraint::State {
            i: 2,
            comp: 2,
            tau: 0.37,
            basis: b0,
            upper: false,
            limit: -300.0,
        },
        PointConstraint::Control {
            i: 0,
            comp: 3,
            tau: -1.0,
            basis: bc.clone(),
            upper: false,
            limit: -19.62,
        },
        PointConstraint::Control {
            i: 1,
            comp: 1,
            tau: -1.0,
            basis: bc,
            upper: true,
            limit: 0.4,
        },
    ]);
    tr.select_working_set(&x);
    (tr, x)
}

fn dense(t: &Triplets, m: usize, n: usize) -> Vec<Vec<f64>> {
    let mut a = vec![vec![0.0; n]; m];
    for ((&r, &c), &v) in t.rows.iter().zip(&t.cols).zip(&t.vals) {
        a[r][c] += v;
    }
    a
}

fn problem() -> (Transcription, Vec<f64>) {
    problem_starting(Start::Flown)
}

/// Both starts (E17 on the thrust vector with E22, and the paper's on the Euler angles).
#[test]
fn constraint_jacobians_match_finite_differences() {
    for start in [Start::Flown, Start::Paper] {
        let (tr, x) = problem_starting(start);
        jacobians_match(&tr, &x);
    }
}

fn jacobians_match(tr: &Transcription, x: &[f64]) {
    let (n, me, mi) = (tr.n(), tr.m_eq(), tr.m_in());
    assert!(
        mi > 5 * 3 * 6,
        "working set holds static rows, node pairs and points: {mi}"
    );
    let (mut je, mut ji) = (Triplets::default(), Triplets::default());
    tr.jacobian(x, &mut je, &mut ji);
    let (je, ji) = (dense(&je, me, n), dense(&ji, mi, n));
    let mut worst: f64 = 0.0;
    for j in 0..n {
        let h = 1e-6 * (1.0 + x[j].abs());
        let (mut xp, mut xm) = (x.to_vec(), x.to_vec());
        xp[j] += h;
        xm[j] -= h;
        let (mut ep, mut em, mut ip, mut im) = (vec![0.0; me], vec![0.0; me], vec![0.0; mi], vec![0.0; mi]);
        tr.constraints(&xp, &mut ep, &mut ip);
        tr.constraints(&xm, &mut em, &mut im);
        for r in 0..me {
            let fd = (ep[r] - em[r]) / (2.0 * h);
            let e = (fd - je[r][j]).abs() / (1.0 + fd.abs());
            assert!(
                e < 1e-5,
                "eq row {r} ({}) col {j}: analytic {} fd {fd}",
                tr.describe_eq(r),
                je[r][j]
            );
            worst = worst.max(e);
        }
        for r in 0..mi {
            let fd = (ip[r] - im[r]) / (2.0 * h);
            let e = (fd - ji[r][j]).abs() / (1.0 + fd.abs());
            assert!(
                e < 1e-5,
                "ineq row {r} ({}) col {j}: analytic {} fd {fd}",
                tr.describe_in(r),
                ji[r][j]
            );
        }
    }
    assert!(worst < 1e-5);
}

#[test]
fn objective_gradient_matches_finite_differences() {
    let (tr, x) = problem();
    let n = tr.n();
    let mut g = vec![0.0; n];
    tr.gradient(&x, &mut g);
    for j in 0..n {
        let h = 1e-6 * (1.0 + x[j].abs());
        let (mut xp, mut xm) = (x.clone(), x.clone());
        xp[j] += h;
        xm[j] -= h;
        let fd = (tr.objective(&xp) - tr.objective(&xm)) / (2.0 * h);
        assert!((fd - g[j]).abs() < 1e-5 * (1.0 + fd.abs()), "col {j}: {} vs {fd}", g[j]);
    }
}

#[test]
fn hessian_is_positive_semidefinite_and_upper_triangular() {
    let (tr, x) = problem();
    let n = tr.n();
    let mut rng = SplitMix64::new(3);
    let lam_eq: Vec<f64> = (0..tr.m_eq()).map(|_| rng.uniform(-5.0, 5.0)).collect();
    let lam_in: Vec<f64> = (0..tr.m_in()).map(|_| rng.uniform(0.0, 5.0)).collect();
    let mut h = Triplets::default();
    tr.hessian(&x, &lam_eq, &lam_in, 1e-3, &mut h);
    let mut m = nalgebra::DMatrix::<f64>::zeros(n, n);
    for ((&r, &c), &v) in h.rows.iter().zip(&h.cols).zip(&h.vals) {
        assert!(r <= c, "entry ({r}, {c}) below the diagonal");
        m[(r, c)] += v;
        if r != c {
            m[(c, r)] += v;
        }
    }
    let eig = m.symmetric_eigen();
    let min = eig.eigenvalues.iter().cloned().fold(f64::INFINITY, f64::min);
    assert!(min > 0.0, "smallest eigenvalue {min}");
}
