//! Carrier-frequency-offset tools: mixing, the cyclic-prefix (van de Beek) estimator of chapter
//! Section 6.2.1 and a split-correlation estimator on a known symbol.
//!
//! Sign convention: a received signal `r(n) = s(n) exp(j 2 pi f n / f_s)` has offset `+f`;
//! [`mix`] with `-f` removes it. With this convention the CP correlation
//! `sum r(n) r*(n + N_c) = |s|^2 exp(-j 2 pi f N_c T_s)`, so the chapter's estimator reads
//! `f = -arg{sum_{n in CP} r(n) r*(n + N_c)} / (2 pi N_c T_s)`, unambiguous within
//! `+-1 / (2 N_c T_s) = +-7.5 kHz`.

use crate::frame::{FrameTiming, SLOTS_PER_FRAME, SymbolIndex};
use num_complex::{Complex32, Complex64};

/// `samples[n] * exp(j 2 pi freq_hz n / sample_rate_hz)` (phase accumulated in `f64`).
pub fn mix(samples: &[Complex32], freq_hz: f64, sample_rate_hz: f64) -> Vec<Complex32> {
    let w = 2.0 * std::f64::consts::PI * freq_hz / sample_rate_hz;
    samples
        .iter()
        .enumerate()
        .map(|(n, s)| {
            // Reduce the phase exactly from the integer index to keep f64 precision.
            let ph = (w * n as f64).rem_euclid(2.0 * std::f64::consts::PI);
            s * Complex32::new(ph.cos() as f32, ph.sin() as f32)
        })
        .collect()
}

/// Van de Beek CP estimate of the fractional CFO (Hz, within `+-f_s / (2 N_c)`) over every
/// OFDM symbol of the frames whose start is `frame_start` (may be negative: symbols outside the
/// buffer are skipped). Returns `None` when no full symbol is inside the buffer or the
/// correlation is zero.
pub fn cp_cfo_estimate(
    samples: &[Complex32],
    frame_start: i64,
    timing: &FrameTiming,
    sample_rate_hz: f64,
) -> Option<f64> {
    let n = timing.fft_size();
    let frame_len = timing.frame_len() as i64;
    let n_symb = timing.cyclic_prefix().symbols_per_slot();
    let mut acc = Complex64::new(0.0, 0.0);
    let mut used = 0usize;
    // Frames overlapping the buffer.
    let first = (-frame_start).div_euclid(frame_len) - 1;
    let last = (samples.len() as i64 - frame_start).div_euclid(frame_len) + 1;
    for f in first..=last {
        for slot in 0..SLOTS_PER_FRAME {
            for l in 0..n_symb {
                let s = SymbolIndex { slot, l };
                let start = frame_start + f * frame_len + timing.symbol_start(s) as i64;
                let cp = timing.cp_len(l);
                if start < 0 || start as usize + cp + n > samples.len() {
                    continue;
                }
                let st = start as usize;
                for i in st..st + cp {
                    let a = samples[i];
                    let b = samples[i + n];
                    acc += Complex64::new(a.re as f64, a.im as f64)
                        * Complex64::new(b.re as f64, -b.im as f64);
                }
                used += 1;
            }
        }
    }
    if used == 0 || acc.norm() == 0.0 {
        return None;
    }
    Some(-acc.arg() * sample_rate_hz / (2.0 * std::f64::consts::PI * n as f64))
}

/// CFO (Hz) from the phase advance between the two halves of a matched correlation of
/// `received` with the known `reference` (same length): unambiguous within
/// `+-f_s / len`. `None` if either half correlates to zero.
pub fn split_correlation_cfo(
    received: &[Complex32],
    reference: &[Complex32],
    sample_rate_hz: f64,
) -> Option<f64> {
    let len = received.len().min(reference.len());
    let half = len / 2;
    if half == 0 {
        return None;
    }
    let corr = |a: usize, b: usize| -> Complex64 {
        (a..b)
            .map(|i| {
                let v = received[i] * reference[i].conj();
                Complex64::new(v.re as f64, v.im as f64)
            })
            .sum()
    };
    let (c1, c2) = (corr(0, half), corr(half, 2 * half));
    let z = c2 * c1.conj();
    if z.norm() == 0.0 {
        return None;
    }
    Some(z.arg() * sample_rate_hz / (2.0 * std::f64::consts::PI * half as f64))
}

/// Wraps `f` into `[-period/2, period/2)`.
pub fn wrap_hz(f: f64, period_hz: f64) -> f64 {
    (f + period_hz / 2.0).rem_euclid(period_hz) - period_hz / 2.0
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)] // index loops mirror the standard's formulas
mod tests {
    use super::*;
    use crate::ofdm::CyclicPrefix;
    use crate::transmitter::{CellConfig, build_frame, modulate_frame};

    fn frame(cp: CyclicPrefix) -> Vec<Complex32> {
        let cfg = CellConfig::fdd_1_4_mhz(42, cp, 1).unwrap();
        let g = build_frame(&cfg, 0).unwrap();
        modulate_frame(&g, 6, 128, cp).unwrap().remove(0)
    }

    #[test]
    fn cp_estimator_recovers_fractional_offsets() {
        for cp in [CyclicPrefix::Normal, CyclicPrefix::Extended] {
            let x = frame(cp);
            let t = FrameTiming::new(128, cp).unwrap();
            for f in [-7000.0, -1234.5, 0.0, 333.0, 6900.0] {
                let y = mix(&x, f, 1.92e6);
                let est = cp_cfo_estimate(&y, 0, &t, 1.92e6).unwrap();
                assert!((est - f).abs() < 1.0, "{cp:?} f {f} est {est}");
            }
            // Aliasing: 15 kHz + 1 kHz looks like 1 kHz.
            let est = cp_cfo_estimate(&mix(&x, 16_000.0, 1.92e6), 0, &t, 1.92e6).unwrap();
            assert!((est - 1000.0).abs() < 1.0);
        }
    }

    #[test]
    fn split_correlation_and_wrap() {
        let reference: Vec<Complex32> = (0..128)
            .map(|i| Complex32::from_polar(1.0, (i * i) as f32 * 0.1))
            .collect();
        let rx = mix(&reference, 4321.0, 1.92e6);
        let est = split_correlation_cfo(&rx, &reference, 1.92e6).unwrap();
        assert!((est - 4321.0).abs() < 0.5, "{est}");
        assert!((wrap_hz(8000.0, 15000.0) + 7000.0).abs() < 1e-9);
        assert!((wrap_hz(-7000.0, 15000.0) + 7000.0).abs() < 1e-9);
        assert!(split_correlation_cfo(&[], &[], 1.0).is_none());
        assert!(
            cp_cfo_estimate(
                &[Complex32::new(0.0, 0.0); 10],
                0,
                &FrameTiming::new(128, CyclicPrefix::Normal).unwrap(),
                1.92e6
            )
            .is_none()
        );
    }
}
