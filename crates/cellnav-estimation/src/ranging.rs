//! Closed-loop DLL ranging error models: the pseudorange noise variance as a function of C/N0.
//!
//! - cdma2000 pilot, coherent DLL: chapter eq. (17),
//!   `var{dt} = B q(t_eml) / (2 (1 - 2 B T_sub) C/N0)`, `q = (1 - R_c(t_eml T_c)) / R_c'(t_eml T_c / 2)^2`,
//!   with `R_c` the autocorrelation of the pulse-shaped short code (Table 3 filter).
//! - LTE, non-coherent dot-product DLL: chapter eq. (41)-(42),
//!   `var{dtau} = B g_a(t_eml) (1 + 1/(2 T_sub C/N0)) / (16 (1 - 2 B T_sub) W^2 C/N0)`,
//!   `g_a = t_eml^2 (1 - R(t_eml T_c)) / (sinc(t_eml/2) - cos(pi t_eml/2))^2`, `R(tau) = sinc(W tau)`,
//!   `T_c = 1/W`.
//!
//! The pseudorange noise variance is `c^2 var{.}` (chapter Section 5.3.2, after eq. 17).

use cellnav_dsp::pulse_shape::CdmaAutocorrelation;
use serde::{Deserialize, Serialize};

use crate::SPEED_OF_LIGHT_M_S;
use crate::error::{EstimationError, finite, positive};

/// cdma2000 chip interval `T_c = 1 / 1.2288 MHz` (chapter Section 5.1.5).
pub const CDMA_CHIP_S: f64 = 1.0 / 1.2288e6;

/// One PN code period, 32,768 chips = 26.67 ms (chapter Table 1); the chapter's `T_sub`.
pub const CDMA_CODE_PERIOD_S: f64 = 32_768.0 * CDMA_CHIP_S;

/// SSS bandwidth `W_SSS = 930 kHz` (chapter Section 6.3.1: 62 subcarriers of 15 kHz).
pub const LTE_SSS_BANDWIDTH_HZ: f64 = 930.0e3;

/// Normalised sinc, `sin(pi x) / (pi x)`.
pub fn sinc(x: f64) -> f64 {
    if x.abs() < 1e-9 {
        1.0 - (std::f64::consts::PI * x).powi(2) / 6.0
    } else {
        let px = std::f64::consts::PI * x;
        px.sin() / px
    }
}

/// Converts C/N0 from dB-Hz to a ratio in Hz, rejecting non-finite values.
pub fn cn0_ratio_hz(cn0_db_hz: f64) -> Result<f64, EstimationError> {
    finite("cn0_db_hz", cn0_db_hz)?;
    Ok(10f64.powf(cn0_db_hz / 10.0))
}

fn check_loop(b_n_hz: f64, t_sub_s: f64) -> Result<(), EstimationError> {
    positive("b_n_dll_hz", b_n_hz)?;
    positive("t_sub_s", t_sub_s)?;
    if 2.0 * b_n_hz * t_sub_s >= 1.0 {
        return Err(EstimationError::InvalidParameter {
            name: "b_n_dll_hz",
            value: b_n_hz,
            reason: "the first-order loop needs 2 B_n T_sub < 1 (eq. 17 / 41)",
        });
    }
    Ok(())
}

/// The cdma2000 coherent DLL of chapter Section 5.3 (eq. 17).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CdmaDll {
    /// DLL noise-equivalent bandwidth `B_n,DLL` (Hz); the chapter's receiver uses 0.5 Hz.
    pub b_n_hz: f64,
    /// Early-minus-late correlator spacing in chips (Figure 19 uses 1.25).
    pub t_eml_chips: f64,
    /// Subaccumulation `T_sub` (s); one code period in the chapter.
    pub t_sub_s: f64,
}

impl Default for CdmaDll {
    fn default() -> Self {
        Self {
            b_n_hz: 0.05,
            t_eml_chips: 1.25,
            t_sub_s: CDMA_CODE_PERIOD_S,
        }
    }
}

impl CdmaDll {
    /// `q(t_eml)` of eq. (17), in s^2.
    pub fn q_s2(&self) -> Result<f64, EstimationError> {
        positive("t_eml_chips", self.t_eml_chips)?;
        let r = CdmaAutocorrelation::new();
        let slope_per_s = r.derivative_per_chip(self.t_eml_chips / 2.0) / CDMA_CHIP_S;
        if slope_per_s.abs() < 1e-12 / CDMA_CHIP_S {
            return Err(EstimationError::InvalidParameter {
                name: "t_eml_chips",
                value: self.t_eml_chips,
                reason: "R_c' vanishes at this spacing: the discriminator has no slope",
            });
        }
        Ok((1.0 - r.value(self.t_eml_chips)) / (slope_per_s * slope_per_s))
    }

    /// Loop gain `K = 2 B / R_c'(t_eml T_c / 2)` of eq. (15), with `R_c'` per chip.
    pub fn gain(&self) -> f64 {
        let r = CdmaAutocorrelation::new();
        2.0 * self.b_n_hz / r.derivative_per_chip(self.t_eml_chips / 2.0).abs()
    }

    /// Steady-state code start time variance `var{dt}` (s^2), eq. (17).
    pub fn code_variance_s2(&self, cn0_db_hz: f64) -> Result<f64, EstimationError> {
        check_loop(self.b_n_hz, self.t_sub_s)?;
        let cn0 = cn0_ratio_hz(cn0_db_hz)?;
        Ok(self.b_n_hz * self.q_s2()? / (2.0 * (1.0 - 2.0 * self.b_n_hz * self.t_sub_s) * cn0))
    }

    /// Pseudorange noise variance `sigma^2 = c^2 var{dt}` (m^2).
    pub fn pseudorange_variance_m2(&self, cn0_db_hz: f64) -> Result<f64, EstimationError> {
        Ok(self.code_variance_s2(cn0_db_hz)? * SPEED_OF_LIGHT_M_S * SPEED_OF_LIGHT_M_S)
    }
}

/// The LTE non-coherent dot-product DLL of chapter Section 6.3.2 (eq. 41).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LteDll {
    /// DLL noise-equivalent bandwidth (Hz); the 6.4.2 experiment used 0.001 Hz.
    pub b_n_hz: f64,
    /// Correlator spacing in chips of `T_c = 1 / W`.
    pub t_eml_chips: f64,
    /// Subaccumulation (s); one 10 ms frame in the chapter's receiver.
    pub t_sub_s: f64,
    /// Ranging signal bandwidth `W` (Hz): 930 kHz for the SSS; with CRS-aided timing the
    /// occupied bandwidth `N_r * 15 kHz` of Table 4 is the relevant one.
    pub bandwidth_hz: f64,
}

impl Default for LteDll {
    fn default() -> Self {
        Self {
            b_n_hz: 0.05,
            t_eml_chips: 1.0,
            t_sub_s: 0.01,
            bandwidth_hz: LTE_SSS_BANDWIDTH_HZ,
        }
    }
}

impl LteDll {
    /// `g_alpha(t_eml)` of eq. (42) (dimensionless).
    pub fn g_alpha(&self) -> Result<f64, EstimationError> {
        let t = positive("t_eml_chips", self.t_eml_chips)?;
        let den = sinc(t / 2.0) - (std::f64::consts::PI * t / 2.0).cos();
        if den.abs() < 1e-12 {
            return Err(EstimationError::InvalidParameter {
                name: "t_eml_chips",
                value: t,
                reason: "the dot-product discriminator has no slope at this spacing",
            });
        }
        Ok(t * t * (1.0 - sinc(t)) / (den * den))
    }

    /// Steady-state TOA variance `var{dtau}` (s^2), eq. (41), at the link's C/N0 `cn0_db_hz`
    /// taken as an ideal correlator's (its prompt SNR `C T / N0`, as the LTE receiver and the
    /// signal synthesis count it): eq. (41) is evaluated at half of it, its correlator model
    /// (eqs. (31)-(32)) having a prompt SNR of `2 C T / N0` (checked by Monte Carlo in
    /// `cellnav-lte`'s `tests/dll_monte_carlo.rs`).
    pub fn code_variance_s2(&self, cn0_db_hz: f64) -> Result<f64, EstimationError> {
        check_loop(self.b_n_hz, self.t_sub_s)?;
        let w = positive("bandwidth_hz", self.bandwidth_hz)?;
        let cn0 = cn0_ratio_hz(cn0_db_hz)? / 2.0;
        let squaring = 1.0 + 1.0 / (2.0 * self.t_sub_s * cn0);
        Ok(self.b_n_hz * self.g_alpha()? * squaring
            / (16.0 * (1.0 - 2.0 * self.b_n_hz * self.t_sub_s) * w * w * cn0))
    }

    /// Pseudorange noise variance `c^2 var{dtau}` (m^2).
    pub fn pseudorange_variance_m2(&self, cn0_db_hz: f64) -> Result<f64, EstimationError> {
        Ok(self.code_variance_s2(cn0_db_hz)? * SPEED_OF_LIGHT_M_S * SPEED_OF_LIGHT_M_S)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Eq. (15): K = 2 B / R_c'(t_eml / 2), with R_c normalised to R_c(0) = 1 and the slope
    /// per chip. The chapter quotes K ~ 4 B at t_eml = 1.2; with this normalisation the Table 3
    /// filter gives K ~ 1.43 B (R_c'(0.6 chip) ~ -1.40 per chip), which we keep: the value
    /// follows from the filter, and the brute-force check in cellnav-dsp confirms R_c.
    #[test]
    fn cdma_gain_follows_eq_15() {
        let dll = CdmaDll {
            t_eml_chips: 1.2,
            ..CdmaDll::default()
        };
        let slope = CdmaAutocorrelation::new().derivative_per_chip(0.6);
        assert!((dll.gain() - 2.0 * dll.b_n_hz / slope.abs()).abs() < 1e-15);
        let ratio = dll.gain() / dll.b_n_hz;
        assert!((ratio - 1.43).abs() < 0.02, "K / B_n = {ratio}");
    }

    /// Eq. (17) scales as 1/(C/N0): +10 dB divides the variance by 10; and it grows with B.
    #[test]
    fn cdma_variance_scaling() {
        let dll = CdmaDll::default();
        let v40 = dll.code_variance_s2(40.0).expect("valid");
        let v50 = dll.code_variance_s2(50.0).expect("valid");
        assert!((v40 / v50 - 10.0).abs() < 1e-9);
        let wide = CdmaDll { b_n_hz: 0.5, ..dll };
        assert!(wide.code_variance_s2(50.0).expect("valid") > 9.0 * v50);
        assert!(dll.code_variance_s2(f64::NAN).is_err());
        let unstable = CdmaDll {
            b_n_hz: 40.0,
            ..dll
        };
        assert!(unstable.code_variance_s2(50.0).is_err());
    }

    /// With the GPS C/A code of infinite bandwidth g(t_eml) = t_eml (Section 6.3.1); for the
    /// sinc autocorrelation g_alpha(1) has the closed form 1 / (2/pi)^2 = pi^2 / 4.
    #[test]
    fn lte_g_alpha_closed_form_and_eq_41_value() {
        let dll = LteDll::default();
        let g = dll.g_alpha().expect("valid");
        assert!(
            (g - std::f64::consts::PI.powi(2) / 4.0).abs() < 1e-12,
            "{g}"
        );
        // Hand evaluation of eq. (41) for a link at C/N0 = 50 dB-Hz (eq. (41)'s own C/N0 half
        // of it), B = 0.05 Hz, T_sub = 10 ms, W = 930 kHz.
        let cn0 = 0.5e5;
        let expected = 0.05 * g * (1.0 + 1.0 / (2.0 * 0.01 * cn0))
            / (16.0 * (1.0 - 2.0 * 0.05 * 0.01) * 930.0e3f64.powi(2) * cn0);
        let v = dll.code_variance_s2(50.0).expect("valid");
        assert!((v - expected).abs() < 1e-12 * expected);
    }
}
