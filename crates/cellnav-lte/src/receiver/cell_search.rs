//! Cell search: PSS acquisition by FFT correlation over a grid of carrier offsets (chapter
//! eqs. (20)-(21)), fine CFO from the PSS itself and from the cyclic prefix (chapter Section
//! 6.2.1), SSS detection giving `N_ID^cell = 3 N_ID^(1) + N_ID^(2)` (chapter Section 6.1.2),
//! the duplex mode and the CP length (from where the SSS sits relative to the PSS, see
//! `frame`), and the frame start; then MIB decoding on the frame found.
//!
//! Acquisition runs at 1.92 Msps whatever the input rate: the input is decimated by an exact
//! FFT-domain brick-wall filter to the central 128 bins (+-960 kHz, enough for the 62 PSS/SSS
//! subcarriers shifted by +-100 kHz). The PSS timing is then refined at the input rate.

pub(crate) use crate::acquisition::{ACQ_FFT, ACQ_RATE_HZ, SssHit};
pub use crate::acquisition::{CellSearchConfig, CellSearchResult};
use crate::cfo::{cp_cfo_estimate, mix, split_correlation_cfo};
use crate::error::{LteError, invalid};
use crate::frame::{DuplexMode, FrameTiming, pss_symbols};
use crate::known_sss::{detect_known_sss, pss_pair_cfo};
use crate::ofdm::{CyclicPrefix, Ofdm, SUBCARRIER_SPACING_HZ};
use crate::pbch_rx::{MibDecode, decode_pbch_combined, decode_pbch_frame, pbch_frame};
use crate::pss::{pss_sequence, pss_subcarrier, pss_time_domain};
use crate::pss_search::{PssPeak, decimate, pss_peaks_for, top_candidates};
use crate::sss::{SssSubframe, sss_sequence};
use num_complex::Complex32;

/// FFT-window advance into the CP at 1.92 Msps (CP = 9 samples), in samples.
const ACQ_BACKOFF: usize = 2;

fn detect_sss(
    y: &[Complex32],
    lag: usize,
    n_id_2: u8,
    ofdm: &Ofdm,
) -> Result<Option<SssHit>, LteError> {
    let b = ACQ_BACKOFF.min(lag);
    if lag + ACQ_FFT > y.len() + b {
        return Ok(None);
    }
    let yp = ofdm.demodulate_symbol(&y[lag - b..lag - b + ACQ_FFT])?;
    let d = pss_sequence(n_id_2)?;
    let ks: Vec<usize> = (0..62).map(|i| pss_subcarrier(i, 6)).collect();
    let h: Vec<Complex32> = ks
        .iter()
        .zip(&d)
        .map(|(&k, dv)| yp[k] * dv.conj())
        .collect();
    let e_h: f64 = h.iter().map(|v| v.norm_sqr() as f64).sum();
    let mut seqs = Vec::with_capacity(336);
    for n_id_1 in 0..168u16 {
        for sf in [SssSubframe::Zero, SssSubframe::Five] {
            seqs.push((n_id_1, sf, sss_sequence(n_id_1, n_id_2, sf)?));
        }
    }
    let mut best: Option<SssHit> = None;
    for duplex in [DuplexMode::Fdd, DuplexMode::Tdd] {
        for cp in [CyclicPrefix::Normal, CyclicPrefix::Extended] {
            let off = FrameTiming::new(ACQ_FFT, cp)?.sss_to_pss(duplex);
            if lag < off + b {
                continue;
            }
            let s = lag - off - b;
            let ys = ofdm.demodulate_symbol(&y[s..s + ACQ_FFT])?;
            let z: Vec<Complex32> = ks
                .iter()
                .zip(&h)
                .map(|(&k, hv)| ys[k] * hv.conj())
                .collect();
            let e_y: f64 = ks.iter().map(|&k| ys[k].norm_sqr() as f64).sum();
            let norm = (e_y * e_h).sqrt();
            if norm <= 0.0 {
                continue;
            }
            for (n_id_1, sf, seq) in &seqs {
                let c: Complex32 = z.iter().zip(seq).map(|(zv, &dv)| zv * dv).sum();
                let metric = c.norm() as f64 / norm;
                if best.as_ref().is_none_or(|bh| metric > bh.metric) {
                    best = Some(SssHit {
                        metric,
                        duplex,
                        cp,
                        n_id_1: *n_id_1,
                        subframe: *sf,
                    });
                }
            }
        }
    }
    Ok(best)
}

/// Finds the strongest cell in `samples` taken at `fft_size * 15 kHz` (`fft_size` a multiple
/// of 128: 128, 256, 512, 1024, 1536, 2048 for the bandwidths of chapter Table 4).
pub fn search_cell(
    samples: &[Complex32],
    fft_size: usize,
    cfg: &CellSearchConfig,
) -> Result<CellSearchResult, LteError> {
    search_restricted(samples, fft_size, cfg, None, &[])
}

/// Searches for the cell `cell_id` only (a neighbour whose identity is known, e.g. from a
/// SIB, chapter Section 6.2.2 on the near-far effect): its PSS root, its `N_ID^(1)`, and PSS
/// lags away from `known_pss_samples` (input-rate PSS positions of cells already found,
/// taken modulo the 5 ms half frame, +-2 acquisition samples), so that a stronger cell with
/// the same root does not mask it.
pub fn search_known_cell(
    samples: &[Complex32],
    fft_size: usize,
    cfg: &CellSearchConfig,
    cell_id: u16,
    known_pss_samples: &[usize],
) -> Result<CellSearchResult, LteError> {
    if cell_id > crate::crs::MAX_CELL_ID {
        return Err(invalid("cell_id", cell_id, "0..=503"));
    }
    search_restricted(samples, fft_size, cfg, Some(cell_id), known_pss_samples)
}

fn search_restricted(
    samples: &[Complex32],
    fft_size: usize,
    cfg: &CellSearchConfig,
    only: Option<u16>,
    known_pss_samples: &[usize],
) -> Result<CellSearchResult, LteError> {
    if fft_size == 0 || !fft_size.is_multiple_of(ACQ_FFT) {
        return Err(invalid("fft_size", fft_size, "a positive multiple of 128"));
    }
    if !(cfg.cfo_step_hz > 0.0 && cfg.max_cfo_hz >= 0.0 && cfg.max_cfo_hz < 400e3) {
        return Err(invalid(
            "cfo search",
            format!("{} / {}", cfg.max_cfo_hz, cfg.cfo_step_hz),
            "step > 0, 0 <= max < 400 kHz",
        ));
    }
    let ratio = fft_size / ACQ_FFT;
    let fs = fft_size as f64 * SUBCARRIER_SPACING_HZ;
    let max_len = ((cfg.max_search_s * fs) as usize).max(fft_size);
    let head = &samples[..samples.len().min(max_len)];
    let x = decimate(head, ratio);
    let need = 2 * ACQ_FFT;
    if x.len() < need {
        return Err(LteError::NotEnoughSamples {
            stage: "cell search",
            needed: need * ratio,
            got: samples.len(),
        });
    }
    // Half a frame at the acquisition rate: the PSS repeats every 5 ms.
    let half_frame = ACQ_FFT * 75;
    let known: Vec<usize> = known_pss_samples
        .iter()
        .map(|&s| (s / ratio) % half_frame)
        .collect();
    let excluded = |m: usize| {
        known.iter().any(|&k| {
            let d = (m % half_frame).abs_diff(k);
            d.min(half_frame - d) <= 2
        })
    };
    let roots: Vec<u8> = match only {
        Some(c) => vec![(c % 3) as u8],
        None => vec![0, 1, 2],
    };
    let peaks = pss_peaks_for(&x, cfg, &roots, &excluded)?;
    let best_pss = peaks.iter().map(|p| p.metric).fold(0.0, f64::max);
    if best_pss < cfg.pss_threshold {
        return Err(LteError::NoCellDetected {
            signal: "PSS",
            metric: best_pss,
            threshold: cfg.pss_threshold,
        });
    }
    let ofdm = Ofdm::new(ACQ_FFT, 6, CyclicPrefix::Normal)?;
    let mut best: Option<(SssHit, PssPeak, f64, f64)> = None;
    for p in top_candidates(peaks, cfg.candidates.max(1), cfg.cfo_step_hz) {
        if p.metric < cfg.pss_threshold {
            continue;
        }
        // Fine CFO from the two halves of the PSS, then SSS on the corrected signal.
        // (Only the PSS window is mixed: a constant phase does not change the estimate.)
        let y0 = mix(&x[p.lag..p.lag + ACQ_FFT], -p.cfo_hz, ACQ_RATE_HZ);
        let t = pss_time_domain(p.n_id_2, ACQ_FFT)?;
        let fine = split_correlation_cfo(&y0, &t, ACQ_RATE_HZ).unwrap_or(0.0);
        let f1 = p.cfo_hz + fine;
        let y = mix(&x, -f1, ACQ_RATE_HZ);
        let found = match only {
            None => detect_sss(&y, p.lag, p.n_id_2, &ofdm)?.map(|h| (h, cfg.sss_threshold)),
            Some(c) => detect_known_sss(&y, p.lag, c / 3, p.n_id_2, cfg.candidates, &ofdm)?,
        };
        if let Some((hit, thr)) = found
            && best
                .as_ref()
                .is_none_or(|(b, _, _, bt)| hit.metric - thr > b.metric - bt)
        {
            best = Some((hit, p, f1, thr));
        }
    }
    let Some((hit, peak, f1, sss_threshold)) = best else {
        return Err(LteError::NoCellDetected {
            signal: "SSS",
            metric: 0.0,
            threshold: cfg.sss_threshold,
        });
    };
    if hit.metric < sss_threshold {
        return Err(LteError::NoCellDetected {
            signal: "SSS",
            metric: hit.metric,
            threshold: sss_threshold,
        });
    }
    let half = if hit.subframe == SssSubframe::Zero {
        0
    } else {
        1
    };
    let pss_sym = pss_symbols(hit.duplex, hit.cp)[half];
    let acq_timing = FrameTiming::new(ACQ_FFT, hit.cp)?;
    // Fractional CFO from every CP of the buffer (van de Beek), relative to f1.
    let y = mix(&x, -f1, ACQ_RATE_HZ);
    let frame_acq = peak.lag as i64 - acq_timing.useful_start(pss_sym) as i64;
    let resid = cp_cfo_estimate(&y, frame_acq, &acq_timing, ACQ_RATE_HZ).unwrap_or(0.0);
    // Then the 5 ms PSS-to-PSS phase (chapter Section 6.2.1 estimates the CFO from the
    // sync signals too), which other cells do not bias as they bias the CP estimate.
    let coarse = f1 + resid;
    let y = mix(&x, -coarse, ACQ_RATE_HZ);
    let cfo_hz = coarse + pss_pair_cfo(&y, peak.lag, peak.n_id_2, &ofdm).unwrap_or(0.0);
    let pss_sample = refine_pss_sample(samples, fft_size, peak.lag * ratio, peak.n_id_2, cfo_hz)?;
    let full_timing = FrameTiming::new(fft_size, hit.cp)?;
    Ok(CellSearchResult {
        cell_id: 3 * hit.n_id_1 + peak.n_id_2 as u16,
        n_id_1: hit.n_id_1,
        n_id_2: peak.n_id_2,
        duplex: hit.duplex,
        cp: hit.cp,
        sss_subframe: hit.subframe,
        pss_sample,
        frame_start: pss_sample as i64 - full_timing.useful_start(pss_sym) as i64,
        cfo_hz,
        pss_metric: peak.metric,
        sss_metric: hit.metric,
        sss_threshold,
        half_frames: 1,
        raster_offset_hz: 0.0,
        sampling_offset_ppm: 0.0,
    })
}

/// The input-rate sample (within `+-ratio` of `centre`, `ratio = fft_size / 128`) where the
/// PSS of root `n_id_2`, offset `cfo_hz` removed, correlates best.
pub(crate) fn refine_pss_sample(
    samples: &[Complex32],
    fft_size: usize,
    centre: usize,
    n_id_2: u8,
    cfo_hz: f64,
) -> Result<usize, LteError> {
    let ratio = fft_size / ACQ_FFT;
    if ratio == 1 {
        return Ok(centre);
    }
    let fs = fft_size as f64 * SUBCARRIER_SPACING_HZ;
    let t = pss_time_domain(n_id_2, fft_size)?;
    let lo = centre.saturating_sub(ratio);
    let hi = (centre + ratio).min(samples.len().saturating_sub(fft_size));
    let seg_end = (hi + fft_size).min(samples.len());
    if lo >= seg_end {
        return Ok(centre);
    }
    let seg = mix(&samples[lo..seg_end], -cfo_hz, fs);
    let mut best = (0.0f32, centre);
    for m in lo..=hi.max(lo) {
        let i = m - lo;
        if i + fft_size > seg.len() {
            break;
        }
        let c: Complex32 = seg[i..i + fft_size]
            .iter()
            .zip(&t)
            .map(|(a, b)| a * b.conj())
            .sum();
        if c.norm() > best.0 {
            best = (c.norm(), m);
        }
    }
    Ok(best.1)
}

/// Removes the CFO found by [`search_cell`] and decodes the MIB of the first complete
/// subframe 0 in the buffer (trying every frame start `frame_start + j * 10 ms (1 + epsilon)`
/// inside it, `epsilon` the cell's sampling-clock offset); when no frame decodes alone, the
/// frames of each 40 ms period are combined ([`decode_pbch_combined`]: up to 6 dB for a weak
/// cell).
pub fn decode_mib(
    samples: &[Complex32],
    fft_size: usize,
    cell: &CellSearchResult,
) -> Result<MibDecode, LteError> {
    let fs = fft_size as f64 * SUBCARRIER_SPACING_HZ;
    let timing = FrameTiming::new(fft_size, cell.cp)?;
    let frame_len = timing.frame_len() as i64;
    let y = mix(samples, -cell.cfo_hz, fs);
    // The first frame start from which slot 1 can be demodulated; a start a few samples
    // before the buffer (a frame that begins with the capture) still works.
    let slot = timing.slot_len() as i64;
    let mut first = cell.frame_start.rem_euclid(frame_len);
    if first > frame_len - slot {
        first -= frame_len;
    }
    let drifted = frame_len as f64 * (1.0 + cell.sampling_offset_ppm * 1e-6);
    let mut last_err = LteError::NotEnoughSamples {
        stage: "PBCH (slot 1 of subframe 0)",
        needed: (first + 2 * slot).max(0) as usize,
        got: samples.len(),
    };
    let mut frames = Vec::new();
    for j in 0.. {
        let start = first + (j as f64 * drifted).round() as i64;
        if start + 2 * slot > y.len() as i64 {
            break;
        }
        // Demodulated once: decoded alone, and kept for combining.
        match pbch_frame(&y, start, fft_size, cell.cell_id, cell.cp) {
            Ok(f) => match decode_pbch_frame(&f, cell.cell_id, cell.cp) {
                Ok(d) => return Ok(d),
                Err(e) => {
                    last_err = e;
                    frames.push(f);
                }
            },
            Err(e) => last_err = e,
        }
    }
    if frames.len() >= 2 {
        return decode_pbch_combined(&frames, cell.cell_id, cell.cp);
    }
    Err(last_err)
}
