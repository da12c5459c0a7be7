//! Quantiles for estimator consistency checks (NEES and NIS against chi-square bounds).

/// Inverse of the standard normal CDF (Acklam's rational approximation, relative error below
/// 1.2e-9 over (0, 1)). Returns NaN outside (0, 1).
pub fn normal_quantile(p: f64) -> f64 {
    if !(p > 0.0 && p < 1.0) {
        return f64::NAN;
    }
    const A: [f64; 6] = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.383_577_518_672_69e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    const B: [f64; 5] = [
        -5.447609879822406e1,
        1.615858368580409e2,
        -1.556989798598866e2,
        6.680131188771972e1,
        -1.328068155288572e1,
    ];
    const C: [f64; 6] = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    const D: [f64; 4] = [
        7.784695709041462e-3,
        3.224671290700398e-1,
        2.445134137142996,
        3.754408661907416,
    ];
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    if p < 0.02425 {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - 0.02425 {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

/// The 95 % point of chi-square with 2 dof: a horizontal NEES at or below it puts the truth
/// inside the 95 % error ellipse, whose semi-axes are `sqrt(CHI2_2DOF_95 * lambda_i)`.
pub const CHI2_2DOF_95: f64 = 5.991;

/// Chi-square quantile with `dof` degrees of freedom (Wilson-Hilferty; within 0.5 % of the
/// exact value for dof >= 3 at the 2.5 % and 97.5 % levels, better as dof grows).
pub fn chi2_quantile(p: f64, dof: f64) -> f64 {
    let z = normal_quantile(p);
    let a = 2.0 / (9.0 * dof);
    dof * (1.0 - a + z * a.sqrt()).powi(3)
}

/// The two-sided 95 % interval of the average of `runs` independent NEES (or NIS) values of
/// dimension `dim`: `[chi2(0.025, runs dim), chi2(0.975, runs dim)] / runs`
/// (Bar-Shalom, Li, Kirubarajan 2002, Section 5.4).
pub fn average_nees_interval(dim: usize, runs: usize) -> (f64, f64) {
    let dof = (dim * runs) as f64;
    (
        chi2_quantile(0.025, dof) / runs as f64,
        chi2_quantile(0.975, dof) / runs as f64,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_quantile_known_values() {
        assert!((normal_quantile(0.975) - 1.959963984540054).abs() < 1e-8);
        assert!((normal_quantile(0.5)).abs() < 1e-12);
        assert!((normal_quantile(0.001) + 3.090232306167813).abs() < 1e-7);
        assert!(normal_quantile(1.0).is_nan());
    }

    #[test]
    fn chi2_quantile_against_tables() {
        // Tabulated: chi2(0.975, 10) = 20.483, chi2(0.025, 10) = 3.247.
        assert!((chi2_quantile(0.975, 10.0) - 20.483).abs() < 0.1);
        assert!((chi2_quantile(0.025, 10.0) - 3.247).abs() < 0.05);
        let (lo, hi) = average_nees_interval(4, 200);
        assert!(lo < 4.0 && hi > 4.0 && hi - lo < 1.2);
    }
}
