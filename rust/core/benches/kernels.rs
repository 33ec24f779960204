//! Benchmarks of the Rust kernels on structured tetrahedral boxes, without
//! Python: dof numbering, assembly, system values, symbolic and numeric LDLᵀ and LU and
//! one solve, each at three mesh sizes.
//!
//! Run with `cargo bench --bench kernels` from `rust/`; the Python script
//! `benches/forward_perf.py` measures the same steps on the 3D cabin.

use std::fmt;

use cre_core::fem::assemble::Operators;
use cre_core::fem::forward::{system_values, Medium, PointTerms};
use cre_core::fem::mesh::Mesh;
use cre_core::linalg::solve::{Kind, Op, SystemSolver};
use divan::Bencher;
use faer::{c64, Mat};

/// Box edge lengths (m): the rigid box of the eigenfrequency test.
const BOX: [f64; 3] = [1.0, 0.8, 0.6];
/// An absorbing wall (about ρc) keeps `Z` away from exact resonances.
const ADMITTANCE: f64 = 1.0 / (1.2 * 343.2);
const FREQUENCY: f64 = 300.0;
const MEDIUM: Medium = Medium {
    density: 1.2,
    sound_speed: c64 { re: 343.2, im: 0.0 },
};

/// Cubes per box edge; each cube is cut into six tetrahedra, so the P2 mesh
/// has `(2n + 1)³` dofs.
#[derive(Clone, Copy)]
struct Cubes(usize);

impl Cubes {
    fn p2_dofs(self) -> usize {
        (2 * self.0 + 1).pow(3)
    }
}

impl fmt::Display for Cubes {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}³ cubes, {} P2 dofs", self.0, self.p2_dofs())
    }
}

// About 2k, 9k and 24k P2 dofs: large enough for the LU to show its growth,
// small enough that the whole run stays within a few minutes on 2 cores.
const SIZES: [Cubes; 3] = [Cubes(6), Cubes(10), Cubes(14)];

/// The inputs of `Mesh::new` for a box of `n³` cubes: flat points, flat
/// 4-node cells and one patch, the `x = 0` wall, as flat vertex triples.
struct BoxInput {
    points: Vec<f64>,
    cells: Vec<i64>,
    patches: Vec<Vec<i64>>,
}

fn box_input(n: usize) -> BoxInput {
    let node = |i: usize, j: usize, k: usize| ((k * (n + 1) + j) * (n + 1) + i) as i64;
    let mut points = Vec::with_capacity(3 * (n + 1).pow(3));
    for k in 0..=n {
        for j in 0..=n {
            for i in 0..=n {
                let t = [i, j, k].map(|c| c as f64 / n as f64);
                points.extend((0..3).map(|d| t[d] * BOX[d]));
            }
        }
    }
    // Kuhn subdivision: one tetrahedron per path 0 → (1,1,1) along the axes.
    // Neighbouring cubes then share their face diagonals, so the mesh is
    // conforming.
    const PATHS: [[usize; 3]; 6] = [
        [0, 1, 2],
        [0, 2, 1],
        [1, 0, 2],
        [1, 2, 0],
        [2, 0, 1],
        [2, 1, 0],
    ];
    let mut cells = Vec::with_capacity(24 * n.pow(3));
    let mut wall = Vec::new();
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                for path in PATHS {
                    let mut c = [i, j, k];
                    let mut tet = [node(c[0], c[1], c[2]); 4];
                    let mut on_wall = vec![i == 0];
                    for (v, &axis) in path.iter().enumerate() {
                        c[axis] += 1;
                        tet[v + 1] = node(c[0], c[1], c[2]);
                        on_wall.push(c[0] == 0);
                    }
                    cells.extend_from_slice(&tet);
                    // A face lies on x = 0 when its three vertices do; along a
                    // path only the first three vertices can.
                    if on_wall[..3].iter().all(|&b| b) {
                        wall.extend_from_slice(&tet[..3]);
                    }
                }
            }
        }
    }
    BoxInput {
        points,
        cells,
        patches: vec![wall],
    }
}

fn mesh(n: usize) -> Mesh {
    let b = box_input(n);
    Mesh::new(3, &b.points, &b.cells, 4, &b.patches, 2).expect("valid box mesh")
}

fn z_values(ops: &Operators) -> Vec<c64> {
    let omega = 2.0 * std::f64::consts::PI * FREQUENCY;
    system_values(
        ops,
        omega,
        MEDIUM,
        &[c64::new(ADMITTANCE, 0.0)],
        &PointTerms::default(),
        &[],
    )
}

fn main() {
    // A harness-less bench runs no #[test]s, so the mesh builder is checked
    // here, on a 2³ box, before anything is timed.
    check_box_mesh();
    divan::main();
}

/// Volume, wall area and dof count of the box, so that a wrong mesh cannot
/// be timed.
fn check_box_mesh() {
    let m = mesh(2);
    assert_eq!(m.n_dofs(), Cubes(2).p2_dofs());
    // 2 × 2 squares on the wall, two triangles each, six P2 nodes each.
    assert_eq!(m.patches[0].facets.len(), 8 * 6);
    let ops = Operators::assemble(&m).unwrap();
    let volume: f64 = ops.mass.iter().sum();
    assert!((volume - BOX.iter().product::<f64>()).abs() < 1e-12);
    let area: f64 = ops.boundary_mass[0].values.iter().sum();
    assert!((area - BOX[1] * BOX[2]).abs() < 1e-12);
}

/// Vertex and P2 edge dof numbering, boundary facets and patch dofs.
#[divan::bench(args = SIZES, max_time = 3)]
fn mesh_dofs(bencher: Bencher, size: Cubes) {
    let b = box_input(size.0);
    bencher.bench(|| Mesh::new(3, &b.points, &b.cells, 4, &b.patches, 2).unwrap());
}

/// Sparsity pattern, element matrices and scatter of `K`, `M₀`, `B_m`, `f_m`.
#[divan::bench(args = SIZES, max_time = 3)]
fn assemble(bencher: Bencher, size: Cubes) {
    let m = mesh(size.0);
    bencher.bench(|| Operators::assemble(&m).unwrap());
}

/// `Z(ω, a)` values on the pattern: the per-frequency cost outside the LU.
#[divan::bench(args = SIZES, max_time = 2)]
fn system_matrix(bencher: Bencher, size: Cubes) {
    let ops = Operators::assemble(&mesh(size.0)).unwrap();
    bencher.bench(|| z_values(&ops));
}

/// AMD ordering and supernodal analysis for `LDLᵀ`: once per pattern.
#[divan::bench(args = SIZES, sample_count = 10, max_time = 10)]
fn symbolic_ldlt(bencher: Bencher, size: Cubes) {
    let ops = Operators::assemble(&mesh(size.0)).unwrap();
    bencher.bench(|| SystemSolver::new(&ops.pattern, None).unwrap());
}

/// Numeric `LDLᵀ` of `Z` (the default): once per frequency, the dominant cost
/// of a sweep.
#[divan::bench(args = SIZES, sample_count = 10, max_time = 15)]
fn numeric_ldlt(bencher: Bencher, size: Cubes) {
    numeric(bencher, size, Kind::Ldlt);
}

/// faer's numeric LU of the same `Z`, the reference.
#[divan::bench(args = SIZES, sample_count = 10, max_time = 15)]
fn numeric_lu(bencher: Bencher, size: Cubes) {
    numeric(bencher, size, Kind::Lu);
}

fn numeric(bencher: Bencher, size: Cubes, kind: Kind) {
    let ops = Operators::assemble(&mesh(size.0)).unwrap();
    let solver = SystemSolver::new(&ops.pattern, None).unwrap();
    let z = z_values(&ops);
    // The LU's symbolic analysis is made on first use: not part of the timing.
    solver.factor_as(&z, FREQUENCY, Kind::Lu).unwrap();
    bencher.bench(|| {
        let f = solver.factor_as(&z, FREQUENCY, kind).unwrap();
        assert_eq!(f.is_ldlt(), kind == Kind::Ldlt);
    });
}

/// Forward and back substitution for one right-hand side, with the residual
/// check that `solve_in_place` always does.
#[divan::bench(args = SIZES, sample_count = 20, max_time = 5)]
fn solve_one_rhs(bencher: Bencher, size: Cubes) {
    let ops = Operators::assemble(&mesh(size.0)).unwrap();
    let solver = SystemSolver::new(&ops.pattern, None).unwrap();
    let z = z_values(&ops);
    let factor = solver.factor(&z, FREQUENCY).unwrap();
    let n = ops.pattern.n;
    let rhs = Mat::from_fn(n, 1, |i, _| c64::new(1.0 + (i % 7) as f64, 0.0));
    bencher
        .with_inputs(|| rhs.clone())
        .bench_local_values(|mut x| factor.solve_in_place(Op::Plain, x.as_mut(), FREQUENCY));
}

/// Orders of the dense reduced system `Z_r` (the reduced-order CRE's basis sizes).
const REDUCED_ORDERS: [usize; 3] = [200, 300, 400];

/// The terms of a reduced `Z_r = K_r − k²M_r + jωρ Σ a_m B_{m,r}`: a diagonal
/// stiffness (modal part) with a dense symmetric coupling, identity mass and
/// three dense symmetric boundary masses, with their coefficients.
fn reduced_terms(n: usize) -> (Vec<Vec<f64>>, Vec<c64>) {
    let mut seed = 7u64;
    let mut next = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    let mut sym = |diag: &dyn Fn(usize) -> f64, scale: f64| {
        let mut a = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..=i {
                let v = scale * next() + if i == j { diag(i) } else { 0.0 };
                a[i * n + j] = v;
                a[j * n + i] = v;
            }
        }
        a
    };
    let stiffness = sym(&|i| (i * i) as f64, 0.1);
    let mass = sym(&|_| 1.0, 0.0);
    let mut matrices = vec![stiffness, mass];
    for _ in 0..3 {
        matrices.push(sym(&|_| 0.0, 0.01));
    }
    let k2 = (n * n / 4) as f64;
    let c = vec![
        c64::new(1.0, 0.0),
        c64::new(-k2, 0.0),
        c64::new(0.0, 30.0),
        c64::new(-5.0, 20.0),
        c64::new(2.0, 10.0),
    ];
    (matrices, c)
}

/// Assembly of the lower triangle of `Z_r` and its complex-symmetric `LDLᵀ`.
#[divan::bench(args = REDUCED_ORDERS, sample_count = 50, max_time = 3)]
fn reduced_ldlt(bencher: Bencher, n: usize) {
    let (m, c) = reduced_terms(n);
    let slices: Vec<&[f64]> = m.iter().map(|v| v.as_slice()).collect();
    // Spares as a reduced basis keeps them: every factor after the first reuses one buffer.
    let spare = std::sync::Arc::default();
    bencher.bench(|| {
        cre_core::rom::dense_ldlt::DenseLdlt::factor(&slices, &c, n, Some(&spare)).unwrap()
    });
}

/// The reference: assembly of the whole `Z_r` and faer's LU with partial pivoting.
#[divan::bench(args = REDUCED_ORDERS, sample_count = 50, max_time = 3)]
fn reduced_lu(bencher: Bencher, n: usize) {
    let (m, c) = reduced_terms(n);
    let slices: Vec<&[f64]> = m.iter().map(|v| v.as_slice()).collect();
    bencher.bench(|| {
        let z = cre_core::linalg::dense::complex_combination(&slices, &c);
        faer::MatRef::from_column_major_slice(&z, n, n).partial_piv_lu()
    });
}
