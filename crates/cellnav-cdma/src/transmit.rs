//! Complex baseband synthesis of one BTS's forward link as a receiver samples it (for
//! simulation), chapter Section 5.1.5-5.1.6 and TIA/EIA-95-B §7.1.3.1.
//!
//! Each chip `n` of BTS time (counted from the BTS's zero-offset code start, so the BTS sends
//! short code chip `n - 64 PN`) carries the sum of the Pilot (Walsh 0, all-zero data), Sync
//! (Walsh 32, one symbol per 256 chips) and Paging (Walsh 1..=7, one symbol per 64 chips)
//! channels, each `sqrt(power fraction) (1 - 2 (w XOR d))`, QPSK spread by the I and Q short
//! codes (the same data on I and Q, chapter Figure 4), and shaped by the Table 3 FIR
//! (`cellnav_dsp::pulse_shape::cdma_pulse`: the taps as a band-limited continuous pulse,
//! group delay removed, scaled so a white chip stream has unit average power). Channel
//! symbols are indexed from chip 0 of the BTS's own code period and repeat cyclically.
//!
//! The received sample `m` (time `t_m = m / f_s`) follows chapter eq. (5):
//! `r[m] = sqrt(C / 2) [c'_I(u) - j c'_Q(u)] e^{j theta(t_m)}` with code time
//! `u = t_m R_c (1 + nu) - tau_0` chips (delay `tau_0` at `t = 0`, code Doppler
//! `nu = f_D / f_c`) and `theta(t) = theta_0 + 2 pi f_D t`.

use num_complex::Complex;

use cellnav_dsp::pulse_shape::{CDMA_PULSE_HALF_WIDTH_CHIPS, cdma_pulse};

use crate::error::{CdmaError, invalid};
use crate::paging_channel::PAGING_CHIPS_PER_SYMBOL;
use crate::short_code::{CHIP_RATE_HZ, ShortCode, pn_offset_chips};
use crate::sync_channel::SYNC_CHIPS_PER_SYMBOL;
use crate::walsh::{PILOT_WALSH, SYNC_WALSH, walsh_chip};

/// One BTS's forward-link channels.
#[derive(Debug, Clone, PartialEq)]
pub struct ForwardLink<'a> {
    /// Pilot PN offset (0..=511).
    pub pn_offset: u16,
    /// Pilot share of the BTS power (0..=1).
    pub pilot_fraction: f64,
    /// Sync Channel share.
    pub sync_fraction: f64,
    /// Paging Channel share.
    pub paging_fraction: f64,
    /// Walsh function of the Paging Channel (1..=7).
    pub paging_walsh: u8,
    /// Sync Channel modulation symbols (bits), one per 256 chips; empty sends zeros.
    pub sync_symbols: &'a [u8],
    /// Paging Channel modulation symbols (bits, already scrambled), one per 64 chips.
    pub paging_symbols: &'a [u8],
}

impl ForwardLink<'static> {
    /// The Pilot alone (all the power on Walsh 0, no Sync or Paging Channel): what the
    /// acquisition's replica and the tracking checks need.
    pub fn pilot_only(pn_offset: u16) -> Self {
        Self {
            pn_offset,
            pilot_fraction: 1.0,
            sync_fraction: 0.0,
            paging_fraction: 0.0,
            paging_walsh: 1,
            sync_symbols: &[],
            paging_symbols: &[],
        }
    }
}

/// How the receiver sees the BTS.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReceivedTiming {
    /// Sample rate, at least 2 samples per chip.
    pub sample_rate_hz: f64,
    /// Code delay `tau_0` at the first sample, in chips (beyond the PN offset).
    pub code_delay_chips: f64,
    /// Carrier Doppler `f_D`, Hz.
    pub doppler_hz: f64,
    /// Code Doppler `f_D / f_c` (0 to ignore).
    pub code_doppler_ratio: f64,
    /// Carrier phase `theta_0` at the first sample, rad.
    pub carrier_phase_rad: f64,
    /// Received total power `C` (sample units squared).
    pub power: f64,
}

/// Table steps per chip of [`Pulse`] (read linearly between steps: the error of a chord
/// over 1/1024 chip is about 2e-6 of the peak).
const PULSE_TABLE_STEPS_PER_CHIP: f64 = 1024.0;

/// The shaped pulse `p(v)` (`cellnav_dsp::pulse_shape::cdma_pulse`: band-limited, unit
/// average power), `v` in chips around its centre, tabulated finely for speed.
#[derive(Debug, Clone)]
pub(crate) struct Pulse {
    table: Vec<f64>,
    pub(crate) half_width_chips: f64,
}

impl Pulse {
    fn new() -> Self {
        let hw = CDMA_PULSE_HALF_WIDTH_CHIPS;
        let n = (2.0 * hw * PULSE_TABLE_STEPS_PER_CHIP).ceil() as usize + 2;
        let table = (0..n)
            .map(|i| cdma_pulse(i as f64 / PULSE_TABLE_STEPS_PER_CHIP - hw))
            .collect();
        Self {
            table,
            half_width_chips: hw,
        }
    }

    /// The one table of the process (built on first use).
    pub(crate) fn shared() -> &'static Self {
        static PULSE: std::sync::OnceLock<Pulse> = std::sync::OnceLock::new();
        PULSE.get_or_init(Self::new)
    }

    pub(crate) fn at(&self, v: f64) -> f64 {
        let x = (v + self.half_width_chips) * PULSE_TABLE_STEPS_PER_CHIP;
        if !(0.0..=(self.table.len() - 2) as f64).contains(&x) {
            return 0.0;
        }
        let k = x.floor() as usize;
        let f = x - k as f64;
        self.table[k] * (1.0 - f) + self.table[k + 1] * f
    }
}

fn check_fraction(name: &'static str, v: f64) -> Result<f64, CdmaError> {
    if !(0.0..=1.0).contains(&v) {
        return Err(invalid(name, v, "a power fraction in 0..=1"));
    }
    Ok(v.sqrt())
}

/// The complex chip value (before pulse shaping) of BTS chip `n`.
fn chip_value(
    code: &ShortCode,
    link: &ForwardLink<'_>,
    gains: [f64; 3],
    n: i64,
    pn_delay: i64,
) -> Complex<f64> {
    let local = (n - pn_delay).rem_euclid(1 << 40) as u64;
    let sym = |s: &[u8], per: usize| -> u8 {
        if s.is_empty() {
            0
        } else {
            s[((local / per as u64) % s.len() as u64) as usize]
        }
    };
    let j = (local % 64) as usize;
    let bip = |b: u8| 1.0 - 2.0 * f64::from(b);
    let data = gains[0] * bip(walsh_chip(PILOT_WALSH, j))
        + gains[1] * bip(walsh_chip(SYNC_WALSH, j) ^ sym(link.sync_symbols, SYNC_CHIPS_PER_SYMBOL))
        + gains[2]
            * bip(walsh_chip(link.paging_walsh, j)
                ^ sym(link.paging_symbols, PAGING_CHIPS_PER_SYMBOL));
    let (ci, cq) = code.chip((n - pn_delay).rem_euclid(1 << 40) as u64);
    // Chapter eq. (5): c'_I - j c'_Q.
    Complex::new(data * bip(ci), -data * bip(cq))
}

/// `n_samples` received samples of one BTS (no noise).
pub fn synthesize(
    code: &ShortCode,
    link: &ForwardLink<'_>,
    timing: &ReceivedTiming,
    n_samples: usize,
) -> Result<Vec<Complex<f32>>, CdmaError> {
    let fs = timing.sample_rate_hz;
    if !fs.is_finite() || fs < 2.0 * CHIP_RATE_HZ {
        return Err(invalid(
            "sample_rate_hz",
            fs,
            "at least 2 samples per chip (2.4576 MHz)",
        ));
    }
    for (name, v) in [
        ("code_delay_chips", timing.code_delay_chips),
        ("doppler_hz", timing.doppler_hz),
        ("code_doppler_ratio", timing.code_doppler_ratio),
        ("carrier_phase_rad", timing.carrier_phase_rad),
    ] {
        if !v.is_finite() {
            return Err(invalid(name, v, "must be finite"));
        }
    }
    if !(timing.power.is_finite() && timing.power >= 0.0) {
        return Err(invalid("power", timing.power, "finite and non-negative"));
    }
    if !(1..=7).contains(&link.paging_walsh) {
        return Err(invalid("paging_walsh", link.paging_walsh, "1..=7"));
    }
    let gains = [
        check_fraction("pilot_fraction", link.pilot_fraction)?,
        check_fraction("sync_fraction", link.sync_fraction)?,
        check_fraction("paging_fraction", link.paging_fraction)?,
    ];
    let pn_delay = pn_offset_chips(link.pn_offset)? as i64;
    let pulse = Pulse::shared();
    let amp = (timing.power / 2.0).sqrt();
    let chips_per_sample = CHIP_RATE_HZ * (1.0 + timing.code_doppler_ratio) / fs;
    let u0 = -timing.code_delay_chips;
    let reach = pulse.half_width_chips.ceil() as i64 + 1;
    let first = u0.floor() as i64 - reach;
    let last = (u0 + chips_per_sample * n_samples as f64).ceil() as i64 + reach;
    let chips: Vec<Complex<f64>> = (first..=last)
        .map(|n| chip_value(code, link, gains, n, pn_delay))
        .collect();
    let w = 2.0 * std::f64::consts::PI * timing.doppler_hz / fs;
    Ok((0..n_samples)
        .map(|m| {
            let u = u0 + chips_per_sample * m as f64;
            let lo = (u - pulse.half_width_chips).ceil() as i64;
            let hi = (u + pulse.half_width_chips).floor() as i64;
            let mut s = Complex::new(0.0, 0.0);
            for n in lo..=hi {
                s += chips[(n - first) as usize] * pulse.at(u - n as f64);
            }
            let rot = Complex::from_polar(amp, timing.carrier_phase_rad + w * m as f64);
            let v = s * rot;
            Complex::new(v.re as f32, v.im as f32)
        })
        .collect())
}

/// Adds complex white Gaussian noise for a carrier-to-noise density `cn0_db_hz` relative to
/// `reference_power` (e.g. the pilot's `C`): per-sample variance `C f_s / (C/N0)` split equally
/// between I and Q (chapter Section 5.1.6: `N0 / (2 T_s)` each). `std_normal` draws N(0, 1).
pub fn add_awgn(
    samples: &mut [Complex<f32>],
    reference_power: f64,
    cn0_db_hz: f64,
    sample_rate_hz: f64,
    mut std_normal: impl FnMut() -> f64,
) -> Result<f64, CdmaError> {
    if !(cn0_db_hz.is_finite() && reference_power > 0.0 && sample_rate_hz > 0.0) {
        return Err(invalid(
            "cn0_db_hz",
            cn0_db_hz,
            "finite, with positive power and rate",
        ));
    }
    let n0 = reference_power / 10f64.powf(cn0_db_hz / 10.0);
    let sigma = (n0 * sample_rate_hz / 2.0).sqrt();
    for s in samples.iter_mut() {
        s.re += (sigma * std_normal()) as f32;
        s.im += (sigma * std_normal()) as f32;
    }
    Ok(n0)
}

#[cfg(test)]
mod tests;
