//! Why a simulation stopped.

use crate::DimensionError;
use std::fmt;

/// A simulation that could not go on.
#[derive(Clone, Debug, PartialEq)]
pub enum SimError {
    /// A vector did not match the model size (a bug in the caller).
    Dimension(DimensionError),
    /// The state became NaN or infinite.
    Diverged {
        /// Time of the last finite state, s.
        t: f64,
        /// Step size in use, s.
        step: f64,
    },
    /// The adaptive step fell below the smallest step allowed.
    StepUnderflow {
        /// Time reached, s.
        t: f64,
        /// Step size that was still rejected, s.
        step: f64,
    },
    /// The linear system of the semi-implicit integrator was singular.
    Singular {
        /// Time of the step, s.
        t: f64,
    },
    /// An argument of [`integrate`](super::integrate()) is out of range
    /// (non-positive step, sample period or duration, non-finite state).
    InvalidArgument {
        /// What is wrong.
        message: String,
    },
    /// The run was stopped by its observer (for example on Ctrl-C).
    Stopped {
        /// Time reached, s.
        t: f64,
        /// Why.
        reason: String,
    },
}

impl From<DimensionError> for SimError {
    fn from(e: DimensionError) -> Self {
        SimError::Dimension(e)
    }
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SimError::Dimension(e) => write!(f, "{e}"),
            SimError::Diverged { t, step } => write!(
                f,
                "the simulation diverged at t = {t:.6} s (step {step:e} s): the state is no \
                 longer finite\n  help: the step is probably beyond the integrator's stability \
                 limit; use a smaller `step`, or integrator = \"semi-implicit\" for stiff \
                 springs, or \"dopri5\" (see docs/simulation.md, \"Stable step sizes\")"
            ),
            SimError::StepUnderflow { t, step } => write!(
                f,
                "dopri5 could not meet the tolerances at t = {t:.6} s: the step shrank to \
                 {step:e} s\n  help: loosen `rtol`/`atol`, or check the model and inputs for \
                 discontinuities"
            ),
            SimError::Singular { t } => write!(
                f,
                "the semi-implicit integrator met a singular matrix at t = {t:.6} s\n  help: use \
                 a smaller `step` or another integrator"
            ),
            SimError::InvalidArgument { message } => write!(f, "{message}"),
            SimError::Stopped { t, reason } => write!(f, "stopped at t = {t:.6} s: {reason}"),
        }
    }
}

impl std::error::Error for SimError {}
