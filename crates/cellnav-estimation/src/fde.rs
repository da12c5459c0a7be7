//! Fault detection and exclusion for the navigator WNLS (RAIM-style, after the GNSS practice
//! of Brown's residual test; Misra and Enge 2010, the chapter's reference 55, Section 6.3).
//!
//! Multipath and NLOS reception bias individual pseudoranges (chapter Sections 6.3.3, 6.4.1).
//! With redundancy (`m > n` measurements for `n` states) the weighted sum of squared
//! residuals is chi-square with `m - n` degrees of freedom when the model holds; above its
//! `1 - p_fa` quantile a fault is declared, the measurement with the largest normalised
//! residual `|r_i| / sqrt(Sigma_ii)` is excluded and the solution recomputed, while at least
//! one degree of freedom remains.

use serde::{Deserialize, Serialize};

use crate::error::EstimationError;
use crate::stats::chi2_quantile;
use crate::wnls::{InitialGuess, RangeMeasurement, WnlsConfig, WnlsSolution, solve_wnls};

/// A WNLS solution after fault detection and exclusion.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FdeSolution {
    /// The solution from the measurements kept.
    pub solution: WnlsSolution,
    /// Indices (into the input) of the excluded measurements, in exclusion order.
    pub excluded: Vec<usize>,
    /// Whether the final residual test passed (false: faults remain but no redundancy is left
    /// to exclude them).
    pub consistent: bool,
}

/// Solves with fault detection and exclusion at false-alarm probability `p_fa` per test.
pub fn solve_wnls_fde(
    meas: &[RangeMeasurement],
    config: &WnlsConfig,
    initial: Option<&InitialGuess>,
    p_fa: f64,
) -> Result<FdeSolution, EstimationError> {
    if !(p_fa > 0.0 && p_fa < 1.0) {
        return Err(EstimationError::InvalidParameter {
            name: "p_fa",
            value: p_fa,
            reason: "a probability in (0, 1)",
        });
    }
    let mut kept: Vec<usize> = (0..meas.len()).collect();
    let mut excluded = Vec::new();
    loop {
        let subset: Vec<RangeMeasurement> = kept.iter().map(|&i| meas[i]).collect();
        let solution = solve_wnls(&subset, config, initial)?;
        let dof = subset.len().saturating_sub(solution.states());
        if dof == 0 {
            return Ok(FdeSolution {
                solution,
                excluded,
                consistent: true,
            });
        }
        let threshold = chi2_quantile(1.0 - p_fa, dof as f64);
        if solution.weighted_ssr <= threshold {
            return Ok(FdeSolution {
                solution,
                excluded,
                consistent: true,
            });
        }
        if dof < 2 {
            // Detection without identification: one more exclusion would leave no check.
            return Ok(FdeSolution {
                solution,
                excluded,
                consistent: false,
            });
        }
        let worst = subset
            .iter()
            .zip(&solution.residuals_m)
            .enumerate()
            .map(|(k, (m, r))| (k, r.abs() / m.variance_at(&solution.position_m).sqrt()))
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(k, _)| k)
            .unwrap_or(0);
        excluded.push(kept.remove(worst));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn setup(bias_on: Option<usize>) -> Vec<RangeMeasurement> {
        let truth = Vector3::new(50.0, -20.0, 1.5);
        let towers = [
            Vector3::new(1500.0, 200.0, 35.0),
            Vector3::new(-900.0, 1300.0, 20.0),
            Vector3::new(-600.0, -1400.0, 45.0),
            Vector3::new(1100.0, -900.0, 60.0),
            Vector3::new(100.0, 2000.0, 40.0),
            Vector3::new(-1800.0, -200.0, 30.0),
        ];
        // Small deterministic noise (a few decimetres), within 1-sigma of 1 m.
        let wobble = [0.3, -0.2, 0.1, -0.4, 0.25, -0.1];
        towers
            .iter()
            .enumerate()
            .map(|(i, t)| {
                let fault = if Some(i) == bias_on { 80.0 } else { 0.0 };
                RangeMeasurement::new(
                    *t,
                    0.0,
                    0.0,
                    (truth - t).norm() + 10.0 + wobble[i] + fault,
                    1.0,
                )
            })
            .collect()
    }

    #[test]
    fn a_multipath_fault_is_detected_and_excluded() {
        let sol =
            solve_wnls_fde(&setup(Some(3)), &WnlsConfig::planar(1.5), None, 1e-3).expect("ok");
        assert_eq!(sol.excluded, vec![3]);
        assert!(sol.consistent);
        let err = (sol.solution.position_m - Vector3::new(50.0, -20.0, 1.5)).norm();
        assert!(err < 1.5, "{err}");
    }

    #[test]
    fn clean_data_keeps_every_measurement() {
        let sol = solve_wnls_fde(&setup(None), &WnlsConfig::planar(1.5), None, 1e-3).expect("ok");
        assert!(sol.excluded.is_empty());
        assert!(sol.consistent);
        assert!(solve_wnls_fde(&setup(None), &WnlsConfig::planar(1.5), None, 0.0).is_err());
    }
}
