//! Model sections of a scenario: `[receiver]`, `[propagation]`, `[sector_bias]` and
//! `[multipath]`, each with documented defaults.

use serde::{Deserialize, Serialize};

#[cfg(doc)]
use super::BtsConfig;

/// Receiver models shared by every vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReceiverConfig {
    /// cdma2000 pilot tracking (chapter Section 5.3).
    pub cdma: CdmaTracking,
    /// LTE SSS/CRS tracking (chapter Section 6.3.2).
    pub lte: LteTracking,
    /// Receiver noise figure (dB). Default 5 dB (assumed; a typical SDR front end with an
    /// external low-noise amplifier).
    pub noise_figure_db: f64,
}

impl Default for ReceiverConfig {
    fn default() -> Self {
        Self {
            cdma: CdmaTracking::default(),
            lte: LteTracking::default(),
            noise_figure_db: 5.0,
        }
    }
}

/// Tracking threshold default for both systems (dB-Hz). Assumed: a code loop with
/// `T_sub` of 10-27 ms keeps lock down to roughly 25-30 dB-Hz; the chapter's experiments
/// report 50-68 dB-Hz (Section 6.4.2), well above it.
pub const DEFAULT_CN0_MIN_DB_HZ: f64 = 30.0;

/// cdma2000 DLL parameters; defaults are [`cellnav_estimation::ranging::CdmaDll::default`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CdmaTracking {
    /// DLL noise-equivalent bandwidth (Hz).
    pub b_n_hz: f64,
    /// Early-minus-late spacing (chips).
    pub t_eml_chips: f64,
    /// Subaccumulation period (s).
    pub t_sub_s: f64,
    /// No measurement below this C/N0 (dB-Hz). Default [`DEFAULT_CN0_MIN_DB_HZ`].
    pub cn0_min_db_hz: f64,
}

impl Default for CdmaTracking {
    fn default() -> Self {
        let d = cellnav_estimation::ranging::CdmaDll::default();
        Self {
            b_n_hz: d.b_n_hz,
            t_eml_chips: d.t_eml_chips,
            t_sub_s: d.t_sub_s,
            cn0_min_db_hz: DEFAULT_CN0_MIN_DB_HZ,
        }
    }
}

impl CdmaTracking {
    /// The DLL model of chapter eq. (17).
    pub fn dll(&self) -> cellnav_estimation::ranging::CdmaDll {
        cellnav_estimation::ranging::CdmaDll {
            b_n_hz: self.b_n_hz,
            t_eml_chips: self.t_eml_chips,
            t_sub_s: self.t_sub_s,
        }
    }
}

/// LTE DLL parameters; defaults are [`cellnav_estimation::ranging::LteDll::default`]. The
/// ranging bandwidth `W` is per eNodeB ([`BtsConfig::lte_bandwidth_mhz`],
/// [`BtsConfig::crs_timing`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LteTracking {
    /// DLL noise-equivalent bandwidth (Hz); the 6.4.2 experiment used 0.001 Hz.
    pub b_n_hz: f64,
    /// Correlator spacing (chips of `1/W`).
    pub t_eml_chips: f64,
    /// Subaccumulation period (s).
    pub t_sub_s: f64,
    /// No measurement below this C/N0 (dB-Hz). Default [`DEFAULT_CN0_MIN_DB_HZ`].
    pub cn0_min_db_hz: f64,
}

impl Default for LteTracking {
    fn default() -> Self {
        let d = cellnav_estimation::ranging::LteDll::default();
        Self {
            b_n_hz: d.b_n_hz,
            t_eml_chips: d.t_eml_chips,
            t_sub_s: d.t_sub_s,
            cn0_min_db_hz: DEFAULT_CN0_MIN_DB_HZ,
        }
    }
}

impl LteTracking {
    /// The DLL model of chapter eq. (41) with ranging bandwidth `bandwidth_hz`.
    pub fn dll(&self, bandwidth_hz: f64) -> cellnav_estimation::ranging::LteDll {
        cellnav_estimation::ranging::LteDll {
            b_n_hz: self.b_n_hz,
            t_eml_chips: self.t_eml_chips,
            t_sub_s: self.t_sub_s,
            bandwidth_hz,
        }
    }
}

/// Log-distance path loss with a free-space reference at `d0 = 1 m` ([`crate::link`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PropagationConfig {
    /// Path loss exponent `n`, `0 < n <= 10`. Default 2.2: the distance slope of the 3GPP
    /// TR 36.814 (Table B.1.2.1-1) urban-macro LOS model, `22 log10(d) + 28 + 20 log10(f_GHz)`,
    /// whose intercept is within 4.5 dB of free space at 1 m; elevated macro-cell antennas
    /// and airborne receivers are mostly LOS. Use 3-4 for dense NLOS streets.
    pub exponent: f64,
    /// Fixed loss (dB) on every link, `>= 0`. Default 57 dB (assumed, calibrated): it lumps
    /// what a clean link budget leaves out (the ranging signal's share of the BTS power, e.g.
    /// the cdma2000 pilot's or the SSS's; cable, body and clutter losses; co-channel
    /// interference of reuse-1 networks raising the effective noise floor) so that a 43 dBm
    /// BTS at 882.75 MHz is received at 40-80 dB-Hz between 100 m and 5 km, and at 50-68 dB-Hz
    /// (chapter Section 6.4.2's reported range) between about 0.35 and 2.2 km.
    pub excess_loss_db: f64,
    /// Standard deviation of log-normal shadowing (dB), `>= 0`. Default 0 (off).
    pub shadowing_sigma_db: f64,
    /// Decorrelation distance of the shadowing (m), `> 0`, exponential in the distance the
    /// receiver moves (Gudmundson, Electronics Letters 27(23), 1991). Default 50 m (3GPP
    /// TR 36.814 Table B.1.2.1-1, urban macro).
    pub shadowing_decorrelation_m: f64,
    /// Model the co-channel interference of a frequency-reuse-1 LTE network at full load
    /// explicitly (chapter Section 6.3: "the frequency reuse factor in LTE systems is set to be
    /// one, which results in high interference from neighboring cells"; eq. (41)'s
    /// `sigma_IQ^2` is the interference-plus-noise variance). Every other eNodeB on the same
    /// carrier fills every resource element with the energy of its own link budget, which an
    /// SSS correlation sees as noise: in the SSS convention of `cellnav_lte::pseudorange`
    /// (`C T_sub / N0` the SNR of one 62-subcarrier correlation, every resource element of a
    /// cell at the same energy) a resource element of eNodeB `j` carries `gamma_j T_sub / 62`
    /// times the thermal noise, so link `i` is at
    /// `gamma_eff,i = gamma_i / (1 + (T_sub / 62) sum_{j != i} gamma_j)`
    /// ([`crate::link::co_channel_cn0_db_hz`]), which sets eq. (41)'s sigma and the tracking
    /// threshold. This is what the signal-level synthesis (`crate::signal`, every resource
    /// element filled) produces. Default false: the excess loss lumps the interference for the
    /// measurement-level replications of the chapter's experiments.
    pub lte_co_channel_interference: bool,
}

impl Default for PropagationConfig {
    fn default() -> Self {
        Self {
            exponent: 2.2,
            excess_loss_db: 57.0,
            shadowing_sigma_db: 0.0,
            shadowing_decorrelation_m: 50.0,
            lte_co_channel_interference: false,
        }
    }
}

/// The sector clock-bias discrepancy of chapter Section 7.2: for every sector `q` other than
/// sector 0 (the reference `p`) of a site, `dt_q(k) = dt_p(k) + eps_q(k)` with
/// `eps_q(k+1) = phi eps_q(k) + zeta(k)`, `phi = exp(-alpha T)` (eq. 46), `zeta` white Laplace
/// with scale `lambda` (eq. 47).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SectorBiasConfig {
    /// Apply the discrepancy (only sites with more than one sector have one). Default true.
    pub enabled: bool,
    /// `alpha = 1/tau` (Hz), `> 0`. Default 2e-4 Hz, inside the chapter's identified
    /// 1.39e-4 .. 2.53e-4 Hz (Section 7.2, Tests (a)-(f)).
    pub alpha_hz: f64,
    /// Laplace scale `lambda` of `zeta` (s) at the sampling period `reference_period_s`,
    /// `>= 0`. Default 3.162e-9 s, chosen for a stationary standard deviation of `eps` of
    /// 0.5 us (the chapter's 24-hour records stay within 0.65 us and 2.02 us, Section 7.1):
    /// `var(eps) = var(zeta) / (1 - phi^2)` and `var(zeta) = 2 lambda^2`, so
    /// `lambda = 0.5 us * sqrt((1 - exp(-2 * 2e-4 * 0.2)) / 2) = 3.162e-9 s`.
    pub lambda_s: f64,
    /// Sampling period at which `lambda_s` is given (s), `> 0`. Default 0.2 s, the chapter's
    /// identification period (Section 7.2, "T = 0.2 s"). The simulator keeps the stationary
    /// variance and rescales the per-step variance to its own period:
    /// `var(zeta_T) = var(eps) (1 - exp(-2 alpha T))`.
    pub reference_period_s: f64,
}

impl Default for SectorBiasConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            alpha_hz: 2.0e-4,
            lambda_s: 3.162e-9,
            reference_period_s: 0.2,
        }
    }
}

/// Multipath and NLOS errors added to pseudoranges ([`crate::impairments`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MultipathConfig {
    /// Probability that a link's measurement at one epoch is an NLOS outlier, `0..=1`, drawn
    /// independently per link and epoch. Default 0 (off).
    pub probability: f64,
    /// Location of the outlier bias (m), `>= 0`. The bias is the folded normal
    /// `|N(bias_mean_m, bias_sigma_m^2)|`: always positive, as an excess path delay is.
    /// Default 50 m (assumed; the chapter's SSS multipath errors reached 130 m and 330 m,
    /// Section 6.4.1).
    pub bias_mean_m: f64,
    /// Spread of the outlier bias (m), `>= 0`. Default 30 m (assumed).
    pub bias_sigma_m: f64,
    /// Stationary standard deviation of a persistent, exponentially correlated (first-order
    /// Gauss-Markov) multipath error on every link (m), `>= 0`. Zero-mean: with the LOS path
    /// present, code multipath errors take either sign. Default 0 (off).
    pub persistent_sigma_m: f64,
    /// Correlation time of the persistent error (s), `> 0`. Default 30 s (assumed).
    pub persistent_correlation_s: f64,
}

impl Default for MultipathConfig {
    fn default() -> Self {
        Self {
            probability: 0.0,
            bias_mean_m: 50.0,
            bias_sigma_m: 30.0,
            persistent_sigma_m: 0.0,
            persistent_correlation_s: 30.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The default lambda gives the documented 0.5 us stationary standard deviation.
    #[test]
    fn default_sector_lambda_matches_its_derivation() {
        let c = SectorBiasConfig::default();
        let one_minus_phi2 = -(-2.0 * c.alpha_hz * c.reference_period_s).exp_m1();
        let std_eps = (2.0 * c.lambda_s * c.lambda_s / one_minus_phi2).sqrt();
        assert!((std_eps - 0.5e-6).abs() < 1e-9, "{std_eps}");
    }

    #[test]
    fn tracking_defaults_follow_the_dll_types() {
        let c = CdmaTracking::default();
        assert_eq!(c.dll(), cellnav_estimation::ranging::CdmaDll::default());
        let l = LteTracking::default();
        assert_eq!(l.dll(930e3), cellnav_estimation::ranging::LteDll::default());
        assert_eq!(c.cn0_min_db_hz, DEFAULT_CN0_MIN_DB_HZ);
    }
}
