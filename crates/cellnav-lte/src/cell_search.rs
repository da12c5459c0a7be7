//! Cell search: PSS acquisition by FFT correlation over a grid of carrier offsets (chapter
//! eqs. (20)-(21)), fine CFO from the PSS itself and from the cyclic prefix (chapter Section
//! 6.2.1), SSS detection giving `N_ID^cell = 3 N_ID^(1) + N_ID^(2)` (chapter Section 6.1.2),
//! the duplex mode and the CP length (from where the SSS sits relative to the PSS, see
//! `frame`), and the frame start; then MIB decoding on the frame found.
//!
//! Acquisition runs at 1.92 Msps whatever the input rate: the input is decimated by an exact
//! FFT-domain brick-wall filter to the central 128 bins (+-960 kHz, enough for the 62 PSS/SSS
//! subcarriers shifted by +-100 kHz). The PSS timing is then refined at the input rate.

use crate::cfo::{cp_cfo_estimate, mix, split_correlation_cfo};
use crate::error::{LteError, invalid};
use crate::frame::{DuplexMode, FrameTiming, pss_symbols};
use crate::known_sss::{detect_known_sss, pss_pair_cfo};
use crate::ofdm::{CyclicPrefix, Ofdm, SUBCARRIER_SPACING_HZ};
use crate::pbch_rx::{MibDecode, decode_pbch, decode_pbch_combined, pbch_frame};
use crate::pss::{pss_sequence, pss_subcarrier, pss_time_domain};
use crate::pss_search::{PssPeak, decimate, pss_peaks_for, top_candidates};
use crate::sss::{SssSubframe, sss_sequence};
use num_complex::Complex32;

/// FFT size of the acquisition rate (1.92 Msps).
pub(crate) const ACQ_FFT: usize = 128;
/// Acquisition sample rate.
pub(crate) const ACQ_RATE_HZ: f64 = ACQ_FFT as f64 * SUBCARRIER_SPACING_HZ;
/// FFT-window advance into the CP at 1.92 Msps (CP = 9 samples), in samples.
const ACQ_BACKOFF: usize = 2;

/// Cell-search settings.
#[derive(Debug, Clone, PartialEq)]
pub struct CellSearchConfig {
    /// Carrier offsets `-max_cfo_hz ..= +max_cfo_hz` are searched (default 100 kHz).
    pub max_cfo_hz: f64,
    /// Coarse CFO bin spacing (default 5 kHz: at most 2.5 kHz error, a coherent loss of
    /// `sinc(2.5 kHz * 66.7 us)` = 0.4 dB over the PSS symbol).
    pub cfo_step_hz: f64,
    /// Minimum normalised PSS correlation `|c|^2 / (E_t E_r)`. Default 0.15: with noise alone
    /// the statistic is about Beta(1, 84) (85 independent samples in the band kept), so the
    /// chance to exceed 0.15 is `e^-13` per trial, below 1e-3 over a 10 ms, 41-bin search.
    pub pss_threshold: f64,
    /// Minimum normalised SSS correlation `|sum Y H* d| / sqrt(sum |Y|^2 sum |H|^2)`. Default
    /// 0.5: noise alone exceeds it with probability `e^(-62 * 0.25)` = 2e-7 per trial, about
    /// 1e-3 over 4 hypotheses x 336 sequences x the candidates.
    pub sss_threshold: f64,
    /// PSS peaks examined with the SSS (default 6: the true peak, its Zadoff-Chu
    /// delay-Doppler aliases one subcarrier away, and the other roots).
    pub candidates: usize,
    /// Longest stretch searched for the PSS, in seconds (default 20 ms, two frames; the
    /// receiver's [`crate::scan`] combines every half frame of it).
    pub max_search_s: f64,
    /// False-alarm probability per search of [`crate::scan`] (default 1e-3), from which its
    /// PSS and SSS thresholds follow.
    pub p_false_alarm: f64,
    /// Most cells one [`crate::scan`] reports (default 8).
    pub max_cells: usize,
    /// Once a cell is found, further cells are searched for within this distance of its
    /// carrier offset (Hz, default 5 kHz: eNodeBs hold their carrier within 0.05 ppm,
    /// TS 36.104 §6.5.1, 130 Hz at 2.6 GHz; a vehicle's Doppler adds a few hundred hertz).
    pub neighbour_cfo_hz: f64,
    /// Largest error of the receiver's oscillator (ppm, default 100: an rtl-sdr without a
    /// TCXO); with the tuned centre it bounds the raster offsets [`crate::scan`] considers for
    /// each carrier offset, each with its own sampling offset.
    pub max_clock_ppm: f64,
}

impl Default for CellSearchConfig {
    fn default() -> Self {
        Self {
            max_cfo_hz: 100e3,
            cfo_step_hz: 5e3,
            pss_threshold: 0.15,
            sss_threshold: 0.5,
            candidates: 6,
            max_search_s: 20e-3,
            p_false_alarm: 1e-3,
            max_cells: 8,
            neighbour_cfo_hz: 5e3,
            max_clock_ppm: 100.0,
        }
    }
}

/// A detected cell.
#[derive(Debug, Clone, PartialEq)]
pub struct CellSearchResult {
    /// Physical cell identity `3 N_ID^(1) + N_ID^(2)`.
    pub cell_id: u16,
    /// `N_ID^(1)` from the SSS.
    pub n_id_1: u16,
    /// `N_ID^(2)` from the PSS.
    pub n_id_2: u8,
    /// Duplex mode found from the SSS-PSS distance.
    pub duplex: DuplexMode,
    /// CP length found from the SSS-PSS distance.
    pub cp: CyclicPrefix,
    /// Which SSS was seen (its subframe, 0 or 5).
    pub sss_subframe: SssSubframe,
    /// Input-rate sample index of the useful part of the PSS detected.
    pub pss_sample: usize,
    /// Input-rate sample index of the start of the frame holding that PSS (negative when the
    /// frame began before the buffer).
    pub frame_start: i64,
    /// Carrier frequency offset (Hz, sign as in `cfo`).
    pub cfo_hz: f64,
    /// Normalised PSS correlation of the peak (0..=1).
    pub pss_metric: f64,
    /// Normalised SSS correlation of the best sequence (0..=1; from [`crate::scan`], its
    /// mean over the half frames searched).
    pub sss_metric: f64,
    /// The threshold `sss_metric` had to exceed.
    pub sss_threshold: f64,
    /// 5 ms half frames whose PSS/SSS pairs were combined (1 for a single-window search).
    pub half_frames: usize,
    /// The part of `cfo_hz` that does not move the code (Hz): `cfo_hz + epsilon f_c`, what
    /// the user's tuning put between the centre and the cell's carrier (a multiple of the
    /// 100 kHz raster away) plus, on a dongle, its tuner's fractional-N step; the rest,
    /// `-epsilon f_c`, is the crystal's error (0 without a carrier frequency).
    pub raster_offset_hz: f64,
    /// Sampling-clock offset `epsilon` (ppm): measured from the PSS timing over the search
    /// stretch by the scan (`crate::scan`), else `-(cfo - raster) / f_c` when one crystal
    /// drives the receiver's oscillator and sampling clock (0 without a carrier frequency).
    pub sampling_offset_ppm: f64,
}

/// SSS hypothesis test around a PSS at `lag` of the CFO-corrected 1.92 Msps signal `y`.
pub(crate) struct SssHit {
    pub(crate) metric: f64,
    pub(crate) duplex: DuplexMode,
    pub(crate) cp: CyclicPrefix,
    pub(crate) n_id_1: u16,
    pub(crate) subframe: SssSubframe,
}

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
        match decode_pbch(&y, start, fft_size, cell.cell_id, cell.cp) {
            Ok(d) => return Ok(d),
            Err(e) => last_err = e,
        }
        match pbch_frame(&y, start, fft_size, cell.cell_id, cell.cp) {
            Ok(f) => frames.push(f),
            Err(e) => last_err = e,
        }
    }
    if frames.len() >= 2 {
        return decode_pbch_combined(&frames, cell.cell_id, cell.cp);
    }
    Err(last_err)
}
