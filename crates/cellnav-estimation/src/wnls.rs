//! The navigator's weighted nonlinear least squares (chapter Section 4.1).
//!
//! The navigator's pseudorange on BTS `i` with the mapper's clock estimate is
//! `rho_i = ||r_r - r_s_i|| + c dt_r - c dt_s_i_hat + eta_i`, `eta ~ N(0, Sigma)`,
//! `Sigma = C + R` (map clock uncertainty plus measurement noise). Gauss-Newton iterations
//! `x^(l+1) = x^(l) + (H' Sigma^-1 H)^-1 H' Sigma^-1 (rho - rho_hat^(l))`,
//! `P = (H' Sigma^-1 H)^-1`, with `H = [G 1]`.
//!
//! A mapped transmitter's position is uncertain too: with `P_s` its position covariance,
//! `c_s` the covariance of its position with its clock estimate and `u_i` the unit vector
//! from the transmitter to the receiver, the predicted range `||r_r - r_s|| - c dt_s` errs
//! by `-u_i' dr_s - d(c dt_s)`, so `Sigma_ii = C_ii + R_ii + u_i' P_s u_i + 2 u_i' c_s`
//! (`Sigma = C + R + J P_bts J'`, recomputed at every iterate since `u_i` depends on it).
//!
//! Two modes: 3-D (`x_r = [x, y, z, c dt_r]`) and 2-D with known height (the chapter's 5.4.2
//! and 5.4.3 set-ups: `x_r = [x, y, c dt_r]`, ranges still 3-D with the receiver at the given
//! height). A step that increases the weighted cost is halved (damped Gauss-Newton), so the
//! iteration converges from the chapter's initialisation (the origin first, then the
//! previous solution, see [`Navigator`]); a solution whose corrections keep growing is
//! reported as diverged instead of returned.

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::dop::{Dop, dop_from_jacobian};
use crate::error::{EstimationError, finite, positive};
use crate::fde::{FdeSolution, solve_wnls_fde};
use crate::linalg::spd_inverse;

/// One navigator pseudorange with the map's knowledge of its transmitter.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RangeMeasurement {
    /// Transmitter position (m).
    pub tx_position_m: Vector3<f64>,
    /// The map's estimate of the transmitter clock bias `c dt_s` (m).
    pub tx_clock_bias_m: f64,
    /// Variance of that estimate, the transmitter's entry of `C` (m^2).
    pub map_variance_m2: f64,
    /// Pseudorange (m).
    pub pseudorange_m: f64,
    /// Measurement noise variance, the entry of `R` (m^2).
    pub noise_variance_m2: f64,
    /// Covariance of the transmitter position (m^2): zero for an exactly known one.
    #[serde(default)]
    pub tx_position_cov_m2: Matrix3<f64>,
    /// Covariance of the transmitter position with its clock estimate `c dt_s` (m^2).
    #[serde(default)]
    pub tx_position_clock_cov_m2: Vector3<f64>,
}

impl RangeMeasurement {
    /// A measurement from its parts.
    pub fn new(
        tx_position_m: Vector3<f64>,
        tx_clock_bias_m: f64,
        map_variance_m2: f64,
        pseudorange_m: f64,
        noise_variance_m2: f64,
    ) -> Self {
        Self {
            tx_position_m,
            tx_clock_bias_m,
            map_variance_m2,
            pseudorange_m,
            noise_variance_m2,
            tx_position_cov_m2: Matrix3::zeros(),
            tx_position_clock_cov_m2: Vector3::zeros(),
        }
    }

    /// The same with the transmitter position's covariance and its covariance with the
    /// clock estimate (a mapped transmitter).
    pub fn with_tx_uncertainty(
        self,
        position_cov_m2: Matrix3<f64>,
        clock_cov_m2: Vector3<f64>,
    ) -> Self {
        Self {
            tx_position_cov_m2: position_cov_m2,
            tx_position_clock_cov_m2: clock_cov_m2,
            ..self
        }
    }

    /// `Sigma_ii` for a receiver at `receiver_m`: `C + R + u' P_s u + 2 u' c_s`.
    pub fn variance_at(&self, receiver_m: &Vector3<f64>) -> f64 {
        let base = self.map_variance_m2 + self.noise_variance_m2;
        let los = receiver_m - self.tx_position_m;
        let range = los.norm();
        if range < 1e-3 {
            return base + self.tx_position_cov_m2.trace();
        }
        let u = los / range;
        let extra = (u.transpose() * self.tx_position_cov_m2 * u)[(0, 0)]
            + 2.0 * u.dot(&self.tx_position_clock_cov_m2);
        // The joint covariance is positive semi-definite, so `u' P u + 2 u' c + var(c dt_s)`
        // is >= 0; the bound keeps a slightly inconsistent input from lowering Sigma below R.
        self.noise_variance_m2 + (self.map_variance_m2 + extra).max(0.0)
    }

    fn validate(&self) -> Result<f64, EstimationError> {
        for v in self.tx_position_m.iter() {
            finite("tx_position_m", *v)?;
        }
        finite("tx_clock_bias_m", self.tx_clock_bias_m)?;
        finite("pseudorange_m", self.pseudorange_m)?;
        finite("map_variance_m2", self.map_variance_m2)?;
        for v in self
            .tx_position_cov_m2
            .iter()
            .chain(self.tx_position_clock_cov_m2.iter())
        {
            finite("tx_position_cov_m2", *v)?;
        }
        if self.map_variance_m2 < 0.0 {
            return Err(EstimationError::InvalidParameter {
                name: "map_variance_m2",
                value: self.map_variance_m2,
                reason: "a variance is >= 0",
            });
        }
        positive("noise_variance_m2", self.noise_variance_m2)?;
        // Sigma = C + R: independent map and measurement errors.
        Ok(self.map_variance_m2 + self.noise_variance_m2)
    }
}

/// Which position components the WNLS estimates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "mode")]
pub enum WnlsMode {
    /// 2-D position and clock; the receiver's third coordinate is known.
    Planar {
        /// The known receiver height (third coordinate) in the solution frame (m).
        height_m: f64,
    },
    /// 3-D position and clock.
    ThreeD,
}

/// Solver settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WnlsConfig {
    /// 2-D or 3-D.
    pub mode: WnlsMode,
    /// Iteration limit (default 50).
    pub max_iterations: usize,
    /// Converged when the correction norm falls below this (m; default 1e-5).
    pub tolerance_m: f64,
    /// A correction larger than this (m; default 1e6, beyond any terrestrial cell) is
    /// divergence.
    pub max_step_m: f64,
}

impl WnlsConfig {
    /// 3-D with the defaults.
    pub fn three_d() -> Self {
        Self {
            mode: WnlsMode::ThreeD,
            max_iterations: 50,
            tolerance_m: 1e-5,
            max_step_m: 1e6,
        }
    }

    /// 2-D at the known `height_m` with the defaults.
    pub fn planar(height_m: f64) -> Self {
        Self {
            mode: WnlsMode::Planar { height_m },
            ..Self::three_d()
        }
    }

    fn position_dims(&self) -> usize {
        match self.mode {
            WnlsMode::Planar { .. } => 2,
            WnlsMode::ThreeD => 3,
        }
    }
}

/// A starting point for the iterations.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct InitialGuess {
    /// Position (m); in 2-D mode the third coordinate is ignored.
    pub position_m: Vector3<f64>,
    /// Clock bias `c dt_r` (m).
    pub clock_bias_m: f64,
}

/// A WNLS solution.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WnlsSolution {
    /// Position (m); in 2-D mode the third coordinate is the known height.
    pub position_m: Vector3<f64>,
    /// Receiver clock bias `c dt_r` (m).
    pub clock_bias_m: f64,
    /// `P = (H' Sigma^-1 H)^-1`, order `[x, y, (z,) c dt_r]`.
    pub covariance: DMatrix<f64>,
    /// Gauss-Newton iterations used.
    pub iterations: usize,
    /// Post-fit residuals `rho - h(x)` (m), one per measurement.
    pub residuals_m: Vec<f64>,
    /// Weighted sum of squared residuals, chi-square with `m - n` dof under the model.
    pub weighted_ssr: f64,
    /// Unweighted DOP of the solution geometry.
    pub dop: Dop,
    /// Weighted DOP (`Sigma^-1` weights): standard deviations in metres.
    pub weighted_dop: Dop,
}

impl WnlsSolution {
    /// Number of estimated states (3 in 2-D, 4 in 3-D).
    pub fn states(&self) -> usize {
        self.covariance.nrows()
    }
}

/// Measurement model and Jacobian at `x` (states `[x, y, (z,) b]`).
fn linearize(
    meas: &[RangeMeasurement],
    x: &DVector<f64>,
    config: &WnlsConfig,
) -> Result<(DVector<f64>, DMatrix<f64>), EstimationError> {
    let d = config.position_dims();
    let r = position_of(x, config);
    let mut h = DMatrix::zeros(meas.len(), d + 1);
    let mut pred = DVector::zeros(meas.len());
    for (i, m) in meas.iter().enumerate() {
        let los = r - m.tx_position_m;
        let range = los.norm();
        if range < 1e-3 {
            return Err(EstimationError::SingularGeometry {
                what: "receiver estimate at a transmitter (range < 1 mm)",
            });
        }
        for k in 0..d {
            h[(i, k)] = los[k] / range;
        }
        h[(i, d)] = 1.0;
        pred[i] = range + x[d] - m.tx_clock_bias_m;
    }
    Ok((pred, h))
}

fn position_of(x: &DVector<f64>, config: &WnlsConfig) -> Vector3<f64> {
    match config.mode {
        WnlsMode::Planar { height_m } => Vector3::new(x[0], x[1], height_m),
        WnlsMode::ThreeD => Vector3::new(x[0], x[1], x[2]),
    }
}

/// `1 / Sigma_ii` at the iterate `x` ([`RangeMeasurement::variance_at`]).
fn weights(meas: &[RangeMeasurement], x: &DVector<f64>, config: &WnlsConfig) -> DVector<f64> {
    let r = position_of(x, config);
    DVector::from_iterator(meas.len(), meas.iter().map(|m| 1.0 / m.variance_at(&r)))
}

fn weighted_cost(rho: &DVector<f64>, pred: &DVector<f64>, w: &DVector<f64>) -> f64 {
    (rho - pred).component_mul(&(rho - pred)).dot(w)
}

/// Solves for the navigator state from `meas`, starting at `initial` (the frame origin with
/// a zero clock when `None`, as the chapter initialises its first epoch).
pub fn solve_wnls(
    meas: &[RangeMeasurement],
    config: &WnlsConfig,
    initial: Option<&InitialGuess>,
) -> Result<WnlsSolution, EstimationError> {
    let d = config.position_dims();
    if let WnlsMode::Planar { height_m } = config.mode {
        finite("height_m", height_m)?;
    }
    if meas.len() < d + 1 {
        return Err(EstimationError::InsufficientMeasurements {
            what: "navigator WNLS",
            needed: d + 1,
            got: meas.len(),
        });
    }
    for m in meas {
        m.validate()?;
    }
    let rho = DVector::from_iterator(meas.len(), meas.iter().map(|m| m.pseudorange_m));
    let mut x = DVector::zeros(d + 1);
    if let Some(g) = initial {
        for k in 0..d {
            x[k] = finite("initial position_m", g.position_m[k])?;
        }
        x[d] = finite("initial clock_bias_m", g.clock_bias_m)?;
    }
    let mut last_step = f64::INFINITY;
    for iteration in 1..=config.max_iterations {
        let w = weights(meas, &x, config);
        let (pred, h) = linearize(meas, &x, config)?;
        let mut hw = h.clone();
        for i in 0..meas.len() {
            hw.row_mut(i).scale_mut(w[i]);
        }
        let normal = h.transpose() * &hw;
        let n_inv = spd_inverse(&normal, "H' Sigma^-1 H (navigator geometry)")?;
        let dx = &n_inv * (hw.transpose() * (&rho - &pred));
        let step = dx.norm();
        if !step.is_finite() || step > config.max_step_m {
            return Err(EstimationError::Diverged {
                what: "navigator WNLS",
                iteration,
                step_m: step,
            });
        }
        // Damped Gauss-Newton: halve the step while it increases the weighted cost.
        let cost = weighted_cost(&rho, &pred, &w);
        let mut alpha = 1.0;
        let mut candidate = &x + &dx;
        for _ in 0..20 {
            match linearize(meas, &candidate, config) {
                Ok((p, _)) if weighted_cost(&rho, &p, &w) <= cost * (1.0 + 1e-12) + 1e-18 => break,
                _ => {
                    alpha *= 0.5;
                    candidate = &x + &dx * alpha;
                }
            }
        }
        x = candidate;
        last_step = step * alpha;
        if last_step < config.tolerance_m {
            let w = weights(meas, &x, config);
            return finish(meas, x, &w, &rho, config, iteration);
        }
    }
    Err(EstimationError::NotConverged {
        what: "navigator WNLS",
        iterations: config.max_iterations,
        last_step_m: last_step,
    })
}

fn finish(
    meas: &[RangeMeasurement],
    x: DVector<f64>,
    w: &DVector<f64>,
    rho: &DVector<f64>,
    config: &WnlsConfig,
    iterations: usize,
) -> Result<WnlsSolution, EstimationError> {
    let d = config.position_dims();
    let (pred, h) = linearize(meas, &x, config)?;
    let mut hw = h.clone();
    for i in 0..meas.len() {
        hw.row_mut(i).scale_mut(w[i]);
    }
    let covariance = spd_inverse(&(h.transpose() * &hw), "H' Sigma^-1 H (navigator geometry)")?;
    let residuals = rho - &pred;
    Ok(WnlsSolution {
        position_m: position_of(&x, config),
        clock_bias_m: x[d],
        covariance,
        iterations,
        weighted_ssr: weighted_cost(rho, &pred, w),
        residuals_m: residuals.iter().copied().collect(),
        dop: dop_from_jacobian(&h, None)?,
        weighted_dop: dop_from_jacobian(&h, Some(w))?,
    })
}

/// A navigator that applies the chapter's initialisation (Section 5.4.2): its first epoch
/// starts at the frame origin with a zero clock, every later epoch at the previous solution.
/// If the iterations from the previous solution fail, it retries once from the origin.
#[derive(Debug, Clone)]
pub struct Navigator {
    config: WnlsConfig,
    previous: Option<InitialGuess>,
}

impl Navigator {
    /// A navigator with no previous solution.
    pub fn new(config: WnlsConfig) -> Self {
        Self {
            config,
            previous: None,
        }
    }

    /// The solver configuration.
    pub fn config(&self) -> &WnlsConfig {
        &self.config
    }

    /// Changes the configuration (for example the known height of a 2-D solution) and keeps
    /// the previous solution as the next starting point.
    pub fn set_config(&mut self, config: WnlsConfig) {
        self.config = config;
    }

    /// Solves one epoch.
    pub fn solve(&mut self, meas: &[RangeMeasurement]) -> Result<WnlsSolution, EstimationError> {
        let config = self.config;
        self.warm_started(|init| solve_wnls(meas, &config, init), |s| s)
    }

    /// Solves one epoch with fault detection and exclusion at false-alarm probability `p_fa`
    /// ([`crate::fde`]).
    pub fn solve_fde(
        &mut self,
        meas: &[RangeMeasurement],
        p_fa: f64,
    ) -> Result<FdeSolution, EstimationError> {
        let config = self.config;
        self.warm_started(
            |init| solve_wnls_fde(meas, &config, init, p_fa),
            |s| &s.solution,
        )
    }

    /// Runs `solve` from the previous solution (then, if that fails, from the origin) and
    /// remembers the result as the next starting point.
    fn warm_started<T>(
        &mut self,
        solve: impl Fn(Option<&InitialGuess>) -> Result<T, EstimationError>,
        solution: impl Fn(&T) -> &WnlsSolution,
    ) -> Result<T, EstimationError> {
        let result = match self.previous {
            Some(prev) => solve(Some(&prev)).or_else(|_| solve(None)),
            None => solve(None),
        };
        if let Ok(r) = &result {
            let sol = solution(r);
            self.previous = Some(InitialGuess {
                position_m: sol.position_m,
                clock_bias_m: sol.clock_bias_m,
            });
        }
        result
    }

    /// Forgets the previous solution (the next epoch starts at the origin).
    pub fn reset(&mut self) {
        self.previous = None;
    }
}

#[cfg(test)]
mod tests;
