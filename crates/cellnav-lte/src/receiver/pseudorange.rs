//! Pseudorange observables of a tracked cell (chapter Sections 6.2.3-6.2.5): the carrier-to-noise
//! ratio from the prompt and from a correlation with an SSS no eNodeB transmits, the closed-loop
//! code-phase standard deviation of the dot-product DLL (chapter eqs. (41)-(42)), and the CRS
//! timing correction `tau` (chapter Figure 40, eqs. (24)-(25)).
//!
//! C/N0 convention: the chapter's analysis (eqs. (33)-(41)) integrates the SSS over one
//! subaccumulation `T_sub`, so `C T_sub / N0` is the SNR of one prompt correlation. With `P` the
//! mean `|S_p|^2` and `N` the mean `|S_u|^2` of the untransmitted sequence (chapter Section
//! 6.2.3: "the received signal was correlated with an orthogonal sequence that is not
//! transmitted by any of the eNodeBs ... the average of the squared-magnitude of the
//! correlation was assumed to be the interference-plus-noise variance"),
//! `C/N0 = (P - N) / (N T_sub)`: the quantity eq. (41) needs.

use crate::cfo::mix;
use crate::channel_estimate::GridSymbol;
use crate::crs_timing::{FirstPeakConfig, first_peak_toa};
use crate::error::{LteError, invalid};
use crate::frame::SymbolIndex;
use crate::ofdm::{CyclicPrefix, Ofdm};
use crate::tracking::{DllDiscriminator, SSS_BANDWIDTH_HZ};
use num_complex::Complex32;

/// Speed of light in vacuum, m/s.
pub const SPEED_OF_LIGHT_M_S: f64 = 299_792_458.0;

/// Lowest C/N0 reported, dB-Hz (the value given when the prompt is not above the noise).
pub const CN0_FLOOR_DB_HZ: f64 = 0.0;

/// Normalised `sinc(x) = sin(pi x) / (pi x)`.
pub fn sinc(x: f64) -> f64 {
    if x.abs() < 1e-12 {
        1.0
    } else {
        (std::f64::consts::PI * x).sin() / (std::f64::consts::PI * x)
    }
}

/// Chapter eq. (42) with `R(tau) = sinc(W_SSS tau)` (chapter Section 6.2.5):
/// `g_alpha(t) = t^2 [1 - sinc(t)] / [sinc(t/2) - cos(pi t / 2)]^2`.
pub fn g_alpha(t_eml: f64) -> Result<f64, LteError> {
    if !(t_eml > 0.0 && t_eml <= 2.0) {
        return Err(invalid("t_eml", t_eml, "0 < t_eml <= 2 chips"));
    }
    let d = sinc(t_eml / 2.0) - (std::f64::consts::PI * t_eml / 2.0).cos();
    Ok(t_eml * t_eml * (1.0 - sinc(t_eml)) / (d * d))
}

/// C/N0 (dB-Hz) from the mean prompt power and the interference-plus-noise power (see the
/// module notes); [`CN0_FLOOR_DB_HZ`] when the prompt is not above the noise.
pub fn cn0_db_hz(prompt_power: f64, noise_power: f64, t_sub_s: f64) -> f64 {
    if !(noise_power > 0.0 && prompt_power > noise_power && t_sub_s > 0.0) {
        return CN0_FLOOR_DB_HZ;
    }
    (10.0 * ((prompt_power - noise_power) / (noise_power * t_sub_s)).log10()).max(CN0_FLOOR_DB_HZ)
}

/// Chapter eq. (41): standard deviation (s) of the closed-loop code-phase error of the
/// dot-product DLL, `var = B g_alpha (1 + 1 / (2 T C/N0)) / (16 (1 - 2 B T) W^2 C/N0)`.
pub fn dot_product_dll_sigma_s(
    cn0_db_hz: f64,
    dll_bandwidth_hz: f64,
    t_eml: f64,
    t_sub_s: f64,
) -> Result<f64, LteError> {
    dll_sigma_s(
        DllDiscriminator::DotProduct,
        cn0_db_hz,
        dll_bandwidth_hz,
        t_eml,
        t_sub_s,
    )
}

/// C/N0 of eqs. (41) and (43) below the prompt-SNR C/N0 of an ideal correlator (dB): their
/// correlator model, eqs. (31)-(32) (amplitude `sqrt(C)`, noise `N0 / (4 T)` per component),
/// has a prompt SNR of `2 C T / N0`, where an ideal correlator of the same signal and noise has
/// `C T / N0` (this crate's convention, see the module notes; eq. (30)'s analysis uses it).
pub const NONCOHERENT_CN0_OFFSET_DB: f64 = 3.010_299_956_639_812;

/// The standard deviation (s) of the closed-loop code-phase error of the receiver's DLL with
/// `discriminator` at this crate's C/N0 (`C T / N0` the prompt SNR): [`dll_sigma_s`] with
/// eqs. (41) and (43) at [`NONCOHERENT_CN0_OFFSET_DB`] less. What the receiver publishes;
/// `tests/dll_monte_carlo.rs` checks it against the tracker.
pub fn tracking_sigma_s(
    discriminator: DllDiscriminator,
    cn0_db_hz: f64,
    dll_bandwidth_hz: f64,
    t_eml: f64,
    t_sub_s: f64,
) -> Result<f64, LteError> {
    let offset = match discriminator {
        DllDiscriminator::Coherent => 0.0,
        DllDiscriminator::DotProduct | DllDiscriminator::EarlyMinusLatePower => {
            NONCOHERENT_CN0_OFFSET_DB
        }
    };
    dll_sigma_s(
        discriminator,
        cn0_db_hz - offset,
        dll_bandwidth_hz,
        t_eml,
        t_sub_s,
    )
}

/// Standard deviation (s) of the closed-loop code-phase error of a first-order DLL with
/// `discriminator` (chapter Section 6.3; `W = W_SSS`, `R(tau) = sinc(W tau)`):
/// - coherent, eq. (30): `var = B g(t_eml) / (8 (1 - 2 B T) W^2 C/N0)`, the chapter's
///   `g(t) = [1 - sinc(t)] / [2 sin(pi t / 2) / (pi t) - cos(pi t / 2) / t]^2` being
///   [`g_alpha`] written out (`2 sin(pi t / 2) / (pi t) = sinc(t / 2)`);
/// - dot product, eq. (41): `var = B g_alpha (1 + 1 / (2 T C/N0)) / (16 (1 - 2 B T) W^2 C/N0)`;
/// - early power minus late power, eqs. (43)-(44):
///   `var = B [g_beta / (C/N0) + 4 T g_alpha] / (64 (1 - 2 B T) T W^2 C/N0)`,
///   `g_beta = (1 + R(t_eml T_c)) g_alpha / R^2(t_eml T_c / 2)`.
///
/// The C/N0 is each equation's own: eq. (30)'s correlator has a prompt SNR of `C T / N0`, the
/// correlator model of eqs. (31)-(32) behind (41) and (43) one of `2 C T / N0`
/// ([`tracking_sigma_s`] converts).
pub fn dll_sigma_s(
    discriminator: DllDiscriminator,
    cn0_db_hz: f64,
    dll_bandwidth_hz: f64,
    t_eml: f64,
    t_sub_s: f64,
) -> Result<f64, LteError> {
    let bt = dll_bandwidth_hz * t_sub_s;
    if !(dll_bandwidth_hz > 0.0 && bt < 0.5) {
        return Err(invalid(
            "dll_bandwidth_hz",
            dll_bandwidth_hz,
            "0 < B_n,DLL < 1 / (2 T_sub)",
        ));
    }
    if !cn0_db_hz.is_finite() {
        return Err(invalid("cn0_db_hz", cn0_db_hz, "finite"));
    }
    let cn0 = 10f64.powf(cn0_db_hz / 10.0);
    let (b, t, w2) = (
        dll_bandwidth_hz,
        t_sub_s,
        SSS_BANDWIDTH_HZ * SSS_BANDWIDTH_HZ,
    );
    let ga = g_alpha(t_eml)?;
    let var = match discriminator {
        DllDiscriminator::Coherent => b * ga / (8.0 * (1.0 - 2.0 * bt) * w2 * cn0),
        DllDiscriminator::DotProduct => {
            b * ga * (1.0 + 1.0 / (2.0 * t * cn0)) / (16.0 * (1.0 - 2.0 * bt) * w2 * cn0)
        }
        DllDiscriminator::EarlyMinusLatePower => {
            let gb = (1.0 + sinc(t_eml)) * ga / sinc(t_eml / 2.0).powi(2);
            b * (gb / cn0 + 4.0 * t * ga) / (64.0 * (1.0 - 2.0 * bt) * t * w2 * cn0)
        }
    };
    Ok(var.sqrt())
}

/// Where the CRS are read for the timing correction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CrsTimingInput {
    /// Physical cell identity.
    pub cell_id: u16,
    /// Resource blocks demodulated (at most the FFT's and the MIB's).
    pub n_rb: usize,
    /// Cyclic prefix.
    pub cp: CyclicPrefix,
    /// Frame start estimate from the SSS loop, seconds from stream sample 0.
    pub frame_start_s: f64,
    /// Carrier offset removed before demodulation, Hz.
    pub doppler_hz: f64,
}

/// The CRS timing correction `tau` of chapter Section 6.2.4: the first-peak TOA of the port-0
/// CRS in slot 0 of the frame at `frame_start_s` (symbols 0 and `N_symb - 3`), minus that
/// frame start; seconds. `samples` starts at stream sample `offset`, rate `fft_size * 15 kHz`.
pub fn crs_delay_s(
    samples: &[Complex32],
    offset: usize,
    fft_size: usize,
    input: &CrsTimingInput,
) -> Result<f64, LteError> {
    let ofdm = Ofdm::new(fft_size, input.n_rb, input.cp)?;
    let fs = ofdm.sample_rate_hz();
    let n0 = (input.frame_start_s * fs).round() as i64;
    let n_symb = input.cp.symbols_per_slot();
    let mut symbols = Vec::with_capacity(2);
    for l in [0, n_symb - 3] {
        let start = n0 + ofdm.useful_offset_in_slot(l) as i64 - offset as i64;
        if start < 0 || start as usize + fft_size > samples.len() {
            return Err(LteError::NotEnoughSamples {
                stage: "CRS timing",
                needed: (start.max(0) as usize) + fft_size,
                got: samples.len(),
            });
        }
        let s = start as usize;
        let wiped = mix(&samples[s..s + fft_size], -input.doppler_hz, fs);
        symbols.push(GridSymbol {
            index: SymbolIndex { slot: 0, l },
            values: ofdm.demodulate_symbol(&wiped)?,
        });
    }
    let toa = first_peak_toa(
        &symbols,
        0,
        input.cell_id,
        input.n_rb,
        input.cp,
        &FirstPeakConfig::default(),
    )?;
    Ok(n0 as f64 / fs + toa - input.frame_start_s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn g_alpha_at_one_chip_is_pi_squared_over_four() {
        // t = 1: sinc(1) = 0, sinc(1/2) = 2/pi, cos(pi/2) = 0, so g = 1 / (2/pi)^2.
        let g = g_alpha(1.0).unwrap();
        assert!(
            (g - std::f64::consts::PI.powi(2) / 4.0).abs() < 1e-12,
            "{g}"
        );
        assert!(g_alpha(0.0).is_err() && g_alpha(2.5).is_err());
    }

    #[test]
    fn eq41_by_hand() {
        // C/N0 = 40 dB-Hz, B = 0.05 Hz, T = 10 ms, t = 1:
        // var = 0.05 * 2.4674 * (1 + 1/200) / (16 * 0.999 * 945e3^2 * 1e4) = 8.693e-19 s^2.
        let s = dot_product_dll_sigma_s(40.0, 0.05, 1.0, 0.01).unwrap();
        let var = 0.05 * std::f64::consts::PI.powi(2) / 4.0 * 1.005
            / (16.0 * 0.999 * 945e3f64.powi(2) * 1e4);
        assert!((s - var.sqrt()).abs() < 1e-15, "{s}");
        assert!(
            (s * SPEED_OF_LIGHT_M_S - 0.2795).abs() < 1e-3,
            "{}",
            s * 3e8
        );
        assert!(dot_product_dll_sigma_s(40.0, 60.0, 1.0, 0.01).is_err());
        assert!(dot_product_dll_sigma_s(f64::NAN, 0.05, 1.0, 0.01).is_err());
    }

    #[test]
    fn cn0_from_powers() {
        // Prompt SNR (P - N) / N = 100 over 10 ms: 20 dB + 20 dB-Hz.
        assert!((cn0_db_hz(101.0, 1.0, 0.01) - 40.0).abs() < 1e-9);
        assert_eq!(cn0_db_hz(0.5, 1.0, 0.01), CN0_FLOOR_DB_HZ);
        assert_eq!(cn0_db_hz(1.0, 0.0, 0.01), CN0_FLOOR_DB_HZ);
    }
}
