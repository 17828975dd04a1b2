//! The cones of [`super`] and their algebra: the nonnegative orthant and the second-order cone
//! `{(u0, u1) : ‖u1‖ ≤ u0}`, each with its Jordan product `∘` (`u ∘ v = (uᵀv, u0 v1 + v0 u1)` on
//! the second-order cone, elementwise on the orthant), identity `e`, the Nesterov-Todd scaling `W`
//! of a pair `(s, z)` in the interior (`W z = W⁻¹ s = λ`), and the largest step that keeps a point
//! in the cone.

/// One cone of the product `K`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cone {
    /// `{u ∈ ℝ^n : u ≥ 0}`.
    NonNegative(usize),
    /// `{(u0, u1) ∈ ℝ × ℝ^{n−1} : ‖u1‖ ≤ u0}`.
    SecondOrder(usize),
}

impl Cone {
    /// Dimension.
    pub fn dim(&self) -> usize {
        match *self {
            Cone::NonNegative(n) | Cone::SecondOrder(n) => n,
        }
    }

    /// Degree ν (the barrier parameter's share): `n` for the orthant, 1 for a second-order cone.
    pub fn degree(&self) -> usize {
        match *self {
            Cone::NonNegative(n) => n,
            Cone::SecondOrder(_) => 1,
        }
    }
}

/// Consecutive cones that the iteration treats as one: a run of orthants merged into one orthant
/// (their algebra is elementwise, so the partition changes no operation, and one loop over a run
/// replaces a call per cone: the convex method's programs have 120 orthants of two rows in a
/// row), or a second-order cone alone.
#[derive(Debug, Clone)]
pub struct Run {
    /// Index of the run's first cone.
    pub first: usize,
    /// The run as one cone.
    pub cone: Cone,
    /// Its rows.
    pub rows: std::ops::Range<usize>,
}

/// The runs of `cones`, in order.
pub fn runs(cones: &[Cone]) -> Vec<Run> {
    let mut out: Vec<Run> = Vec::new();
    let mut at = 0;
    for (c, cone) in cones.iter().enumerate() {
        let d = cone.dim();
        match (out.last_mut(), cone) {
            (
                Some(Run {
                    cone: Cone::NonNegative(n),
                    rows,
                    ..
                }),
                Cone::NonNegative(_),
            ) => {
                *n += d;
                rows.end += d;
            }
            _ => out.push(Run {
                first: c,
                cone: *cone,
                rows: at..at + d,
            }),
        }
        at += d;
    }
    out
}

/// The Nesterov-Todd scaling of one cone at `(s, z)`, a view of [`Scalings`].
#[derive(Debug, Clone, Copy)]
pub enum Scaling<'a> {
    /// `W = diag(w)`, `w = √(s / z)`, and `1 / w` (applying `W⁻¹` multiplies: a division costs
    /// several multiplications' time, and the Newton directions apply `W⁻¹` four times a row).
    NonNegative { w: &'a [f64], w_inv: &'a [f64] },
    /// `W = β (2 v vᵀ − J)` with `J = diag(1, −I)` and `vᵀ J v = 1`; `W⁻¹ = (2 (Jv)(Jv)ᵀ − J) / β`.
    SecondOrder { beta: f64, v: &'a [f64] },
}

/// `u0² − ‖u1‖²`.
fn det(u: &[f64]) -> f64 {
    u[0] * u[0] - u[1..].iter().map(|x| x * x).sum::<f64>()
}

/// The scalings of every cone of a program, in one allocation for the whole solve: per cone row
/// its `w` (orthant) or `v` (second-order cone), and per cone its `β`.
#[derive(Debug, Clone)]
pub struct Scalings {
    beta: Vec<f64>,
    data: Vec<f64>,
    /// `1 / w` on the orthants' rows (unused on the second-order cones').
    inv: Vec<f64>,
}

impl Scalings {
    /// Storage for `cones` (all zero until [`Scalings::update`]).
    pub fn for_cones(cones: &[Cone]) -> Self {
        let m = cones.iter().map(|c| c.dim()).sum();
        Self {
            beta: vec![0.0; cones.len()],
            data: vec![0.0; m],
            inv: vec![0.0; m],
        }
    }

    /// The scalings at `(s, z)`, both in the interior of every cone, by the runs of the cones.
    pub fn update(&mut self, runs: &[Run], s: &[f64], z: &[f64]) {
        for run in runs {
            let r = run.rows.clone();
            self.beta[run.first] = scaling_of(run.cone, &s[r.clone()], &z[r.clone()], &mut self.data[r.clone()]);
            if let Cone::NonNegative(_) = run.cone {
                for (i, w) in self.inv[r.clone()].iter_mut().zip(&self.data[r]) {
                    *i = 1.0 / w;
                }
            }
        }
    }

    /// The scaling of `run`.
    #[inline]
    pub fn get(&self, run: &Run) -> Scaling<'_> {
        match run.cone {
            Cone::NonNegative(_) => Scaling::NonNegative {
                w: &self.data[run.rows.clone()],
                w_inv: &self.inv[run.rows.clone()],
            },
            Cone::SecondOrder(_) => Scaling::SecondOrder {
                beta: self.beta[run.first],
                v: &self.data[run.rows.clone()],
            },
        }
    }
}

/// The scaling of `(s, z)` in `cone`'s interior: `w` or `v` into `out`, and `β` (0 for an orthant).
pub fn scaling_of(cone: Cone, s: &[f64], z: &[f64], out: &mut [f64]) -> f64 {
    match cone {
        Cone::NonNegative(_) => {
            for ((o, s), z) in out.iter_mut().zip(s).zip(z) {
                *o = (s / z).sqrt();
            }
            0.0
        }
        Cone::SecondOrder(n) => {
            let (ds, dz) = (det(s).max(f64::MIN_POSITIVE), det(z).max(f64::MIN_POSITIVE));
            let (rs, rz) = (ds.sqrt(), dz.sqrt());
            // Normalised s̄ = s / √det s, z̄ = z / √det z; γ² = (1 + s̄ᵀz̄) / 2; the scaling
            // point w̄ = (s̄ + J z̄) / 2γ (whose reflection 2w̄w̄ᵀ − J maps z̄ to s̄, W̄²), and
            // its square root v = (w̄ + e) / √(2 (w̄0 + 1)) (Vandenberghe 2010, §4.3).
            let dot: f64 = s.iter().zip(z).map(|(a, b)| a * b).sum::<f64>() / (rs * rz);
            let gamma = ((1.0 + dot) / 2.0).max(f64::MIN_POSITIVE).sqrt();
            let v = &mut out[..n];
            v[0] = (s[0] / rs + z[0] / rz) / (2.0 * gamma);
            for j in 1..n {
                v[j] = (s[j] / rs - z[j] / rz) / (2.0 * gamma);
            }
            let root = (2.0 * (v[0] + 1.0)).sqrt();
            v[0] += 1.0;
            v.iter_mut().for_each(|x| *x /= root);
            (ds / dz).sqrt().sqrt()
        }
    }
}

impl Scaling<'_> {
    /// `out = W u`.
    pub fn apply(&self, u: &[f64], out: &mut [f64]) {
        match self {
            Scaling::NonNegative { w, .. } => {
                for ((o, w), u) in out.iter_mut().zip(*w).zip(u) {
                    *o = w * u;
                }
            }
            Scaling::SecondOrder { beta, v } => {
                // β (2 v (vᵀu) − J u).
                let vu: f64 = v.iter().zip(u).map(|(a, b)| a * b).sum();
                out[0] = beta * (2.0 * v[0] * vu - u[0]);
                for ((o, vj), uj) in out[1..].iter_mut().zip(&v[1..]).zip(&u[1..]) {
                    *o = beta * (2.0 * vj * vu + uj);
                }
            }
        }
    }

    /// `out = W⁻¹ u`.
    pub fn apply_inverse(&self, u: &[f64], out: &mut [f64]) {
        match self {
            Scaling::NonNegative { w_inv, .. } => {
                for ((o, u), wi) in out.iter_mut().zip(u).zip(*w_inv) {
                    *o = u * wi;
                }
            }
            Scaling::SecondOrder { beta, v } => {
                // (2 (Jv)((Jv)ᵀu) − J u) / β with Jv = (v0, −v1).
                let jvu = v[0] * u[0] - v[1..].iter().zip(&u[1..]).map(|(a, b)| a * b).sum::<f64>();
                out[0] = (2.0 * v[0] * jvu - u[0]) / beta;
                for ((o, vj), uj) in out[1..].iter_mut().zip(&v[1..]).zip(&u[1..]) {
                    *o = (-2.0 * vj * jvu + uj) / beta;
                }
            }
        }
    }

    /// `out = W⁻¹ (W⁻¹ u + t)`, as two [`Scaling::apply_inverse`] with the sum between them give
    /// it, bit for bit, in one pass over an orthant (`tmp`: scratch of `u`'s length).
    pub fn apply_inverse_twice(&self, u: &[f64], t: &[f64], tmp: &mut [f64], out: &mut [f64]) {
        match self {
            Scaling::NonNegative { w_inv, .. } => {
                for (((o, u), t), wi) in out.iter_mut().zip(u).zip(t).zip(*w_inv) {
                    *o = (u * wi + t) * wi;
                }
            }
            Scaling::SecondOrder { .. } => {
                self.apply_inverse(u, tmp);
                for (a, b) in tmp.iter_mut().zip(t) {
                    *a += b;
                }
                self.apply_inverse(tmp, out);
            }
        }
    }

    /// `W⁻¹`: its diagonal (`d` entries) for an orthant, dense row-major `d × d` (symmetric) for a
    /// second-order cone.
    pub fn inverse(&self, out: &mut [f64]) {
        match self {
            Scaling::NonNegative { w_inv, .. } => out[..w_inv.len()].copy_from_slice(w_inv),
            Scaling::SecondOrder { beta, v } => {
                // (2 (Jv)(Jv)ᵀ − J) / β.
                let d = v.len();
                for r in 0..d {
                    let jr = if r == 0 { v[0] } else { -v[r] };
                    for c in 0..d {
                        let jc = if c == 0 { v[0] } else { -v[c] };
                        let j = if r != c {
                            0.0
                        } else if r == 0 {
                            1.0
                        } else {
                            -1.0
                        };
                        out[r * d + c] = (2.0 * jr * jc - j) / beta;
                    }
                }
            }
        }
    }
}

/// `out = u ∘ v` on `cone`.
pub fn product(cone: Cone, u: &[f64], v: &[f64], out: &mut [f64]) {
    match cone {
        Cone::NonNegative(_) => {
            for ((o, u), v) in out.iter_mut().zip(u).zip(v) {
                *o = u * v;
            }
        }
        Cone::SecondOrder(n) => {
            out[0] = u.iter().zip(v).map(|(a, b)| a * b).sum();
            for j in 1..n {
                out[j] = u[0] * v[j] + v[0] * u[j];
            }
        }
    }
}

/// `out = λ \ u`, the `x` with `λ ∘ x = u` (λ in the interior).
pub fn divide(cone: Cone, lambda: &[f64], u: &[f64], out: &mut [f64]) {
    match cone {
        Cone::NonNegative(_) => {
            for ((o, u), l) in out.iter_mut().zip(u).zip(lambda) {
                *o = u / l;
            }
        }
        Cone::SecondOrder(n) => {
            // x0 = (λ0 u0 − λ1ᵀu1) / det λ, x1 = (u1 − x0 λ1) / λ0.
            let l1u1: f64 = lambda[1..].iter().zip(&u[1..]).map(|(a, b)| a * b).sum();
            let x0 = (lambda[0] * u[0] - l1u1) / det(lambda);
            out[0] = x0;
            for j in 1..n {
                out[j] = (u[j] - x0 * lambda[j]) / lambda[0];
            }
        }
    }
}

/// Adds `a e` (the cone's identity times `a`) to `u`.
pub fn add_identity(cone: Cone, a: f64, u: &mut [f64]) {
    match cone {
        Cone::NonNegative(_) => u.iter_mut().for_each(|x| *x += a),
        Cone::SecondOrder(_) => u[0] += a,
    }
}

/// The smallest `a` with `u + a e` in the cone (negative if `u` is in the interior).
pub fn distance_to_boundary(cone: Cone, u: &[f64]) -> f64 {
    match cone {
        Cone::NonNegative(_) => -u.iter().copied().fold(f64::INFINITY, f64::min),
        Cone::SecondOrder(_) => u[1..].iter().map(|x| x * x).sum::<f64>().sqrt() - u[0],
    }
}

/// The largest `α ≥ 0` (∞ if unbounded) with `u + α d` in the cone, for `u` in its interior.
pub fn max_step(cone: Cone, u: &[f64], d: &[f64]) -> f64 {
    match cone {
        Cone::NonNegative(_) => u
            .iter()
            .zip(d)
            .filter(|(_, d)| **d < 0.0)
            .map(|(u, d)| -u / d)
            .fold(f64::INFINITY, f64::min),
        Cone::SecondOrder(_) => {
            // det(u + α d) = a α² + 2 b α + c, c = det u > 0: its smallest positive root.
            let a = det(d);
            let b = u[0] * d[0] - u[1..].iter().zip(&d[1..]).map(|(x, y)| x * y).sum::<f64>();
            let c = det(u).max(0.0);
            let disc = b * b - a * c;
            if b < 0.0 {
                if disc < 0.0 {
                    f64::INFINITY
                } else {
                    c / (-b + disc.sqrt())
                }
            } else if a < 0.0 {
                -(b + disc.max(0.0).sqrt()) / a
            } else {
                f64::INFINITY
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::prng::SplitMix64;

    fn interior(rng: &mut SplitMix64, n: usize) -> Vec<f64> {
        let mut u: Vec<f64> = (0..n).map(|_| rng.uniform(-1.0, 1.0)).collect();
        u[0] = u[1..].iter().map(|x| x * x).sum::<f64>().sqrt() + rng.uniform(0.01, 2.0);
        u
    }

    /// The Nesterov-Todd scaling of random interior pairs: `W z = W⁻¹ s`, `W⁻¹` inverts `W`, and
    /// the dense `W⁻¹` is what applying it gives.
    #[test]
    fn nesterov_todd_scaling_maps_z_and_s_to_the_same_point() {
        let mut rng = SplitMix64::new(7);
        for n in [2, 3, 4, 7] {
            for _ in 0..200 {
                let (s, z) = (interior(&mut rng, n), interior(&mut rng, n));
                let mut v = vec![0.0; n];
                let beta = scaling_of(Cone::SecondOrder(n), &s, &z, &mut v);
                let w = Scaling::SecondOrder { beta, v: &v };
                let (mut wz, mut wis, mut back) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
                w.apply(&z, &mut wz);
                w.apply_inverse(&s, &mut wis);
                w.apply_inverse(&wz, &mut back);
                for j in 0..n {
                    assert!(
                        (wz[j] - wis[j]).abs() < 1e-9 * (1.0 + wz[j].abs()),
                        "{wz:?} against {wis:?}"
                    );
                    assert!((back[j] - z[j]).abs() < 1e-9 * (1.0 + z[j].abs()));
                }
                let mut m = vec![0.0; n * n];
                w.inverse(&mut m);
                let mut t = vec![0.0; n];
                w.apply_inverse(&z, &mut t);
                for r in 0..n {
                    let mz: f64 = (0..n).map(|c| m[r * n + c] * z[c]).sum();
                    assert!((mz - t[r]).abs() < 1e-8 * (1.0 + t[r].abs()));
                }
            }
        }
    }

    /// `apply_inverse_twice` is the two applications with the sum between them, bit for bit, on
    /// random orthants and second-order cones.
    #[test]
    fn the_fused_double_inverse_is_the_two_applications() {
        let mut rng = SplitMix64::new(13);
        for cone in [Cone::NonNegative(5), Cone::SecondOrder(3), Cone::SecondOrder(4)] {
            let n = cone.dim();
            for _ in 0..100 {
                let (s, z) = match cone {
                    Cone::NonNegative(_) => {
                        let pos = |rng: &mut SplitMix64| (0..n).map(|_| rng.uniform(0.01, 3.0)).collect::<Vec<f64>>();
                        (pos(&mut rng), pos(&mut rng))
                    }
                    Cone::SecondOrder(_) => (interior(&mut rng, n), interior(&mut rng, n)),
                };
                let mut sc = Scalings::for_cones(&[cone]);
                let run = Run {
                    cone,
                    first: 0,
                    rows: 0..n,
                };
                sc.update(std::slice::from_ref(&run), &s, &z);
                let w = sc.get(&run);
                let (u, t): (Vec<f64>, Vec<f64>) =
                    (0..n).map(|_| (rng.uniform(-2.0, 2.0), rng.uniform(-2.0, 2.0))).unzip();
                let (mut a, mut b, mut tmp, mut fused) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
                w.apply_inverse(&u, &mut a);
                for (x, y) in a.iter_mut().zip(&t) {
                    *x += y;
                }
                w.apply_inverse(&a, &mut b);
                w.apply_inverse_twice(&u, &t, &mut tmp, &mut fused);
                assert_eq!(fused, b, "{cone:?}");
            }
        }
    }

    /// `λ \ (λ ∘ u) = u`, and the largest step lands on the boundary (`det = 0`) from the interior.
    #[test]
    fn division_inverts_the_product_and_steps_stop_at_the_boundary() {
        let mut rng = SplitMix64::new(11);
        for n in [3, 4] {
            let cone = Cone::SecondOrder(n);
            for _ in 0..200 {
                let lambda = interior(&mut rng, n);
                let u: Vec<f64> = (0..n).map(|_| rng.uniform(-1.0, 1.0)).collect();
                let (mut p, mut q) = (vec![0.0; n], vec![0.0; n]);
                product(cone, &lambda, &u, &mut p);
                divide(cone, &lambda, &p, &mut q);
                for j in 0..n {
                    assert!((q[j] - u[j]).abs() < 1e-8 * (1.0 + u[j].abs()));
                }
                let x = interior(&mut rng, n);
                let a = max_step(cone, &x, &u);
                if a.is_finite() {
                    let y: Vec<f64> = x.iter().zip(&u).map(|(x, d)| x + a * d).collect();
                    assert!(det(&y).abs() < 1e-8 * (1.0 + y[0] * y[0]) && y[0] >= -1e-9, "{y:?}");
                    let inside: Vec<f64> = x.iter().zip(&u).map(|(x, d)| x + 0.999 * a * d).collect();
                    assert!(distance_to_boundary(cone, &inside) < 0.0);
                } else {
                    let far: Vec<f64> = x.iter().zip(&u).map(|(x, d)| x + 1e6 * d).collect();
                    assert!(distance_to_boundary(cone, &far) <= 1e-6 * far[0].abs().max(1.0));
                }
            }
        }
    }
}
