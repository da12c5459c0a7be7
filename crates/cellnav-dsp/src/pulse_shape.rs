//! The cdma2000 forward-link pulse-shaping filter and the autocorrelation of the pulse-shaped
//! short code.
//!
//! Chapter Table 3 (from 3GPP2 C.S0002-E §3.1.3.1.10 / TIA/EIA-95-B §7.1.3.1.10) gives the 48
//! taps `h[m']`, spaced `T_c / 4`. The short code's chip autocorrelation is a Kronecker delta up
//! to a `-1/N` floor (an m-sequence of length `N = 2^15`), so the autocorrelation of the
//! pulse-shaped code is the normalised autocorrelation of `h` itself: 95 values of `tau` spaced
//! `T_c / 4` (chapter Section 5.3.1, "Since the FIR ... is defined over only 48 values of k,
//! the autocorrelation function R_c(tau) will be defined over 95 values"). Between grid points it
//! is interpolated with a cubic (Catmull-Rom) spline, whose derivative gives `R_c'`.

/// Taps `h[0..=23]` of chapter Table 3; the filter is symmetric, `h[47 - m] = h[m]`.
const CDMA_FIR_HALF: [f64; 24] = [
    -0.02528832,
    -0.03416793,
    -0.03575232,
    -0.01673370,
    0.02160251,
    0.06493849,
    0.09100214,
    0.08189497,
    0.03707116,
    -0.02199807,
    -0.06071628,
    -0.05117866,
    0.00787453,
    0.08436873,
    0.12686931,
    0.09452834,
    -0.01283966,
    -0.14347703,
    -0.21182909,
    -0.14051313,
    0.09460192,
    0.44138714,
    0.78587564,
    1.0,
];

/// Number of taps of the cdma2000 pulse-shaping filter.
pub const CDMA_FIR_TAPS: usize = 48;

/// Samples per chip of the tabulated filter (taps spaced `T_c / 4`).
pub const CDMA_FIR_SAMPLES_PER_CHIP: usize = 4;

/// The 48 taps of the cdma2000 pulse-shaping filter (chapter Table 3).
pub fn cdma_pulse_shape_fir() -> [f64; CDMA_FIR_TAPS] {
    let mut h = [0.0; CDMA_FIR_TAPS];
    for (m, &v) in CDMA_FIR_HALF.iter().enumerate() {
        h[m] = v;
        h[CDMA_FIR_TAPS - 1 - m] = v;
    }
    h
}

/// Half length, in taps, of the interpolation kernel that turns the tabulated taps into a
/// continuous pulse.
pub const CDMA_PULSE_KERNEL_HALF_TAPS: usize = 6;

/// Kaiser window parameter `beta` of the interpolation kernel.
pub const CDMA_PULSE_KAISER_BETA: f64 = 10.0;

/// Half width of the continuous pulse [`cdma_pulse`], chips: the taps span `+-47/8` chips
/// around the centre and the kernel reaches `CDMA_PULSE_KERNEL_HALF_TAPS / 4` chips beyond.
pub const CDMA_PULSE_HALF_WIDTH_CHIPS: f64 = (CDMA_FIR_TAPS - 1) as f64
    / (2 * CDMA_FIR_SAMPLES_PER_CHIP) as f64
    + CDMA_PULSE_KERNEL_HALF_TAPS as f64 / CDMA_FIR_SAMPLES_PER_CHIP as f64;

/// The modified Bessel function `I0(x)` by its power series (converges fast for `x <= 20`).
fn bessel_i0(x: f64) -> f64 {
    let q = x * x / 4.0;
    let (mut term, mut sum) = (1.0, 1.0);
    for k in 1..60 {
        term *= q / f64::from(k * k);
        sum += term;
        if term < 1e-17 * sum {
            break;
        }
    }
    sum
}

/// The interpolation kernel, `x` in taps: `sinc(x)` (cut off at half the tap rate, two chip
/// rates) under a Kaiser window of half length `a` = [`CDMA_PULSE_KERNEL_HALF_TAPS`]. It is 1
/// at 0 and 0 at the other integers, so the pulse passes through every tap.
fn kernel(x: f64) -> f64 {
    let a = CDMA_PULSE_KERNEL_HALF_TAPS as f64;
    if x.abs() >= a {
        return 0.0;
    }
    let window = bessel_i0(CDMA_PULSE_KAISER_BETA * (1.0 - (x / a).powi(2)).sqrt())
        / bessel_i0(CDMA_PULSE_KAISER_BETA);
    if x == 0.0 {
        return window;
    }
    let px = std::f64::consts::PI * x;
    px.sin() / px * window
}

/// The Table 3 taps as a continuous, band-limited pulse, unnormalised: the taps (spaced
/// `T_c / 4`, centred on `v = 0`) interpolated with [`kernel`].
fn cdma_pulse_raw(v_chips: f64) -> f64 {
    if !v_chips.is_finite() || v_chips.abs() > CDMA_PULSE_HALF_WIDTH_CHIPS {
        return 0.0;
    }
    let h = cdma_pulse_shape_fir();
    let x = v_chips * CDMA_FIR_SAMPLES_PER_CHIP as f64 + (CDMA_FIR_TAPS - 1) as f64 / 2.0;
    let a = CDMA_PULSE_KERNEL_HALF_TAPS as i64;
    let k = x.floor() as i64;
    ((k - a + 1)..=(k + a))
        .filter(|m| (0..CDMA_FIR_TAPS as i64).contains(m))
        .map(|m| h[m as usize] * kernel(x - m as f64))
        .sum()
}

/// The continuous cdma2000 baseband pulse `p(v)`, `v` in chips from its centre (group delay
/// removed), scaled so that a white +-1 chip stream shaped by it has unit average power.
///
/// Chapter Table 3 gives the filter only at `T_c / 4`; a transmitter's DAC and analogue
/// filters make the waveform between those instants band-limited. What a sampled receiver
/// needs from the continuous pulse is that the images of its passband (within 0.75 chip rate
/// of multiples of the 4-per-chip tap rate) are gone: otherwise the sampled correlation
/// depends on where the samples fall and a sampled early-minus-late discriminator is biased.
/// Reading the taps linearly between grid points (a triangle kernel) biased it by 0.0027 chip
/// (0.66 m); an 8-lobe Lanczos kernel by 0.00023 chip; the Kaiser-windowed sinc used here
/// (half length 6 taps, `beta` = 10, stopband from 3.25 chip rates) by less than 1e-5 chip at 4
/// samples per chip (test below). The pulse passes through every tap and reaches
/// [`CDMA_PULSE_HALF_WIDTH_CHIPS`] chips on either side.
pub fn cdma_pulse(v_chips: f64) -> f64 {
    static SCALE: std::sync::OnceLock<f64> = std::sync::OnceLock::new();
    let scale = *SCALE.get_or_init(|| {
        // Mean over the chip phase of sum_n p(v - n)^2.
        let phases = 64;
        let reach = CDMA_PULSE_HALF_WIDTH_CHIPS.ceil() as i64 + 1;
        let power = (0..phases)
            .map(|i| {
                let v = f64::from(i) / f64::from(phases);
                (-reach..=reach)
                    .map(|n| cdma_pulse_raw(v - n as f64).powi(2))
                    .sum::<f64>()
            })
            .sum::<f64>()
            / f64::from(phases);
        1.0 / power.sqrt()
    });
    scale * cdma_pulse_raw(v_chips)
}

/// Normalised autocorrelation `R_c(tau)` of the pulse-shaped cdma2000 short code, with `tau` in
/// chips. `R_c(0) = 1`; `R_c(tau) = 0` beyond the filter's support (`|tau| > 47/4` chips).
#[derive(Debug, Clone)]
pub struct CdmaAutocorrelation {
    /// `R_c` at lags `0, 1/4, 2/4, ... 47/4` chips (symmetric, so only `tau >= 0` is stored).
    lags: Vec<f64>,
}

impl Default for CdmaAutocorrelation {
    fn default() -> Self {
        Self::new()
    }
}

impl CdmaAutocorrelation {
    /// Computes the 95-point autocorrelation of the Table 3 filter.
    pub fn new() -> Self {
        let h = cdma_pulse_shape_fir();
        let energy: f64 = h.iter().map(|v| v * v).sum();
        let lags = (0..CDMA_FIR_TAPS)
            .map(|n| {
                let s: f64 = (0..CDMA_FIR_TAPS - n).map(|k| h[k] * h[k + n]).sum();
                s / energy
            })
            .collect();
        Self { lags }
    }

    /// The tabulated value at integer lag `n` (quarter chips), zero outside the support.
    fn at(&self, n: i64) -> f64 {
        let idx = n.unsigned_abs() as usize;
        self.lags.get(idx).copied().unwrap_or(0.0)
    }

    /// Catmull-Rom segment: value and derivative (per quarter chip) at fractional position `u`
    /// between grid points `n` and `n + 1`.
    fn spline(&self, tau_chips: f64) -> (f64, f64) {
        let x = tau_chips * CDMA_FIR_SAMPLES_PER_CHIP as f64;
        if !x.is_finite() || x.abs() > (CDMA_FIR_TAPS + 2) as f64 {
            return (0.0, 0.0);
        }
        let n = x.floor() as i64;
        let u = x - n as f64;
        let (p0, p1, p2, p3) = (self.at(n - 1), self.at(n), self.at(n + 1), self.at(n + 2));
        let a = -0.5 * p0 + 1.5 * p1 - 1.5 * p2 + 0.5 * p3;
        let b = p0 - 2.5 * p1 + 2.0 * p2 - 0.5 * p3;
        let c = -0.5 * p0 + 0.5 * p2;
        let value = ((a * u + b) * u + c) * u + p1;
        let slope = (3.0 * a * u + 2.0 * b) * u + c;
        (value, slope)
    }

    /// `R_c(tau)`, `tau` in chips. Non-finite input gives 0.
    pub fn value(&self, tau_chips: f64) -> f64 {
        self.spline(tau_chips).0
    }

    /// `dR_c/dtau` in 1/chip at `tau` chips.
    pub fn derivative_per_chip(&self, tau_chips: f64) -> f64 {
        self.spline(tau_chips).1 * CDMA_FIR_SAMPLES_PER_CHIP as f64
    }

    /// The 95 tabulated values at lags `-47/4 ..= 47/4` chips.
    pub fn table(&self) -> Vec<f64> {
        (-(CDMA_FIR_TAPS as i64 - 1)..CDMA_FIR_TAPS as i64)
            .map(|n| self.at(n))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn filter_is_symmetric_with_unit_centre_taps() {
        let h = cdma_pulse_shape_fir();
        assert_eq!(h[23], 1.0);
        assert_eq!(h[24], 1.0);
        assert_eq!(h[0], -0.02528832);
        assert_eq!(h[47], -0.02528832);
        for m in 0..CDMA_FIR_TAPS {
            assert_eq!(h[m], h[CDMA_FIR_TAPS - 1 - m]);
        }
    }

    #[test]
    fn autocorrelation_has_95_points_peak_one_and_is_symmetric() {
        let r = CdmaAutocorrelation::new();
        let t = r.table();
        assert_eq!(t.len(), 95);
        assert!((t[47] - 1.0).abs() < 1e-15);
        for k in 0..95 {
            assert_eq!(t[k], t[94 - k]);
            assert!(t[k] <= 1.0 + 1e-15);
        }
        // The spline passes through the grid points.
        for n in 0..48 {
            let tau = n as f64 / 4.0;
            assert!((r.value(tau) - t[47 + n]).abs() < 1e-12, "lag {n}");
        }
        assert_eq!(r.value(f64::NAN), 0.0);
        assert_eq!(r.value(100.0), 0.0);
    }

    #[test]
    fn derivative_matches_finite_difference_and_slope_is_negative_off_peak() {
        let r = CdmaAutocorrelation::new();
        for &tau in &[0.3, 0.6, 0.625, 0.9] {
            let d = 1e-6;
            let fd = (r.value(tau + d) - r.value(tau - d)) / (2.0 * d);
            assert!((r.derivative_per_chip(tau) - fd).abs() < 1e-6, "tau {tau}");
            assert!(r.derivative_per_chip(tau) < 0.0);
        }
    }

    #[test]
    fn continuous_pulse_passes_through_the_taps_is_symmetric_and_has_unit_power() {
        assert!((bessel_i0(1.0) - 1.266_065_877_752_008_4).abs() < 1e-14);
        let h = cdma_pulse_shape_fir();
        let scale = cdma_pulse(0.125) / h[24];
        for (m, &hm) in h.iter().enumerate() {
            let v = (m as f64 - 23.5) / 4.0;
            assert!((cdma_pulse(v) - scale * hm).abs() < 1e-12, "tap {m}");
            assert!((cdma_pulse(v) - cdma_pulse(-v)).abs() < 1e-12);
        }
        for &v in &[0.01, 0.3, 1.77, 5.0, 7.0] {
            assert!((cdma_pulse(v) - cdma_pulse(-v)).abs() < 1e-12, "{v}");
        }
        assert_eq!(cdma_pulse(CDMA_PULSE_HALF_WIDTH_CHIPS + 1e-9), 0.0);
        assert_eq!(cdma_pulse(f64::NAN), 0.0);
        assert!((CDMA_PULSE_HALF_WIDTH_CHIPS - 7.375).abs() < 1e-15);
        // Unit average power of shaped white chips at phases other than the ones used to scale.
        let power = (0..37)
            .map(|i| {
                let v = (f64::from(i) + 0.3) / 37.0;
                (-9..=9)
                    .map(|n| cdma_pulse(v - f64::from(n)).powi(2))
                    .sum::<f64>()
            })
            .sum::<f64>()
            / 37.0;
        assert!((power - 1.0).abs() < 1e-3, "{power}");
    }

    /// The point of the interpolation: the sampled correlation of the pulse with itself does
    /// not depend on where the samples fall. For an isolated pulse sampled at 4 per chip, the
    /// delay at which a sampled early-minus-late discriminator (spacing 1.25 chips) crosses
    /// zero, for several fractional sample phases: below 1e-5 chip (the 8-lobe Lanczos pulse
    /// measures 2.3e-4 chip here, the triangle-interpolated one 2.7e-3).
    #[test]
    fn sampled_discriminator_of_the_continuous_pulse_is_unbiased() {
        let (spc, half) = (4.0, 0.625);
        let disc = |frac: f64, eps: f64| -> f64 {
            (-40 * 4..40 * 4)
                .map(|m| {
                    let a = f64::from(m) / spc - frac;
                    cdma_pulse(a - eps) * (cdma_pulse(a + half) - cdma_pulse(a - half))
                })
                .sum()
        };
        for &frac in &[0.05, 0.1, 0.2, 0.3, 0.45, 0.7] {
            let d0 = disc(frac, 0.0);
            let slope = (disc(frac, 1e-4) - d0) / 1e-4;
            let zero = -d0 / slope;
            assert!(
                zero.abs() < 1e-5,
                "fraction {frac}: zero crossing at {zero:e} chip"
            );
        }
    }

    /// Independent check of the claim that the pulse-shaped code's autocorrelation is the
    /// filter's: shape a pseudo-random +-1 chip stream (an LFSR, 8191 chips, 4 samples per
    /// chip) with the FIR, correlate it with itself by brute force and compare.
    #[test]
    fn brute_force_autocorrelation_of_shaped_chips_matches_table() {
        let h = cdma_pulse_shape_fir();
        let chips = 8191usize;
        let mut state: u16 = 0x1ACE;
        let mut up = vec![0.0f64; chips * 4 + CDMA_FIR_TAPS];
        for c in 0..chips {
            // x^13 + x^4 + x^3 + x + 1 maximal-length LFSR.
            let bit = ((state >> 12) ^ (state >> 3) ^ (state >> 2) ^ state) & 1;
            state = ((state << 1) | bit) & 0x1FFF;
            up[4 * c] = if bit == 1 { 1.0 } else { -1.0 };
        }
        let shaped: Vec<f64> = (0..up.len())
            .map(|n| {
                (0..CDMA_FIR_TAPS)
                    .filter(|k| *k <= n)
                    .map(|k| h[k] * up[n - k])
                    .sum()
            })
            .collect();
        let corr = |lag: usize| -> f64 {
            (0..shaped.len() - lag)
                .map(|n| shaped[n] * shaped[n + lag])
                .sum::<f64>()
        };
        let r0 = corr(0);
        let table = CdmaAutocorrelation::new();
        for lag in 0..20 {
            let brute = corr(lag) / r0;
            let expected = table.value(lag as f64 / 4.0);
            assert!(
                (brute - expected).abs() < 0.03,
                "lag {lag}: {brute} vs {expected}"
            );
        }
    }
}
