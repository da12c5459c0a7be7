//! SSS detection for a cell whose identity is known (a configured neighbour): with `N_ID^(1)`
//! known only the duplex mode, the CP and which SSS comes first remain (8 hypotheses), so the
//! SSS correlations of every 5 ms PSS/SSS pair in the buffer can be summed coherently (the
//! channel is estimated afresh from each PSS, chapter eq. (24) on the PSS), and a weaker
//! threshold keeps the same false-alarm rate. This is what lets the receiver pick up cells
//! several dB below the strongest one (the near-far effect of chapter Section 6.2.2).
//!
//! Metric: `|sum_j sum_k Y_s,j(k) H_j*(k) d_j(k)| / sqrt(sum_j E_y,j  sum_j E_h,j)` (at most 1 by
//! Cauchy-Schwarz). With noise alone and `K` pairs it is about Rayleigh with
//! `E|m|^2 = 1 / (62 K)`, so `P(m > t) = exp(-62 K t^2)`.

use crate::acquisition::{ACQ_FFT, SssHit};
use crate::error::LteError;
use crate::frame::{DuplexMode, FrameTiming};
use crate::ofdm::{CyclicPrefix, Ofdm};
use crate::pss::{pss_sequence, pss_subcarrier};
use crate::sss::{SssSubframe, sss_sequence};
use num_complex::Complex32;

/// False-alarm probability per search the threshold is set for.
const P_FALSE_ALARM: f64 = 1e-3;
/// PSS/SSS pairs 5 ms apart at 1.92 Msps.
const HALF_FRAME: usize = ACQ_FFT * 75;

/// Best hypothesis and the threshold for `hypotheses` searched in total (this call's 8 times
/// the number of PSS candidates tried), or `None` when no PSS/SSS pair fits in `y`.
pub(crate) fn detect_known_sss(
    y: &[Complex32],
    lag: usize,
    n_id_1: u16,
    n_id_2: u8,
    candidates: usize,
    ofdm: &Ofdm,
) -> Result<Option<(SssHit, f64)>, LteError> {
    let b = 2usize;
    let d = pss_sequence(n_id_2)?;
    let ks: Vec<usize> = (0..62).map(|i| pss_subcarrier(i, 6)).collect();
    let seq = [
        sss_sequence(n_id_1, n_id_2, SssSubframe::Zero)?,
        sss_sequence(n_id_1, n_id_2, SssSubframe::Five)?,
    ];
    let first = lag % HALF_FRAME;
    let mut best: Option<(SssHit, usize)> = None;
    for duplex in [DuplexMode::Fdd, DuplexMode::Tdd] {
        for cp in [CyclicPrefix::Normal, CyclicPrefix::Extended] {
            let off = FrameTiming::new(ACQ_FFT, cp)?.sss_to_pss(duplex);
            // (index relative to `lag`'s pair, z, E_y, E_h) for every pair in the buffer.
            let mut pairs = Vec::new();
            let mut m = first;
            while m + ACQ_FFT <= y.len() + b {
                if m >= off + b {
                    let yp = ofdm.demodulate_symbol(&y[m - b..m - b + ACQ_FFT])?;
                    let ys = ofdm.demodulate_symbol(&y[m - off - b..m - off - b + ACQ_FFT])?;
                    let h: Vec<Complex32> = ks
                        .iter()
                        .zip(&d)
                        .map(|(&k, dv)| yp[k] * dv.conj())
                        .collect();
                    let z: Vec<Complex32> = ks
                        .iter()
                        .zip(&h)
                        .map(|(&k, hv)| ys[k] * hv.conj())
                        .collect();
                    let e_y: f64 = ks.iter().map(|&k| ys[k].norm_sqr() as f64).sum();
                    let e_h: f64 = h.iter().map(|v| v.norm_sqr() as f64).sum();
                    let j = (m as i64 - lag as i64).div_euclid(HALF_FRAME as i64);
                    pairs.push((j, z, e_y, e_h));
                }
                m += HALF_FRAME;
            }
            let (e_y, e_h) = pairs
                .iter()
                .fold((0.0, 0.0), |(a, c), p| (a + p.2, c + p.3));
            let norm = (e_y * e_h).sqrt();
            if pairs.is_empty() || norm <= 0.0 {
                continue;
            }
            // `s`: the sequence of the pair at `lag` (0 -> subframe 0, 1 -> subframe 5).
            for s in 0..2usize {
                let c: Complex32 = pairs
                    .iter()
                    .map(|(j, z, _, _)| {
                        let q = &seq[(s + j.rem_euclid(2) as usize) % 2];
                        z.iter().zip(q).map(|(zv, &dv)| zv * dv).sum::<Complex32>()
                    })
                    .sum();
                let metric = c.norm() as f64 / norm;
                if best.as_ref().is_none_or(|(h, _)| metric > h.metric) {
                    let subframe = if s == 0 {
                        SssSubframe::Zero
                    } else {
                        SssSubframe::Five
                    };
                    best = Some((
                        SssHit {
                            metric,
                            duplex,
                            cp,
                            n_id_1,
                            subframe,
                        },
                        pairs.len(),
                    ));
                }
            }
        }
    }
    Ok(best.map(|(hit, k)| {
        let hypotheses = 8.0 * candidates.max(1) as f64;
        let t = ((hypotheses / P_FALSE_ALARM).ln() / (62.0 * k as f64)).sqrt();
        (hit, t)
    }))
}

/// Residual carrier offset (Hz, within `+-100 Hz`) from the phase advance between the PSS
/// channel estimates `H_j = sum_k Y_j(k) d*(k)` of consecutive 5 ms PSS occurrences of the
/// already CFO-corrected 1.92 Msps signal `y`: `arg(sum H_j+1 H_j*) / (2 pi 5 ms)`. Unlike the
/// CP estimator, other cells' PSS (other roots, or other delays) hardly enter it. `None` with
/// fewer than two occurrences.
pub(crate) fn pss_pair_cfo(y: &[Complex32], lag: usize, n_id_2: u8, ofdm: &Ofdm) -> Option<f64> {
    let b = 2usize;
    let d = pss_sequence(n_id_2).ok()?;
    let mut m = lag % HALF_FRAME;
    let mut h = Vec::new();
    while m + ACQ_FFT <= y.len() + b {
        if m >= b {
            let yp = ofdm.demodulate_symbol(&y[m - b..m - b + ACQ_FFT]).ok()?;
            h.push(
                d.iter()
                    .enumerate()
                    .map(|(i, dv)| yp[pss_subcarrier(i, 6)] * dv.conj())
                    .sum::<Complex32>(),
            );
        }
        m += HALF_FRAME;
    }
    if h.len() < 2 {
        return None;
    }
    let s: Complex32 = h.windows(2).map(|w| w[1] * w[0].conj()).sum();
    let dt = HALF_FRAME as f64 / crate::acquisition::ACQ_RATE_HZ;
    Some(s.im.atan2(s.re) as f64 / (2.0 * std::f64::consts::PI * dt))
}

/// The frame start of `cell` in `x` (samples at `fft_size * 15 kHz`, `cell.frame_start`
/// relative to `x`) moved to the integer lag within `+-(CP + 2)` samples that maximises the
/// cell's own SSS energy, `sum_j |sum_k Y_j(k) d_j(k)|^2` over every SSS (subframes 0 and 5) in
/// `x` with the cell's CFO removed. The acquisition takes the timing from the PSS, which a cell
/// shares with every cell of its root `N_ID^(2)`: a same-root neighbour a few samples away
/// (eNodeBs synchronised to GPS arrive within microseconds) can lend it its own PSS lag, while
/// the SSS is the cell's alone. Returns `cell.frame_start` unchanged when no SSS fits.
pub(crate) fn refine_frame_start_by_sss(
    x: &[Complex32],
    fft_size: usize,
    cell: &crate::acquisition::CellSearchResult,
) -> Result<i64, LteError> {
    use crate::frame::sss_symbols;
    let ofdm = Ofdm::new(fft_size, 6, cell.cp)?;
    let timing = FrameTiming::new(fft_size, cell.cp)?;
    let fs = fft_size as f64 * crate::ofdm::SUBCARRIER_SPACING_HZ;
    let frame = 150 * fft_size as i64;
    let y = crate::cfo::mix(x, -cell.cfo_hz, fs);
    let ks: Vec<usize> = (0..62).map(|i| pss_subcarrier(i, 6)).collect();
    let syms = sss_symbols(cell.duplex, cell.cp);
    let seqs = [
        sss_sequence(cell.n_id_1, cell.n_id_2, SssSubframe::Zero)?,
        sss_sequence(cell.n_id_1, cell.n_id_2, SssSubframe::Five)?,
    ];
    let reach = (timing.cp_len(syms[0].l) + 2) as i64;
    let mut best = (f64::MIN, 0i64);
    for delta in -reach..=reach {
        let mut energy = 0.0f64;
        let mut any = false;
        for (s, seq) in syms.iter().zip(&seqs) {
            // Every frame's copy of this SSS that lies in x.
            let u0 = (cell.frame_start + delta + timing.useful_start(*s) as i64).rem_euclid(frame);
            let mut u = u0;
            while u + fft_size as i64 <= y.len() as i64 {
                let v = ofdm.demodulate_symbol(&y[u as usize..u as usize + fft_size])?;
                let c: Complex32 = ks.iter().zip(seq).map(|(&k, &d)| v[k] * d).sum();
                energy += c.norm_sqr() as f64;
                any = true;
                u += frame;
            }
        }
        if any && energy > best.0 {
            best = (energy, delta);
        }
    }
    Ok(cell.frame_start + best.1)
}
