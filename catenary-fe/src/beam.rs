//! Two-node Hermite beam element with tension (geometric) stiffness: vertical displacement and
//! rotation per node. Cubic Hermite shape functions make the element exact for a tensioned
//! Euler–Bernoulli beam's static point-load response between nodes up to the tension/bending
//! coupling, and C¹ so the contact point can slide smoothly across element boundaries.

/// 4×4 element matrix in DOF order [w1, θ1, w2, θ2].
pub type Elem = [[f64; 4]; 4];

/// Bending stiffness EI/L³·[...].
pub fn bending_stiffness(ei: f64, l: f64) -> Elem {
    let c = ei / (l * l * l);
    let l2 = l * l;
    [
        [12.0 * c, 6.0 * l * c, -12.0 * c, 6.0 * l * c],
        [6.0 * l * c, 4.0 * l2 * c, -6.0 * l * c, 2.0 * l2 * c],
        [-12.0 * c, -6.0 * l * c, 12.0 * c, -6.0 * l * c],
        [6.0 * l * c, 2.0 * l2 * c, -6.0 * l * c, 4.0 * l2 * c],
    ]
}

/// Geometric stiffness from the axial tension T (consistent with the Hermite shape functions).
pub fn geometric_stiffness(t: f64, l: f64) -> Elem {
    let c = t / (30.0 * l);
    let l2 = l * l;
    [
        [36.0 * c, 3.0 * l * c, -36.0 * c, 3.0 * l * c],
        [3.0 * l * c, 4.0 * l2 * c, -3.0 * l * c, -l2 * c],
        [-36.0 * c, -3.0 * l * c, 36.0 * c, -3.0 * l * c],
        [3.0 * l * c, -l2 * c, -3.0 * l * c, 4.0 * l2 * c],
    ]
}

/// Consistent mass matrix for line density ρA (keeps the wave speed accurate on coarse meshes).
pub fn consistent_mass(rho_a: f64, l: f64) -> Elem {
    let c = rho_a * l / 420.0;
    let l2 = l * l;
    [
        [156.0 * c, 22.0 * l * c, 54.0 * c, -13.0 * l * c],
        [22.0 * l * c, 4.0 * l2 * c, 13.0 * l * c, -3.0 * l2 * c],
        [54.0 * c, 13.0 * l * c, 156.0 * c, -22.0 * l * c],
        [-13.0 * l * c, -3.0 * l2 * c, -22.0 * l * c, 4.0 * l2 * c],
    ]
}

/// Consistent nodal load of a uniform line load q (positive up).
pub fn uniform_load(q: f64, l: f64) -> [f64; 4] {
    [
        q * l / 2.0,
        q * l * l / 12.0,
        q * l / 2.0,
        -q * l * l / 12.0,
    ]
}

/// Hermite shape functions at local coordinate ξ ∈ [0, 1] on an element of length l.
pub fn shape(xi: f64, l: f64) -> [f64; 4] {
    let x2 = xi * xi;
    let x3 = x2 * xi;
    [
        1.0 - 3.0 * x2 + 2.0 * x3,
        l * (xi - 2.0 * x2 + x3),
        3.0 * x2 - 2.0 * x3,
        l * (-x2 + x3),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A rigid-body translation produces no force; the geometric stiffness of a rotation
    /// w = θ·x equals the tension times the slope over the element (string limit).
    #[test]
    fn element_matrices_have_expected_null_space_and_sums() {
        let l = 0.5;
        for k in [bending_stiffness(195.0, l), geometric_stiffness(2.0e4, l)] {
            let d = [1.0, 0.0, 1.0, 0.0];
            for row in &k {
                let f: f64 = row.iter().zip(d).map(|(a, b)| a * b).sum();
                assert!(f.abs() < 1e-9, "translation gives force {f}");
            }
        }
        // Total mass of the consistent matrix equals ρA·l.
        let m = consistent_mass(1.35, l);
        let d = [1.0, 0.0, 1.0, 0.0];
        let total: f64 = [0, 2]
            .iter()
            .map(|&i| m[i].iter().zip(d).map(|(a, b)| a * b).sum::<f64>())
            .sum();
        assert!((total - 1.35 * l).abs() < 1e-12, "mass {total}");
        // Shape functions: partition of unity for w and interpolation at the nodes.
        let n = shape(0.3, l);
        assert!((n[0] + n[2] - 1.0).abs() < 1e-14);
        assert_eq!(shape(0.0, l), [1.0, 0.0, 0.0, 0.0]);
        assert_eq!(shape(1.0, l), [0.0, 0.0, 1.0, 0.0]);
    }

    /// One span of the shipped contact wire (60 m, 0.5 m elements, pinned ends: w = 0, θ free),
    /// assembled from these elements: (K, M) with the pinned ends' w removed.
    fn pinned_span() -> (nalgebra::DMatrix<f64>, nalgebra::DMatrix<f64>, Wire) {
        let wire = Wire {
            rho: 1.35,
            t: 20_000.0,
            ei: 195.0,
            length: 60.0,
        };
        let n = SPAN_ELEMENTS;
        let l = wire.length / n as f64;
        let dofs = 2 * (n + 1);
        let mut k = nalgebra::DMatrix::zeros(dofs, dofs);
        let mut m = nalgebra::DMatrix::zeros(dofs, dofs);
        let (kb, kg, me) = (
            bending_stiffness(wire.ei, l),
            geometric_stiffness(wire.t, l),
            consistent_mass(wire.rho, l),
        );
        for e in 0..n {
            for i in 0..4 {
                for j in 0..4 {
                    k[(2 * e + i, 2 * e + j)] += kb[i][j] + kg[i][j];
                    m[(2 * e + i, 2 * e + j)] += me[i][j];
                }
            }
        }
        let kept = kept_dofs();
        let pick = |a: &nalgebra::DMatrix<f64>| a.select_rows(&kept).select_columns(&kept);
        (pick(&k), pick(&m), wire)
    }

    const SPAN_ELEMENTS: usize = 120;

    /// Pinned: the displacement of the first and the last node is held.
    fn kept_dofs() -> Vec<usize> {
        let n = SPAN_ELEMENTS;
        (0..2 * (n + 1)).filter(|&d| d != 0 && d != 2 * n).collect()
    }

    struct Wire {
        /// Line density, kg/m.
        rho: f64,
        /// Tension, N.
        t: f64,
        /// Bending stiffness, N m².
        ei: f64,
        length: f64,
    }

    /// The natural frequencies of a tensioned Euler–Bernoulli beam with pinned ends,
    /// ω_n² = (nπ/L)²·T/ρ + (nπ/L)⁴·EI/ρ, against the assembled span's generalized eigenvalues
    /// (M = LLᵀ, eigenvalues of L⁻¹KL⁻ᵀ), modes 1 to 20 (wavelengths 120 m down to 6 m).
    #[test]
    fn a_pinned_span_has_the_natural_frequencies_of_a_tensioned_beam() {
        let (k, m, wire) = pinned_span();
        let chol = nalgebra::Cholesky::new(m).expect("the consistent mass is positive definite");
        let l_inv = chol
            .l()
            .try_inverse()
            .expect("a Cholesky factor is invertible");
        let a = &l_inv * k * l_inv.transpose();
        let a = (&a + a.transpose()) * 0.5;
        let mut omega2: Vec<f64> = a.symmetric_eigenvalues().iter().copied().collect();
        omega2.sort_by(f64::total_cmp);
        for n in 1..=20 {
            let kn = n as f64 * std::f64::consts::PI / wire.length;
            let exact = kn * kn * wire.t / wire.rho + kn.powi(4) * wire.ei / wire.rho;
            let fe = omega2[n - 1];
            let relative = (fe / exact).sqrt() - 1.0;
            assert!(
                relative.abs() < 1e-6,
                "mode {n}: FE {:.6} Hz, closed form {:.6} Hz ({relative:+.2e})",
                fe.sqrt() / (2.0 * std::f64::consts::PI),
                exact.sqrt() / (2.0 * std::f64::consts::PI)
            );
        }
    }

    /// The static sag of the span under its own weight against the tensioned beam's closed
    /// form: EI·w⁗ − T·w″ = −ρg with w = w″ = 0 at both ends gives, with k = √(T/EI),
    /// w(x) = −(ρg/T)·[x(L−x)/2 + (cosh(k(x−L/2))/cosh(kL/2) − 1)/k²].
    #[test]
    fn a_pinned_span_sags_under_its_weight_as_a_tensioned_beam() {
        let (k, _, wire) = pinned_span();
        let n = SPAN_ELEMENTS;
        let l = wire.length / n as f64;
        let q = -wire.rho * 9.81;
        let mut f = vec![0.0; 2 * (n + 1)];
        for e in 0..n {
            for (i, v) in uniform_load(q, l).iter().enumerate() {
                f[2 * e + i] += v;
            }
        }
        let f: Vec<f64> = kept_dofs().iter().map(|&d| f[d]).collect();
        let w = k
            .cholesky()
            .expect("the tensioned span is positive definite once pinned")
            .solve(&nalgebra::DVector::from_vec(f));
        let kk = (wire.t / wire.ei).sqrt();
        let half = wire.length / 2.0;
        // cosh(a)/cosh(b) for b ≫ 1 without overflow.
        let cosh_ratio = |a: f64, b: f64| {
            ((a.abs() - b).exp() + (-a.abs() - b).exp()) / (1.0 + (-2.0 * b).exp())
        };
        let exact = |x: f64| {
            q / wire.t
                * (x * (wire.length - x) / 2.0
                    + (cosh_ratio(kk * (x - half), kk * half) - 1.0) / (kk * kk))
        };
        // The closed form is the string's qL²/8T up to the bending term, EI/T of it.
        let string = q * wire.length * wire.length / (8.0 * wire.t);
        assert!(((exact(half) - string) / string).abs() < 1e-4);
        // Node j's w is entry 2j − 1 (node 0's w is held: its θ is entry 0).
        let mut worst = 0.0_f64;
        for j in 1..n {
            worst = worst.max((w[2 * j - 1] - exact(j as f64 * l)).abs());
        }
        assert!(
            worst < 1e-6 * string.abs(),
            "largest nodal error {worst:.3e} m against a mid-span sag of {string:.6} m"
        );
    }
}
