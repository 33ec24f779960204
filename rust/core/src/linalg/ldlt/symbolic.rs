//! The analysis of one symmetric pattern: the fill-reducing ordering and supernodes from
//! faer's symbolic Cholesky, the permuted lower triangle, which supernodes
//! update which, and the subtrees that can be factorized in parallel.

use faer::sparse::linalg::cholesky::supernodal::SymbolicSupernodalCholesky;
use faer::sparse::linalg::cholesky::{CholeskySymbolicParams, SymbolicCholeskyRaw};
use faer::sparse::linalg::SupernodalThreshold;

use super::SymmetricSymbolic;
use crate::linalg::pattern::Pattern;

/// A subtree is factorized on its own thread when it holds at most this share
/// of the flops: small enough to balance two threads and more, large enough
/// that the top of the tree keeps the big separators (parallel products).
const SUBTREE_SHARE: f64 = 1.0 / 8.0;

/// Whether the pattern is structurally symmetric (the case `LDLᵀ` handles):
/// each column's rows, sorted, equal the same row's columns.
pub fn is_symmetric(p: &Pattern) -> bool {
    let n = p.n;
    let mut ptr = vec![0usize; n + 1];
    for &i in &p.row_idx {
        ptr[i + 1] += 1;
    }
    for i in 0..n {
        ptr[i + 1] += ptr[i];
    }
    // Columns of the transpose, filled in increasing j: already sorted.
    let mut next = ptr.clone();
    let mut cols = vec![0usize; p.row_idx.len()];
    for j in 0..n {
        for &i in &p.row_idx[p.col_ptr[j]..p.col_ptr[j + 1]] {
            cols[next[i]] = j;
            next[i] += 1;
        }
    }
    (0..n).all(|j| {
        let mut rows = p.row_idx[p.col_ptr[j]..p.col_ptr[j + 1]].to_vec();
        rows.sort_unstable();
        rows == cols[ptr[j]..ptr[j + 1]]
    })
}

impl SymmetricSymbolic {
    /// Ordering and supernodal analysis of a structurally symmetric pattern:
    /// `fill` is the fill-reducing order (position → dof), AMD's if `None`.
    pub fn new(p: &Pattern, fill: Option<&[usize]>) -> Result<Self, String> {
        let n = p.n;
        let params = CholeskySymbolicParams {
            supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
            ..Default::default()
        };
        let symbolic = crate::linalg::ordering::symbolic_cholesky(p, fill, params)?;
        let (perm_fwd, perm_inv) = match symbolic.perm() {
            Some(perm) => {
                let (fwd, inv) = perm.arrays();
                (fwd.to_vec(), inv.to_vec())
            }
            None => ((0..n).collect(), (0..n).collect()),
        };
        let (lower_ptr, lower_row, lower_src) = permuted_lower(p, &perm_inv);
        let mut this = SymmetricSymbolic {
            n,
            perm_fwd,
            symbolic,
            lower_ptr,
            lower_row,
            lower_src,
            owner: Vec::new(),
            updaters_ptr: Vec::new(),
            updaters: Vec::new(),
            subtrees: Vec::new(),
            top: Vec::new(),
        };
        this.owner = column_owners(this.supernodal());
        this.find_updaters();
        this.split_tree();
        Ok(this)
    }

    /// The parallel schedule: maximal subtrees with at most `SUBTREE_SHARE` of
    /// the flops, and the rest (their ancestors) on top. Falls back to one
    /// sequential sweep if the supernodes are not in postorder.
    fn split_tree(&mut self) {
        let sn = self.supernodal();
        let ns = sn.n_supernodes();
        let owner = &self.owner;
        let parent: Vec<Option<usize>> = (0..ns)
            .map(|s| sn.supernode(s).pattern().first().map(|&r| owner[r]))
            .collect();
        let mut size = vec![1usize; ns];
        let mut weight: Vec<f64> = (0..ns)
            .map(|s| {
                let nc = (sn.supernode_end()[s] - sn.supernode_begin()[s]) as f64;
                let nr = nc + sn.supernode(s).pattern().len() as f64;
                nc * nr * nr
            })
            .collect();
        for s in 0..ns {
            if let Some(p) = parent[s] {
                if p <= s {
                    self.sequential(ns);
                    return;
                }
                size[p] += size[s];
                weight[p] += weight[s];
            }
        }
        let total: f64 = (0..ns)
            .filter(|&s| parent[s].is_none())
            .map(|s| weight[s])
            .sum();
        let limit = SUBTREE_SHARE * total;
        for s in 0..ns {
            if weight[s] > limit {
                self.top.push(s);
            } else if parent[s].is_none_or(|p| weight[p] > limit) {
                // In postorder the subtree of s is the range [s + 1 − size(s), s]:
                // checked, since the tasks may only read their own range.
                let Some(lo) = (s + 1).checked_sub(size[s]) else {
                    self.sequential(ns);
                    return;
                };
                let mut inside = vec![false; s + 1 - lo];
                inside[s - lo] = true;
                for x in (lo..s).rev() {
                    inside[x - lo] = parent[x].is_some_and(|p| p <= s && inside[p - lo]);
                }
                if !inside.iter().all(|&b| b) {
                    self.sequential(ns);
                    return;
                }
                self.subtrees.push((lo, s));
            }
        }
    }

    pub(super) fn sequential(&mut self, ns: usize) {
        self.subtrees.clear();
        self.top = (0..ns).collect();
    }

    pub(super) fn supernodal(&self) -> &SymbolicSupernodalCholesky<usize> {
        match self.symbolic.raw() {
            SymbolicCholeskyRaw::Supernodal(s) => s,
            SymbolicCholeskyRaw::Simplicial(_) => unreachable!("supernodal analysis was forced"),
        }
    }

    /// Entries of the factor `L` (a measure of fill).
    pub fn factor_len(&self) -> usize {
        self.supernodal().len_val()
    }

    /// Supernode `d` updates supernode `s` when a row of `d`'s pattern falls in `s`.
    fn find_updaters(&mut self) {
        let sn = self.supernodal();
        let ns = sn.n_supernodes();
        let owner = &self.owner;
        let mut lists: Vec<Vec<usize>> = vec![Vec::new(); ns];
        for d in 0..ns {
            let mut last = usize::MAX;
            for &row in sn.supernode(d).pattern() {
                let s = owner[row];
                if s != last {
                    lists[s].push(d);
                    last = s;
                }
            }
        }
        let mut ptr = vec![0usize; ns + 1];
        for s in 0..ns {
            ptr[s + 1] = ptr[s] + lists[s].len();
        }
        self.updaters = lists.concat();
        self.updaters_ptr = ptr;
    }
}

/// The supernode of every column.
fn column_owners(sn: &SymbolicSupernodalCholesky<usize>) -> Vec<usize> {
    let mut owner = vec![0usize; sn.nrows()];
    for s in 0..sn.n_supernodes() {
        for o in &mut owner[sn.supernode_begin()[s]..sn.supernode_end()[s]] {
            *o = s;
        }
    }
    owner
}

/// Lower triangle of `P A Pᵀ` (CSC) for `A` on the pattern, with the index of
/// each entry in the pattern's values; `perm_inv[i]` is the new index of `i`.
fn permuted_lower(p: &Pattern, perm_inv: &[usize]) -> (Vec<usize>, Vec<usize>, Vec<usize>) {
    let n = p.n;
    let mut ptr = vec![0usize; n + 1];
    for j in 0..n {
        for &i in &p.row_idx[p.col_ptr[j]..p.col_ptr[j + 1]] {
            let (r, c) = (perm_inv[i], perm_inv[j]);
            if r >= c {
                ptr[c + 1] += 1;
            }
        }
    }
    for c in 0..n {
        ptr[c + 1] += ptr[c];
    }
    let mut next = ptr.clone();
    let mut row = vec![0usize; ptr[n]];
    let mut src = vec![0usize; ptr[n]];
    for j in 0..n {
        for k in p.col_ptr[j]..p.col_ptr[j + 1] {
            let (r, c) = (perm_inv[p.row_idx[k]], perm_inv[j]);
            if r >= c {
                row[next[c]] = r;
                src[next[c]] = k;
                next[c] += 1;
            }
        }
    }
    (ptr, row, src)
}
