//! Assembly of the subproblems' sparse matrices from triplets in linear time.
//!
//! Written here because clarabel's `CscMatrix::new_from_triplets` orders the triplets by a
//! comparison sort through an index permutation, a visible share of a solve (docs/planner.md,
//! "Profile"). Two stable counting sorts (by row, then by column) give the same column-major order
//! in O(nnz + m + n), and repeated entries are summed in the order they were given, as clarabel
//! does, so the matrix is the same to the bit.

use clarabel::algebra::CscMatrix;

/// The `m × n` matrix with entries `v[e]` at `(r[e], c[e])`; repeated positions are summed.
///
/// # Panics
/// When the three vectors differ in length or an index is out of range (a bug of the caller,
/// as in `CscMatrix::new_from_triplets`).
///
/// ```
/// let a = planner::csc::from_triplets(2, 2, vec![1, 0, 1], vec![0, 1, 0], vec![1.0, 2.0, 3.0]);
/// assert_eq!(a.colptr, vec![0, 1, 2]);
/// assert_eq!(a.rowval, vec![1, 0]);
/// assert_eq!(a.nzval, vec![4.0, 2.0]);
/// ```
pub fn from_triplets(m: usize, n: usize, r: Vec<usize>, c: Vec<usize>, v: Vec<f64>) -> CscMatrix<f64> {
    assert!(
        r.len() == c.len() && c.len() == v.len(),
        "triplet vectors differ in length"
    );
    let nnz = v.len();
    // Pass 1: stable by row. Pass 2: stable by column, so rows ascend within each column and
    // repeated positions keep their given order.
    let by_row = counting_order(m, &r, (0..nnz).collect());
    let order = counting_order(n, &c, by_row);
    let mut colptr = vec![0usize; n + 1];
    let mut rowval = Vec::with_capacity(nnz);
    let mut nzval = Vec::with_capacity(nnz);
    let mut col = 0;
    for e in order {
        while col < c[e] {
            col += 1;
            colptr[col] = rowval.len();
        }
        if rowval.len() > colptr[col] && rowval.last() == Some(&r[e]) {
            *nzval.last_mut().expect("an entry of this column") += v[e];
        } else {
            rowval.push(r[e]);
            nzval.push(v[e]);
        }
    }
    while col < n {
        col += 1;
        colptr[col] = rowval.len();
    }
    CscMatrix::new(m, n, colptr, rowval, nzval)
}

/// `items` reordered stably by `key[item]` (each key below `buckets`).
fn counting_order(buckets: usize, key: &[usize], items: Vec<usize>) -> Vec<usize> {
    let mut start = vec![0usize; buckets + 1];
    for &e in &items {
        assert!(key[e] < buckets, "triplet index {} out of range {}", key[e], buckets);
        start[key[e] + 1] += 1;
    }
    for b in 0..buckets {
        start[b + 1] += start[b];
    }
    let mut out = vec![0usize; items.len()];
    for e in items {
        out[start[key[e]]] = e;
        start[key[e]] += 1;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::prng::SplitMix64;

    /// Random triplets with many repeated positions, against clarabel's own constructor.
    #[test]
    fn matches_clarabel_on_random_triplets_with_repeats() {
        let mut rng = SplitMix64::new(7);
        for &(m, n, nnz) in &[(1, 1, 0), (3, 5, 40), (40, 7, 300), (7, 40, 300), (200, 150, 2000)] {
            let (mut r, mut c, mut v) = (Vec::new(), Vec::new(), Vec::new());
            for _ in 0..nnz {
                r.push(rng.below(m));
                c.push(rng.below(n));
                v.push(rng.uniform(-0.5, 0.5));
            }
            let ours = from_triplets(m, n, r.clone(), c.clone(), v.clone());
            let theirs = CscMatrix::new_from_triplets(m, n, r, c, v);
            assert_eq!(ours.colptr, theirs.colptr, "{m}x{n}, {nnz} entries");
            assert_eq!(ours.rowval, theirs.rowval, "{m}x{n}, {nnz} entries");
            // Bit-identical: repeated entries are summed in the same order.
            let bits = |x: &[f64]| x.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&ours.nzval), bits(&theirs.nzval), "{m}x{n}, {nnz} entries");
        }
    }

    #[test]
    fn empty_trailing_columns_and_rows_are_kept() {
        let a = from_triplets(4, 3, vec![2], vec![0], vec![1.5]);
        assert_eq!((a.m, a.n), (4, 3));
        assert_eq!(a.colptr, vec![0, 1, 1, 1]);
        assert_eq!(a.rowval, vec![2]);
    }
}
