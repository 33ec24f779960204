//! The sparsity pattern every matrix of a discretization shares: the
//! finite elements assemble on it, the factorizations and products read it.

/// A square CSC pattern with sorted row indices in every column.
#[derive(Debug, Clone)]
pub struct Pattern {
    pub n: usize,
    pub col_ptr: Vec<usize>,
    pub row_idx: Vec<usize>,
}

impl Pattern {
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
}
