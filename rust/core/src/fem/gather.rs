//! Sparse matrices summed from element matrices, with their sparsity
//! pattern, built column by column from the elements around each dof.
//!
//! A scatter of stored element matrices (`values[position] += local`) needs a
//! binary search per entry, writes at random places (one thread alone) and
//! keeps 1.6 kB per P2 tetrahedron in memory. Gathering instead — column `j`
//! sums the columns of the matrices of the elements that contain dof `j`,
//! each computed when needed — writes only into that column's slice, so
//! columns run in parallel without locks, and the row positions come from a
//! rank table instead of a search. The contributions to an entry are summed
//! in increasing element order, as the scatter did. Used for `K` and `M₀`
//! over the cells and for the boundary mass over a patch's facets.

use rayon::prelude::*;

use crate::fem::element::MAX_NODES;
use crate::linalg::pattern::Pattern;

/// Elements (cells or facets) as flat lists of their dofs, `0..n_dofs`.
#[derive(Clone, Copy)]
pub struct Elements<'a> {
    pub nodes: &'a [usize],
    pub per_element: usize,
    pub n_dofs: usize,
}

impl Elements<'_> {
    fn element(&self, e: usize) -> &[usize] {
        &self.nodes[e * self.per_element..(e + 1) * self.per_element]
    }
}

/// The elements around every dof, as (element, local node) in increasing order.
pub(crate) struct Incidence {
    start: Vec<usize>,
    slots: Vec<(usize, usize)>,
}

impl Incidence {
    pub(crate) fn new(elements: Elements<'_>) -> Self {
        let n = elements.n_dofs;
        let mut start = vec![0usize; n + 1];
        for &d in elements.nodes {
            start[d + 1] += 1;
        }
        for i in 0..n {
            start[i + 1] += start[i];
        }
        let mut fill = start[..n].to_vec();
        let k = elements.per_element;
        let mut slots = vec![(0, 0); elements.nodes.len()];
        for (slot, &d) in elements.nodes.iter().enumerate() {
            slots[fill[d]] = (slot / k, slot % k);
            fill[d] += 1;
        }
        Incidence { start, slots }
    }

    pub(crate) fn around(&self, dof: usize) -> &[(usize, usize)] {
        &self.slots[self.start[dof]..self.start[dof + 1]]
    }
}

/// Per-task scratch over all dofs: the last column that listed each dof
/// (so each row is listed once), its rank among that column's rows, and the
/// column being summed.
struct Scratch<const M: usize> {
    seen: Vec<usize>,
    rank: Vec<usize>,
    sums: [Vec<f64>; M],
}

impl<const M: usize> Scratch<M> {
    fn new(n: usize) -> Self {
        Scratch {
            seen: vec![usize::MAX; n],
            rank: vec![0; n],
            sums: std::array::from_fn(|_| Vec::new()),
        }
    }

    /// Counts the distinct rows of column `j` and, given `rows`, writes them
    /// there (unsorted).
    fn list_rows(
        &mut self,
        elements: Elements<'_>,
        around: &[(usize, usize)],
        j: usize,
        mut rows: Option<&mut [usize]>,
    ) -> usize {
        let mut count = 0;
        for &(e, _) in around {
            for &d in elements.element(e) {
                if self.seen[d] != j {
                    self.seen[d] = j;
                    if let Some(rows) = rows.as_deref_mut() {
                        rows[count] = d;
                    }
                    count += 1;
                }
            }
        }
        count
    }
}

/// `M` matrices on their common pattern.
pub struct Gathered<const M: usize> {
    pub pattern: Pattern,
    pub values: [Vec<f64>; M],
}

/// One column's slices of the outputs: rows and the values of each matrix.
type ColumnsOut<'a, const M: usize> = (usize, usize, &'a mut [usize], [&'a mut [f64]; M]);

/// Sums `M` element matrices. `element_rows(e, l, rows)` writes row `l` of
/// each of the `M` matrices of element `e` into `rows[0..M][..per_element]`;
/// each element matrix must be exactly symmetric, so that the row is also the
/// column.
pub fn gather<const M: usize, F>(elements: Elements<'_>, element_rows: F) -> Gathered<M>
where
    F: Fn(usize, usize, &mut [[f64; MAX_NODES]; M]) + Sync,
{
    let n = elements.n_dofs;
    let incidence = Incidence::new(elements);
    // A few tasks per thread balance the cores; each allocates its scratch once.
    let n_tasks = (4 * rayon::current_num_threads()).clamp(1, n.max(1));
    let bounds: Vec<usize> = (0..=n_tasks).map(|t| t * n / n_tasks).collect();
    let tasks: Vec<(usize, usize)> = bounds.windows(2).map(|w| (w[0], w[1])).collect();

    // Pass 1: the number of rows of every column.
    let counts: Vec<Vec<usize>> = tasks
        .par_iter()
        .map(|&(a, b)| {
            let mut scratch = Scratch::<M>::new(n);
            (a..b)
                .map(|j| scratch.list_rows(elements, incidence.around(j), j, None))
                .collect()
        })
        .collect();
    let mut col_ptr = Vec::with_capacity(n + 1);
    col_ptr.push(0);
    for &c in counts.iter().flatten() {
        col_ptr.push(col_ptr.last().unwrap() + c);
    }
    let nnz = col_ptr[n];

    // Pass 2: every task fills its own columns' slices of the outputs.
    let mut row_idx = vec![0usize; nnz];
    let mut values: [Vec<f64>; M] = std::array::from_fn(|_| vec![0.0; nnz]);
    let mut jobs: Vec<ColumnsOut<'_, M>> = Vec::with_capacity(tasks.len());
    let mut rows_rest = &mut row_idx[..];
    let mut values_rest: [&mut [f64]; M] = {
        let mut it = values.iter_mut();
        std::array::from_fn(|_| &mut it.next().unwrap()[..])
    };
    for &(a, b) in &tasks {
        let len = col_ptr[b] - col_ptr[a];
        let (rows, rest) = std::mem::take(&mut rows_rest).split_at_mut(len);
        rows_rest = rest;
        let vals = std::array::from_fn(|i| {
            let (head, rest) = std::mem::take(&mut values_rest[i]).split_at_mut(len);
            values_rest[i] = rest;
            head
        });
        jobs.push((a, b, rows, vals));
    }
    jobs.into_par_iter().for_each(|(a, b, rows, mut vals)| {
        let mut scratch = Scratch::<M>::new(n);
        let offset = col_ptr[a];
        let mut element_row = [[0.0; MAX_NODES]; M];
        for j in a..b {
            let (lo, hi) = (col_ptr[j] - offset, col_ptr[j + 1] - offset);
            let around = incidence.around(j);
            let column = &mut rows[lo..hi];
            scratch.list_rows(elements, around, j, Some(&mut *column));
            column.sort_unstable();
            for (r, &d) in column.iter().enumerate() {
                scratch.rank[d] = r;
            }
            // Sums in scratch, then one write per entry: a first access to
            // fresh zeroed memory that reads before it writes costs a
            // copy-on-write fault and a TLB shootdown per page.
            for sum in &mut scratch.sums {
                sum.clear();
                sum.resize(hi - lo, 0.0);
            }
            for &(e, l) in around {
                element_rows(e, l, &mut element_row);
                for (i, &d) in elements.element(e).iter().enumerate() {
                    let r = scratch.rank[d];
                    for (sum, row) in scratch.sums.iter_mut().zip(&element_row) {
                        sum[r] += row[i];
                    }
                }
            }
            for (out, sum) in vals.iter_mut().zip(&scratch.sums) {
                out[lo..hi].copy_from_slice(sum);
            }
        }
    });
    Gathered {
        pattern: Pattern {
            n,
            col_ptr,
            row_idx,
        },
        values,
    }
}
