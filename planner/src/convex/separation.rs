//! The separation rows of eq. 9 / E18 linearised at the iterate (the one nonconvex constraint of
//! the convex program), and the fixed points a partial round keeps its airframes from.

use super::layout::{distance, pos, Layout, Where};
use crate::transcription::{norm, Transcription};

/// A point an airframe of the program keeps `s_min` from: a held airframe's position at a node
/// or at a refinement point, in a partial refinement round ([`super::rounds`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Keepout {
    /// Airframe of the program.
    pub i: usize,
    /// Node `k`, or `None` for a refinement point at `basis`.
    pub node: Option<usize>,
    /// State basis over the K+1 support points (index 0 is the start); empty for a node.
    pub basis: Vec<f64>,
    /// The point (m, NED).
    pub p: [f64; 3],
}

/// The other side of a separation row.
#[derive(Debug, Clone, Copy)]
pub(super) enum Partner {
    Airframe(usize),
    Fixed([f64; 3]),
}

/// One separation row `n̂ᵀ(P_i(τ) − P_j(τ)) ≥ s_min − e`, or `n̂ᵀ(P_i(τ) − p) ≥ s_min − e` for a
/// fixed point `p`.
#[derive(Debug, Clone)]
pub(super) struct SepRow<'a> {
    pub(super) i: usize,
    pub(super) j: Partner,
    /// Node `k` (a single unit weight) or a refinement point's state basis over the K+1 support
    /// points (index 0 is the start).
    pub(super) at: Where<'a>,
    pub(super) n: [f64; 3],
}

impl<'a> SepRow<'a> {
    /// The row of pair (i, j) at `at`, linearised at the iterate `z`, and the pair's distance there.
    pub(super) fn linearised(
        tr: &Transcription,
        z: &[f64],
        lay: &Layout,
        i: usize,
        j: usize,
        at: Where<'a>,
    ) -> (Self, f64) {
        let (dv, dn) = distance(tr, z, lay, i, j, &at);
        (
            Self {
                i,
                j: Partner::Airframe(j),
                n: direction(dv, dn, i, j),
                at,
            },
            dn,
        )
    }

    /// The row of keep-out `ko`, linearised at the iterate `z`.
    pub(super) fn keepout(tr: &Transcription, z: &[f64], lay: &Layout, ko: &'a Keepout) -> Self {
        let at = match ko.node {
            Some(k) => Where::Node(k),
            None => Where::Basis(&ko.basis),
        };
        let mut row = Self {
            i: ko.i,
            j: Partner::Fixed(ko.p),
            n: [0.0; 3],
            at,
        };
        let (dv, dn) = row.gap(tr, z, lay);
        row.n = direction(dv, dn, ko.i, usize::MAX);
        row
    }

    /// The row's margin at `z`: `n̂ᵀ(P_i − P_j) − s_min` (m), negative where it is violated.
    pub(super) fn margin(&self, tr: &Transcription, z: &[f64], lay: &Layout) -> f64 {
        let (dv, _) = self.gap(tr, z, lay);
        self.n[0] * dv[0] + self.n[1] * dv[1] + self.n[2] * dv[2] - tr.sep
    }

    /// `P_i − P_j` (or `P_i − p`) at the row's point in `z`, and its norm.
    fn gap(&self, tr: &Transcription, z: &[f64], lay: &Layout) -> ([f64; 3], f64) {
        match self.j {
            Partner::Airframe(j) => distance(tr, z, lay, self.i, j, &self.at),
            Partner::Fixed(p) => {
                let a = pos(tr, z, lay, self.i, &self.at);
                let d = [a[0] - p[0], a[1] - p[1], a[2] - p[2]];
                (d, norm(d))
            }
        }
    }
}

/// The unit direction of `d`, or, for coincident points, a horizontal direction fixed by the pair
/// (any unit vector is a valid linearisation of `‖·‖` there).
fn direction(d: [f64; 3], n: f64, i: usize, j: usize) -> [f64; 3] {
    if n > 1e-6 {
        [d[0] / n, d[1] / n, d[2] / n]
    } else {
        let a = (i * 7 + j * 13) as f64;
        [a.cos(), a.sin(), 0.0]
    }
}
