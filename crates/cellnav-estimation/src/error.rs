//! The estimation crate's error type: every variant names its physical or numerical cause.

/// Why an estimator refused an input or could not produce a result.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum EstimationError {
    /// An input value was NaN or infinite.
    #[error("{field} is not finite ({value})")]
    NonFinite {
        /// The offending field.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// A parameter was outside its valid range.
    #[error("{name} = {value} is invalid: {reason}")]
    InvalidParameter {
        /// The parameter.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What the valid range is.
        reason: &'static str,
    },
    /// Too few measurements for the number of unknowns.
    #[error("{what}: {got} measurements for {needed} unknowns")]
    InsufficientMeasurements {
        /// Which estimate.
        what: &'static str,
        /// Unknowns to solve for.
        needed: usize,
        /// Measurements given.
        got: usize,
    },
    /// The geometry does not determine the unknowns (for example collinear transmitters, or a
    /// receiver on top of a transmitter).
    #[error("singular geometry: {what}")]
    SingularGeometry {
        /// What was singular.
        what: &'static str,
    },
    /// A covariance matrix that must be positive definite was not.
    #[error("covariance not positive definite: {what}")]
    NotPositiveDefinite {
        /// Which matrix.
        what: &'static str,
    },
    /// An iterative solver did not converge.
    #[error("{what} did not converge after {iterations} iterations (last step {last_step_m} m)")]
    NotConverged {
        /// Which solver.
        what: &'static str,
        /// Iterations done.
        iterations: usize,
        /// Norm of the last state correction.
        last_step_m: f64,
    },
    /// An iterative solver diverged (its corrections grew instead of shrinking).
    #[error("{what} diverged at iteration {iteration} (step {step_m} m)")]
    Diverged {
        /// Which solver.
        what: &'static str,
        /// Iteration at which divergence was detected.
        iteration: usize,
        /// Norm of the offending correction.
        step_m: f64,
    },
    /// The accumulated data cannot determine the requested quantity yet.
    #[error("not observable: {what}")]
    Unobservable {
        /// What cannot be determined, and why.
        what: String,
    },
    /// A measurement arrived for a time before the estimator's current epoch.
    #[error("measurement at {at_ns} ns is older than the estimate at {current_ns} ns")]
    OutOfOrder {
        /// Time of the measurement (GPS ns).
        at_ns: i64,
        /// Time of the estimator (GPS ns).
        current_ns: i64,
    },
    /// A transmitter is not known to the estimator.
    #[error("unknown transmitter {id}")]
    UnknownTransmitter {
        /// Its identifier.
        id: String,
    },
    /// A fault was detected that the remaining redundancy cannot identify: the solution
    /// exists but fails its consistency test, so it is not reported as a fix.
    #[error("fault detected but not excluded: {what}")]
    FaultNotExcluded {
        /// The test that failed.
        what: String,
    },
}

/// Checks that `value` is finite, naming `field` otherwise.
pub(crate) fn finite(field: &'static str, value: f64) -> Result<f64, EstimationError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(EstimationError::NonFinite { field, value })
    }
}

/// Checks that `value` is finite and strictly positive.
pub(crate) fn positive(field: &'static str, value: f64) -> Result<f64, EstimationError> {
    finite(field, value)?;
    if value > 0.0 {
        Ok(value)
    } else {
        Err(EstimationError::InvalidParameter {
            name: field,
            value,
            reason: "must be > 0",
        })
    }
}
