//! The RRT initial guess of section III.A.2 with the collision strategy of III.A.3.
//!
//! Airframes plan in turn. Each grows a tree from its start: Step 1 picks `q_rand` (the goal with
//! probability `p_g`, else a uniform point of the task box), Step 2 the nearest tree node `q_near`,
//! Step 3 extends one step δ towards `q_rand`; `q_new` at tree depth k is kept only if it is at least
//! the separation away from every earlier airframe's path points at iterations k−1..k+1 (an airframe
//! that has arrived holds its goal), else a new `q_rand` is drawn. Step 4 stops when `q_new` is within
//! δ of the goal and the goal itself, held from then on, conflicts with no earlier path (if it does,
//! the airframe waits one iteration where it is, an addition to the paper's steps). The same step
//! for all airframes makes the depth a common clock. Deterministic for a seed.

use crate::prng::SplitMix64;
use crate::scenario::{dist, Scenario};
use kiddo::{KdTree, SquaredEuclidean};
use std::collections::HashMap;

/// Why the RRT found no path.
#[derive(Debug, Clone, PartialEq)]
pub enum RrtError {
    /// The tree of `airframe` did not reach its goal within `max_samples` samples.
    NoPath { airframe: usize, samples: usize },
}

impl std::fmt::Display for RrtError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NoPath { airframe, samples } => {
                write!(f, "RRT: airframe {airframe} found no conflict-free path to its goal in rrt.max_samples = {samples} samples")
            }
        }
    }
}

impl std::error::Error for RrtError {}

/// Paths on the common clock: `paths[i][k]` is airframe i's point at iteration k (its last point
/// is its goal, held afterwards).
#[derive(Debug, Clone, PartialEq)]
pub struct RrtPaths {
    /// One path per airframe.
    pub paths: Vec<Vec<[f64; 3]>>,
    /// Tree nodes grown in total.
    pub nodes: usize,
}

fn at(path: &[[f64; 3]], k: usize) -> [f64; 3] {
    path[k.min(path.len() - 1)]
}

/// Whether point `q` at iteration `k` keeps `sep` from every path in `others` at iterations k−1..k+1.
fn free(q: [f64; 3], k: usize, others: &[Vec<[f64; 3]>], sep: f64) -> bool {
    others
        .iter()
        .all(|p| (k.saturating_sub(1)..=k + 1).all(|m| dist(q, at(p, m)) >= sep))
}

/// Whether holding `goal` from iteration `k` on keeps `sep` from every path in `others`.
fn hold_free(goal: [f64; 3], k: usize, others: &[Vec<[f64; 3]>], sep: f64) -> bool {
    others
        .iter()
        .all(|p| (k.saturating_sub(1)..p.len().max(k + 2)).all(|m| dist(goal, at(p, m)) >= sep))
}

/// Points from `a` to `b` (exclusive of `a`, inclusive of `b`) spaced at most `step` apart.
fn segment(a: [f64; 3], b: [f64; 3], step: f64) -> Vec<[f64; 3]> {
    let n = (dist(a, b) / step).ceil().max(1.0) as usize;
    (1..=n)
        .map(|s| {
            let t = s as f64 / n as f64;
            [
                a[0] + t * (b[0] - a[0]),
                a[1] + t * (b[1] - a[1]),
                a[2] + t * (b[2] - a[2]),
            ]
        })
        .collect()
}

/// Shortens `path` by straight shortcuts that keep the collision strategy on the (re-timed) clock;
/// returns `None` when no valid shortened path is found (the raw path is then kept).
fn smooth(path: &[[f64; 3]], others: &[Vec<[f64; 3]>], sep: f64, step: f64) -> Option<Vec<[f64; 3]>> {
    let mut out = vec![path[0]];
    let mut a = 0;
    while a + 1 < path.len() {
        let mut found = None;
        for b in (a + 1..path.len()).rev() {
            let seg = segment(path[a], path[b], step);
            let k0 = out.len();
            let ok = seg.iter().enumerate().all(|(s, &q)| free(q, k0 + s, others, sep))
                && (b + 1 < path.len() || hold_free(path[b], k0 + seg.len() - 1, others, sep));
            if ok {
                found = Some((b, seg));
                break;
            }
        }
        let (b, seg) = found?;
        out.extend(seg);
        a = b;
    }
    Some(out)
}

/// One airframe's tree: nodes `(point, parent, depth)` and a k-d tree over their distinct points
/// for Step 2. A linear scan made Step 2 quadratic in the samples, most of the RRT's time on the
/// generated scenarios where one airframe uses all `max_samples`.
///
/// Ties between distinct points at exactly the same distance go to whichever the k-d tree finds
/// (the linear scan took the newest); with uniformly sampled points that needs exact equidistance.
/// kiddo 5's buckets also answer wrongly for thousands of points that share two coordinates (on a
/// few lines), which the RRT's samples never do; points on a plane (a scenario whose altitude box
/// is flat) are tested.
struct Tree {
    nodes: Vec<([f64; 3], usize, usize)>,
    kd: KdTree<f64, 3>,
    /// Per distinct point (the k-d tree's item): its newest node. A wait adds a node at a point the
    /// tree already holds, and among the nodes at one point Step 2 takes the newest, so later
    /// samples extend the wait; the k-d tree itself holds each point once (its buckets cannot split
    /// duplicates).
    newest: Vec<usize>,
    slot: HashMap<[u64; 3], usize>,
}

impl Tree {
    fn new(root: [f64; 3]) -> Self {
        let mut t = Self {
            nodes: Vec::new(),
            kd: KdTree::new(),
            newest: Vec::new(),
            slot: HashMap::new(),
        };
        t.push(root, usize::MAX, 0);
        t
    }

    /// Adds a node and returns its index.
    fn push(&mut self, q: [f64; 3], parent: usize, depth: usize) -> usize {
        let id = self.nodes.len();
        self.nodes.push((q, parent, depth));
        let key = q.map(f64::to_bits);
        match self.slot.get(&key) {
            Some(&s) => self.newest[s] = id,
            None => {
                let s = self.newest.len();
                self.newest.push(id);
                self.slot.insert(key, s);
                self.kd.add(&q, s as u64);
            }
        }
        id
    }

    /// Step 2: the node nearest to `q` and its distance.
    fn nearest(&self, q: [f64; 3]) -> (usize, f64) {
        let n = self.kd.nearest_one::<SquaredEuclidean>(&q);
        (self.newest[n.item as usize], n.distance.sqrt())
    }
}

/// Plans the RRT paths of all airframes of `scn`.
pub fn plan(scn: &Scenario) -> Result<RrtPaths, RrtError> {
    let r = &scn.rrt;
    let sep = scn.separation_m;
    let step = r.step_m;
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for a in &scn.airframes {
        for p in [a.start, a.goal] {
            for c in 0..3 {
                lo[c] = lo[c].min(p[c]);
                hi[c] = hi[c].max(p[c]);
            }
        }
    }
    for c in 0..2 {
        lo[c] = (lo[c] - r.margin_m).max(-scn.bounds.xy_m);
        hi[c] = (hi[c] + r.margin_m).min(scn.bounds.xy_m);
    }
    lo[2] = (lo[2] - r.alt_margin_m).max(-scn.bounds.alt_max_m);
    hi[2] = hi[2].min(0.0);
    let mut rng = SplitMix64::new(r.seed);
    let mut paths: Vec<Vec<[f64; 3]>> = Vec::with_capacity(scn.airframes.len());
    let mut total = 0;
    for (i, af) in scn.airframes.iter().enumerate() {
        // Tree: point, parent, depth.
        let mut tree = Tree::new(af.start);
        let mut reached = None;
        if dist(af.start, af.goal) < 1e-9 && hold_free(af.goal, 0, &paths, sep) {
            reached = Some(0);
        }
        let mut samples = 0;
        while reached.is_none() && samples < r.max_samples {
            samples += 1;
            // Step 1.
            let q_rand = if rng.next_f64() < r.goal_bias {
                af.goal
            } else {
                [
                    rng.uniform(lo[0], hi[0]),
                    rng.uniform(lo[1], hi[1]),
                    rng.uniform(lo[2], hi[2]),
                ]
            };
            // Step 2.
            let (near, dn) = tree.nearest(q_rand);
            // Step 3.
            let qn = tree.nodes[near].0;
            let q_new = if dn <= step {
                q_rand
            } else {
                let t = step / dn;
                [
                    qn[0] + t * (q_rand[0] - qn[0]),
                    qn[1] + t * (q_rand[1] - qn[1]),
                    qn[2] + t * (q_rand[2] - qn[2]),
                ]
            };
            let depth = tree.nodes[near].2 + 1;
            if !free(q_new, depth, &paths, sep) {
                continue;
            }
            if dist(q_new, af.goal) < 1e-9 && !hold_free(af.goal, depth, &paths, sep) {
                // Arriving now would block an earlier airframe that still passes the goal: wait
                // one iteration at q_near instead (ties in Step 2 prefer the newest node, so later
                // goal samples extend the wait).
                if free(qn, depth, &paths, sep) {
                    tree.push(qn, near, depth);
                }
                continue;
            }
            let id = tree.push(q_new, near, depth);
            // Step 4.
            if dist(q_new, af.goal) <= step {
                if dist(q_new, af.goal) < 1e-9 {
                    if hold_free(af.goal, depth, &paths, sep) {
                        reached = Some(id);
                    }
                } else if free(af.goal, depth + 1, &paths, sep) && hold_free(af.goal, depth + 1, &paths, sep) {
                    reached = Some(tree.push(af.goal, id, depth + 1));
                } else if free(q_new, depth + 1, &paths, sep) {
                    // The goal is not yet free to hold (an earlier airframe still passes it): wait
                    // one iteration at q_new. Ties in Step 2 prefer the newest node, so later goal
                    // samples extend the wait.
                    tree.push(q_new, id, depth + 1);
                }
            }
        }
        total += tree.nodes.len();
        let Some(mut id) = reached else {
            return Err(RrtError::NoPath {
                airframe: i,
                samples: r.max_samples,
            });
        };
        let mut path = Vec::new();
        loop {
            path.push(tree.nodes[id].0);
            if tree.nodes[id].1 == usize::MAX {
                break;
            }
            id = tree.nodes[id].1;
        }
        path.reverse();
        if r.smooth {
            if let Some(s) = smooth(&path, &paths, sep, step) {
                path = s;
            }
        }
        paths.push(path);
    }
    Ok(RrtPaths { paths, nodes: total })
}

/// Smallest distance between any two paths on the common clock (for checks and tests).
pub fn min_clock_separation(paths: &[Vec<[f64; 3]>]) -> f64 {
    let len = paths.iter().map(|p| p.len()).max().unwrap_or(0);
    let mut m = f64::INFINITY;
    for k in 0..len {
        for i in 0..paths.len() {
            for j in i + 1..paths.len() {
                m = m.min(dist(at(&paths[i], k), at(&paths[j], k)));
            }
        }
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points on one plane (all samples at one altitude, as in a scenario whose altitude box is
    /// flat) are answered as a linear scan answers them.
    #[test]
    fn nearest_node_on_a_plane_matches_a_linear_scan() {
        let mut rng = SplitMix64::new(11);
        let mut tree = Tree::new([0.0, 0.0, -10.0]);
        for n in 0..5000 {
            let q = [rng.uniform(-50.0, 200.0), rng.uniform(-50.0, 300.0), -10.0];
            tree.push(q, tree.nodes.len() - 1, n + 1);
        }
        for _ in 0..5000 {
            let q = [rng.uniform(-60.0, 210.0), rng.uniform(-60.0, 310.0), -10.0];
            let best = tree.nodes.iter().map(|n| dist(n.0, q)).fold(f64::INFINITY, f64::min);
            let (idx, d) = tree.nearest(q);
            assert!(
                (d - best).abs() <= 1e-9 && (dist(tree.nodes[idx].0, q) - best).abs() <= 1e-9,
                "query {q:?}"
            );
        }
    }

    /// Step 2 by the k-d tree answers as a linear scan over all nodes does, ties between the nodes
    /// at one point (waits) going to the newest; 40 duplicates exceed one k-d bucket.
    #[test]
    fn nearest_node_matches_a_linear_scan() {
        let mut rng = SplitMix64::new(7);
        let mut pt = || {
            [
                rng.uniform(-50.0, 50.0),
                rng.uniform(-50.0, 50.0),
                rng.uniform(-30.0, 0.0),
            ]
        };
        let mut tree = Tree::new([0.0, 0.0, -10.0]);
        for n in 0..3000 {
            let q = pt();
            let parent = tree.nodes.len() - 1;
            let id = tree.push(q, parent, n + 1);
            if n % 100 == 0 {
                for w in 0..40 {
                    tree.push(q, id, n + 2 + w);
                }
            }
        }
        let queries: Vec<[f64; 3]> = (0..500)
            .map(|_| pt())
            .chain(tree.nodes.iter().step_by(97).map(|n| n.0))
            .collect();
        for q in queries {
            let linear = tree
                .nodes
                .iter()
                .enumerate()
                .map(|(idx, n)| (idx, dist(n.0, q)))
                .fold((0, f64::INFINITY), |b, c| if c.1 <= b.1 { c } else { b });
            let (idx, d) = tree.nearest(q);
            assert_eq!(idx, linear.0, "query {q:?}");
            assert!((d - linear.1).abs() <= 1e-9 * (1.0 + linear.1));
        }
    }
}
