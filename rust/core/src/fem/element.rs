//! Reference simplices (segment, triangle, tetrahedron), Lagrange P1/P2 shape
//! functions on them, quadrature rules, and element matrices.
//!
//! Local node order follows meshio/VTK: vertices first, then one node per
//! edge in the order of [`edges`]. Elements are isoparametric: the geometry
//! is interpolated with the element's own basis, so a P2 element on a
//! straight-sided cell is affine and one on a curved 10-node cell follows it.

/// Largest number of local nodes (P2 tetrahedron).
pub const MAX_NODES: usize = 10;

/// Local edges (pairs of local vertices) of the simplex of dimension `d`.
pub fn edges(d: usize) -> &'static [(usize, usize)] {
    match d {
        1 => &[(0, 1)],
        2 => &[(0, 1), (1, 2), (2, 0)],
        3 => &[(0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3)],
        _ => &[],
    }
}

/// Number of local nodes of the P`order` element on the simplex of dimension `d`.
pub fn n_nodes(d: usize, order: usize) -> usize {
    d + 1 + if order == 2 { edges(d).len() } else { 0 }
}

/// A quadrature rule on the reference simplex (points in `d` coordinates).
pub struct Quadrature {
    pub points: Vec<[f64; 3]>,
    pub weights: Vec<f64>,
}

/// Symmetric rules, exact up to `degree` (2 or 4; 5 for segments). Weights sum
/// to the measure of the reference simplex (1, 1/2, 1/6).
pub fn quadrature(d: usize, degree: usize) -> Quadrature {
    let mut points = Vec::new();
    let mut weights = Vec::new();
    // Push every distinct permutation of barycentric coordinates `lam`.
    let mut orbit = |lam: &[f64], w: f64| {
        let mut seen: Vec<Vec<u64>> = Vec::new();
        for p in permutations(lam.len()) {
            let l: Vec<f64> = p.iter().map(|&i| lam[i]).collect();
            let key: Vec<u64> = l.iter().map(|x| x.to_bits()).collect();
            if seen.contains(&key) {
                continue;
            }
            seen.push(key);
            let mut x = [0.0; 3];
            x[..d].copy_from_slice(&l[1..=d]);
            points.push(x);
            weights.push(w);
        }
    };
    match (d, degree) {
        (1, _) => {
            let s = 0.5 * (0.6f64).sqrt();
            orbit(&[0.5, 0.5], 4.0 / 9.0);
            orbit(&[0.5 - s, 0.5 + s], 5.0 / 18.0);
        }
        (2, 0..=2) => orbit(&[2.0 / 3.0, 1.0 / 6.0, 1.0 / 6.0], 1.0 / 6.0),
        (2, _) => {
            let a = 0.445_948_490_915_965;
            let b = 0.091_576_213_509_771;
            orbit(&[1.0 - 2.0 * a, a, a], 0.5 * 0.223_381_589_678_011);
            orbit(&[1.0 - 2.0 * b, b, b], 0.5 * 0.109_951_743_655_322);
        }
        (3, 0..=2) => {
            let a = 0.585_410_196_624_968_5;
            let b = 0.138_196_601_125_010_5;
            orbit(&[a, b, b, b], 1.0 / 24.0);
        }
        (3, _) => {
            let c = (1.0 + (5.0f64 / 14.0).sqrt()) / 4.0;
            let e = (1.0 - (5.0f64 / 14.0).sqrt()) / 4.0;
            orbit(&[0.25; 4], -74.0 / 5625.0);
            orbit(
                &[11.0 / 14.0, 1.0 / 14.0, 1.0 / 14.0, 1.0 / 14.0],
                343.0 / 45000.0,
            );
            orbit(&[c, c, e, e], 56.0 / 2250.0);
        }
        _ => {}
    }
    Quadrature { points, weights }
}

fn permutations(n: usize) -> Vec<Vec<usize>> {
    if n == 1 {
        return vec![vec![0]];
    }
    let mut out = Vec::new();
    for p in permutations(n - 1) {
        for pos in 0..n {
            let mut q = p.clone();
            q.insert(pos, n - 1);
            out.push(q);
        }
    }
    out
}

/// Shape function values and reference gradients at a point `xi`.
pub fn shape(d: usize, order: usize, xi: &[f64; 3]) -> ([f64; MAX_NODES], [[f64; 3]; MAX_NODES]) {
    let mut lam = [0.0; 4];
    let mut dlam = [[0.0; 3]; 4];
    lam[0] = 1.0 - xi[..d].iter().sum::<f64>();
    for j in 0..d {
        lam[j + 1] = xi[j];
        dlam[0][j] = -1.0;
        dlam[j + 1][j] = 1.0;
    }
    let mut n = [0.0; MAX_NODES];
    let mut g = [[0.0; 3]; MAX_NODES];
    for i in 0..=d {
        if order == 1 {
            n[i] = lam[i];
            g[i] = dlam[i];
        } else {
            n[i] = lam[i] * (2.0 * lam[i] - 1.0);
            for j in 0..d {
                g[i][j] = (4.0 * lam[i] - 1.0) * dlam[i][j];
            }
        }
    }
    if order == 2 {
        for (e, &(a, b)) in edges(d).iter().enumerate() {
            let k = d + 1 + e;
            n[k] = 4.0 * lam[a] * lam[b];
            for j in 0..d {
                g[k][j] = 4.0 * (lam[a] * dlam[b][j] + lam[b] * dlam[a][j]);
            }
        }
    }
    (n, g)
}

/// Shape functions tabulated at the points of a quadrature rule.
pub struct Reference {
    pub d: usize,
    pub order: usize,
    pub n_nodes: usize,
    pub weights: Vec<f64>,
    pub values: Vec<[f64; MAX_NODES]>,
    pub grads: Vec<[[f64; 3]; MAX_NODES]>,
}

impl Reference {
    /// Degree 2 rules for P1 (exact mass), degree 4 for P2 (exact mass and,
    /// on affine cells, exact stiffness).
    pub fn new(d: usize, order: usize) -> Self {
        let q = quadrature(d, 2 * order);
        let (values, grads) = q.points.iter().map(|x| shape(d, order, x)).unzip();
        Reference {
            d,
            order,
            n_nodes: n_nodes(d, order),
            weights: q.weights,
            values,
            grads,
        }
    }
}

/// Reference matrices of an element on straight-sided (affine) cells:
/// `∫ ∂_a N_i ∂_b N_j dξ` for every pair of reference directions and
/// `∫ N_i N_j dξ`. On an affine cell the Jacobian is constant, so the cell's
/// stiffness is `|det J| Σ_ab C_ab K_ab` with `C = J⁻¹ J⁻ᵀ`: a few hundred
/// flops instead of a loop over quadrature points.
pub struct AffineReference {
    pub d: usize,
    pub n_nodes: usize,
    /// Row `i` of every `K_ab` at `[(i · 9 + a · 3 + b) · n ..][..n]`, each
    /// entry taken from the upper triangle (`min(i, j)`, `max(i, j)`) so that
    /// the cell matrices are exactly symmetric, as `Z` must be complex
    /// symmetric.
    stiffness: Vec<f64>,
    /// `∫ N_i N_j dξ`, row-major `n × n`, from the upper triangle as well.
    mass: Vec<f64>,
}

/// What a straight-sided cell adds to the reference matrices: `C = |det J|
/// J⁻¹J⁻ᵀ` and `|det J|`.
#[derive(Debug, Clone, Copy)]
pub struct AffineFactors {
    c: [[f64; 3]; 3],
    abs_det: f64,
}

impl AffineReference {
    pub fn new(d: usize, order: usize) -> Self {
        let re = Reference::new(d, order);
        let n = re.n_nodes;
        let mut stiffness = vec![vec![0.0; n * n]; 9];
        let mut mass = vec![0.0; n * n];
        for q in 0..re.weights.len() {
            let (w, g, v) = (re.weights[q], &re.grads[q], &re.values[q]);
            for i in 0..n {
                for j in 0..n {
                    mass[i * n + j] += w * v[i] * v[j];
                    for a in 0..d {
                        for b in 0..d {
                            stiffness[a * 3 + b][i * n + j] += w * g[i][a] * g[j][b];
                        }
                    }
                }
            }
        }
        let upper = |i: usize, j: usize| i.min(j) * n + i.max(j);
        AffineReference {
            d,
            n_nodes: n,
            stiffness: (0..n * 9 * n)
                .map(|e| stiffness[e / n % 9][upper(e / (9 * n), e % n)])
                .collect(),
            mass: (0..n * n).map(|e| mass[upper(e / n, e % n)]).collect(),
        }
    }

    /// The geometric factors of a straight-sided cell from its vertices (the
    /// first `d + 1` rows of `x`); `Err(det)` when it is degenerate.
    pub fn factors(&self, x: &[[f64; 3]]) -> std::result::Result<AffineFactors, f64> {
        let d = self.d;
        let mut j = [[0.0; 3]; 3];
        for b in 0..d {
            for a in 0..d {
                j[a][b] = x[b + 1][a] - x[0][a];
            }
        }
        let (det, inv) = det_inv(&j, d);
        if det == 0.0 || !det.is_finite() {
            return Err(det);
        }
        let mut c = [[0.0; 3]; 3];
        for a in 0..d {
            for b in 0..d {
                c[a][b] = det.abs() * (0..d).map(|e| inv[a][e] * inv[b][e]).sum::<f64>();
            }
        }
        Ok(AffineFactors {
            c,
            abs_det: det.abs(),
        })
    }

    /// Row `i` of the cell's stiffness and mass.
    pub fn rows(&self, f: &AffineFactors, i: usize, k: &mut [f64], m: &mut [f64]) {
        let (n, d) = (self.n_nodes, self.d);
        // Over the row's entries innermost: independent sums that vectorize,
        // each still summed in the order (a, b) = (0, 0), (0, 1), ….
        k[..n].fill(0.0);
        for a in 0..d {
            for b in 0..d {
                let start = (i * 9 + a * 3 + b) * n;
                let (c, s) = (f.c[a][b], &self.stiffness[start..start + n]);
                for (kj, sj) in k.iter_mut().zip(s) {
                    *kj += c * sj;
                }
            }
        }
        for (mj, m0) in m.iter_mut().zip(&self.mass[i * n..(i + 1) * n]) {
            *mj = f.abs_det * m0;
        }
    }

    /// Stiffness and mass of a straight-sided cell (row-major `n × n`) and
    /// its measure; `Err(det)` when it is degenerate.
    pub fn cell_matrices(
        &self,
        x: &[[f64; 3]],
        k: &mut [f64],
        m: &mut [f64],
    ) -> std::result::Result<f64, f64> {
        let n = self.n_nodes;
        let f = self.factors(x)?;
        for i in 0..n {
            self.rows(
                &f,
                i,
                &mut k[i * n..(i + 1) * n],
                &mut m[i * n..(i + 1) * n],
            );
        }
        Ok(f.abs_det * self.mass_total())
    }

    fn mass_total(&self) -> f64 {
        self.mass.iter().sum()
    }
}

/// Whether the midside nodes of a P2 cell sit at the midpoints of its edges
/// (to rounding), so that the affine formulas are exact.
pub fn is_straight(x: &[[f64; 3]], d: usize) -> bool {
    edges(d).iter().enumerate().all(|(e, &(a, b))| {
        let (xa, xb, xm) = (x[a], x[b], x[d + 1 + e]);
        let len2: f64 = (0..3).map(|i| (xb[i] - xa[i]).powi(2)).sum();
        let off2: f64 = (0..3)
            .map(|i| (xm[i] - 0.5 * (xa[i] + xb[i])).powi(2))
            .sum();
        off2 <= 1e-24 * len2
    })
}

/// Jacobian `J[a][b] = ∂x_a/∂ξ_b` of the geometry map at one quadrature point.
fn jacobian(re: &Reference, q: usize, x: &[[f64; 3]], dim: usize) -> [[f64; 3]; 3] {
    let mut j = [[0.0; 3]; 3];
    for (i, xi) in x.iter().enumerate().take(re.n_nodes) {
        for a in 0..dim {
            for b in 0..re.d {
                j[a][b] += xi[a] * re.grads[q][i][b];
            }
        }
    }
    j
}

/// Determinant and inverse of a `d × d` matrix (d = 2, 3).
fn det_inv(j: &[[f64; 3]; 3], d: usize) -> (f64, [[f64; 3]; 3]) {
    let mut inv = [[0.0; 3]; 3];
    if d == 2 {
        let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
        inv[0][0] = j[1][1] / det;
        inv[0][1] = -j[0][1] / det;
        inv[1][0] = -j[1][0] / det;
        inv[1][1] = j[0][0] / det;
        return (det, inv);
    }
    let c = |r: usize, s: usize| {
        let (r1, r2) = ((r + 1) % 3, (r + 2) % 3);
        let (s1, s2) = ((s + 1) % 3, (s + 2) % 3);
        j[r1][s1] * j[r2][s2] - j[r1][s2] * j[r2][s1]
    };
    let det = j[0][0] * c(0, 0) + j[0][1] * c(0, 1) + j[0][2] * c(0, 2);
    for r in 0..3 {
        for s in 0..3 {
            inv[s][r] = c(r, s) / det;
        }
    }
    (det, inv)
}

/// Stiffness `∫∇Nᵢ·∇Nⱼ` and mass `∫NᵢNⱼ` of one volume cell (row-major
/// `n × n`), or `Err(measure)` when the cell is degenerate.
pub fn cell_matrices(
    re: &Reference,
    x: &[[f64; 3]],
    k: &mut [f64],
    m: &mut [f64],
) -> std::result::Result<f64, f64> {
    let (n, d) = (re.n_nodes, re.d);
    k[..n * n].fill(0.0);
    m[..n * n].fill(0.0);
    let mut measure = 0.0;
    for q in 0..re.weights.len() {
        let (det, inv) = det_inv(&jacobian(re, q, x, d), d);
        if det == 0.0 || !det.is_finite() {
            return Err(det);
        }
        let w = re.weights[q] * det.abs();
        measure += w;
        let mut gx = [[0.0; 3]; MAX_NODES];
        for i in 0..n {
            for a in 0..d {
                gx[i][a] = (0..d).map(|b| inv[b][a] * re.grads[q][i][b]).sum();
            }
        }
        let v = &re.values[q];
        for i in 0..n {
            for jn in i..n {
                let dot: f64 = (0..d).map(|a| gx[i][a] * gx[jn][a]).sum();
                k[i * n + jn] += w * dot;
                m[i * n + jn] += w * v[i] * v[jn];
            }
        }
    }
    for i in 0..n {
        for jn in 0..i {
            k[i * n + jn] = k[jn * n + i];
            m[i * n + jn] = m[jn * n + i];
        }
    }
    Ok(measure)
}

/// Boundary mass `∫NᵢNⱼ dΓ` and load `∫Nᵢ dΓ` of one facet embedded in
/// `dim` dimensions; returns its measure (length or area).
pub fn facet_matrices(
    re: &Reference,
    x: &[[f64; 3]],
    dim: usize,
    b: &mut [f64],
    f: &mut [f64],
) -> f64 {
    let n = re.n_nodes;
    b[..n * n].fill(0.0);
    f[..n].fill(0.0);
    let mut measure = 0.0;
    for q in 0..re.weights.len() {
        let j = jacobian(re, q, x, dim);
        // Metric: sqrt(det(JᵀJ)) for the (dim−1)-dimensional tangent frame.
        let jac = if re.d == 1 {
            (0..dim).map(|a| j[a][0] * j[a][0]).sum::<f64>().sqrt()
        } else {
            let t = |a: usize, b: usize| j[a][b];
            let cx = t(1, 0) * t(2, 1) - t(2, 0) * t(1, 1);
            let cy = t(2, 0) * t(0, 1) - t(0, 0) * t(2, 1);
            let cz = t(0, 0) * t(1, 1) - t(1, 0) * t(0, 1);
            (cx * cx + cy * cy + cz * cz).sqrt()
        };
        let w = re.weights[q] * jac;
        measure += w;
        let v = &re.values[q];
        for i in 0..n {
            f[i] += w * v[i];
            for jn in i..n {
                b[i * n + jn] += w * v[i] * v[jn];
            }
        }
    }
    // Mirror the upper triangle: the products above are not symmetric in
    // floating point, and Z must be exactly complex symmetric.
    for i in 0..n {
        for jn in 0..i {
            b[i * n + jn] = b[jn * n + i];
        }
    }
    measure
}

#[cfg(test)]
mod tests {
    use super::*;

    fn factorial(n: usize) -> f64 {
        (1..=n).map(|k| k as f64).product()
    }

    #[test]
    fn quadrature_integrates_monomials_exactly() {
        // ∫ ξ^a η^b ζ^c over the unit simplex = a! b! c! / (a + b + c + d)!
        for (d, degree) in [(1, 5), (2, 2), (2, 4), (3, 2), (3, 4)] {
            let q = quadrature(d, degree);
            for a in 0..=degree {
                for b in 0..=(if d > 1 { degree - a } else { 0 }) {
                    for c in 0..=(if d > 2 { degree - a - b } else { 0 }) {
                        let num: f64 = q
                            .points
                            .iter()
                            .zip(&q.weights)
                            .map(|(x, w)| {
                                w * x[0].powi(a as i32) * x[1].powi(b as i32) * x[2].powi(c as i32)
                            })
                            .sum();
                        let exact =
                            factorial(a) * factorial(b) * factorial(c) / factorial(a + b + c + d);
                        assert!((num - exact).abs() < 1e-14, "d={d} deg={degree} {a}{b}{c}");
                    }
                }
            }
        }
    }

    #[test]
    fn shape_functions_are_nodal_and_sum_to_one() {
        for d in 1..=3 {
            for order in 1..=2 {
                let nn = n_nodes(d, order);
                let mut nodes = vec![[0.0; 3]; nn];
                for v in 1..=d {
                    nodes[v][v - 1] = 1.0;
                }
                if order == 2 {
                    for (e, &(a, b)) in edges(d).iter().enumerate() {
                        for j in 0..3 {
                            nodes[d + 1 + e][j] = 0.5 * (nodes[a][j] + nodes[b][j]);
                        }
                    }
                }
                for (i, x) in nodes.iter().enumerate() {
                    let (n, g) = shape(d, order, x);
                    for (j, nj) in n.iter().enumerate().take(nn) {
                        let want = if i == j { 1.0 } else { 0.0 };
                        assert!((nj - want).abs() < 1e-14);
                    }
                    for a in 0..d {
                        let s: f64 = (0..nn).map(|j| g[j][a]).sum();
                        assert!(s.abs() < 1e-13);
                    }
                }
            }
        }
    }

    #[test]
    fn affine_path_equals_quadrature_path() {
        // A straight P2 tetrahedron and triangle: both formulas must agree.
        for d in [2usize, 3] {
            let mut x = vec![[0.0; 3]; n_nodes(d, 2)];
            let verts = [
                [0.1, 0.2, 0.0],
                [1.3, 0.1, 0.2],
                [0.4, 1.1, 0.1],
                [0.2, 0.3, 0.9],
            ];
            for v in 0..=d {
                x[v] = verts[v];
                if d == 2 {
                    x[v][2] = 0.0;
                }
            }
            for (e, &(a, b)) in edges(d).iter().enumerate() {
                for i in 0..3 {
                    x[d + 1 + e][i] = 0.5 * (x[a][i] + x[b][i]);
                }
            }
            assert!(is_straight(&x, d));
            let nn = n_nodes(d, 2);
            let (mut k1, mut m1, mut k2, mut m2) = (
                vec![0.0; nn * nn],
                vec![0.0; nn * nn],
                vec![0.0; nn * nn],
                vec![0.0; nn * nn],
            );
            let v1 = cell_matrices(&Reference::new(d, 2), &x, &mut k1, &mut m1).unwrap();
            let v2 = AffineReference::new(d, 2)
                .cell_matrices(&x, &mut k2, &mut m2)
                .unwrap();
            assert!((v1 - v2).abs() < 1e-14);
            for e in 0..nn * nn {
                assert!((k1[e] - k2[e]).abs() < 1e-12 * (1.0 + k1[e].abs()));
                assert!((m1[e] - m2[e]).abs() < 1e-15);
            }
            x[d + 1][0] += 0.05;
            assert!(!is_straight(&x, d));
        }
    }

    #[test]
    fn cell_matrices_reproduce_volume_and_kill_constants() {
        let x = [
            [0.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [0.0, 3.0, 0.0],
            [0.0, 0.0, 1.5],
        ];
        let re = Reference::new(3, 1);
        let (mut k, mut m) = ([0.0; 100], [0.0; 100]);
        let vol = cell_matrices(&re, &x, &mut k, &mut m).unwrap();
        assert!((vol - 1.5).abs() < 1e-14);
        let msum: f64 = m[..16].iter().sum();
        assert!((msum - 1.5).abs() < 1e-14);
        for i in 0..4 {
            let row: f64 = k[i * 4..i * 4 + 4].iter().sum();
            assert!(row.abs() < 1e-13);
        }
    }
}
