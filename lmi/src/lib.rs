//! A small LMI layer over Clarabel's PSD cone.
//!
//! Decision variables are scalars; a symmetric matrix variable X of size n owns n(n+1)/2 of them
//! (one per upper-triangular entry, X = Σ x_ij·E_ij with E_ij = e_i e_jᵀ + e_j e_iᵀ off the
//! diagonal). Constraints are affine symmetric expressions M(x) = M0 + Σ x_i·M_i required to be
//! positive semidefinite; each becomes one `PSDTriangleConeT`. The objective is linear and
//! minimised.
//!
//! Clarabel's PSD cone holds the upper triangle column by column with the off-diagonal entries
//! multiplied by √2 ([`svec`]), so that ⟨svec A, svec B⟩ = tr(A·B). Forgetting the √2 still
//! "solves", with a wrong X (ERRATA 12); the unit tests pin the packing.

use std::cell::Cell;
use std::panic::{self, AssertUnwindSafe};
use std::sync::Once;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::DMatrix;

/// How the solver stopped: Clarabel's status, without Clarabel's type in this crate's API.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum SolveStatus {
    Solved,
    /// A solution of reduced accuracy: the caller's a-posteriori checks decide.
    AlmostSolved,
    PrimalInfeasible,
    AlmostPrimalInfeasible,
    DualInfeasible,
    AlmostDualInfeasible,
    /// The iteration bound was reached without an answer.
    MaxIterations,
    /// The time bound was reached without an answer.
    MaxTime,
    NumericalError,
    InsufficientProgress,
    /// The solver did not run to an end (Unsolved, or stopped by a callback).
    Unsolved,
}

impl SolveStatus {
    /// Whether the solve stopped at its work bound (iterations or time) without deciding.
    pub fn at_work_bound(self) -> bool {
        matches!(self, SolveStatus::MaxIterations | SolveStatus::MaxTime)
    }
}

impl From<SolverStatus> for SolveStatus {
    fn from(s: SolverStatus) -> SolveStatus {
        match s {
            SolverStatus::Solved => SolveStatus::Solved,
            SolverStatus::AlmostSolved => SolveStatus::AlmostSolved,
            SolverStatus::PrimalInfeasible => SolveStatus::PrimalInfeasible,
            SolverStatus::AlmostPrimalInfeasible => SolveStatus::AlmostPrimalInfeasible,
            SolverStatus::DualInfeasible => SolveStatus::DualInfeasible,
            SolverStatus::AlmostDualInfeasible => SolveStatus::AlmostDualInfeasible,
            SolverStatus::MaxIterations => SolveStatus::MaxIterations,
            SolverStatus::MaxTime => SolveStatus::MaxTime,
            SolverStatus::NumericalError => SolveStatus::NumericalError,
            SolverStatus::InsufficientProgress => SolveStatus::InsufficientProgress,
            SolverStatus::Unsolved | SolverStatus::CallbackTerminated => SolveStatus::Unsolved,
        }
    }
}

impl std::fmt::Display for SolveStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{self:?}")
    }
}

/// Errors of building or solving an LMI problem.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LmiError {
    #[error("constraint `{constraint}`: expression is {rows}x{cols}, a square symmetric matrix is required")]
    NotSquare {
        constraint: String,
        rows: usize,
        cols: usize,
    },
    #[error("constraint `{constraint}`: expression is not symmetric (asymmetry {asymmetry:e})")]
    NotSymmetric { constraint: String, asymmetry: f64 },
    #[error("problem data contains a non-finite number")]
    NonFinite,
    /// Infeasible; `detail` says how that was decided when not by the status alone.
    #[error("the LMIs are infeasible (solver status {status}{})", detail.as_deref().unwrap_or(""))]
    Infeasible {
        status: SolveStatus,
        detail: Option<String>,
    },
    #[error("the objective is unbounded (solver status {status})")]
    Unbounded { status: SolveStatus },
    #[error("the solver failed numerically (status {status}, {iterations} iterations)")]
    NumericalFailure {
        status: SolveStatus,
        iterations: u32,
    },
    #[error("the solver rejected the problem: {message}")]
    Setup { message: String },
    #[error("the solver panicked (usually near infeasibility): {message}")]
    SolverPanic { message: String },
}

/// Gap and feasibility tolerance of the interior-point solve.
pub const TOLERANCE: f64 = 1e-7;

/// A symmetric matrix decision variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SymVar {
    offset: usize,
    dim: usize,
}

impl SymVar {
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Index of the scalar variable of entry (i, j) (either order).
    pub fn index(&self, i: usize, j: usize) -> usize {
        let (i, j) = if i <= j { (i, j) } else { (j, i) };
        // Upper triangle, column by column: column j starts after j(j+1)/2 entries.
        self.offset + j * (j + 1) / 2 + i
    }

    /// The value of this variable in a solution vector.
    pub fn value(&self, x: &[f64]) -> DMatrix<f64> {
        DMatrix::from_fn(self.dim, self.dim, |i, j| x[self.index(i, j)])
    }
}

/// An affine symmetric matrix expression M0 + Σ x_i·M_i.
#[derive(Debug, Clone, PartialEq)]
pub struct SymExpr {
    constant: DMatrix<f64>,
    terms: Vec<(usize, DMatrix<f64>)>,
}

impl SymExpr {
    /// The constant matrix `m`.
    pub fn constant(m: DMatrix<f64>) -> SymExpr {
        SymExpr {
            constant: m,
            terms: Vec::new(),
        }
    }

    /// The matrix variable itself.
    pub fn var(x: &SymVar) -> SymExpr {
        let n = x.dim;
        let mut terms = Vec::with_capacity(n * (n + 1) / 2);
        for j in 0..n {
            for i in 0..=j {
                let mut e = DMatrix::zeros(n, n);
                e[(i, j)] = 1.0;
                e[(j, i)] = 1.0;
                terms.push((x.index(i, j), e));
            }
        }
        SymExpr {
            constant: DMatrix::zeros(n, n),
            terms,
        }
    }

    /// A scalar variable times a constant matrix.
    pub fn scalar(index: usize, m: DMatrix<f64>) -> SymExpr {
        let n = m.nrows();
        SymExpr {
            constant: DMatrix::zeros(n, m.ncols()),
            terms: vec![(index, m)],
        }
    }

    pub fn dim(&self) -> usize {
        self.constant.nrows()
    }

    /// The expression of an affine symmetric-matrix function of the first `n_vars` decision
    /// variables, found by probing: M0 = f(0), M_i = f(e_i) − M0. For block LMIs whose blocks
    /// mix matrix and vector variables (e.g. [[He(AX + BY), XCᵀ], [CX, −μI]]); `f` must be
    /// affine, which the caller's construction guarantees.
    pub fn affine(n_vars: usize, f: impl Fn(&[f64]) -> DMatrix<f64>) -> SymExpr {
        let mut v = vec![0.0; n_vars];
        let constant = f(&v);
        let mut terms = Vec::new();
        for i in 0..n_vars {
            v[i] = 1.0;
            let m = f(&v) - &constant;
            v[i] = 0.0;
            if m.iter().any(|x| *x != 0.0) {
                terms.push((i, m));
            }
        }
        SymExpr { constant, terms }
    }

    fn map(&self, f: impl Fn(&DMatrix<f64>) -> DMatrix<f64>) -> SymExpr {
        SymExpr {
            constant: f(&self.constant),
            terms: self.terms.iter().map(|(i, m)| (*i, f(m))).collect(),
        }
    }

    /// A·M + M·Aᵀ: the Lyapunov operator applied to the expression.
    pub fn lyapunov(&self, a: &DMatrix<f64>) -> SymExpr {
        self.map(|m| a * m + m * a.transpose())
    }

    /// T·M·Tᵀ.
    pub fn congruence(&self, t: &DMatrix<f64>) -> SymExpr {
        self.map(|m| t * m * t.transpose())
    }

    pub fn scale(&self, c: f64) -> SymExpr {
        self.map(|m| m * c)
    }

    pub fn plus(&self, other: &SymExpr) -> SymExpr {
        let mut out = self.clone();
        out.constant += &other.constant;
        for (i, m) in &other.terms {
            match out.terms.iter_mut().find(|(j, _)| j == i) {
                Some((_, existing)) => *existing += m,
                None => out.terms.push((*i, m.clone())),
            }
        }
        out
    }

    pub fn minus(&self, other: &SymExpr) -> SymExpr {
        self.plus(&other.scale(-1.0))
    }

    pub fn plus_constant(&self, m: &DMatrix<f64>) -> SymExpr {
        let mut out = self.clone();
        out.constant += m;
        out
    }

    /// The expression's value at a solution vector.
    pub fn eval(&self, x: &[f64]) -> DMatrix<f64> {
        let mut v = self.constant.clone();
        for (i, m) in &self.terms {
            v += m * x[*i];
        }
        v
    }
}

/// The packing Clarabel's PSD cone uses: upper triangle column by column, off-diagonals × √2.
pub fn svec(m: &DMatrix<f64>) -> Vec<f64> {
    let n = m.nrows();
    let mut v = Vec::with_capacity(n * (n + 1) / 2);
    for j in 0..n {
        for i in 0..=j {
            let scale = if i == j {
                1.0
            } else {
                std::f64::consts::SQRT_2
            };
            v.push(m[(i, j)] * scale);
        }
    }
    v
}

/// Inverse of [`svec`] for an n×n symmetric matrix.
pub fn smat(v: &[f64], n: usize) -> DMatrix<f64> {
    let mut m = DMatrix::zeros(n, n);
    let mut k = 0;
    for j in 0..n {
        for i in 0..=j {
            let value = if i == j {
                v[k]
            } else {
                v[k] / std::f64::consts::SQRT_2
            };
            m[(i, j)] = value;
            m[(j, i)] = value;
            k += 1;
        }
    }
    m
}

/// One named PSD constraint.
#[derive(Debug, Clone)]
struct Constraint {
    name: String,
    expr: SymExpr,
}

/// Solver outcome (accepted statuses only: Solved or AlmostSolved, which the caller must verify).
#[derive(Debug, Clone)]
pub struct Solution {
    pub x: Vec<f64>,
    pub status: SolveStatus,
    pub iterations: u32,
    pub solve_seconds: f64,
    pub objective: f64,
}

/// An LMI problem: variables, PSD constraints, a linear objective to minimise.
#[derive(Debug, Clone, Default)]
pub struct Problem {
    n_vars: usize,
    constraints: Vec<Constraint>,
    objective: Vec<(usize, f64)>,
    /// The solver's iteration limit (Clarabel's default when None).
    max_iterations: Option<u32>,
    time_limit: Option<f64>,
    tolerance: Option<f64>,
    /// Factor the KKT system with faer's supernodal LDLᵀ (see [`Problem::dense_kkt`]).
    dense_kkt: bool,
}

/// Iterative-refinement steps per KKT solve of a [`Problem::dense_kkt`] problem (Clarabel's
/// default is 10; the solution is judged by the caller's check either way).
const DENSE_KKT_REFINEMENTS: u32 = 2;

/// Clarabel's data of a problem: the constraint matrix A, the vector b, the cones.
type ConicForm = (CscMatrix<f64>, Vec<f64>, Vec<SupportedConeT<f64>>);

impl Problem {
    pub fn new() -> Problem {
        Problem::default()
    }

    /// Caps the solver's iterations: a problem that needs more is reported unsolved.
    pub fn max_iterations(&mut self, n: u32) {
        self.max_iterations = Some(n);
    }

    /// The solver's gap and feasibility tolerance (default [`TOLERANCE`]), for a problem whose
    /// solution is judged by an a-posteriori check with room to spare.
    pub fn tolerance(&mut self, tolerance: f64) {
        self.tolerance = Some(tolerance);
    }

    /// Stop the solver after this many seconds (it then reports a numerical failure).
    pub fn time_limit(&mut self, seconds: f64) {
        self.time_limit = Some(seconds);
    }

    /// For a problem whose PSD blocks each couple to every variable, so that the KKT matrix is
    /// essentially dense: factor it with faer's supernodal LDLᵀ on one thread, with fewer
    /// refinement steps, instead of QDLDL's scalar one: a supernodal factor does the dense
    /// work in blocks (measurements: docs/decisions/001-sampled-certificate.md). One thread:
    /// more of them spin waiting for work on a 2-core machine. The design LMIs are sparse and
    /// stay on QDLDL.
    pub fn dense_kkt(&mut self) {
        self.dense_kkt = true;
    }

    /// A new n×n symmetric matrix variable.
    pub fn sym_var(&mut self, n: usize) -> SymVar {
        let v = SymVar {
            offset: self.n_vars,
            dim: n,
        };
        self.n_vars += n * (n + 1) / 2;
        v
    }

    /// Number of scalar decision variables declared so far.
    pub fn var_count(&self) -> usize {
        self.n_vars
    }

    /// A new scalar variable; returns its index.
    pub fn scalar_var(&mut self) -> usize {
        self.n_vars += 1;
        self.n_vars - 1
    }

    /// Requires `expr ⪰ 0`.
    pub fn psd(&mut self, name: impl Into<String>, expr: SymExpr) -> Result<(), LmiError> {
        let name = name.into();
        let (rows, cols) = expr.constant.shape();
        if rows != cols || expr.terms.iter().any(|(_, m)| m.shape() != (rows, cols)) {
            return Err(LmiError::NotSquare {
                constraint: name,
                rows,
                cols,
            });
        }
        let asymmetry = std::iter::once(&expr.constant)
            .chain(expr.terms.iter().map(|(_, m)| m))
            .map(|m| (m - m.transpose()).abs().max() / m.abs().max().max(1.0))
            .fold(0.0, f64::max);
        if asymmetry > 1e-12 {
            return Err(LmiError::NotSymmetric {
                constraint: name,
                asymmetry,
            });
        }
        self.constraints.push(Constraint { name, expr });
        Ok(())
    }

    /// Requires `expr ⪯ 0`.
    pub fn nsd(&mut self, name: impl Into<String>, expr: SymExpr) -> Result<(), LmiError> {
        self.psd(name, expr.scale(-1.0))
    }

    /// Adds `c·x_i` to the objective (minimised).
    pub fn add_objective(&mut self, index: usize, c: f64) {
        self.objective.push((index, c));
    }

    /// Maximise tr(X) (implemented as minimising −tr X).
    pub fn maximize_trace(&mut self, x: &SymVar) {
        for i in 0..x.dim {
            self.add_objective(x.index(i, i), -1.0);
        }
    }

    pub fn constraint_names(&self) -> impl Iterator<Item = &str> {
        self.constraints.iter().map(|c| c.name.as_str())
    }

    /// Solves with Clarabel. Statuses other than Solved/AlmostSolved are errors; a solution
    /// that is returned is still to be verified by the caller (ERRATA 11).
    pub fn solve(&self) -> Result<Solution, LmiError> {
        single_threaded_blas();
        let (a, b, cones) = self.conic_form()?;
        let mut q = vec![0.0; self.n_vars];
        for &(i, c) in &self.objective {
            q[i] += c;
        }
        let p = CscMatrix::zeros((self.n_vars, self.n_vars));
        let mut builder = DefaultSettingsBuilder::default();
        if let Some(n) = self.max_iterations {
            builder.max_iter(n);
        }
        if let Some(t) = self.time_limit {
            builder.time_limit(t);
        }
        if self.dense_kkt {
            builder
                .direct_solve_method("faer".to_string())
                .max_threads(1)
                .iterative_refinement_max_iter(DENSE_KKT_REFINEMENTS);
        }
        let settings = builder
            .verbose(false)
            // Our cones are small and dense: a chordal decomposition only costs analysis time.
            .chordal_decomposition_enable(false)
            // 1e-7 rather than 1e-8 saves iterations; acceptance is decided by the caller's
            // a-posteriori checks, not by the solver's tolerance.
            .tol_gap_abs(self.tolerance.unwrap_or(TOLERANCE))
            .tol_gap_rel(self.tolerance.unwrap_or(TOLERANCE))
            .tol_feas(self.tolerance.unwrap_or(TOLERANCE))
            .build()
            .map_err(|e| LmiError::Setup {
                message: e.to_string(),
            })?;
        let outcome = quietly(|| {
            let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings).map_err(|e| {
                LmiError::Setup {
                    message: e.to_string(),
                }
            })?;
            solver.solve();
            Ok::<_, LmiError>(solver.solution)
        });
        let solution = match outcome {
            Ok(result) => result?,
            Err(message) => return Err(LmiError::SolverPanic { message }),
        };
        let status = SolveStatus::from(solution.status);
        match solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => Ok(Solution {
                x: solution.x,
                status,
                iterations: solution.iterations,
                solve_seconds: solution.solve_time,
                objective: solution.obj_val,
            }),
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                Err(LmiError::Infeasible {
                    status,
                    detail: None,
                })
            }
            SolverStatus::DualInfeasible | SolverStatus::AlmostDualInfeasible => {
                Err(LmiError::Unbounded { status })
            }
            _ => Err(LmiError::NumericalFailure {
                status,
                iterations: solution.iterations,
            }),
        }
    }

    /// A·x + s = b, s ∈ Π PSD: b = svec(M0), column i of A = −svec(M_i).
    fn conic_form(&self) -> Result<ConicForm, LmiError> {
        let (mut rows, mut cols, mut vals) = (Vec::new(), Vec::new(), Vec::new());
        let mut b = Vec::new();
        let mut cones = Vec::with_capacity(self.constraints.len());
        for c in &self.constraints {
            let offset = b.len();
            b.extend(svec(&c.expr.constant));
            for (var, m) in &c.expr.terms {
                for (r, value) in svec(m).into_iter().enumerate() {
                    if value != 0.0 {
                        rows.push(offset + r);
                        cols.push(*var);
                        vals.push(-value);
                    }
                }
            }
            cones.push(SupportedConeT::PSDTriangleConeT(c.expr.dim()));
        }
        if !b.iter().chain(vals.iter()).all(|v| v.is_finite()) {
            return Err(LmiError::NonFinite);
        }
        let a = CscMatrix::new_from_triplets(b.len(), self.n_vars, rows, cols, vals);
        Ok((a, b, cones))
    }
}

/// OpenBLAS threads degrade accuracy and speed on these tiny dense problems (ERRATA 13). A
/// program calls this before its first solve, and before it solves on two threads at once.
pub fn single_threaded_blas() {
    static ONCE: Once = Once::new();
    extern "C" {
        fn openblas_set_num_threads(n: std::ffi::c_int);
    }
    // SAFETY: a plain setter exported by the linked OpenBLAS; called once, before any solve.
    ONCE.call_once(|| unsafe { openblas_set_num_threads(1) });
}

/// The name of the kernel the linked OpenBLAS chose for this CPU (e.g. "Haswell"; forced with
/// `OPENBLAS_CORETYPE`). LMI solutions differ in their last digits from one kernel to another.
pub fn blas_kernel() -> String {
    extern "C" {
        fn openblas_get_corename() -> *const std::ffi::c_char;
    }
    // SAFETY: OpenBLAS returns a pointer to a static NUL-terminated name (or null, checked).
    let name = unsafe { openblas_get_corename() };
    if name.is_null() {
        return "unknown".into();
    }
    // SAFETY: non-null, NUL-terminated and static for the life of the process (see above).
    unsafe { std::ffi::CStr::from_ptr(name) }
        .to_string_lossy()
        .trim()
        .to_string()
}

thread_local! {
    static IN_SOLVER: Cell<bool> = const { Cell::new(false) };
}

/// Runs `f`, turning a panic inside it into `Err(message)` without printing the default panic
/// report (Clarabel panics with "Eigval error" near infeasibility; that is a result, not a crash).
fn quietly<R>(f: impl FnOnce() -> R) -> Result<R, String> {
    static HOOK: Once = Once::new();
    HOOK.call_once(|| {
        let previous = panic::take_hook();
        panic::set_hook(Box::new(move |info| {
            if !IN_SOLVER.with(Cell::get) {
                previous(info);
            }
        }));
    });
    IN_SOLVER.with(|c| c.set(true));
    let result = panic::catch_unwind(AssertUnwindSafe(f));
    IN_SOLVER.with(|c| c.set(false));
    result.map_err(|payload| {
        payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic".to_string())
    })
}

#[cfg(test)]
mod tests;
