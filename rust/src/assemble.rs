//! Assembly of the acoustic operators of design/cre-math.md §2 on one fixed
//! sparsity pattern: `K = ∫∇Nᵀ∇N`, `M₀ = ∫NᵀN` (so that `M = M₀/c²`), the
//! boundary mass `B_m = ∫_{Γ_m} NᵀN` of every patch and the boundary load
//! `f_m = ∫_{Γ_m} N`. The pattern is computed once; every matrix that enters
//! `Z(ω, a)` is a list of values on it.

use rayon::prelude::*;

use crate::element::{cell_matrices, facet_matrices, is_straight, AffineReference, Reference};
use crate::error::{CreError, Result};
use crate::mesh::Mesh;

/// A square CSC pattern with sorted row indices in every column.
#[derive(Debug, Clone)]
pub struct Pattern {
    pub n: usize,
    pub col_ptr: Vec<usize>,
    pub row_idx: Vec<usize>,
}

impl Pattern {
    /// The pattern of all dof pairs that share a cell.
    pub fn from_mesh(mesh: &Mesh) -> Self {
        let n = mesh.n_dofs();
        let nn = mesh.n_cell_nodes();
        // dof → cells incidence (CSR), then each column's rows in parallel.
        let mut start = vec![0usize; n + 1];
        for &d in &mesh.cells {
            start[d + 1] += 1;
        }
        for i in 0..n {
            start[i + 1] += start[i];
        }
        let mut fill = start.clone();
        let mut incident = vec![0usize; mesh.cells.len()];
        for (c, cell) in mesh.cells.chunks(nn).enumerate() {
            for &d in cell {
                incident[fill[d]] = c;
                fill[d] += 1;
            }
        }
        let columns: Vec<Vec<usize>> = (0..n)
            .into_par_iter()
            .map(|j| {
                let mut rows: Vec<usize> = incident[start[j]..start[j + 1]]
                    .iter()
                    .flat_map(|&c| mesh.cells[c * nn..(c + 1) * nn].iter().copied())
                    .collect();
                rows.sort_unstable();
                rows.dedup();
                rows
            })
            .collect();
        let mut col_ptr = Vec::with_capacity(n + 1);
        col_ptr.push(0);
        let mut row_idx = Vec::with_capacity(columns.iter().map(Vec::len).sum());
        for rows in columns {
            row_idx.extend_from_slice(&rows);
            col_ptr.push(row_idx.len());
        }
        Pattern {
            n,
            col_ptr,
            row_idx,
        }
    }

    pub fn nnz(&self) -> usize {
        self.row_idx.len()
    }

    /// `out += A x` for the matrix with `values` on this pattern.
    pub fn mul_add<T>(&self, values: &[T], x: &[faer::c64], out: &mut [faer::c64])
    where
        T: Copy + Into<faer::c64>,
    {
        for j in 0..self.n {
            for k in self.col_ptr[j]..self.col_ptr[j + 1] {
                out[self.row_idx[k]] += values[k].into() * x[j];
            }
        }
    }

    /// Position of entry (row `i`, column `j`) in the value array.
    pub fn position(&self, i: usize, j: usize) -> Option<usize> {
        let (a, b) = (self.col_ptr[j], self.col_ptr[j + 1]);
        self.row_idx[a..b].binary_search(&i).ok().map(|k| a + k)
    }

    /// Value positions of the local `n × n` block of `dofs`, row-major.
    fn block_positions(&self, dofs: &[usize], out: &mut Vec<usize>) {
        for &i in dofs {
            for &j in dofs {
                out.push(self.position(i, j).expect("entry lies in the pattern"));
            }
        }
    }
}

/// A matrix that touches few entries of the pattern (a boundary mass).
#[derive(Debug, Clone, Default)]
pub struct SparseValues {
    pub positions: Vec<usize>,
    pub values: Vec<f64>,
    /// Row and column of each position.
    pub rows: Vec<usize>,
    pub cols: Vec<usize>,
}

impl SparseValues {
    /// Sums duplicated positions so each appears once, sorted. The sort is
    /// stable so that (i, j) and (j, i) sum their terms in the same order and
    /// the matrix stays exactly symmetric.
    fn compress(mut pairs: Vec<(usize, f64)>) -> Self {
        pairs.sort_by_key(|p| p.0);
        let mut out = SparseValues::default();
        for (pos, v) in pairs {
            if out.positions.last() == Some(&pos) {
                *out.values.last_mut().unwrap() += v;
            } else {
                out.positions.push(pos);
                out.values.push(v);
            }
        }
        out
    }

    /// `out += self · x` for dense vectors over dofs.
    pub fn mul_add(&self, x: &[faer::c64], out: &mut [faer::c64]) {
        for k in 0..self.values.len() {
            out[self.rows[k]] += x[self.cols[k]] * self.values[k];
        }
    }

    /// The Hermitian form `yᴴ B x`.
    pub fn form(&self, y: &[faer::c64], x: &[faer::c64]) -> faer::c64 {
        (0..self.values.len())
            .map(|k| y[self.rows[k]].conj() * x[self.cols[k]] * self.values[k])
            .sum()
    }

    /// Adds `scale · self` to values indexed by pattern position.
    pub fn add_scaled_to<T>(&self, scale: T, out: &mut [T])
    where
        T: Copy + std::ops::AddAssign + std::ops::Mul<f64, Output = T>,
    {
        for (&p, &v) in self.positions.iter().zip(&self.values) {
            out[p] += scale * v;
        }
    }
}

/// Every operator of the discrete model, on one pattern.
#[derive(Debug, Clone)]
pub struct Operators {
    pub pattern: Pattern,
    /// Stiffness `K`, on the pattern.
    pub stiffness: Vec<f64>,
    /// Unit mass `M₀ = ∫NᵀN` (the mass matrix is `M₀/c²`).
    pub mass: Vec<f64>,
    /// Boundary mass `B_m` of each patch.
    pub boundary_mass: Vec<SparseValues>,
    /// Boundary load `∫_{Γ_m} N dΓ` of each patch, dense over dofs.
    pub boundary_load: Vec<Vec<f64>>,
    /// Measure (length or area) of every facet of each patch.
    pub facet_measures: Vec<Vec<f64>>,
}

impl Operators {
    pub fn assemble(mesh: &Mesh) -> Result<Self> {
        let pattern = Pattern::from_mesh(mesh);
        let nn = mesh.n_cell_nodes();
        let re = Reference::new(mesh.dim, mesh.order);
        let affine = AffineReference::new(mesh.dim, mesh.order);
        let nc = mesh.n_cells();
        // Element matrices and their positions in parallel, into buffers made
        // once; straight cells take the affine formulas, curved P2 cells the
        // quadrature of the isoparametric map.
        let mut k_local = vec![0.0; nc * nn * nn];
        let mut m_local = vec![0.0; nc * nn * nn];
        let mut positions = vec![0usize; nc * nn * nn];
        k_local
            .par_chunks_mut(nn * nn)
            .zip(m_local.par_chunks_mut(nn * nn))
            .zip(positions.par_chunks_mut(nn * nn))
            .enumerate()
            .try_for_each(|(c, ((k, m), pos))| {
                let x = mesh.cell_coords(c);
                let straight = mesh.order == 1 || is_straight(&x, mesh.dim);
                let res = if straight {
                    affine.cell_matrices(&x, k, m)
                } else {
                    cell_matrices(&re, &x, k, m)
                };
                res.map_err(|measure| CreError::DegenerateCell { cell: c, measure })?;
                let dofs = mesh.cell(c);
                for (i, &di) in dofs.iter().enumerate() {
                    for (j, &dj) in dofs.iter().enumerate() {
                        pos[i * nn + j] =
                            pattern.position(di, dj).expect("entry lies in the pattern");
                    }
                }
                Ok::<(), CreError>(())
            })?;
        // The scatter is memory bound: K and M on the two sides of a join.
        let scatter = |local: &[f64]| {
            let mut values = vec![0.0; pattern.nnz()];
            for (&p, &v) in positions.iter().zip(local) {
                values[p] += v;
            }
            values
        };
        let (stiffness, mass) = rayon::join(|| scatter(&k_local), || scatter(&m_local));
        drop((k_local, m_local, positions));

        let fre = Reference::new(mesh.dim - 1, mesh.order);
        let nf = mesh.n_facet_nodes();
        let mut boundary_mass = Vec::new();
        let mut boundary_load = Vec::new();
        let mut facet_measures = Vec::new();
        for patch in &mesh.patches {
            let mut pairs = Vec::new();
            let mut load = vec![0.0; mesh.n_dofs()];
            let mut measures = Vec::new();
            let (mut b, mut f) = (vec![0.0; nf * nf], vec![0.0; nf]);
            let mut pos = Vec::with_capacity(nf * nf);
            for facet in patch.facets.chunks(nf) {
                let x: Vec<[f64; 3]> = facet.iter().map(|&i| mesh.coords[i]).collect();
                measures.push(facet_matrices(&fre, &x, mesh.dim, &mut b, &mut f));
                pos.clear();
                pattern.block_positions(facet, &mut pos);
                pairs.extend(pos.iter().copied().zip(b.iter().copied()));
                for (i, &d) in facet.iter().enumerate() {
                    load[d] += f[i];
                }
            }
            let mut bm = SparseValues::compress(pairs);
            bm.rows = bm.positions.iter().map(|&p| pattern.row_idx[p]).collect();
            bm.cols = bm
                .positions
                .iter()
                .map(|&p| pattern.col_ptr.partition_point(|&s| s <= p) - 1)
                .collect();
            boundary_mass.push(bm);
            boundary_load.push(load);
            facet_measures.push(measures);
        }
        Ok(Operators {
            pattern,
            stiffness,
            mass,
            boundary_mass,
            boundary_load,
            facet_measures,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::tests::square;

    #[test]
    fn mass_sums_to_area_and_boundary_to_length() {
        for order in 1..=2 {
            let (p, c, f) = square();
            let mesh = Mesh::new(2, &p, &c, 3, &f, order).unwrap();
            let ops = Operators::assemble(&mesh).unwrap();
            let area: f64 = ops.mass.iter().sum();
            assert!((area - 1.0).abs() < 1e-14);
            let len: f64 = ops.boundary_mass[0].values.iter().sum();
            assert!((len - 1.0).abs() < 1e-14);
            let load: f64 = ops.boundary_load[0].iter().sum();
            assert!((load - 1.0).abs() < 1e-14);
            // K annihilates constants.
            let mut row = vec![0.0; ops.pattern.n];
            for j in 0..ops.pattern.n {
                for k in ops.pattern.col_ptr[j]..ops.pattern.col_ptr[j + 1] {
                    row[ops.pattern.row_idx[k]] += ops.stiffness[k];
                }
            }
            assert!(row.iter().all(|r| r.abs() < 1e-13));
        }
    }
}
