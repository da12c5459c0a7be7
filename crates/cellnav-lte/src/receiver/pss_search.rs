//! PSS acquisition (chapter eqs. (20)-(21)): the circular correlation of the received signal
//! with the three time-domain PSS templates, computed as `IFFT{R(k) S*_PSS(k)}`, over a grid of
//! carrier-offset bins (each bin shifts the template, so one FFT of the signal serves all), with
//! the normalised metric `|c(m)|^2 / (E_t E_r(m))`; plus the exact FFT-domain decimation that
//! brings any input rate to the 1.92 Msps of acquisition.

use crate::acquisition::{ACQ_FFT, ACQ_RATE_HZ, CellSearchConfig};
use crate::cfo::mix;
use crate::error::LteError;
use crate::pss::pss_time_domain;
use num_complex::Complex32;
use rustfft::FftPlanner;

/// Exact decimation by `ratio` keeping the central `len / ratio` FFT bins.
pub(crate) fn decimate(samples: &[Complex32], ratio: usize) -> Vec<Complex32> {
    if ratio == 1 {
        return samples.to_vec();
    }
    let out_len = samples.len().div_ceil(ratio);
    let small = out_len.next_power_of_two();
    let big = small * ratio;
    let mut planner = FftPlanner::new();
    let mut buf = vec![Complex32::new(0.0, 0.0); big];
    buf[..samples.len()].copy_from_slice(samples);
    planner.plan_fft_forward(big).process(&mut buf);
    let mut s = vec![Complex32::new(0.0, 0.0); small];
    for i in 0..small / 2 {
        s[i] = buf[i];
        s[small - 1 - i] = buf[big - 1 - i];
    }
    planner.plan_fft_inverse(small).process(&mut s);
    let scale = 1.0 / big as f32;
    s.truncate(out_len);
    s.iter_mut().for_each(|v| *v *= scale);
    s
}

/// One PSS peak: root, coarse CFO, lag at 1.92 Msps, metric.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PssPeak {
    pub(crate) n_id_2: u8,
    pub(crate) cfo_hz: f64,
    pub(crate) lag: usize,
    pub(crate) metric: f64,
}

/// Chapter eq. (21) for every root and CFO bin; the best lag of each (root, bin).
#[cfg(test)]
pub(crate) fn pss_peaks(x: &[Complex32], cfg: &CellSearchConfig) -> Result<Vec<PssPeak>, LteError> {
    pss_peaks_for(x, cfg, &[0, 1, 2], &|_| false)
}

/// [`pss_peaks`] restricted to the roots `roots`, ignoring lags for which `excluded` holds
/// (the PSS of cells already known, when searching for a weaker neighbour).
pub(crate) fn pss_peaks_for(
    x: &[Complex32],
    cfg: &CellSearchConfig,
    roots: &[u8],
    excluded: &dyn Fn(usize) -> bool,
) -> Result<Vec<PssPeak>, LteError> {
    let n = ACQ_FFT;
    let l = (x.len() + n).next_power_of_two();
    let mut planner = FftPlanner::new();
    let fwd = planner.plan_fft_forward(l);
    let inv = planner.plan_fft_inverse(l);
    let mut xf = vec![Complex32::new(0.0, 0.0); l];
    xf[..x.len()].copy_from_slice(x);
    fwd.process(&mut xf);
    // Prefix sums of |x|^2 for the window energy E_r(m).
    let mut cum = vec![0.0f64; x.len() + 1];
    for (i, v) in x.iter().enumerate() {
        cum[i + 1] = cum[i] + v.norm_sqr() as f64;
    }
    let lags = x.len() - n + 1;
    let n_bins = (cfg.max_cfo_hz / cfg.cfo_step_hz).floor() as i64;
    let mut peaks = Vec::new();
    // One correlation buffer and one FFT scratch for every (root, bin).
    let mut tf = vec![Complex32::new(0.0, 0.0); l];
    let mut scratch = vec![
        Complex32::new(0.0, 0.0);
        fwd.get_inplace_scratch_len()
            .max(inv.get_inplace_scratch_len())
    ];
    for &n_id_2 in roots {
        let t = pss_time_domain(n_id_2, n)?;
        let e_t: f64 = t.iter().map(|v| v.norm_sqr() as f64).sum();
        for b in -n_bins..=n_bins {
            let f = b as f64 * cfg.cfo_step_hz;
            tf.fill(Complex32::new(0.0, 0.0));
            tf[..n].copy_from_slice(&mix(&t, f, ACQ_RATE_HZ));
            fwd.process_with_scratch(&mut tf, &mut scratch);
            for (a, xv) in tf.iter_mut().zip(&xf) {
                *a = xv * a.conj();
            }
            inv.process_with_scratch(&mut tf, &mut scratch);
            let mut best = PssPeak {
                n_id_2,
                cfo_hz: f,
                lag: 0,
                metric: 0.0,
            };
            for (m, c) in tf.iter().take(lags).enumerate() {
                let e_r = cum[m + n] - cum[m];
                if e_r <= 0.0 || excluded(m) {
                    continue;
                }
                let c2 = c.norm_sqr() as f64 / (l as f64 * l as f64);
                let metric = c2 / (e_t * e_r);
                if metric > best.metric {
                    best = PssPeak {
                        n_id_2,
                        cfo_hz: f,
                        lag: m,
                        metric,
                    };
                }
            }
            peaks.push(best);
        }
    }
    Ok(peaks)
}

/// The strongest `k` peaks, merging neighbours in frequency of the same root and lag.
pub(crate) fn top_candidates(mut peaks: Vec<PssPeak>, k: usize, step_hz: f64) -> Vec<PssPeak> {
    peaks.sort_by(|a, b| b.metric.total_cmp(&a.metric));
    let mut out: Vec<PssPeak> = Vec::new();
    for p in peaks {
        let dup = out.iter().any(|q| {
            q.n_id_2 == p.n_id_2
                && q.lag.abs_diff(p.lag) <= 2
                && (q.cfo_hz - p.cfo_hz).abs() <= 1.5 * step_hz
        });
        if !dup {
            out.push(p);
        }
        if out.len() == k {
            break;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimation_keeps_in_band_tones_exactly() {
        // A 300 kHz tone at 15.36 Msps decimated by 8 is the same tone at 1.92 Msps; a 3 MHz
        // tone (outside +-960 kHz) is removed.
        let n = 8 * 1024;
        let tone = |f: f64, fs: f64, len: usize| -> Vec<Complex32> {
            (0..len)
                .map(|i| {
                    let p = 2.0 * std::f64::consts::PI * f * i as f64 / fs;
                    Complex32::new(p.cos() as f32, p.sin() as f32)
                })
                .collect()
        };
        let x: Vec<Complex32> = tone(300e3, 15.36e6, n)
            .iter()
            .zip(tone(3e6, 15.36e6, n))
            .map(|(a, b)| a + b)
            .collect();
        let y = decimate(&x, 8);
        let want = tone(300e3, 1.92e6, n / 8);
        // 300 kHz = 160 bins of the 8192-point FFT: periodic in the block, so exact.
        let err = y
            .iter()
            .zip(&want)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f32::max);
        assert!(err < 1e-3, "{err}");
        assert_eq!(decimate(&x, 1), x);
    }

    #[test]
    fn peak_found_at_the_right_lag_root_and_bin() {
        let t = pss_time_domain(2, ACQ_FFT).unwrap();
        let mut x = vec![Complex32::new(0.0, 0.0); 3000];
        let shifted = mix(&t, 20e3, ACQ_RATE_HZ);
        x[1234..1234 + ACQ_FFT].copy_from_slice(&shifted);
        let cfg = CellSearchConfig::default();
        let peaks = pss_peaks(&x, &cfg).unwrap();
        let best = top_candidates(peaks, 3, cfg.cfo_step_hz);
        assert_eq!((best[0].n_id_2, best[0].lag), (2, 1234));
        assert!((best[0].cfo_hz - 20e3).abs() < 1.0);
        assert!((best[0].metric - 1.0).abs() < 1e-3);
    }
}
