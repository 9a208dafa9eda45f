//! Bounded quasi-Newton minimisation: L-BFGS-B (`basin`'s port of Nocedal–Zhu v3.0) over any
//! [`Objective`], with the reason it stopped as our own enum.

use std::cell::{Cell, RefCell};
use std::time::{Duration, Instant};

use basin::{
    BoxBounds, ConstraintSet, ConstraintSolveError, ConvergenceTest, CostFunction, Executor,
    FirstOrderState, Gradient, Lbfgsb, NumericalFailure, Termination,
};

use crate::{Error, Result};

/// A smooth function of a vector with its gradient, as the solver sees it.
pub trait Objective {
    /// Number of variables.
    fn dim(&self) -> usize;

    /// The value at `x`.
    fn cost(&mut self, x: &[f64]) -> Result<f64>;

    /// The value at `x`, writing the gradient into `gradient` (`dim()` values).
    fn cost_and_gradient(&mut self, x: &[f64], gradient: &mut [f64]) -> Result<f64>;
}

/// Stopping rules of a solve.
///
/// The defaults are scipy's `fmin_l_bfgs_b` (`pgtol = 1e-5`, `factr·ε ≈ 2.2e-9`, `m = 10`),
/// which the reference implementation used, with a cap that keeps a control step bounded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolverSettings {
    /// Most iterations (each one line search).
    pub max_iter: usize,
    /// Stop when the infinity norm of the bound-clipped gradient is at most this.
    pub gradient_tolerance: f64,
    /// Stop when an accepted step lowers the cost by at most this times `max(|f|, 1)`.
    pub cost_tolerance: f64,
    /// Number of curvature pairs L-BFGS-B keeps.
    pub memory: usize,
}

impl Default for SolverSettings {
    fn default() -> Self {
        SolverSettings {
            max_iter: 100,
            gradient_tolerance: 1e-5,
            cost_tolerance: 1e7 * f64::EPSILON,
            memory: 10,
        }
    }
}

/// Why a solve stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum SolveStop {
    /// The bound-clipped gradient fell below the tolerance: a (local) optimum.
    Gradient,
    /// An accepted step lowered the cost by less than the relative tolerance.
    CostReduction,
    /// The iteration cap was reached first.
    IterationCap,
    /// The line search found no acceptable step, even after clearing the curvature history
    /// (usually: the cost is flat to rounding in the search direction).
    LineSearch,
    /// Another numerical failure inside L-BFGS-B (a singular compact-form matrix).
    Numerical,
}

impl SolveStop {
    /// Whether the solve ended at a point the solver believes to be optimal.
    pub fn converged(self) -> bool {
        matches!(self, SolveStop::Gradient | SolveStop::CostReduction)
    }
}

/// What a solve did.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SolveReport {
    /// Why it stopped.
    pub stop: SolveStop,
    /// Completed iterations.
    pub iterations: usize,
    /// Cost (and gradient) evaluations, including the initial one.
    pub evaluations: usize,
    /// Cost at the (projected) initial point.
    pub initial_cost: f64,
    /// Cost at the returned point.
    pub cost: f64,
    /// Wall time of the solve.
    #[serde(with = "seconds")]
    pub elapsed: Duration,
}

mod seconds {
    pub(crate) fn serialize<S: serde::Serializer>(
        d: &std::time::Duration,
        s: S,
    ) -> Result<S::Ok, S::Error> {
        s.serialize_f64(d.as_secs_f64())
    }
}

/// A minimiser and its report.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// The point returned, inside the bounds.
    pub x: Vec<f64>,
    /// What the solve did.
    pub report: SolveReport,
}

/// Minimises `objective` over the box `lower ≤ x ≤ upper` from `x0` (projected onto the box)
/// with L-BFGS-B.
///
/// L-BFGS-B accepts only steps that satisfy the Wolfe conditions, so the cost decreases
/// monotonically and every iterate is feasible.
///
/// ## Reference
/// Byrd, Lu, Nocedal & Zhu (1995), *A limited memory algorithm for bound constrained
/// optimization*; Zhu et al. (1997), ACM TOMS Algorithm 778; design §9 (why `basin`).
pub fn minimize_bounded<O: Objective + ?Sized>(
    objective: &mut O,
    x0: &[f64],
    lower: &[f64],
    upper: &[f64],
    settings: &SolverSettings,
) -> Result<Solution> {
    let n = objective.dim();
    check_inputs(n, x0, lower, upper, settings)?;
    let started = Instant::now();
    let (lower, upper) = (lower.to_vec(), upper.to_vec());
    let first_cost = Cell::new(None);
    let problem = BasinProblem {
        objective: RefCell::new(objective),
        lower: &lower,
        upper: &upper,
        first_cost: &first_cost,
    };
    let solver = Lbfgsb::new()
        .with_m_capacity(settings.memory)
        .with_absolute_projected_gradient_tolerance(settings.gradient_tolerance)
        .with_relative_cost_reduction_tolerance(settings.cost_tolerance);
    let result = Executor::new(problem, solver, FirstOrderState::new(x0.to_vec()))
        .max_iter(settings.max_iter as u64)
        .run()
        .map_err(|e| match e {
            ConstraintSolveError::Evaluation(inner) => inner,
            other => Error::invalid(format!("invalid bounds: {other}")),
        })?;
    let stop = stop_reason(&result.report.termination);
    let x = result.param().clone();
    let cost = result.cost();
    let evaluations = result.counts.cost_evals as usize;
    let iterations = result.iter() as usize;
    Ok(Solution {
        x,
        report: SolveReport {
            stop,
            iterations,
            evaluations,
            initial_cost: first_cost.get().unwrap_or(cost),
            cost,
            elapsed: started.elapsed(),
        },
    })
}

fn check_inputs(
    n: usize,
    x0: &[f64],
    lower: &[f64],
    upper: &[f64],
    settings: &SolverSettings,
) -> Result<()> {
    for (name, v) in [("x0", x0), ("lower", lower), ("upper", upper)] {
        if v.len() != n {
            return Err(Error::invalid(format!(
                "{name} has {} value(s), the objective has {n} variable(s)",
                v.len()
            )));
        }
    }
    if let Some(i) = (0..n).find(|&i| {
        lower[i]
            .partial_cmp(&upper[i])
            .is_none_or(|order| order.is_gt())
    }) {
        return Err(Error::invalid(format!(
            "bound {i}: lower {} exceeds upper {}",
            lower[i], upper[i]
        )));
    }
    if !x0.iter().all(|v| v.is_finite()) {
        return Err(Error::NonFinite(format!("initial point {x0:?}")));
    }
    if settings.max_iter == 0 {
        return Err(Error::invalid("max_iter must be at least 1, got 0"));
    }
    if settings.memory == 0 {
        return Err(Error::invalid("memory must be at least 1, got 0"));
    }
    for (name, v) in [
        ("gradient_tolerance", settings.gradient_tolerance),
        ("cost_tolerance", settings.cost_tolerance),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(Error::invalid(format!(
                "{name} must be finite and ≥ 0, got {v}"
            )));
        }
    }
    Ok(())
}

/// Our reading of basin's termination report.
fn stop_reason(termination: &Termination<f64>) -> SolveStop {
    match termination {
        Termination::Converged(convergence) => {
            let passed =
                |test: ConvergenceTest| convergence.criteria().iter().any(|c| c.test == test);
            if passed(ConvergenceTest::RelativeCostReduction)
                && !passed(ConvergenceTest::BoundClippedGradient)
            {
                SolveStop::CostReduction
            } else {
                SolveStop::Gradient
            }
        }
        Termination::Limit(_) => SolveStop::IterationCap,
        // basin reports both as numerical failures and tells them apart only by message.
        Termination::Failed(NumericalFailure::Solver { message, .. })
            if message.contains("line search") =>
        {
            SolveStop::LineSearch
        }
        _ => SolveStop::Numerical,
    }
}

/// An [`Objective`] seen through basin's traits: they take `&self`, the objective needs
/// `&mut` for its preallocated workspaces, hence the `RefCell` (never borrowed twice: basin
/// evaluates one point at a time).
struct BasinProblem<'a, O: ?Sized> {
    objective: RefCell<&'a mut O>,
    lower: &'a Vec<f64>,
    upper: &'a Vec<f64>,
    /// The cost of the first evaluation, which L-BFGS-B makes at the projected initial point.
    first_cost: &'a Cell<Option<f64>>,
}

impl<O: Objective + ?Sized> BasinProblem<'_, O> {
    fn evaluate(&self, x: &[f64], gradient: &mut [f64]) -> Result<f64> {
        let cost = self.objective.borrow_mut().cost_and_gradient(x, gradient)?;
        if self.first_cost.get().is_none() {
            self.first_cost.set(Some(cost));
        }
        Ok(cost)
    }
}

impl<O: Objective + ?Sized> basin::Constraints for BasinProblem<'_, O> {
    type Set = ConstraintSet<BoxBounds<Vec<f64>>>;

    fn constraints(&self) -> <Self::Set as basin::ConstraintDescription>::Borrowed<'_> {
        ConstraintSet::new().with_bounds(BoxBounds::new(Some(self.lower), Some(self.upper)))
    }
}

impl<O: Objective + ?Sized> CostFunction for BasinProblem<'_, O> {
    type Param = Vec<f64>;
    type Output = f64;
    type Error = Error;

    fn cost(&self, x: &Vec<f64>) -> Result<f64> {
        self.objective.borrow_mut().cost(x)
    }
}

impl<O: Objective + ?Sized> Gradient for BasinProblem<'_, O> {
    type Gradient = Vec<f64>;

    fn gradient(&self, x: &Vec<f64>) -> Result<Vec<f64>> {
        let mut g = vec![0.0; x.len()];
        self.evaluate(x, &mut g)?;
        Ok(g)
    }

    fn cost_and_gradient(&self, x: &Vec<f64>) -> Result<(f64, Vec<f64>)> {
        let mut g = vec![0.0; x.len()];
        let cost = self.evaluate(x, &mut g)?;
        Ok((cost, g))
    }

    fn cost_and_gradient_into(&self, x: &Vec<f64>, gradient: &mut Vec<f64>) -> Result<f64> {
        gradient.resize(x.len(), 0.0);
        self.evaluate(x, gradient)
    }
}
