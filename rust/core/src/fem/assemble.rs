//! Assembly of the acoustic operators of theory §2 on one fixed
//! sparsity pattern: `K = ∫∇Nᵀ∇N`, `M₀ = ∫NᵀN` (so that `M = M₀/c²`), the
//! boundary mass `B_m = ∫_{Γ_m} NᵀN` of every patch and the boundary load
//! `f_m = ∫_{Γ_m} N`. The pattern is computed once, with `K` and `M₀` (see
//! `gather`); every matrix that enters `Z(ω, a)` is a list of values on it.

use rayon::prelude::*;

use crate::error::{CreError, Result};
use crate::fem::element::{
    cell_matrices, facet_matrices, is_straight, AffineFactors, AffineReference, Reference,
    MAX_NODES,
};
use crate::fem::gather::{gather, Elements, Gathered};
use crate::fem::mesh::{Mesh, Patch};
use crate::linalg::pattern::Pattern;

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
        let nn = mesh.n_cell_nodes();
        let affine = AffineReference::new(mesh.dim, mesh.order);
        let cells = CellGeometry::new(mesh, &affine)?;
        let cell_list = Elements {
            nodes: &mesh.cells,
            per_element: nn,
            n_dofs: mesh.n_dofs(),
        };
        let Gathered {
            pattern,
            values: [stiffness, mass],
        } = gather(cell_list, |c, l, [k, m]: &mut [[f64; MAX_NODES]; 2]| {
            let (k, m) = (&mut k[..nn], &mut m[..nn]);
            match cells.kinds[c] {
                CellKind::Straight(f) => affine.rows(&f, l, k, m),
                CellKind::Curved(slot) => {
                    let row = (slot * nn + l) * nn;
                    k.copy_from_slice(&cells.curved_stiffness[row..row + nn]);
                    m.copy_from_slice(&cells.curved_mass[row..row + nn]);
                }
            }
        });

        // Patches are independent: one task each.
        let fre = Reference::new(mesh.dim - 1, mesh.order);
        let per_patch: Vec<_> = mesh
            .patches
            .par_iter()
            .map(|patch| patch_operators(mesh, &pattern, &fre, patch))
            .collect();
        let mut boundary_mass = Vec::with_capacity(per_patch.len());
        let mut boundary_load = Vec::with_capacity(per_patch.len());
        let mut facet_measures = Vec::with_capacity(per_patch.len());
        for (bm, load, measures) in per_patch {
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

/// How the local matrices of a cell are made: straight cells from their
/// affine factors (80 bytes, the rows computed when gathered), curved P2
/// cells by quadrature of the isoparametric map, stored.
enum CellKind {
    Straight(AffineFactors),
    /// Index of the cell among the curved ones.
    Curved(usize),
}

struct CellGeometry {
    kinds: Vec<CellKind>,
    /// Row-major `n × n` stiffness and mass of every curved cell.
    curved_stiffness: Vec<f64>,
    curved_mass: Vec<f64>,
}

impl CellGeometry {
    /// Classifies every cell (in parallel) and rejects a degenerate one.
    fn new(mesh: &Mesh, affine: &AffineReference) -> Result<Self> {
        let nn = mesh.n_cell_nodes();
        let degenerate = |c, measure| CreError::DegenerateCell { cell: c, measure };
        let straight: Vec<Option<AffineFactors>> = (0..mesh.n_cells())
            .into_par_iter()
            .map(|c| {
                let x = mesh.cell_coords(c);
                if mesh.order == 1 || is_straight(&x[..nn], mesh.dim) {
                    affine
                        .factors(&x[..nn])
                        .map(Some)
                        .map_err(|m| degenerate(c, m))
                } else {
                    Ok(None)
                }
            })
            .collect::<Result<_>>()?;
        let curved: Vec<usize> = (0..straight.len())
            .filter(|&c| straight[c].is_none())
            .collect();
        let re = Reference::new(mesh.dim, mesh.order);
        let mut curved_stiffness = vec![0.0; curved.len() * nn * nn];
        let mut curved_mass = vec![0.0; curved.len() * nn * nn];
        curved_stiffness
            .par_chunks_mut(nn * nn)
            .zip(curved_mass.par_chunks_mut(nn * nn))
            .zip(curved.par_iter())
            .try_for_each(|((k, m), &c)| {
                cell_matrices(&re, &mesh.cell_coords(c)[..nn], k, m)
                    .map(|_| ())
                    .map_err(|measure| degenerate(c, measure))
            })?;
        let mut next_curved = 0;
        let kinds = straight
            .into_iter()
            .map(|f| match f {
                Some(f) => CellKind::Straight(f),
                None => {
                    next_curved += 1;
                    CellKind::Curved(next_curved - 1)
                }
            })
            .collect();
        Ok(CellGeometry {
            kinds,
            curved_stiffness,
            curved_mass,
        })
    }
}

/// The boundary mass, the boundary load and the facet measures of one patch.
fn patch_operators(
    mesh: &Mesh,
    pattern: &Pattern,
    fre: &Reference,
    patch: &Patch,
) -> (SparseValues, Vec<f64>, Vec<f64>) {
    let nf = mesh.n_facet_nodes();
    let n_facets = patch.facets.len() / nf;
    let mut facet_mass = vec![0.0; n_facets * nf * nf];
    let mut load = vec![0.0; mesh.n_dofs()];
    let mut measures = Vec::with_capacity(n_facets);
    let mut f = vec![0.0; nf];
    for (facet, b) in patch.facets.chunks(nf).zip(facet_mass.chunks_mut(nf * nf)) {
        let mut x = [[0.0; 3]; MAX_NODES];
        for (xi, &i) in x.iter_mut().zip(facet) {
            *xi = mesh.coords[i];
        }
        measures.push(facet_matrices(fre, &x[..nf], mesh.dim, b, &mut f));
        for (i, &d) in facet.iter().enumerate() {
            load[d] += f[i];
        }
    }
    // Summed over the patch's own dofs (sorted, so the order of rows is the
    // global one), then placed in the volume pattern.
    let local: Vec<usize> = patch
        .facets
        .iter()
        .map(|d| {
            patch
                .dofs
                .binary_search(d)
                .expect("facet dofs are patch dofs")
        })
        .collect();
    let facets = Elements {
        nodes: &local,
        per_element: nf,
        n_dofs: patch.dofs.len(),
    };
    let Gathered {
        pattern: on_patch,
        values: [b],
    } = gather(facets, |e, l, [row]: &mut [[f64; MAX_NODES]; 1]| {
        let start = (e * nf + l) * nf;
        row[..nf].copy_from_slice(&facet_mass[start..start + nf]);
    });
    let mut bm = SparseValues {
        positions: Vec::with_capacity(b.len()),
        values: b,
        rows: Vec::with_capacity(on_patch.nnz()),
        cols: Vec::with_capacity(on_patch.nnz()),
    };
    for (jl, &j) in patch.dofs.iter().enumerate() {
        let column = pattern.col_ptr[j]..pattern.col_ptr[j + 1];
        let rows = &pattern.row_idx[column.clone()];
        // Both row lists are sorted: each search starts where the last ended.
        let mut p = 0;
        for &il in &on_patch.row_idx[on_patch.col_ptr[jl]..on_patch.col_ptr[jl + 1]] {
            let i = patch.dofs[il];
            p += rows[p..].partition_point(|&r| r < i);
            debug_assert_eq!(rows[p], i, "a facet entry lies in the volume pattern");
            bm.positions.push(column.start + p);
            bm.rows.push(i);
            bm.cols.push(j);
        }
    }
    (bm, load, measures)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fem::mesh::tests::square;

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

#[cfg(test)]
mod gather_tests {
    use super::*;
    use crate::fem::element::edges;

    /// Two tetrahedra sharing the face (1, 2, 3), as 10-node cells whose
    /// midside node on edge (0, 1) is moved off the edge when `curved`;
    /// one patch, the face (0, 1, 2).
    fn two_tets(curved: bool) -> (Vec<f64>, Vec<i64>, Vec<Vec<i64>>) {
        let mut pts = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [1.0, 1.0, 1.0],
        ];
        let mut mid = std::collections::HashMap::new();
        let mut cells = Vec::new();
        for tet in [[0usize, 1, 2, 3], [1, 2, 3, 4]] {
            cells.extend(tet.iter().map(|&v| v as i64));
            for &(a, b) in edges(3) {
                let key = (tet[a].min(tet[b]), tet[a].max(tet[b]));
                let node = *mid.entry(key).or_insert_with(|| {
                    let (xa, xb) = (pts[key.0], pts[key.1]);
                    let mut x: [f64; 3] = std::array::from_fn(|i| 0.5 * (xa[i] + xb[i]));
                    if curved && key == (0, 1) {
                        x[1] += 0.05;
                    }
                    pts.push(x);
                    pts.len() - 1
                });
                cells.push(node as i64);
            }
        }
        (pts.concat(), cells, vec![vec![0, 1, 2]])
    }

    /// The textbook dense sum of the element matrices, entry (i, j) at `i·n + j`.
    fn dense_sums(mesh: &Mesh) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let (n, nn, nf) = (mesh.n_dofs(), mesh.n_cell_nodes(), mesh.n_facet_nodes());
        let (re, fre) = (Reference::new(3, mesh.order), Reference::new(2, mesh.order));
        let affine = AffineReference::new(3, mesh.order);
        let (mut k, mut m, mut b) = (vec![0.0; n * n], vec![0.0; n * n], vec![0.0; n * n]);
        let (mut kc, mut mc) = (vec![0.0; nn * nn], vec![0.0; nn * nn]);
        for c in 0..mesh.n_cells() {
            let x = mesh.cell_coords(c);
            if mesh.order == 1 || is_straight(&x[..nn], 3) {
                affine.cell_matrices(&x[..nn], &mut kc, &mut mc).unwrap();
            } else {
                cell_matrices(&re, &x[..nn], &mut kc, &mut mc).unwrap();
            }
            let dofs = mesh.cell(c);
            for i in 0..nn {
                for j in 0..nn {
                    k[dofs[i] * n + dofs[j]] += kc[i * nn + j];
                    m[dofs[i] * n + dofs[j]] += mc[i * nn + j];
                }
            }
        }
        let (mut bf, mut ff) = (vec![0.0; nf * nf], vec![0.0; nf]);
        for facet in mesh.patches[0].facets.chunks(nf) {
            let x: Vec<[f64; 3]> = facet.iter().map(|&i| mesh.coords[i]).collect();
            facet_matrices(&fre, &x, 3, &mut bf, &mut ff);
            for i in 0..nf {
                for j in 0..nf {
                    b[facet[i] * n + facet[j]] += bf[i * nf + j];
                }
            }
        }
        (k, m, b)
    }

    #[test]
    fn gathered_operators_equal_the_dense_sum_of_element_matrices() {
        for (curved, order) in [(false, 1), (false, 2), (true, 2)] {
            let (p, c, f) = two_tets(curved);
            let input = if order == 1 {
                // The vertex nodes of each 10-node cell.
                c.chunks(10).flat_map(|cell| cell[..4].to_vec()).collect()
            } else {
                c
            };
            let npc = if order == 1 { 4 } else { 10 };
            let mesh = Mesh::new(3, &p, &input, npc, &f, order).unwrap();
            if order == 2 {
                // The first cell takes the quadrature path exactly when curved.
                assert_eq!(curved, !is_straight(&mesh.cell_coords(0)[..10], 3));
            }
            let ops = Operators::assemble(&mesh).unwrap();
            let (k, m, b) = dense_sums(&mesh);
            let n = mesh.n_dofs();
            let pat = &ops.pattern;
            let mut seen = 0;
            for j in 0..n {
                for p in pat.col_ptr[j]..pat.col_ptr[j + 1] {
                    let i = pat.row_idx[p];
                    // Both sum the same element entries in cell order: equal
                    // to the last bit, which keeps Z exactly symmetric.
                    assert_eq!(ops.stiffness[p], k[i * n + j], "K({i}, {j})");
                    assert_eq!(ops.mass[p], m[i * n + j], "M₀({i}, {j})");
                    seen += usize::from(m[i * n + j] != 0.0);
                }
            }
            // The pattern holds every nonzero of the dense sum.
            assert_eq!(seen, m.iter().filter(|&&v| v != 0.0).count());
            let bm = &ops.boundary_mass[0];
            let mut on_patch = vec![0.0; n * n];
            for q in 0..bm.values.len() {
                assert_eq!(pat.row_idx[bm.positions[q]], bm.rows[q]);
                on_patch[bm.rows[q] * n + bm.cols[q]] = bm.values[q];
            }
            assert_eq!(on_patch, b, "boundary mass, curved {curved}, order {order}");
        }
    }
}
