//! Pilot tracking: an atan2 PLL and a carrier-aided DLL, one update per short code period,
//! chapter Section 5.2.3 and the closed-loop analysis of Section 5.3.
//!
//! Per update `k` (`T_sub` = one code period, `N` samples) the samples are wiped off with the
//! carrier NCO `theta_hat(t) = theta_k + 2 pi f_k t` and correlated (chapter eq. (7), with the
//! matched filter folded into the shaped replica `q`) with prompt, early and late replicas at
//! code delays `tau_k`, `tau_k -+ t_eml / 2` chips, normalised by the replica energy so
//! `Z_p ~ sqrt(C) R_c(Delta t)` (chapter eq. (8)).
//! - PLL: `e = atan2(Q_p, I_p)`; a second-order loop of noise bandwidth `B_PLL`
//!   (`omega_n = B_PLL / 0.53`, damping 0.707) sets the Doppler and phase of the next update.
//! - DLL: coherent discriminator `D_k = Re{(Z_e - Z_l) conj(Z_p) / |Z_p|} / A`, `A` a smoothed
//!   `|Z_p|` (chapter Section 5.3.1: `D ~ 2 R_c'(t_eml / 2) Delta t`, chips); loop gain
//!   `K = 2 B_DLL / R_c'(t_eml / 2)` (chapter eq. (15)); `v = K D` chips/s and, with carrier
//!   aiding, `tau_{k+1} = tau_k - (v + f_D R_c / f_c) T_sub` (chapter Section 5.2.3).
//! - Pseudorange, chapter eq. (10) with the PN offset removed (chapter Section 5.1.5,
//!   `Delta = 64 PN T_c + dt_s`): `rho = c (tau - 64 PN) T_c`.
//! - Lock: PLL lock when the smoothed `cos 2 phi = (I^2 - Q^2) / (I^2 + Q^2)` exceeds 0.7;
//!   code lock when the smoothed C/N0 (from `|Z_p|^2` against the sample power, which is
//!   noise dominated at these rates) exceeds `min_cn0_db_hz`. Loss of lock is declared after
//!   `LOSS_OF_LOCK_UPDATES` consecutive updates without code lock.

use num_complex::Complex;

use cellnav_dsp::pulse_shape::CdmaAutocorrelation;

use crate::error::{CdmaError, invalid};
use crate::short_code::{CHIP_RATE_HZ, SHORT_CODE_LENGTH, ShortCode, pn_offset_chips};

mod replica;

use replica::Correlator;

/// Speed of light, m/s.
pub const SPEED_OF_LIGHT_M_S: f64 = 299_792_458.0;
/// Updates without code lock before loss of lock is declared.
pub const LOSS_OF_LOCK_UPDATES: usize = 10;
/// Smoothing factor of the lock indicators and amplitude (about 20 updates).
const SMOOTHING: f64 = 0.05;

/// Loop parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackingConfig {
    /// Samples per chip (integer 2..=8).
    pub samples_per_chip: usize,
    /// PLL noise bandwidth, Hz.
    pub pll_bandwidth_hz: f64,
    /// DLL noise bandwidth `B_n,DLL`, Hz (chapter: 0.5).
    pub dll_bandwidth_hz: f64,
    /// Early-minus-late spacing `t_eml`, chips.
    pub early_late_spacing_chips: f64,
    /// Carrier frequency `f_c`, Hz, for carrier aiding.
    pub carrier_frequency_hz: f64,
    /// Smoothed C/N0 below which the code is not locked, dB-Hz.
    pub min_cn0_db_hz: f64,
}

impl Default for TrackingConfig {
    fn default() -> Self {
        Self {
            samples_per_chip: 2,
            pll_bandwidth_hz: 5.0,
            dll_bandwidth_hz: 0.5,
            early_late_spacing_chips: 1.0,
            carrier_frequency_hz: 882.75e6,
            min_cn0_db_hz: 30.0,
        }
    }
}

/// The outputs of one update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackingEpoch {
    /// Code delay used for this update (total, PN offset included), chips modulo 32768.
    pub code_delay_chips: f64,
    /// Pseudorange for this update, m (chapter eq. (10), PN offset removed).
    pub pseudorange_m: f64,
    /// Doppler used for this update, Hz.
    pub doppler_hz: f64,
    /// Carrier NCO phase at the first sample of this update, rad in `[0, 2 pi)` (the prompt's
    /// residual phase `phase_error_rad` adds to it).
    pub carrier_phase_rad: f64,
    /// Prompt correlation.
    pub prompt: Complex<f64>,
    /// PLL discriminator, rad.
    pub phase_error_rad: f64,
    /// DLL discriminator, chips.
    pub code_error_chips: f64,
    /// Smoothed C/N0 estimate, dB-Hz.
    pub cn0_db_hz: f64,
    /// PLL lock indicator state.
    pub phase_locked: bool,
    /// Code lock indicator state.
    pub code_locked: bool,
    /// Loss of lock declared (stays set).
    pub lost_lock: bool,
}

/// A tracking channel for one BTS.
#[derive(Debug, Clone)]
pub struct Tracker {
    correlator: Correlator,
    cfg: TrackingConfig,
    pn_delay_chips: f64,
    tau_chips: f64,
    theta_rad: f64,
    doppler_hz: f64,
    freq_integrator_hz: f64,
    gain_k: f64,
    amplitude: Option<f64>,
    cos2phi: f64,
    cn0_lin: Option<f64>,
    unlocked_updates: usize,
    lost: bool,
}

impl Tracker {
    /// Starts tracking PN offset `pn_offset` from an acquisition estimate.
    pub fn new(
        code: &ShortCode,
        cfg: TrackingConfig,
        pn_offset: u16,
        code_phase_chips: f64,
        doppler_hz: f64,
    ) -> Result<Self, CdmaError> {
        if !(2..=8).contains(&cfg.samples_per_chip) {
            return Err(invalid(
                "samples_per_chip",
                cfg.samples_per_chip,
                "an integer 2..=8",
            ));
        }
        for (name, v) in [
            ("pll_bandwidth_hz", cfg.pll_bandwidth_hz),
            ("dll_bandwidth_hz", cfg.dll_bandwidth_hz),
            ("early_late_spacing_chips", cfg.early_late_spacing_chips),
            ("carrier_frequency_hz", cfg.carrier_frequency_hz),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(invalid(name, v, "finite and positive"));
            }
        }
        if !(code_phase_chips.is_finite() && doppler_hz.is_finite()) {
            return Err(invalid("initial estimate", code_phase_chips, "finite"));
        }
        let r = CdmaAutocorrelation::new();
        let slope = -r.derivative_per_chip(cfg.early_late_spacing_chips / 2.0);
        if slope.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return Err(invalid(
                "early_late_spacing_chips",
                cfg.early_late_spacing_chips,
                "R_c' must be non-zero",
            ));
        }
        Ok(Self {
            correlator: Correlator::new(code, cfg.samples_per_chip),
            cfg,
            pn_delay_chips: pn_offset_chips(pn_offset)? as f64,
            tau_chips: code_phase_chips,
            theta_rad: 0.0,
            doppler_hz,
            freq_integrator_hz: doppler_hz,
            gain_k: 2.0 * cfg.dll_bandwidth_hz / slope,
            amplitude: None,
            cos2phi: 1.0,
            cn0_lin: None,
            unlocked_updates: 0,
            lost: false,
        })
    }

    /// Samples per update (one code period).
    pub fn samples_per_update(&self) -> usize {
        SHORT_CODE_LENGTH * self.cfg.samples_per_chip
    }

    /// The DLL loop gain `K` (chapter eq. (15)), 1/s.
    pub fn dll_gain(&self) -> f64 {
        self.gain_k
    }

    /// Processes one code period of samples and advances the loops.
    pub fn update(&mut self, samples: &[Complex<f32>]) -> Result<TrackingEpoch, CdmaError> {
        let n = self.samples_per_update();
        if samples.len() != n {
            return Err(CdmaError::InvalidLength {
                name: "tracking samples",
                len: samples.len(),
                reason: "exactly one code period",
            });
        }
        let fs = CHIP_RATE_HZ * self.cfg.samples_per_chip as f64;
        let t_sub = n as f64 / fs;
        let w = 2.0 * std::f64::consts::PI * self.doppler_hz / fs;
        let half = self.cfg.early_late_spacing_chips / 2.0;
        let ([zp, ze, zl], power) = self.correlator.correlate_mixed(
            samples,
            -self.theta_rad,
            -w,
            [self.tau_chips, self.tau_chips - half, self.tau_chips + half],
            self.doppler_hz / self.cfg.carrier_frequency_hz,
        );
        let zp_abs = zp.norm().max(f64::MIN_POSITIVE);
        let amp = match self.amplitude {
            None => zp_abs,
            Some(a) => a + SMOOTHING * (zp_abs - a),
        };
        self.amplitude = Some(amp);
        // Lock indicators. Noise variance of the normalised Z: N0 fs / E_q ~ sample power / N.
        let sigma2 = power / n as f64;
        let cn0_now = ((zp.norm_sqr() - sigma2).max(0.0) / sigma2) / t_sub;
        let cn0 = match self.cn0_lin {
            None => cn0_now,
            Some(c) => c + SMOOTHING * (cn0_now - c),
        };
        self.cn0_lin = Some(cn0);
        let c2 = (zp.re * zp.re - zp.im * zp.im) / zp.norm_sqr().max(f64::MIN_POSITIVE);
        self.cos2phi += SMOOTHING * (c2 - self.cos2phi);
        let cn0_db = 10.0 * cn0.max(1e-3).log10();
        let code_locked = cn0_db > self.cfg.min_cn0_db_hz;
        self.unlocked_updates = if code_locked {
            0
        } else {
            self.unlocked_updates + 1
        };
        self.lost |= self.unlocked_updates >= LOSS_OF_LOCK_UPDATES;
        // Discriminators.
        let e_pll = zp.im.atan2(zp.re);
        let d = ((ze - zl) * zp.conj()).re / zp_abs / amp;
        let r = CdmaAutocorrelation::new();
        let code_error = d / (2.0 * -r.derivative_per_chip(half));
        let epoch = TrackingEpoch {
            code_delay_chips: self.tau_chips.rem_euclid(SHORT_CODE_LENGTH as f64),
            pseudorange_m: SPEED_OF_LIGHT_M_S * (self.tau_chips - self.pn_delay_chips)
                / CHIP_RATE_HZ,
            doppler_hz: self.doppler_hz,
            carrier_phase_rad: self.theta_rad,
            prompt: zp,
            phase_error_rad: e_pll,
            code_error_chips: code_error,
            cn0_db_hz: cn0_db,
            phase_locked: self.cos2phi > 0.7,
            code_locked,
            lost_lock: self.lost,
        };
        // PLL: second-order loop (omega_n = B / 0.53, zeta = 0.707).
        let wn = self.cfg.pll_bandwidth_hz / 0.53;
        let two_pi = 2.0 * std::f64::consts::PI;
        // Phase: NCO advance plus the proportional term 2 zeta omega_n T e; frequency: the
        // integral term omega_n^2 T e / (2 pi).
        self.freq_integrator_hz += wn * wn * t_sub * e_pll / two_pi;
        self.theta_rad =
            (self.theta_rad + two_pi * self.doppler_hz * t_sub + 2.0 * 0.707 * wn * t_sub * e_pll)
                .rem_euclid(two_pi);
        // DLL with carrier aiding (chapter Section 5.2.3).
        let v_chips_s = self.gain_k * d;
        let aiding = self.doppler_hz / self.cfg.carrier_frequency_hz * CHIP_RATE_HZ;
        self.tau_chips -= (v_chips_s + aiding) * t_sub;
        self.doppler_hz = self.freq_integrator_hz;
        Ok(epoch)
    }
}

#[cfg(test)]
mod tests;
