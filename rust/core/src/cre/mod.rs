//! The constitutive relation error of theory §3–§6.
//!
//! Three ways to solve the same stationarity conditions:
//! [`sensor_space`] (path C, production: one LU of the forward matrix),
//! [`eliminated`] (path B, the 2N Hermitian system) and [`enlarged`] (path A,
//! the paper's saddle-point system with a wall field per material). All three
//! return the fields `P`, `Λ`; [`finish`] turns them into `e²`, its parts,
//! the gradients (envelope theorem, §5) and the error densities (§6).

pub mod curvature;
pub mod eliminated;
pub mod enlarged;
pub mod sensor_space;

#[cfg(test)]
mod point_tests;

use faer::{c64, Mat};

use crate::error::{CreError, Result};
use crate::fem::assemble::Operators;
use crate::fem::element::{facet_matrices, Reference};
use crate::fem::forward::{Medium, PointTerms, RowOperator};
use crate::fem::mesh::Mesh;

/// Everything that defines one CRE evaluation at one frequency.
pub struct CreProblem<'a> {
    pub mesh: &'a Mesh,
    pub ops: &'a Operators,
    pub sensors: &'a RowOperator,
    pub medium: Medium,
    /// Hz, > 0.
    pub frequency: f64,
    /// Admittance `a_m` (m/(Pa·s)) of every patch.
    pub admittances: &'a [c64],
    /// Admittances concentrated at points (holes), `jωρ Y_k n_k n_kᵀ` in `Z`
    /// (see [`crate::fem::forward`]); always part of the reliable model.
    pub points: &'a PointTerms,
    /// `Y_k` (m³/(Pa·s)) of each point.
    pub point_admittances: &'a [c64],
    /// Which patches carry the less reliable wall law (the set L).
    pub less_reliable: &'a [bool],
    /// Per load case, the volume-velocity distribution on the dofs (m³/s per
    /// shape function; see [`crate::fem::forward::load_vectors`]).
    pub loads: &'a [Vec<c64>],
    /// Per load case, the measured pressure at each sensor (Pa).
    pub measured: &'a [Vec<c64>],
    /// Diagonal of the measurement weight `W` (1/Pa², e.g. 1/σ²).
    pub weights: &'a [f64],
    /// `β = r/(1 − r)`, ≥ 0.
    pub beta: f64,
    /// Load cases whose complex gain is unknown (a loudspeaker driven by a
    /// known voltage): path C replaces their load `F` by `g F` with the `g`
    /// that minimizes `e²` (see [`sensor_space::best_gain`]). Empty: none.
    pub free_gain: &'a [bool],
}

/// What one evaluation returns. Gradients are of the total `Σ_l e²_l`.
#[derive(Debug, Clone)]
pub struct CreEvaluation {
    /// `e²` per load case.
    pub e2: Vec<f64>,
    /// `β (ΠP − P̃)ᴴ W (ΠP − P̃)` per load case.
    pub measurement_part: Vec<f64>,
    /// `Λᴴ B_L Λ` (= `ω²ρ² Σ ‖U_m − a_m P_m‖²`) per load case.
    pub wall_part: Vec<f64>,
    /// Expected `e²` of a correct model under noise of covariance `W⁻¹`
    /// (path C only; NaN from the reference paths).
    pub noise_floor: f64,
    /// `[∂/∂Re a_m, ∂/∂Im a_m]` for every patch.
    pub grad_admittance: Vec<[f64; 2]>,
    /// `[∂/∂Re Y_k, ∂/∂Im Y_k]` for every point admittance.
    pub grad_point: Vec<[f64; 2]>,
    /// `[∂/∂Re c, ∂/∂Im c]` for the (complex) sound speed.
    pub grad_sound_speed: [f64; 2],
    /// Per load case, `[∂/∂Re ε, ∂/∂Im ε]` for the load scaled by `1 + ε`.
    pub grad_load: Vec<[f64; 2]>,
    /// Per load case, the factor applied to its load: the best gain for the
    /// loads of `free_gain`, 1 for the others.
    pub gain: Vec<c64>,
    /// Pressure `P`, `n_dofs × n_loads`.
    pub pressure: Mat<c64>,
    /// Multiplier `Λ`, `n_dofs × n_loads`.
    pub multiplier: Mat<c64>,
}

impl CreProblem<'_> {
    pub fn omega(&self) -> f64 {
        2.0 * std::f64::consts::PI * self.frequency
    }

    pub fn n_loads(&self) -> usize {
        self.loads.len()
    }

    /// Whether the gain of load case `l` is fitted (see `free_gain`).
    pub fn gain_is_free(&self, l: usize) -> bool {
        self.free_gain.get(l).copied().unwrap_or(false)
    }

    /// Paths A and B keep every load as given.
    pub fn check_fixed_gains(&self, path: &str) -> Result<()> {
        if self.free_gain.iter().any(|&f| f) {
            return Err(CreError::InvalidInput(format!(
                "free load gains are fitted on path C only, not on path {path}"
            )));
        }
        Ok(())
    }

    /// Rejects input that would give a meaningless result, before any work.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(CreError::InvalidInput(m));
        let n_patches = self.ops.boundary_mass.len();
        let ns = self.sensors.n_rows();
        if !(self.frequency.is_finite() && self.frequency > 0.0) {
            return bad(format!(
                "the frequency must be > 0 Hz, got {}",
                self.frequency
            ));
        }
        if self.admittances.len() != n_patches || self.less_reliable.len() != n_patches {
            return bad(format!(
                "one admittance and one reliability flag per patch ({n_patches}) are needed"
            ));
        }
        if self
            .admittances
            .iter()
            .any(|a| !(a.re.is_finite() && a.im.is_finite()))
        {
            return bad("an admittance is not finite".into());
        }
        self.points.check(self.point_admittances)?;
        if self.loads.is_empty() || self.measured.len() != self.loads.len() {
            return bad(format!(
                "{} load cases but {} sets of measurements",
                self.loads.len(),
                self.measured.len()
            ));
        }
        crate::fem::forward::check_loads(self.loads, self.ops.pattern.n)?;
        if !self.free_gain.is_empty() && self.free_gain.len() != self.loads.len() {
            return bad(format!(
                "{} free-gain flags for {} load cases",
                self.free_gain.len(),
                self.loads.len()
            ));
        }
        for (l, m) in self.measured.iter().enumerate() {
            if m.len() != ns {
                return bad(format!(
                    "load case {l} has {} measurements for {ns} sensors",
                    m.len()
                ));
            }
            if let Some(s) = m
                .iter()
                .position(|p| !(p.re.is_finite() && p.im.is_finite()))
            {
                return bad(format!(
                    "the measurement of sensor {s} in load case {l} is not finite"
                ));
            }
        }
        if self.weights.len() != ns {
            return bad(format!("{} weights for {ns} sensors", self.weights.len()));
        }
        if let Some(s) = self
            .weights
            .iter()
            .position(|w| !(w.is_finite() && *w > 0.0))
        {
            return bad(format!(
                "the weight of sensor {s} must be finite and > 0, got {}",
                self.weights[s]
            ));
        }
        if !(self.beta.is_finite() && self.beta >= 0.0) {
            return bad(format!(
                "beta = r/(1-r) must be finite and >= 0, got {}",
                self.beta
            ));
        }
        Ok(())
    }

    /// The indices of the less reliable patches (the set L), ascending.
    pub fn less_reliable_patches(&self) -> Vec<usize> {
        (0..self.less_reliable.len())
            .filter(|&m| self.less_reliable[m])
            .collect()
    }

    /// `out += B_L x`.
    pub fn apply_less_reliable(&self, x: &[c64], out: &mut [c64]) {
        for m in self.less_reliable_patches() {
            self.ops.boundary_mass[m].mul_add(x, out);
        }
    }
}

/// Column `j` of a dense matrix as a vector.
pub fn column(m: &Mat<c64>, j: usize) -> Vec<c64> {
    (0..m.nrows()).map(|i| m[(i, j)]).collect()
}

/// `e²`, its parts and all gradients from the fields `P` and `Λ` (`loads` is
/// the matrix of load vectors `F`).
pub fn finish(
    pb: &CreProblem,
    pressure: Mat<c64>,
    multiplier: Mat<c64>,
    loads: &Mat<c64>,
) -> CreEvaluation {
    let omega = pb.omega();
    let rho = pb.medium.density;
    let n_patches = pb.admittances.len();
    let mut e2 = Vec::new();
    let mut measurement_part = Vec::new();
    let mut wall_part = Vec::new();
    let mut s = vec![c64::new(0.0, 0.0); n_patches];
    let mut s_point = vec![c64::new(0.0, 0.0); pb.points.len()];
    let mut mass_form = c64::new(0.0, 0.0);
    let mut grad_load = Vec::new();
    for l in 0..pb.n_loads() {
        let p = column(&pressure, l);
        let lam = column(&multiplier, l);
        let f = column(loads, l);
        let mut bl_lam = vec![c64::new(0.0, 0.0); lam.len()];
        pb.apply_less_reliable(&lam, &mut bl_lam);
        let wall: f64 = lam
            .iter()
            .zip(&bl_lam)
            .map(|(a, b)| (a.conj() * b).re)
            .sum();
        let pp = pb.sensors.apply(pressure.col(l));
        let meas: f64 = pb.beta
            * pp.iter()
                .zip(&pb.measured[l])
                .zip(pb.weights)
                .map(|((x, y), w)| w * (x - y).norm_sqr())
                .sum::<f64>();
        wall_part.push(wall);
        measurement_part.push(meas);
        e2.push(wall + meas);
        for (m, sm) in s.iter_mut().enumerate() {
            *sm += pb.ops.boundary_mass[m].form(&lam, &p);
        }
        // A point admittance enters Z as a boundary mass does, with n nᵀ for B.
        for (t, sk) in pb.points.terms.iter().zip(s_point.iter_mut()) {
            *sk += t.form(&lam, &p);
        }
        let mut m0p = vec![c64::new(0.0, 0.0); p.len()];
        pb.ops.pattern.mul_add(&pb.ops.mass, &p, &mut m0p);
        mass_form += lam.iter().zip(&m0p).map(|(a, b)| a.conj() * b).sum::<c64>();
        let lf: c64 = lam.iter().zip(&f).map(|(a, b)| a.conj() * b).sum();
        grad_load.push([-2.0 * lf.re, -2.0 * (c64::new(0.0, 1.0) * lf).re]);
    }
    let form_gradient = |sm: &c64| [-2.0 * omega * rho * sm.im, -2.0 * omega * rho * sm.re];
    let grad_admittance = s.iter().map(form_gradient).collect();
    let grad_point = s_point.iter().map(form_gradient).collect();
    // Z contains −ω² M₀ / c², so ∂Z/∂c = 2ω² M₀ / c³ (holomorphic in c).
    let dz = c64::new(2.0 * omega * omega, 0.0) / pb.medium.sound_speed.powi(3) * mass_form;
    let grad_sound_speed = [2.0 * dz.re, 2.0 * (c64::new(0.0, 1.0) * dz).re];
    CreEvaluation {
        e2,
        measurement_part,
        wall_part,
        noise_floor: f64::NAN,
        grad_admittance,
        grad_point,
        grad_sound_speed,
        grad_load,
        gain: vec![c64::new(1.0, 0.0); pb.n_loads()],
        pressure,
        multiplier,
    }
}

/// Constitutive error density `η_f = Λ_fᴴ B_f Λ_f / |f|` (per unit area or
/// length) of every facet of patch `m`, summed over load cases.
pub fn facet_densities(mesh: &Mesh, multiplier: &Mat<c64>, m: usize) -> Vec<f64> {
    let re = Reference::new(mesh.dim - 1, mesh.order);
    let nf = mesh.n_facet_nodes();
    let (mut b, mut f) = (vec![0.0; nf * nf], vec![0.0; nf]);
    mesh.patches[m]
        .facets
        .chunks(nf)
        .map(|facet| {
            let x: Vec<[f64; 3]> = facet.iter().map(|&i| mesh.coords[i]).collect();
            let area = facet_matrices(&re, &x, mesh.dim, &mut b, &mut f);
            let mut eta = 0.0;
            for l in 0..multiplier.ncols() {
                for (i, &di) in facet.iter().enumerate() {
                    for (j, &dj) in facet.iter().enumerate() {
                        eta +=
                            (multiplier[(di, l)].conj() * multiplier[(dj, l)]).re * b[i * nf + j];
                    }
                }
            }
            eta / area
        })
        .collect()
}
