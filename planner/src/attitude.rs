//! The paper's attitude set (eq. 5 with ψ free, ERRATA E23) as the set of thrust directions it
//! reaches, its convex pieces, and the recovery of `(φ, θ, ψ, T)` from a thrust vector.
//!
//! # The set
//! The thrust of eq. 4 is `F = R(Θ) e3 T` with `T ≤ 0`, so its direction is the body axis
//! `r = R e3 = −F / ‖F‖`. Write it in gnomonic coordinates `p = (r_x, r_y) / r_z = F_h / F_z`. At
//! `ψ = 0`, `r = [cφ sθ, −sφ, cφ cθ]`, so `p = (tan θ, −tan φ / cos θ)` and `|φ|, |θ| ≤ α` is
//!
//! `S0 = { |p_x| ≤ t, |p_y| ≤ t √(1 + p_x²) }`, `t = tan α`,
//!
//! a square whose two edges along x bulge outward towards its corners (the corners are at radius
//! `ρ_c = t √(2 + t²)`, angle `β_c = atan(1 / cos α)` from the x axis). A yaw ψ rotates `r` (and
//! `p`) by ψ about the vertical, so the paper's set is `G = ∪_{|ψ| ≤ α_ψ} Rot(ψ) S0`. In polar
//! coordinates `p = ρ (cos β, sin β)` and with `γ = β − ψ`, `Rot(−ψ) p ∈ S0` reads
//!
//! `(1 − t²/ρ²) / (1 + t²) ≤ cos² γ ≤ t² / ρ²`,
//!
//! which gives the yaws that realise a direction in closed form ([`AttitudeSet::yaws`]). For
//! α = α_ψ = 25°, `G` reaches 27.2° of tilt along x, 27.8° along y, and 34.8° (`ρ_c`) on the arcs
//! `β ∈ β_c ± α_ψ` (22.8°-72.8° and their mirror images), which the rotated corners sweep.
//!
//! # Not convex
//! `G` has a notch on each axis: along +x its boundary is the θ-edge of `S0` turned by −α_ψ on one
//! side and by +α_ψ on the other, meeting at 27.2°, while the chord between the two ends of the
//! arcs beside it (±22.8°) lies at 32.6°. So no convex set is exact: the largest acceleration
//! along x (at ±22.8°, where the arc begins) comes with a lateral component of either sign, and a
//! convex set can hold one of the two. The convex method therefore describes `G` by convex
//! pieces, each inside `G` and chosen per node from the iterate ([`AttitudeSet::select`]):
//!
//! * [`Piece::Slash`]: `conv(A ∪ −A)` of the arc `A` in the first quadrant, the disc `ρ ≤ ρ_c`
//!   cut by the slab `|n·p| ≤ ρ_c sin α_ψ` with `n` at `β_c + 90°`. It holds the arcs of the first
//!   and third quadrants, and with them the largest acceleration along +x, +y, −x and −y
//!   (22.8°, 72.8°, 202.8°, 252.8°): every support point of `G` a move in the first or third
//!   quadrant uses to speed up and to slow down.
//! * [`Piece::Backslash`]: its mirror image (`p_x → −p_x`), for the second and fourth quadrants.
//! * [`Piece::Square`]: `|p_x|, |p_y| ≤ t`, the attitudes reached at `ψ = 0` with the corners
//!   of `S0` cut off; it holds the axes up to 25° where the slabs reach less (21.6°).
//!
//! In the thrust vector every piece is a convex cone: rows `a·F ≤ 0` and, for the slabs, the
//! second-order cone `‖F_h‖ ≤ ρ_c (−F_z)`. Each contains hover (`p = 0`) and is star-shaped about
//! it, so a thrust vector moved towards hover (a plan flown slower, [`crate::convex::rounds`])
//! stays in its piece. Recovering the attitude from a thrust vector in a piece, `ψ` is the yaw of
//! smallest magnitude that realises it, and `φ, θ` follow from eq. 4 at that yaw; the unit tests
//! check the pieces against the set by sampling the Euler angles.

use crate::model::ThrustAxis;
use smallvec::{smallvec, SmallVec};

/// The yaw intervals of [`AttitudeSet::yaws`]: at most two per multiple of π the bound reaches,
/// ten for any bound of at most 2π, inline (the dense grid asks for them at every sample).
pub type YawIntervals = SmallVec<[[f64; 2]; 10]>;

/// The linear rows of a piece of the attitude set ([`AttitudeSet::rows`], six at most) or of the
/// square at a yaw ([`AttitudeSet::square_at`], four), inline (every node of every subproblem
/// asks for them).
pub type PieceRows = SmallVec<[[f64; 3]; 6]>;

/// A convex piece of the attitude set (module doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Piece {
    /// The arcs of the first and third quadrants (`p_x p_y ≥ 0`), and their chords.
    Slash,
    /// The arcs of the second and fourth quadrants, and their chords.
    Backslash,
    /// `|p_x|, |p_y| ≤ tan α` (ψ = 0).
    Square,
}

/// The attitude set `|φ|, |θ| ≤ tilt`, `|ψ| ≤ yaw` of eq. 5 (with a flight margin, the tilt may be
/// below the yaw bound).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeSet {
    /// Bound on `|φ|` and `|θ|` (rad).
    pub tilt: f64,
    /// Bound on `|ψ|` (rad).
    pub yaw: f64,
    /// `tan tilt`.
    t: f64,
    /// Radius of the corners of `S0` in `p`.
    rho_c: f64,
    /// Angle of the first corner of `S0` from the x axis (rad).
    beta_c: f64,
    /// Whether the quadrant pieces exist: the arcs `β_c ± yaw` stay inside the first quadrant.
    slabs: bool,
    /// The three slabs `|n·p| ≤ c` of [`Piece::Slash`] (with the disc `ρ ≤ ρ_c`).
    slash: [([f64; 2], f64); 3],
}

/// Relative tolerance of the membership tests (rounding of the cone programs' solutions).
const TOL: f64 = 1e-9;

/// Tolerance on the angles of the closed-form yaw intervals (rad).
const YAW_TOL: f64 = 1e-9;

/// A specific thrust shorter than this (m/s²) has no direction to bound: any attitude realises
/// it (the free-fall arcs of a minimum-time plan pass through zero thrust).
pub const NO_THRUST_M_S2: f64 = 1e-4;

impl AttitudeSet {
    /// The set of `|φ|, |θ| ≤ tilt`, `|ψ| ≤ yaw` (rad; `0 < tilt < π/2`, `0 ≤ yaw`).
    pub fn new(tilt: f64, yaw: f64) -> Self {
        let t = tilt.tan();
        let beta_c = (1.0 / tilt.cos()).atan();
        let mut set = Self {
            tilt,
            yaw,
            t,
            rho_c: t * (2.0 + t * t).sqrt(),
            beta_c,
            slabs: yaw > 1e-6 && beta_c + yaw < 0.5 * std::f64::consts::PI - 1e-6,
            slash: [([0.0; 2], 0.0); 3],
        };
        if set.slabs {
            set.slash = set.slash_slabs();
        }
        set
    }

    /// Radius of the arcs in gnomonic coordinates (the largest tilt is `atan ρ_c`).
    pub fn arc_radius(&self) -> f64 {
        self.rho_c
    }

    /// The pieces this set has: the two quadrant pieces when the yaw bound is positive and the
    /// arcs stay inside the quadrants (true for any yaw bound below 40° whatever the tilt), else
    /// the square alone.
    pub fn pieces(&self) -> &'static [Piece] {
        if self.slabs {
            &[Piece::Slash, Piece::Backslash]
        } else {
            &[Piece::Square]
        }
    }

    /// The three slabs `|n·p| ≤ c` of [`Piece::Slash`] (module doc): the edges from `(t, 0)` to
    /// the arc, from the arc to `(0, y)`, and from `(0, y)` to `(−t, 0)`, with `y ≤ t` the highest
    /// point of the y axis from which the edge to the arc stays inside the set (the set's
    /// boundary beyond the arc's end bends inwards, the more so the smaller the yaw bound).
    fn slash_slabs(&self) -> [([f64; 2], f64); 3] {
        let t = self.t;
        let at = |b: f64| [self.rho_c * b.cos(), self.rho_c * b.sin()];
        let (a0, a1) = (at(self.beta_c - self.yaw), at(self.beta_c + self.yaw));
        // Whether the segment p → q lies inside the set (sampled; the set is star-shaped about
        // hover, so the samples between the ends stand for the segment).
        let inside = |p: [f64; 2], q: [f64; 2]| {
            (0..=64).all(|s| {
                let w = s as f64 / 64.0;
                let r = [p[0] + w * (q[0] - p[0]), p[1] + w * (q[1] - p[1])];
                // F with F_h / F_z = r, shrunk by 1e-9 so the arc's end itself counts as inside.
                self.contains([-r[0] * (1.0 - 1e-9), -r[1] * (1.0 - 1e-9), -1.0])
            })
        };
        let y = if inside(a1, [0.0, t]) {
            t
        } else {
            let (mut lo, mut hi) = (0.0, t);
            for _ in 0..40 {
                let m = 0.5 * (lo + hi);
                if inside(a1, [0.0, m]) {
                    lo = m
                } else {
                    hi = m
                }
            }
            lo
        };
        // The outward normal of the edge p → q of a counterclockwise polygon, and its offset.
        let edge = |p: [f64; 2], q: [f64; 2]| {
            let d = [q[0] - p[0], q[1] - p[1]];
            let l = d[0].hypot(d[1]);
            let n = [d[1] / l, -d[0] / l];
            (n, n[0] * p[0] + n[1] * p[1])
        };
        [edge([t, 0.0], a0), edge(a1, [0.0, y]), edge([0.0, y], [-t, 0.0])]
    }

    /// The linear rows `a·F ≤ 0` of `piece`, and the radius `ρ` of its second-order cone
    /// `‖F_h‖ ≤ ρ (−F_z)` if it has one.
    pub fn rows(&self, piece: Piece) -> (PieceRows, Option<f64>) {
        // |n·p| ≤ c with p = F_h / F_z and F_z < 0: ±n·F_h + c F_z ≤ 0.
        let slab_rows = |mirror: f64| {
            let mut rows = PieceRows::new();
            for (n, c) in self.slash {
                let n = [mirror * n[0], n[1]];
                rows.push([n[0], n[1], c]);
                rows.push([-n[0], -n[1], c]);
            }
            rows
        };
        match piece {
            Piece::Slash => (slab_rows(1.0), Some(self.rho_c)),
            Piece::Backslash => (slab_rows(-1.0), Some(self.rho_c)),
            Piece::Square => (
                smallvec![
                    [1.0, 0.0, self.t],
                    [-1.0, 0.0, self.t],
                    [0.0, 1.0, self.t],
                    [0.0, -1.0, self.t],
                ],
                None,
            ),
        }
    }

    /// The rows `a·F ≤ 0` of the square `|φ|, |θ| ≤ atan(t)`-inner set at yaw `psi`: the square
    /// `|q|∞ ≤ t` of the direction turned back by the yaw, `q = Rot(−ψ) p` (inside `Rot(ψ) S0`).
    pub fn square_at(&self, psi: f64) -> PieceRows {
        let (sp, cp) = psi.sin_cos();
        let t = self.t;
        smallvec![[cp, sp, t], [-cp, -sp, t], [-sp, cp, t], [sp, -cp, t]]
    }

    /// Whether the thrust vector `f` lies in `piece` (to a relative tolerance).
    pub fn in_piece(&self, piece: Piece, f: [f64; 3]) -> bool {
        let scale = norm(f).max(1e-300);
        let (rows, disc) = self.rows(piece);
        let lin = rows
            .iter()
            .all(|a| a[0] * f[0] + a[1] * f[1] + a[2] * f[2] <= TOL * scale);
        let soc = disc.is_none_or(|rho| f[0].hypot(f[1]) <= rho * (-f[2]) + TOL * scale);
        lin && soc
    }

    /// How far `piece` reaches in gnomonic coordinates along the direction of `p` (∞ if it is not
    /// bounded that way).
    fn reach(&self, piece: Piece, p: [f64; 2]) -> f64 {
        let n = p[0].hypot(p[1]);
        if n == 0.0 {
            return 0.0;
        }
        let e = [p[0] / n, p[1] / n];
        let (rows, disc) = self.rows(piece);
        // a·F ≤ 0 with F = (λ e, −1) (F_z = −1, p = −λ e): −λ a_h·e − a_z ≤ 0.
        let mut reach = disc.unwrap_or(f64::INFINITY);
        for a in rows {
            let ae = -(a[0] * e[0] + a[1] * e[1]);
            if ae > 0.0 {
                reach = reach.min(a[2] / ae);
            }
        }
        reach
    }

    /// The piece for a node whose thrust vector in the iterate is `f`: of the pieces that hold it,
    /// the one that reaches further along its direction (a node speeding up or slowing down keeps
    /// the most room the way it pushes, and the iterate stays feasible); if neither holds it (an
    /// initial guess), the piece of its quadrant.
    pub fn select(&self, f: [f64; 3]) -> Piece {
        if !self.slabs {
            return Piece::Square;
        }
        let p = if f[2] < 0.0 {
            [f[0] / f[2], f[1] / f[2]]
        } else {
            [0.0, 0.0]
        };
        match (self.in_piece(Piece::Slash, f), self.in_piece(Piece::Backslash, f)) {
            (true, true) if self.reach(Piece::Backslash, p) > self.reach(Piece::Slash, p) => Piece::Backslash,
            (true, _) => Piece::Slash,
            (false, true) => Piece::Backslash,
            (false, false) if p[0] * p[1] >= 0.0 => Piece::Slash,
            (false, false) => Piece::Backslash,
        }
    }

    /// The yaws `|ψ| ≤ yaw` at which the direction of the specific thrust `f` (m/s²) has
    /// `|φ|, |θ| ≤ tilt`, as disjoint closed intervals in increasing order (empty if `f` is outside
    /// the set; every yaw below [`NO_THRUST_M_S2`]).
    pub fn yaws(&self, f: [f64; 3]) -> YawIntervals {
        let (pi, t) = (std::f64::consts::PI, self.t);
        if norm(f) < NO_THRUST_M_S2 {
            return smallvec![[-self.yaw, self.yaw]];
        }
        if !(f[2] < 0.0) {
            return YawIntervals::new();
        }
        let p = [f[0] / f[2], f[1] / f[2]];
        let rho2 = p[0] * p[0] + p[1] * p[1];
        if rho2 <= t * t * (1.0 + TOL) {
            // Inside the disc of radius t: every yaw.
            return smallvec![[-self.yaw, self.yaw]];
        }
        let hi = (t * t / rho2).min(1.0);
        let lo = ((1.0 - t * t / rho2) / (1.0 + t * t)).max(0.0);
        if lo > hi + TOL {
            return YawIntervals::new();
        }
        // |cos γ| ∈ [√lo, √hi] ⇔ the distance of γ to the nearest multiple of π is in [g1, g2];
        // widened by the tolerance, so that a direction on the boundary keeps its yaw.
        let g1 = (hi.sqrt().min(1.0).acos() - YAW_TOL).max(0.0);
        let g2 = lo.min(hi).sqrt().min(1.0).acos() + YAW_TOL;
        let beta = p[1].atan2(p[0]);
        let mut out = YawIntervals::new();
        for m in -2..=2 {
            let base = beta - m as f64 * pi;
            // γ ∈ [mπ + g1, mπ + g2] or [mπ − g2, mπ − g1], ψ = β − γ.
            for iv in [[base - g2, base - g1], [base + g1, base + g2]] {
                let (a, b) = (iv[0].max(-self.yaw), iv[1].min(self.yaw));
                if a <= b + YAW_TOL {
                    let (a, b) = (a.min(self.yaw), b.max(-self.yaw));
                    let (a, b) = if a <= b { (a, b) } else { (b, a) };
                    out.push([a, b]);
                }
            }
        }
        out.sort_by(|a, b| a[0].total_cmp(&b[0]));
        let mut merged = YawIntervals::new();
        for iv in out {
            match merged.last_mut() {
                Some(last) if iv[0] <= last[1] + 1e-12 => last[1] = last[1].max(iv[1]),
                _ => merged.push(iv),
            }
        }
        merged
    }

    /// Whether the thrust vector `f` has an attitude in the set.
    pub fn contains(&self, f: [f64; 3]) -> bool {
        !self.yaws(f).is_empty()
    }

    /// The yaw of smallest magnitude that realises `f`, or `None` outside the set.
    pub fn yaw_for(&self, f: [f64; 3]) -> Option<f64> {
        self.yaws(f)
            .iter()
            .map(|iv| 0f64.clamp(iv[0], iv[1]))
            .min_by(|a, b| a.abs().total_cmp(&b.abs()))
    }

    /// `[φ, θ]` of the specific thrust `f` (m/s²) at yaw `psi` (eq. 4 inverted:
    /// `R(φ, θ, ψ) e3 = −f / ‖f‖`); level below [`NO_THRUST_M_S2`].
    pub fn roll_pitch(f: [f64; 3], psi: f64) -> [f64; 2] {
        let n = norm(f);
        if n < NO_THRUST_M_S2 {
            return [0.0, 0.0];
        }
        let r = [-f[0] / n, -f[1] / n, -f[2] / n];
        let (sp, cp) = psi.sin_cos();
        // Rz(−ψ) r = [cφ sθ, −sφ, cφ cθ].
        let qx = cp * r[0] + sp * r[1];
        let qy = -sp * r[0] + cp * r[1];
        [(-qy).clamp(-1.0, 1.0).asin(), qx.atan2(r[2])]
    }

    /// The controls `[φ, θ, ψ, T]` of the thrust vector `f` (specific force, m/s²) at the yaw
    /// `psi`: `T = −‖f‖`.
    pub fn controls(f: [f64; 3], psi: f64) -> [f64; 4] {
        let [phi, theta] = Self::roll_pitch(f, psi);
        [phi, theta, psi, -norm(f)]
    }
}

fn norm(f: [f64; 3]) -> f64 {
    (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt()
}

/// `R(Θ) e3 T` (the thrust vector of controls `u = [φ, θ, ψ, T]`).
pub fn thrust_vector(u: [f64; 4]) -> [f64; 3] {
    ThrustAxis::new([u[0], u[1], u[2]]).r.map(|c| c * u[3])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::prng::SplitMix64;

    /// A thrust vector of unit magnitude with the given Euler angles.
    fn from_euler(phi: f64, theta: f64, psi: f64) -> [f64; 3] {
        thrust_vector([phi, theta, psi, -1.0])
    }

    /// The closed-form yaws against the definition: for random Euler angles inside the bounds the
    /// direction is in the set and its own yaw is among those found; at every yaw found, the
    /// recovered roll and pitch are within the tilt bound and reproduce the direction.
    #[test]
    fn yaws_are_exact_for_attitudes_inside_the_bounds() {
        let mut rng = SplitMix64::new(3);
        for (tilt_deg, yaw_deg) in [(25.0, 25.0), (20.0, 25.0), (10.0, 30.0), (30.0, 5.0), (25.0, 0.0)] {
            let set = AttitudeSet::new(f64::to_radians(tilt_deg), f64::to_radians(yaw_deg));
            for _ in 0..2000 {
                let mut u = || rng.next_f64() * 2.0 - 1.0;
                let (phi, theta, psi) = (u() * set.tilt, u() * set.tilt, u() * set.yaw);
                let f = from_euler(phi, theta, psi);
                let ivs = set.yaws(f);
                assert!(
                    ivs.iter().any(|iv| iv[0] - 1e-9 <= psi && psi <= iv[1] + 1e-9),
                    "({tilt_deg}, {yaw_deg}): yaw {psi} of ({phi}, {theta}) not in {ivs:?}"
                );
                for iv in &ivs {
                    for y in [iv[0], 0.5 * (iv[0] + iv[1]), iv[1]] {
                        let [ph, th] = AttitudeSet::roll_pitch(f, y);
                        assert!(ph.abs() <= set.tilt + 1e-7 && th.abs() <= set.tilt + 1e-7);
                        let g = from_euler(ph, th, y);
                        for c in 0..3 {
                            assert!((g[c] - f[c]).abs() < 1e-9, "{g:?} against {f:?}");
                        }
                    }
                }
            }
        }
    }

    /// The closed form against a scan of the yaw: a direction is in the set iff some yaw on a fine
    /// grid gives roll and pitch within the bound by eq. 4 inverted, for random directions around
    /// the boundary (Euler angles up to 1.3 times the bounds); directions within 1e-6 rad of the
    /// boundary at the best yaw of the scan are left out, where the grid cannot decide.
    #[test]
    fn membership_matches_a_scan_of_the_yaw() {
        let mut rng = SplitMix64::new(5);
        for (tilt_deg, yaw_deg) in [(25.0, 25.0), (20.0, 25.0), (30.0, 5.0)] {
            let set = AttitudeSet::new(f64::to_radians(tilt_deg), f64::to_radians(yaw_deg));
            let (mut inside, mut outside) = (0, 0);
            for _ in 0..3000 {
                let mut u = || rng.next_f64() * 2.0 - 1.0;
                let (phi, theta, psi) = (1.3 * u() * set.tilt, 1.3 * u() * set.tilt, 1.3 * u() * set.yaw);
                let f = from_euler(phi, theta, psi);
                let steps = 20_000;
                let margin = (0..=steps)
                    .map(|s| {
                        let y = (2.0 * s as f64 / steps as f64 - 1.0) * set.yaw;
                        let [ph, th] = AttitudeSet::roll_pitch(f, y);
                        set.tilt - ph.abs().max(th.abs())
                    })
                    .fold(f64::NEG_INFINITY, f64::max);
                if margin.abs() < 1e-6 {
                    continue;
                }
                assert_eq!(
                    set.contains(f),
                    margin > 0.0,
                    "({tilt_deg}, {yaw_deg}): {f:?}, scan margin {margin}"
                );
                if margin > 0.0 {
                    inside += 1
                } else {
                    outside += 1
                }
            }
            assert!(inside > 300 && outside > 300, "{inside} inside, {outside} outside");
        }
    }

    /// Every piece lies inside the set: points on each piece's boundary (where it is furthest
    /// from hover) have an attitude within the bounds, for several tilt and yaw bounds.
    #[test]
    fn pieces_lie_inside_the_set() {
        for (tilt_deg, yaw_deg) in [
            (25.0, 25.0),
            (20.0, 25.0),
            (10.0, 30.0),
            (30.0, 5.0),
            (25.0, 0.0),
            (40.0, 20.0),
        ] {
            let set = AttitudeSet::new(f64::to_radians(tilt_deg), f64::to_radians(yaw_deg));
            for &piece in set.pieces() {
                for s in 0..720 {
                    let b = s as f64 / 720.0 * std::f64::consts::TAU;
                    let p = [b.cos(), b.sin()];
                    let reach = set.reach(piece, p);
                    // F with F_h / F_z = reach · p: F = (−reach p, −1).
                    let f = [-reach * p[0], -reach * p[1], -1.0];
                    assert!(set.in_piece(piece, f), "{piece:?} at {b}");
                    assert!(
                        set.contains(f),
                        "({tilt_deg}, {yaw_deg}) {piece:?}: boundary point at β = {:.2}° (reach {reach}) outside the set",
                        b.to_degrees()
                    );
                }
            }
        }
    }

    /// What the pieces recover at α = α_ψ = 25°: the set's largest tilt (34.8°) on the arcs, the
    /// largest accelerations along each axis (the support of the set, at the arcs' ends), and the
    /// notch on the axes that makes the set nonconvex (27.2° on x between 32.6° on the chord).
    #[test]
    fn the_pieces_recover_the_support_of_the_set_along_the_axes() {
        let set = AttitudeSet::new(25f64.to_radians(), 25f64.to_radians());
        let deg = |r: f64| r.atan().to_degrees();
        assert!((deg(set.arc_radius()) - 34.78).abs() < 0.01);
        // Support of a piece along unit direction e in p: max e·p over its boundary.
        let support = |piece: Piece, e: [f64; 2]| {
            (0..200_000)
                .map(|s| {
                    let b = s as f64 / 200_000.0 * std::f64::consts::TAU;
                    let r = set.reach(piece, [b.cos(), b.sin()]);
                    r * (b.cos() * e[0] + b.sin() * e[1])
                })
                .fold(f64::NEG_INFINITY, f64::max)
        };
        for e in [[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]] {
            // The set's own support by its Euler angles: max e·p over a fine attitude grid.
            let n = 60;
            let mut h = f64::NEG_INFINITY;
            for a in 0..=n {
                for b in 0..=n {
                    for c in 0..=n {
                        let s = |i: usize| (2.0 * i as f64 / n as f64 - 1.0) * 25f64.to_radians();
                        let f = from_euler(s(a), s(b), s(c));
                        h = h.max(e[0] * f[0] / f[2] + e[1] * f[1] / f[2]);
                    }
                }
            }
            for piece in [Piece::Slash, Piece::Backslash] {
                let hp = support(piece, e);
                assert!((hp - h).abs() < 1e-4 * h, "{piece:?} along {e:?}: {hp} against {h}");
            }
        }
        // The notch: along +x the set reaches 27.2°, the chord between the arcs' ends 32.6°.
        let on_x = |tilt_deg: f64| {
            let q = tilt_deg.to_radians().tan();
            set.contains([-q, 0.0, -1.0])
        };
        assert!(on_x(27.1) && !on_x(27.4) && !on_x(32.5));
        assert!(set.contains([-0.6392 * 0.995, 0.2688 * 0.995, -1.0]));
    }

    /// The yaw of smallest magnitude: zero inside `S0`, the arc's own yaw at a rotated corner.
    #[test]
    fn yaw_for_prefers_zero_and_finds_the_corners() {
        let set = AttitudeSet::new(25f64.to_radians(), 25f64.to_radians());
        let a = 25f64.to_radians();
        assert_eq!(set.yaw_for(from_euler(0.3, -0.2, 0.0)), Some(0.0));
        for psi in [-a, -0.2, 0.1, a] {
            let f = from_euler(a, a, psi);
            let y = set.yaw_for(f).unwrap();
            assert!((y - psi).abs() < 1e-6, "corner at ψ = {psi}: yaw {y}");
        }
        assert_eq!(set.yaw_for([-1.0, 0.0, -1.0]), None);
    }
}
