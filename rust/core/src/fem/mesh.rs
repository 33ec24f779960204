//! Simplex meshes with P1/P2 degrees of freedom and named boundary patches.
//!
//! The input is what the Python layer reads from Gmsh: node coordinates,
//! cells in meshio (VTK) node order, and per patch the vertex nodes of its
//! facets. From a linear mesh the P2 midside nodes are created at edge
//! midpoints; from a quadratic (curved) mesh they are taken from the file.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use rayon::prelude::*;

use crate::error::{CreError, Result};
use crate::fem::element::{edges, n_nodes, MAX_NODES};
use crate::fem::gather::{Elements, Incidence};

/// One named boundary patch: its facets as global dof indices.
#[derive(Debug, Clone)]
pub struct Patch {
    /// Flat `n_facets × n_facet_nodes` dof indices, facet-local node order.
    pub facets: Vec<usize>,
    /// Sorted, unique dofs of the patch (from its facets, never from `B_m`).
    pub dofs: Vec<usize>,
}

#[derive(Debug, Clone)]
pub struct Mesh {
    /// Spatial dimension (2 or 3).
    pub dim: usize,
    /// Polynomial order of the elements (1 or 2).
    pub order: usize,
    /// Coordinates of every dof (z = 0 in 2D).
    pub coords: Vec<[f64; 3]>,
    /// Number of vertex dofs; they come first, edge dofs after.
    pub n_vertices: usize,
    /// Flat `n_cells × n_cell_nodes` dof indices.
    pub cells: Vec<usize>,
    pub patches: Vec<Patch>,
}

impl Mesh {
    /// Dofs per cell.
    pub fn n_cell_nodes(&self) -> usize {
        n_nodes(self.dim, self.order)
    }

    /// Dofs per boundary facet.
    pub fn n_facet_nodes(&self) -> usize {
        n_nodes(self.dim - 1, self.order)
    }

    pub fn n_dofs(&self) -> usize {
        self.coords.len()
    }

    pub fn n_cells(&self) -> usize {
        self.cells.len() / self.n_cell_nodes()
    }

    pub fn cell(&self, c: usize) -> &[usize] {
        let k = self.n_cell_nodes();
        &self.cells[c * k..(c + 1) * k]
    }

    /// Coordinates of the nodes of cell `c`, in its first `n_cell_nodes()`
    /// rows (an array: no allocation per cell in the assembly loops).
    pub fn cell_coords(&self, c: usize) -> [[f64; 3]; MAX_NODES] {
        let mut x = [[0.0; 3]; MAX_NODES];
        for (xi, &i) in x.iter_mut().zip(self.cell(c)) {
            *xi = self.coords[i];
        }
        x
    }

    /// Builds the dof numbering of P`order` elements on the given cells.
    ///
    /// `points` is `n_nodes × dim` (flat), `cells` is `n_cells × k` (flat)
    /// with `k` vertices (+ midside nodes), `patches` holds per patch the
    /// flat `n_facets × dim` vertex nodes of its facets.
    pub fn new(
        dim: usize,
        points: &[f64],
        cells: &[i64],
        nodes_per_cell: usize,
        patches: &[Vec<i64>],
        order: usize,
    ) -> Result<Self> {
        if !(dim == 2 || dim == 3) {
            return Err(CreError::InvalidInput(format!(
                "the mesh must be 2D or 3D, got dimension {dim}"
            )));
        }
        if !(order == 1 || order == 2) {
            return Err(CreError::InvalidInput(format!(
                "element order must be 1 or 2, got {order}"
            )));
        }
        let nv_cell = dim + 1;
        let n_edges = edges(dim).len();
        let quadratic_input = nodes_per_cell == nv_cell + n_edges;
        if nodes_per_cell != nv_cell && !quadratic_input {
            return Err(CreError::InvalidInput(format!(
                "{dim}D cells must have {nv_cell} or {} nodes, got {nodes_per_cell}",
                nv_cell + n_edges
            )));
        }
        let n_points = points.len() / dim;
        if cells.iter().any(|&i| i < 0 || i as usize >= n_points) {
            return Err(CreError::InvalidInput(format!(
                "a cell refers to a node outside 0..{n_points}"
            )));
        }
        let n_cells = cells.len() / nodes_per_cell;
        let point = |i: usize| {
            let mut x = [0.0; 3];
            x[..dim].copy_from_slice(&points[i * dim..(i + 1) * dim]);
            x
        };

        // Vertices, numbered in the order of their node index (keeps locality).
        let mut vertex_of_node = vec![usize::MAX; n_points];
        for c in 0..n_cells {
            for &v in &cells[c * nodes_per_cell..c * nodes_per_cell + nv_cell] {
                vertex_of_node[v as usize] = 0;
            }
        }
        let mut coords = Vec::new();
        for (node, slot) in vertex_of_node.iter_mut().enumerate() {
            if *slot == 0 {
                *slot = coords.len();
                coords.push(point(node));
            }
        }
        let n_vertices = coords.len();

        let mut edge_dof: HashMap<(usize, usize), usize, BuildHasherDefault<IndexHasher>> =
            HashMap::default();
        if order == 2 {
            // A simplex mesh has fewer edges than two per cell.
            edge_dof.reserve(2 * n_cells);
        }
        let n_cell_nodes = n_nodes(dim, order);
        let mut cell_dofs = Vec::with_capacity(n_cells * n_cell_nodes);
        for c in 0..n_cells {
            let cell = &cells[c * nodes_per_cell..(c + 1) * nodes_per_cell];
            let mut verts = [0usize; 4];
            for (v, &node) in verts.iter_mut().zip(&cell[..nv_cell]) {
                *v = vertex_of_node[node as usize];
            }
            cell_dofs.extend_from_slice(&verts[..nv_cell]);
            if order == 2 {
                for (e, &(a, b)) in edges(dim).iter().enumerate() {
                    let key = (verts[a].min(verts[b]), verts[a].max(verts[b]));
                    let next = coords.len();
                    let dof = *edge_dof.entry(key).or_insert(next);
                    if dof == next {
                        coords.push(if quadratic_input {
                            point(cell[nv_cell + e] as usize)
                        } else {
                            let (xa, xb) = (coords[verts[a]], coords[verts[b]]);
                            [
                                0.5 * (xa[0] + xb[0]),
                                0.5 * (xa[1] + xb[1]),
                                0.5 * (xa[2] + xb[2]),
                            ]
                        });
                    }
                    cell_dofs.push(dof);
                }
            }
        }

        let around = Incidence::new(Elements {
            nodes: &cell_dofs,
            per_element: n_cell_nodes,
            n_dofs: coords.len(),
        });
        let mut out_patches = Vec::with_capacity(patches.len());
        for (p, facets) in patches.iter().enumerate() {
            let mut dofs = Vec::with_capacity(facets.len() / dim * n_nodes(dim - 1, order));
            for (f, facet) in facets.chunks(dim).enumerate() {
                let bad = CreError::FacetNotInMesh { patch: p, facet: f };
                let mut verts = Vec::with_capacity(dim);
                for &node in facet {
                    if node < 0 || node as usize >= n_points {
                        return Err(bad);
                    }
                    let v = vertex_of_node[node as usize];
                    if v == usize::MAX {
                        return Err(bad);
                    }
                    verts.push(v);
                }
                // A boundary facet lies in exactly one cell; an interior one in two.
                if cells_sharing(&around, &verts, &cell_dofs, n_cell_nodes) != 1 {
                    return Err(bad);
                }
                dofs.extend_from_slice(&verts);
                if order == 2 {
                    for &(a, b) in edges(dim - 1) {
                        let key = (verts[a].min(verts[b]), verts[a].max(verts[b]));
                        dofs.push(*edge_dof.get(&key).ok_or(bad.clone())?);
                    }
                }
            }
            let mut unique = dofs.clone();
            unique.sort_unstable();
            unique.dedup();
            out_patches.push(Patch {
                facets: dofs,
                dofs: unique,
            });
        }

        Ok(Mesh {
            dim,
            order,
            coords,
            n_vertices,
            cells: cell_dofs,
            patches: out_patches,
        })
    }

    /// Signed-free measure (area or volume) of every cell; `Err` names the
    /// first degenerate cell.
    pub fn cell_measures(&self) -> Result<Vec<f64>> {
        let re = crate::fem::element::Reference::new(self.dim, self.order);
        let nn = self.n_cell_nodes();
        (0..self.n_cells())
            .into_par_iter()
            .map(|c| {
                let (mut k, mut m) = (vec![0.0; nn * nn], vec![0.0; nn * nn]);
                crate::fem::element::cell_matrices(&re, &self.cell_coords(c)[..nn], &mut k, &mut m)
                    .map_err(|measure| CreError::DegenerateCell { cell: c, measure })
            })
            .collect()
    }
}

/// The number of cells that contain every vertex in `verts` (0 when a vertex
/// repeats: that is no facet). A boundary facet lies in one cell, an interior
/// one in two: no table of all facets is needed.
fn cells_sharing(around: &Incidence, verts: &[usize], cells: &[usize], nn: usize) -> usize {
    if (1..verts.len()).any(|i| verts[..i].contains(&verts[i])) {
        return 0;
    }
    around
        .around(verts[0])
        .iter()
        .filter(|&&(c, _)| {
            let cell = &cells[c * nn..(c + 1) * nn];
            verts.iter().all(|w| cell.contains(w))
        })
        .count()
}

/// A multiplicative hash for the integer keys of the dof numbering: it hashes
/// six edges per cell, where SipHash's resistance to chosen keys (needless
/// for mesh indices) costs more than the rest of the numbering.
#[derive(Default)]
struct IndexHasher(u64);

impl Hasher for IndexHasher {
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(u64::from(b));
        }
    }

    fn write_u64(&mut self, x: u64) {
        // Knuth's golden-ratio multiplier spreads consecutive indices.
        self.0 = (self.0.rotate_left(5) ^ x).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    }

    fn write_usize(&mut self, x: usize) {
        self.write_u64(x as u64);
    }

    fn finish(&self) -> u64 {
        // The table indexes by the low bits, which a product leaves weak.
        self.0 ^ (self.0 >> 29)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Unit square split into two triangles; patch 0 is the bottom edge.
    pub fn square() -> (Vec<f64>, Vec<i64>, Vec<Vec<i64>>) {
        let pts = vec![0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 1.0];
        let cells = vec![0, 1, 2, 0, 2, 3];
        (pts, cells, vec![vec![0, 1]])
    }

    #[test]
    fn p2_dofs_are_vertices_plus_edges() {
        let (p, c, f) = square();
        let m = Mesh::new(2, &p, &c, 3, &f, 2).unwrap();
        assert_eq!(m.n_vertices, 4);
        assert_eq!(m.n_dofs(), 4 + 5);
        assert_eq!(m.patches[0].dofs.len(), 3);
        let mid = m.coords[m.patches[0].facets[2]];
        assert_eq!(mid, [0.5, 0.0, 0.0]);
    }

    #[test]
    fn interior_facet_is_rejected() {
        let (p, c, _) = square();
        let err = Mesh::new(2, &p, &c, 3, &[vec![0, 2]], 1).unwrap_err();
        assert_eq!(err, CreError::FacetNotInMesh { patch: 0, facet: 0 });
        // A facet with a repeated vertex is none, even where one cell holds it.
        let err = Mesh::new(2, &p, &c, 3, &[vec![0, 1, 1, 1]], 1).unwrap_err();
        assert_eq!(err, CreError::FacetNotInMesh { patch: 0, facet: 1 });
    }
}
