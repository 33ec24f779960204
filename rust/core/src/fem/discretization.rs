//! A discretization and what is computed once on it and shared by every
//! solve: the mesh, its operators, the symbolic analysis of `Z`, the order
//! of the block products, the fill ordering and the choice of
//! factorization.

use std::sync::{Mutex, OnceLock};

use crate::error::Result;
use crate::fem::assemble::Operators;
use crate::fem::mesh::Mesh;
use crate::linalg::ordering::check_permutation;
use crate::linalg::product::Renumbering;
use crate::linalg::solve::{Kind, SystemSolver};

/// The mesh and its operators, with the analyses made on first use.
pub struct Discretization {
    pub mesh: Mesh,
    pub ops: Operators,
    solver: OnceLock<SystemSolver>,
    /// Order in which block products compute their rows (see `ordering`).
    product_order: OnceLock<Renumbering>,
    /// Fill-reducing order of every factorization on the pattern (position →
    /// dof), when one was given; AMD's otherwise.
    fill_ordering: OnceLock<Vec<usize>>,
    /// The factorization of `Z`. Held locked while the solver is installed,
    /// so that a change cannot fall between its creation and its use.
    factorization: Mutex<Kind>,
}

impl Discretization {
    /// Assembles the operators of `mesh`; the factorization is `LDLᵀ`.
    pub fn new(mesh: Mesh) -> Result<Self> {
        let ops = Operators::assemble(&mesh)?;
        Ok(Discretization {
            mesh,
            ops,
            solver: OnceLock::new(),
            product_order: OnceLock::new(),
            fill_ordering: OnceLock::new(),
            factorization: Mutex::new(Kind::Ldlt),
        })
    }

    /// The symbolic analysis of `Z`, made on the first call.
    pub fn solver(&self) -> Result<&SystemSolver> {
        if let Some(s) = self.solver.get() {
            return Ok(s);
        }
        let s = SystemSolver::new(&self.ops.pattern, self.fill_ordering())?;
        let kind = self.lock_factorization();
        s.set_kind(*kind)?;
        Ok(self.solver.get_or_init(|| s))
    }

    /// The size of one factorization of `Z`, in entries of its factor (of
    /// the pattern before the analysis): what [`crate::linalg::threads::sized`]
    /// weighs.
    pub fn factor_work(&self) -> usize {
        self.solver
            .get()
            .and_then(SystemSolver::ldlt_len)
            .unwrap_or(self.ops.pattern.row_idx.len())
    }

    /// Whether the symbolic analysis of `Z` has been made.
    pub fn is_analyzed(&self) -> bool {
        self.solver.get().is_some()
    }

    /// The factorization every later solve of `Z` uses.
    pub fn factorization(&self) -> Kind {
        *self.lock_factorization()
    }

    /// Chooses the factorization of `Z` for every later solve: `Ldlt` (with
    /// its fallback to LU) or `Lu` (faer's LU, every time).
    pub fn set_factorization(&self, kind: Kind) -> Result<()> {
        let mut current = self.lock_factorization();
        if let Some(s) = self.solver.get() {
            s.set_kind(kind)?;
        }
        *current = kind;
        Ok(())
    }

    fn lock_factorization(&self) -> std::sync::MutexGuard<'_, Kind> {
        self.factorization.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The fill ordering set by [`Self::set_fill_ordering`], if any.
    pub fn fill_ordering(&self) -> Option<&[usize]> {
        self.fill_ordering.get().map(|v| v.as_slice())
    }

    /// Sets the fill-reducing order of every later factorization on the
    /// pattern (`order[p]` is the dof eliminated at position `p`). Refused
    /// once a factorization's analysis has been made, or if `order` is not a
    /// permutation of the dofs; the message says which.
    pub fn set_fill_ordering(&self, order: Vec<usize>) -> std::result::Result<(), String> {
        check_permutation(&order, self.mesh.n_dofs())?;
        let already = || "the fill ordering of this model is already set".to_string();
        if self.fill_ordering.get().is_some() {
            return Err(already());
        }
        if self.is_analyzed() {
            return Err(
                "the fill ordering must be set before the first factorization of this model".into(),
            );
        }
        self.fill_ordering.set(order).map_err(|_| already())
    }

    /// The row order of the pattern products, made on the first call.
    pub fn product_order(&self) -> Result<&Renumbering> {
        if let Some(r) = self.product_order.get() {
            return Ok(r);
        }
        let r = Renumbering::new(&self.ops.pattern)?;
        Ok(self.product_order.get_or_init(|| r))
    }
}
