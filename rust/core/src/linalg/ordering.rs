//! Orders of the dofs: a bandwidth-reducing one (reverse Cuthill–McKee) for
//! block products, and the fill-reducing one of the sparse Cholesky and
//! `LDLᵀ` factorizations (AMD, or a nested dissection given from outside).
//!
//! The mesh generator numbers vertices in its own order and the P2 edge dofs
//! after all of them, so the neighbours of a dof lie all over the numbering
//! (on the 59k-dof cabin the mean `|i − j|` of an entry is 16.7k). A product
//! with a block of vectors then reads the rows of the block from memory in
//! no useful order. Visiting the rows in a reverse Cuthill–McKee order makes
//! consecutive rows read nearly the same rows of the block, which stay in
//! cache. The numbering itself is not changed: only the order in which the
//! product computes its rows.

use std::collections::VecDeque;

use faer::perm::PermRef;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, SymbolicCholesky, SymmetricOrdering,
};
use faer::sparse::SymbolicSparseColMatRef;
use faer::Side;

use crate::linalg::pattern::Pattern;

/// The symbolic Cholesky of `pattern` (lower triangle) in the fill-reducing
/// order `fill` (position → dof), or AMD's when there is none.
///
/// On the 59k-dof cabin a nested dissection (METIS) halves the factor's
/// entries against AMD (20.1M against 38.4M) and cuts the numeric Cholesky
/// of `K − σM₀` 2.6-fold; AMD is the fallback of small meshes and of
/// callers that give no order.
pub fn symbolic_cholesky(
    pattern: &Pattern,
    fill: Option<&[usize]>,
    params: CholeskySymbolicParams<'_>,
) -> Result<SymbolicCholesky<usize>, String> {
    let n = pattern.n;
    let a = SymbolicSparseColMatRef::new_checked(n, n, &pattern.col_ptr, None, &pattern.row_idx);
    let result = match fill {
        None => factorize_symbolic_cholesky(a, Side::Lower, SymmetricOrdering::Amd, params),
        Some(order) => {
            check_permutation(order, n)?;
            let inverse = positions(order);
            let perm = PermRef::new_checked(order, &inverse, n);
            factorize_symbolic_cholesky(a, Side::Lower, SymmetricOrdering::Custom(perm), params)
        }
    };
    result.map_err(|e| format!("{e:?}"))
}

/// Whether `order` is a permutation of `0..n`, with the reason if not.
pub fn check_permutation(order: &[usize], n: usize) -> Result<(), String> {
    if order.len() != n {
        return Err(format!(
            "the ordering has {} entries for {n} dofs",
            order.len()
        ));
    }
    let mut seen = vec![false; n];
    for (p, &i) in order.iter().enumerate() {
        if i >= n || std::mem::replace(&mut seen[i], true) {
            return Err(format!(
                "the ordering is not a permutation of the {n} dofs: entry {p} is {i}"
            ));
        }
    }
    Ok(())
}

/// Reverse Cuthill–McKee order of a symmetric pattern (both triangles stored).
///
/// Every connected component is numbered by a breadth-first search from a
/// pseudo-peripheral dof (George and Liu's search: restart from a
/// least-connected dof of the last level while the depth grows), visiting
/// the neighbours of each dof by increasing degree; the whole order is then
/// reversed. Returns a permutation of `0..n`: position → dof.
pub fn reverse_cuthill_mckee(pattern: &Pattern) -> Vec<usize> {
    let n = pattern.n;
    let degree: Vec<usize> = (0..n)
        .map(|i| pattern.col_ptr[i + 1] - pattern.col_ptr[i])
        .collect();
    let mut placed = vec![false; n];
    let mut order = Vec::with_capacity(n);
    let mut levels = Levels::new(n);
    // Components are started from their least-connected dof, in dof order.
    let mut by_degree: Vec<usize> = (0..n).collect();
    by_degree.sort_by_key(|&i| (degree[i], i));
    for &seed in &by_degree {
        if placed[seed] {
            continue;
        }
        let start = peripheral(pattern, &degree, &placed, seed, &mut levels);
        let first = order.len();
        order.push(start);
        placed[start] = true;
        let mut head = first;
        let mut fresh = Vec::new();
        while head < order.len() {
            let i = order[head];
            head += 1;
            fresh.clear();
            for &j in neighbours(pattern, i) {
                if !placed[j] {
                    placed[j] = true;
                    fresh.push(j);
                }
            }
            fresh.sort_by_key(|&j| (degree[j], j));
            order.extend_from_slice(&fresh);
        }
    }
    order.reverse();
    order
}

/// The position of each dof in `order` (the inverse permutation).
pub fn positions(order: &[usize]) -> Vec<usize> {
    let mut pos = vec![usize::MAX; order.len()];
    for (p, &i) in order.iter().enumerate() {
        pos[i] = p;
    }
    pos
}

fn neighbours(pattern: &Pattern, i: usize) -> &[usize] {
    &pattern.row_idx[pattern.col_ptr[i]..pattern.col_ptr[i + 1]]
}

/// Scratch of the level-structure searches, reused across components.
struct Levels {
    depth: Vec<usize>,
    queue: VecDeque<usize>,
    seen: Vec<usize>,
}

impl Levels {
    fn new(n: usize) -> Self {
        Levels {
            depth: vec![usize::MAX; n],
            queue: VecDeque::new(),
            seen: Vec::new(),
        }
    }

    /// Breadth-first levels from `root` over dofs not yet `placed`; returns
    /// the depth and the least-connected dof of the last level.
    fn search(
        &mut self,
        pattern: &Pattern,
        degree: &[usize],
        placed: &[bool],
        root: usize,
    ) -> (usize, usize) {
        for &i in &self.seen {
            self.depth[i] = usize::MAX;
        }
        self.seen.clear();
        self.depth[root] = 0;
        self.seen.push(root);
        self.queue.push_back(root);
        let (mut last_depth, mut last) = (0, root);
        while let Some(i) = self.queue.pop_front() {
            let d = self.depth[i];
            if d > last_depth || (d == last_depth && (degree[i], i) < (degree[last], last)) {
                (last_depth, last) = (d, i);
            }
            for &j in neighbours(pattern, i) {
                if !placed[j] && self.depth[j] == usize::MAX {
                    self.depth[j] = d + 1;
                    self.seen.push(j);
                    self.queue.push_back(j);
                }
            }
        }
        (last_depth, last)
    }
}

/// A pseudo-peripheral dof of the component of `seed` (George–Liu).
fn peripheral(
    pattern: &Pattern,
    degree: &[usize],
    placed: &[bool],
    seed: usize,
    levels: &mut Levels,
) -> usize {
    let (mut root, (mut depth, mut far)) = (seed, levels.search(pattern, degree, placed, seed));
    // Each restart is a whole search; the depth stops growing within a few.
    for _ in 0..8 {
        let (d, f) = levels.search(pattern, degree, placed, far);
        if d <= depth {
            break;
        }
        (root, depth, far) = (far, d, f);
    }
    root
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The 5-point pattern of an `nx × ny` grid, dofs numbered with a
    /// scrambling permutation so that the natural order is lost.
    fn grid(nx: usize, ny: usize) -> Pattern {
        let n = nx * ny;
        // 7919 is prime and coprime with n for the sizes used here.
        let label = |i: usize| (i * 7919) % n;
        let mut cols: Vec<Vec<usize>> = vec![Vec::new(); n];
        for y in 0..ny {
            for x in 0..nx {
                let i = label(y * nx + x);
                cols[i].push(i);
                let mut link = |xx: usize, yy: usize| cols[i].push(label(yy * nx + xx));
                if x > 0 {
                    link(x - 1, y);
                }
                if x + 1 < nx {
                    link(x + 1, y);
                }
                if y > 0 {
                    link(x, y - 1);
                }
                if y + 1 < ny {
                    link(x, y + 1);
                }
            }
        }
        let mut col_ptr = vec![0];
        let mut row_idx = Vec::new();
        for mut c in cols {
            c.sort_unstable();
            row_idx.extend(c);
            col_ptr.push(row_idx.len());
        }
        Pattern {
            n,
            col_ptr,
            row_idx,
        }
    }

    fn bandwidth(p: &Pattern, pos: &[usize]) -> usize {
        (0..p.n)
            .flat_map(|i| neighbours(p, i).iter().map(move |&j| (i, j)))
            .map(|(i, j)| pos[i].abs_diff(pos[j]))
            .max()
            .unwrap()
    }

    #[test]
    fn the_order_is_a_permutation() {
        let p = grid(13, 29);
        let mut order = reverse_cuthill_mckee(&p);
        order.sort_unstable();
        assert_eq!(order, (0..p.n).collect::<Vec<_>>());
    }

    #[test]
    fn a_grid_gets_the_bandwidth_of_its_short_side() {
        // From a corner (the pseudo-peripheral dof) the breadth-first levels
        // are the grid's diagonals, of at most min(nx, ny) dofs, and an
        // entry joins a level to itself or the next: no two joined dofs are
        // further apart than two levels. Scrambled, the bandwidth is nearly n.
        let (nx, ny) = (13, 29);
        let p = grid(nx, ny);
        let identity: Vec<usize> = (0..p.n).collect();
        assert!(bandwidth(&p, &identity) > p.n / 2);
        let pos = positions(&reverse_cuthill_mckee(&p));
        assert!(
            bandwidth(&p, &pos) <= 2 * nx.min(ny),
            "{}",
            bandwidth(&p, &pos)
        );
    }

    #[test]
    fn orderings_that_are_not_permutations_are_refused() {
        assert!(check_permutation(&[2, 0, 1], 3).is_ok());
        assert!(check_permutation(&[0, 1], 3).is_err());
        assert!(check_permutation(&[0, 1, 1], 3).is_err());
        assert!(check_permutation(&[0, 1, 3], 3).is_err());
        let p = grid(3, 4);
        assert!(symbolic_cholesky(&p, Some(&[0, 1]), Default::default()).is_err());
    }

    #[test]
    fn a_given_fill_ordering_is_the_one_used() {
        // The grid's Cuthill–McKee order as the fill ordering: the symbolic
        // factor must carry exactly that permutation.
        let p = grid(7, 9);
        let order = reverse_cuthill_mckee(&p);
        let sym = symbolic_cholesky(&p, Some(&order), Default::default()).unwrap();
        let (fwd, _) = sym.perm().unwrap().arrays();
        assert_eq!(fwd, &order[..]);
        assert!(symbolic_cholesky(&p, None, Default::default()).is_ok());
    }

    #[test]
    fn every_component_is_numbered() {
        // Two grids side by side with no entry between them, and a lone dof.
        let (a, b) = (grid(4, 5), grid(3, 3));
        let n = a.n + b.n + 1;
        let mut col_ptr = a.col_ptr.clone();
        let mut row_idx = a.row_idx.clone();
        for i in 0..b.n {
            row_idx.extend(neighbours(&b, i).iter().map(|&j| j + a.n));
            col_ptr.push(row_idx.len());
        }
        row_idx.push(n - 1);
        col_ptr.push(row_idx.len());
        let p = Pattern {
            n,
            col_ptr,
            row_idx,
        };
        let mut order = reverse_cuthill_mckee(&p);
        order.sort_unstable();
        assert_eq!(order, (0..n).collect::<Vec<_>>());
    }
}
