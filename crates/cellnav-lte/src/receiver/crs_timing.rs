//! Timing information extraction from the CRS (chapter Section 6.2.4, Figure 40): the channel
//! frequency response on the CRS subcarriers, `H(k) = S*(k) R(k)` (chapter eq. (24)), its
//! inverse transform, the channel impulse response `h(n) = IFFT{H(k)}` (chapter eq. (25)), and
//! the time of arrival as the first peak of `|h|^2` above a threshold relative to the strongest
//! peak (the "first peak detection approach" of that section).
//!
//! The CRS comb skips the DC subcarrier, so the pilots are not exactly uniform in frequency;
//! the IFFT of eq. (25) is therefore evaluated directly as `h(tau) = sum_k H(k) e^{j 2 pi f_k
//! tau}` on a fine delay grid (the same as a zero-padded IFFT, but exact across DC). Delays are
//! relative to the start of the FFT window; one comb (pilots 6 subcarriers = 90 kHz apart)
//! repeats every 11.1 us, which bounds the usable delay span.

use crate::channel_estimate::GridSymbol;
use crate::crs::crs_elements;
use crate::error::{LteError, invalid};
use crate::ofdm::{CyclicPrefix, SUBCARRIER_SPACING_HZ};
use num_complex::{Complex32, Complex64};

/// One CFR sample: subcarrier frequency relative to the carrier, and `H`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CfrSample {
    /// Subcarrier frequency (Hz), DC excluded.
    pub freq_hz: f64,
    /// Channel estimate `S*(k) R(k)`.
    pub h: Complex32,
}

/// Frequency of grid subcarrier `k` in a grid of `n_rb` resource blocks (TS 36.211 §6.12).
pub fn subcarrier_freq_hz(k: usize, n_rb: usize) -> f64 {
    let half = 6 * n_rb as i64;
    let k = k as i64;
    let idx = if k < half { k - half } else { k - half + 1 };
    idx as f64 * SUBCARRIER_SPACING_HZ
}

/// Chapter eq. (24) on the CRS of `port` in one demodulated symbol.
pub fn crs_cfr(
    symbol: &GridSymbol,
    port: usize,
    cell_id: u16,
    n_rb: usize,
    cp: CyclicPrefix,
) -> Result<Vec<CfrSample>, LteError> {
    if symbol.values.len() != 12 * n_rb {
        return Err(LteError::BadLength {
            field: "symbol values",
            got: symbol.values.len(),
            expected: 12 * n_rb,
        });
    }
    Ok(
        crs_elements(port, symbol.index.slot, symbol.index.l, cell_id, n_rb, cp)?
            .into_iter()
            .map(|e| CfrSample {
                freq_hz: subcarrier_freq_hz(e.k, n_rb),
                h: e.value.conj() * symbol.values[e.k],
            })
            .collect(),
    )
}

/// Chapter eq. (25) evaluated at the delays `delays_s`: `h(tau) = (1/K) sum H_k e^{j 2 pi f_k tau}`.
///
/// On a uniform delay grid (what [`first_peak_toa`] uses) each pilot's phasor is advanced by a
/// constant rotation from one delay to the next (one complex multiply instead of a sine and a
/// cosine; in f64 the recurrence drifts by ~1e-13 rad over a thousand steps).
pub fn cir(cfr: &[CfrSample], delays_s: &[f64]) -> Vec<Complex64> {
    let norm = 1.0 / cfr.len().max(1) as f64;
    let two_pi = 2.0 * std::f64::consts::PI;
    let step = match delays_s {
        [a, b, ..] => b - a,
        _ => 0.0,
    };
    let uniform = delays_s.len() > 2
        && delays_s
            .windows(2)
            .all(|w| ((w[1] - w[0]) - step).abs() <= 1e-9 * step.abs().max(1e-18));
    if !uniform {
        return delays_s
            .iter()
            .map(|&tau| {
                cfr.iter()
                    .map(|s| {
                        let ph = two_pi * s.freq_hz * tau;
                        Complex64::new(s.h.re as f64, s.h.im as f64)
                            * Complex64::new(ph.cos(), ph.sin())
                    })
                    .sum::<Complex64>()
                    * norm
            })
            .collect();
    }
    let mut out = vec![Complex64::new(0.0, 0.0); delays_s.len()];
    for s in cfr {
        let h = Complex64::new(s.h.re as f64, s.h.im as f64) * norm;
        let mut v = h * Complex64::from_polar(1.0, two_pi * s.freq_hz * delays_s[0]);
        let rot = Complex64::from_polar(1.0, two_pi * s.freq_hz * step);
        for o in out.iter_mut() {
            *o += v;
            v *= rot;
        }
    }
    out
}

/// First-peak search settings.
#[derive(Debug, Clone, PartialEq)]
pub struct FirstPeakConfig {
    /// Delays searched: `-span_s ..= span_s` around the window start (default 5 us, about the
    /// normal CP).
    pub span_s: f64,
    /// Grid step (default 10 ns).
    pub step_s: f64,
    /// A peak counts when its power is at least this fraction of the strongest (default 0.25,
    /// -6 dB: below the main lobe, above the -13 dB sidelobes of a flat band).
    pub relative_threshold: f64,
}

impl Default for FirstPeakConfig {
    fn default() -> Self {
        Self {
            span_s: 5e-6,
            step_s: 10e-9,
            relative_threshold: 0.25,
        }
    }
}

/// Time of arrival: the earliest local maximum of the non-coherently summed `|h(tau)|^2` of the
/// given symbols' CRS (port `port`) whose power reaches `relative_threshold` of the strongest,
/// refined by a parabola through the three grid points around it. Seconds, relative to the FFT
/// window start.
pub fn first_peak_toa(
    symbols: &[GridSymbol],
    port: usize,
    cell_id: u16,
    n_rb: usize,
    cp: CyclicPrefix,
    cfg: &FirstPeakConfig,
) -> Result<f64, LteError> {
    if !(cfg.step_s > 0.0 && cfg.span_s > cfg.step_s) {
        return Err(invalid(
            "first-peak grid",
            format!("span {} step {}", cfg.span_s, cfg.step_s),
            "span > step > 0",
        ));
    }
    let n = (2.0 * cfg.span_s / cfg.step_s).round() as usize + 1;
    let delays: Vec<f64> = (0..n)
        .map(|i| -cfg.span_s + i as f64 * cfg.step_s)
        .collect();
    let mut power = vec![0.0f64; n];
    let mut used = 0;
    for s in symbols {
        let cfr = crs_cfr(s, port, cell_id, n_rb, cp)?;
        if cfr.is_empty() {
            continue;
        }
        used += 1;
        for (p, h) in power.iter_mut().zip(cir(&cfr, &delays)) {
            *p += h.norm_sqr();
        }
    }
    if used == 0 {
        return Err(invalid(
            "symbols",
            symbols.len(),
            "at least one symbol carrying CRS of the port",
        ));
    }
    let max = power.iter().copied().fold(0.0, f64::max);
    let thr = cfg.relative_threshold * max;
    let i = (1..n - 1)
        .find(|&i| power[i] >= thr && power[i] >= power[i - 1] && power[i] >= power[i + 1])
        .ok_or(LteError::NoCellDetected {
            signal: "CRS first peak",
            metric: max,
            threshold: thr,
        })?;
    let (a, b, c) = (power[i - 1], power[i], power[i + 1]);
    let den = a - 2.0 * b + c;
    let frac = if den.abs() > 0.0 {
        0.5 * (a - c) / den
    } else {
        0.0
    };
    Ok(delays[i] + frac.clamp(-0.5, 0.5) * cfg.step_s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::SymbolIndex;

    /// A CRS symbol through a multipath channel `sum a_i exp(-j 2 pi f tau_i)`.
    fn symbol(paths: &[(f64, f64)], cell: u16, n_rb: usize, l: usize) -> GridSymbol {
        let mut v = vec![Complex32::new(0.0, 0.0); 12 * n_rb];
        for e in crs_elements(0, 0, l, cell, n_rb, CyclicPrefix::Normal).unwrap() {
            let f = subcarrier_freq_hz(e.k, n_rb);
            let h: Complex64 = paths
                .iter()
                .map(|&(a, tau)| Complex64::from_polar(a, -2.0 * std::f64::consts::PI * f * tau))
                .sum();
            v[e.k] = e.value * Complex32::new(h.re as f32, h.im as f32);
        }
        GridSymbol {
            index: SymbolIndex { slot: 0, l },
            values: v,
        }
    }

    #[test]
    fn frequencies_skip_dc() {
        assert_eq!(subcarrier_freq_hz(35, 6), -15e3);
        assert_eq!(subcarrier_freq_hz(36, 6), 15e3);
        assert_eq!(subcarrier_freq_hz(0, 50), -300.0 * 15e3);
    }

    #[test]
    fn single_path_delay_is_recovered() {
        let s = [
            symbol(&[(1.0, 0.437e-6)], 150, 50, 0),
            symbol(&[(1.0, 0.437e-6)], 150, 50, 4),
        ];
        let toa = first_peak_toa(
            &s,
            0,
            150,
            50,
            CyclicPrefix::Normal,
            &FirstPeakConfig::default(),
        )
        .unwrap();
        assert!((toa - 0.437e-6).abs() < 2e-9, "{toa}");
        // The CIR of one path has unit peak at its delay (|S|^2 = 1, normalised sum).
        let cfr = crs_cfr(&s[0], 0, 150, 50, CyclicPrefix::Normal).unwrap();
        assert!((cir(&cfr, &[0.437e-6])[0].norm() - 1.0).abs() < 1e-4);
    }

    #[test]
    fn first_peak_beats_a_stronger_later_reflection() {
        // Direct path 0.8 us at amplitude 0.6 (-4.4 dB), reflection 1.6 us at full: the strongest peak
        // is the reflection, the first peak the direct path (9 MHz of CRS resolves 0.8 us).
        let paths = [(0.6, 0.8e-6), (1.0, 1.6e-6)];
        let s = [symbol(&paths, 7, 50, 0), symbol(&paths, 7, 50, 4)];
        let toa = first_peak_toa(
            &s,
            0,
            7,
            50,
            CyclicPrefix::Normal,
            &FirstPeakConfig::default(),
        )
        .unwrap();
        assert!((toa - 0.8e-6).abs() < 20e-9, "{toa}");
        let strict = FirstPeakConfig {
            relative_threshold: 0.5,
            ..Default::default()
        };
        let toa = first_peak_toa(&s, 0, 7, 50, CyclicPrefix::Normal, &strict).unwrap();
        assert!((toa - 1.6e-6).abs() < 20e-9, "{toa}");
    }

    #[test]
    fn uniform_grid_recurrence_matches_direct_evaluation() {
        let s = symbol(&[(1.0, 0.3e-6), (0.5, 1.1e-6)], 42, 100, 0);
        let cfr = crs_cfr(&s, 0, 42, 100, CyclicPrefix::Normal).unwrap();
        let grid: Vec<f64> = (0..1001).map(|i| -5e-6 + i as f64 * 10e-9).collect();
        let fast = cir(&cfr, &grid);
        for (i, &tau) in grid.iter().enumerate().step_by(97) {
            // A one-element call takes the direct path.
            let direct = cir(&cfr, &[tau])[0];
            assert!(
                (fast[i] - direct).norm() < 1e-9,
                "{i}: {} vs {}",
                fast[i],
                direct
            );
        }
    }

    #[test]
    fn rejects_bad_input() {
        let s = [symbol(&[(1.0, 0.0)], 1, 6, 0)];
        let bad = FirstPeakConfig {
            step_s: 0.0,
            ..Default::default()
        };
        assert!(first_peak_toa(&s, 0, 1, 6, CyclicPrefix::Normal, &bad).is_err());
        // Port 2 has no CRS on symbol 0.
        assert!(
            first_peak_toa(
                &s,
                2,
                1,
                6,
                CyclicPrefix::Normal,
                &FirstPeakConfig::default()
            )
            .is_err()
        );
        assert!(crs_cfr(&s[0], 0, 1, 50, CyclicPrefix::Normal).is_err());
    }
}
