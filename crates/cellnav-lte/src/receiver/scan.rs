//! Multi-cell search over a whole stretch of samples, as a scanner searches a real capture
//! (chapter Section 6.2.1's PSS/SSS acquisition, combined over many half frames).
//!
//! 1. **PSS, every half frame, non-coherently.** The PSS correlation of chapter eqs.
//!    (20)-(21) is computed by overlap-save in blocks of 768 samples at 1.92 Msps, whose bins
//!    are 2.5 kHz apart: a carrier-offset hypothesis is a rotation of the block's spectrum by
//!    whole bins, one forward FFT serving every offset and root. The normalised metric
//!    `|c(n)|^2 / (E_t E_r(n))` (robust to AGC steps: each window is normalised by its own
//!    energy) is summed over every 5 ms half frame of the stretch at the lag the PSS would
//!    have there: a receiver whose sampling clock comes from the same crystal as its local
//!    oscillator (every rtl-sdr, HackRF, USRP) sees a carrier offset `f` together with a
//!    sampling-rate error `epsilon = -f / f_c` (tens of ppm for a dongle without a TCXO,
//!    58 samples over a second at 1.92 Msps), so for each offset hypothesis the lag of stream
//!    sample `n` is `n (1 + f / f_c)` modulo the half frame. Only the oscillator's part of
//!    the offset goes with the sampling error: a user tuned 100 kHz beside a carrier (LTE
//!    carriers sit on a 100 kHz raster, TS 36.101 §5.7.3) sees `f = R - epsilon f_c` with `R` a
//!    multiple of 100 kHz minus the tuning, so each offset is tried with every raster offset
//!    `R` that leaves an oscillator error within `max_clock_ppm`. Once one cell is found (or
//!    a tracked one is given), the receiver's crystal is known and every later search uses
//!    its sampling error alone.
//! 2. **A threshold from a stated false-alarm probability.** With noise alone each half frame
//!    adds an independent, exponentially distributed metric, so the sum over `K` half frames,
//!    divided by its mean, is `Gamma(K, 1)` (the mean is measured as the median of every lag
//!    of the same hypothesis over `K - 1/3`, the Gamma median); the threshold holds the
//!    chance that any lag of any root and offset exceeds it to `p_false_alarm`.
//! 3. **SSS over every half frame.** Each PSS candidate is tested against every SSS hypothesis
//!    (`N_ID^(1)`, which SSS comes first, FDD/TDD, normal/extended CP): per half frame the
//!    SSS is equalised with the channel of its own PSS (chapter eq. (24) on the PSS) and the
//!    normalised correlation `|sum_k Y_s H* d|^2 / (E_y E_h)` (exponential with mean 1/62 for
//!    noise) is summed over the half frames, `62 x` the sum being `Gamma(K, 1)` for noise; a
//!    threshold for `p_false_alarm` over every hypothesis tested.
//! 4. **Carrier offset** from the finest PSS bin (a 250 Hz search around the coarse one), the
//!    SSS-to-PSS phase (unambiguous within +-7 kHz for FDD, +-2.3 kHz for TDD) and the 5 ms
//!    PSS-to-PSS phase (+-100 Hz), each averaged over the stretch.
//! 5. **The CRS as a test of the identity.** The port-0 CRS of the stretch (some 300 pilots
//!    a frame against the SSS's 62 subcarriers) is tested for every `N_ID^(1)` of the root at
//!    both half-frame timings; the SSS's choice stands only when no other identity is more
//!    coherent, and a more coherent one that passes its own threshold (all `2 x 168`
//!    hypotheses counted) replaces it. A cell the CRS does not confirm is refused.
//! 6. **Successive cancellation.** A cell found has its PSS and SSS rebuilt and subtracted
//!    from the stretch ([`crate::sync_cancel`], its frames `10 ms (1 + epsilon)` apart), and the
//!    search is repeated, over offsets near those of the cells found (eNodeBs hold their
//!    carrier within 0.05 ppm, TS 36.104 §6.5.1; a vehicle adds at most a few hundred hertz
//!    of Doppler), for the weaker cells on the same carrier, until nothing passes.
//!
//! What is reported here is what the sync signals show; the receiver confirms every cell by
//! its CRS over many subframes or its MIB CRC before reporting it.

use crate::acquisition::{ACQ_FFT, ACQ_RATE_HZ, CellSearchConfig, CellSearchResult};
use crate::crs_detect::{CrsPilots, CrsPresence, CrsSymbols};
use crate::error::{LteError, invalid};
use crate::frame::{DuplexMode, FrameTiming, pss_symbols};
use crate::ofdm::{CyclicPrefix, Ofdm, SUBCARRIER_SPACING_HZ};
use crate::pss::{pss_sequence, pss_subcarrier, pss_time_domain};
use crate::pss_search::decimate;
use crate::sss::{SssSubframe, sss_sequence};
use crate::sync_cancel::{SyncCanceller, SyncInterferer};
use num_complex::{Complex32, Complex64};
use rustfft::{Fft, FftPlanner};
use std::f64::consts::PI;
use std::sync::Arc;

/// Overlap-save block of the PSS correlation at 1.92 Msps.
const BLOCK: usize = 768;
/// New lags per block (a whole number of them per half frame: 15).
const HOP: usize = BLOCK - ACQ_FFT;
/// Bin spacing of the block, Hz.
const BIN_HZ: f64 = ACQ_RATE_HZ / BLOCK as f64;
/// A half frame (5 ms) at 1.92 Msps.
pub(crate) const HALF_FRAME: usize = 75 * ACQ_FFT;
/// FFT-window advance into the CP at 1.92 Msps, samples.
const BACKOFF: usize = 2;
/// PSS candidates that may lie within this many lags of a stronger one of the same root and
/// a nearby offset are the same peak.
const PEAK_REACH: usize = 3;

/// `ln P(Gamma(k, 1) > t)` for integer `k >= 1`: `-t + ln sum_{i<k} t^i / i!`.
pub(crate) fn gamma_log_survival(k: usize, t: f64) -> f64 {
    if t <= 0.0 {
        return 0.0;
    }
    let lt = t.ln();
    let terms: Vec<f64> = (0..k.max(1))
        .scan(0.0f64, |lf, i| {
            if i > 0 {
                *lf += (i as f64).ln();
            }
            Some(i as f64 * lt - *lf)
        })
        .collect();
    let m = terms.iter().copied().fold(f64::MIN, f64::max);
    -t + m + terms.iter().map(|v| (v - m).exp()).sum::<f64>().ln()
}

/// The `t` with `P(Gamma(k, 1) > t) = p`.
pub(crate) fn gamma_threshold(k: usize, p: f64) -> f64 {
    let target = p.clamp(1e-300, 1.0).ln();
    let (mut lo, mut hi) = (0.0f64, k as f64 + 10.0);
    while gamma_log_survival(k, hi) > target {
        hi *= 2.0;
    }
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if gamma_log_survival(k, mid) > target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    hi
}

/// LTE carriers sit on a 100 kHz raster (TS 36.101 §5.7.3: `F_DL = F_DL_low + 0.1 (N_DL -
/// N_Offs-DL)` MHz).
pub const CHANNEL_RASTER_HZ: f64 = 100e3;

/// Sampling-rate error `epsilon` that goes with carrier offset `cfo_hz` at tuned centre
/// `carrier_hz` when one crystal makes the receiver's oscillator and its sampling clock: the
/// part of the offset that is not `raster_offset_hz` (the cell's carrier minus the tuned
/// centre, a choice of the user's tuning) is the oscillator's error `-epsilon f_c` (`None`: no
/// carrier known, no drift assumed).
pub fn sampling_offset(cfo_hz: f64, raster_offset_hz: f64, carrier_hz: Option<f64>) -> f64 {
    carrier_hz
        .filter(|f| *f > 0.0)
        .map_or(0.0, |fc| -(cfo_hz - raster_offset_hz) / fc)
}

/// The carrier-minus-tuning offsets `R - f_c` (R on the 100 kHz raster) that leave an
/// oscillator error within `max_ppm` for a cell seen at offset `cfo_hz`; `[0]` without a
/// carrier frequency.
fn raster_offsets(cfo_hz: f64, carrier_hz: Option<f64>, max_ppm: f64) -> Vec<f64> {
    let Some(fc) = carrier_hz.filter(|f| *f > 0.0) else {
        return vec![0.0];
    };
    let reach = max_ppm * 1e-6 * fc;
    let lo = ((fc + cfo_hz - reach) / CHANNEL_RASTER_HZ).ceil() as i64;
    let hi = ((fc + cfo_hz + reach) / CHANNEL_RASTER_HZ).floor() as i64;
    (lo..=hi)
        .map(|r| r as f64 * CHANNEL_RASTER_HZ - fc)
        .collect()
}

/// One accumulated PSS hypothesis: root, offset, the raster offset that sets its sampling
/// offset, and the summed metric per reference lag.
struct PssMap {
    n_id_2: u8,
    cfo_hz: f64,
    raster_offset_hz: f64,
    drift: f64,
    acc: Vec<f32>,
}

/// A PSS candidate above the threshold.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    n_id_2: u8,
    cfo_hz: f64,
    /// The cell's carrier minus the tuned centre (see [`sampling_offset`]).
    raster_offset_hz: f64,
    /// Sampling-rate error of the hypothesis.
    drift: f64,
    /// Reference lag (stream sample of the first half frame's PSS, drift removed).
    lag: usize,
    /// Fraction of a sample to add to `lag` (parabola through the peak and its neighbours).
    lag_frac: f64,
    /// Accumulated metric over its floor (`Gamma(K, 1)` for noise).
    score: f64,
}

/// The PSS correlator of step 1.
struct PssCorrelator {
    fwd: Arc<dyn Fft<f32>>,
    inv: Arc<dyn Fft<f32>>,
    /// Conjugate spectra of the three zero-padded PSS templates, and their energies.
    templates: Vec<(Vec<Complex32>, f64)>,
}

impl PssCorrelator {
    fn new() -> Result<Self, LteError> {
        let mut planner = FftPlanner::new();
        let fwd = planner.plan_fft_forward(BLOCK);
        let inv = planner.plan_fft_inverse(BLOCK);
        let mut templates = Vec::with_capacity(3);
        for n_id_2 in 0..3u8 {
            let t = pss_time_domain(n_id_2, ACQ_FFT)?;
            let e_t: f64 = t.iter().map(|v| v.norm_sqr() as f64).sum();
            let mut buf = vec![Complex32::new(0.0, 0.0); BLOCK];
            buf[..ACQ_FFT].copy_from_slice(&t);
            fwd.process(&mut buf);
            buf.iter_mut().for_each(|v| *v = v.conj());
            templates.push((buf, e_t));
        }
        Ok(Self {
            fwd,
            inv,
            templates,
        })
    }

    /// Step 1 over the whole half frames of `x` for `roots` x `cfos` (multiples of
    /// [`BIN_HZ`]) x the raster offsets of each (an oscillator error within `max_ppm`), or,
    /// once the receiver's sampling offset `crystal` is known (from a cell found or tracked:
    /// one crystal clocks the receiver, and a cell's own frequency error is within 0.05 ppm,
    /// TS 36.104 §6.5.1), that one hypothesis per offset; returns the maps and the number of
    /// half frames `K`.
    fn accumulate(
        &self,
        x: &[Complex32],
        roots: &[u8],
        cfos: &[f64],
        carrier_hz: Option<f64>,
        max_ppm: f64,
        crystal: Option<f64>,
    ) -> (Vec<PssMap>, usize) {
        let k = x.len().saturating_sub(ACQ_FFT) / HALF_FRAME;
        let lags = k * HALF_FRAME;
        let mut cum = vec![0.0f64; x.len() + 1];
        for (i, v) in x.iter().enumerate() {
            cum[i + 1] = cum[i] + v.norm_sqr() as f64;
        }
        // One correlation per (root, bin), accumulated into one map per raster offset.
        let mut groups: Vec<(u8, i64, Vec<PssMap>)> = Vec::new();
        for &r in roots {
            for &f in cfos {
                let rasters = match (crystal, carrier_hz.filter(|fc| *fc > 0.0)) {
                    (Some(e), Some(fc)) => vec![f + e * fc],
                    _ => raster_offsets(f, carrier_hz, max_ppm),
                };
                let maps = rasters
                    .into_iter()
                    .map(|raster| PssMap {
                        n_id_2: r,
                        cfo_hz: f,
                        raster_offset_hz: raster,
                        drift: sampling_offset(f, raster, carrier_hz),
                        acc: vec![0.0; HALF_FRAME],
                    })
                    .collect();
                groups.push((r, (f / BIN_HZ).round() as i64, maps));
            }
        }
        let mut spec = vec![Complex32::new(0.0, 0.0); BLOCK];
        let mut prod = vec![Complex32::new(0.0, 0.0); BLOCK];
        let mut metric = vec![0.0f32; HOP];
        let mut inv_energy = vec![0.0f32; HOP];
        let mut scratch = vec![
            Complex32::new(0.0, 0.0);
            self.fwd
                .get_inplace_scratch_len()
                .max(self.inv.get_inplace_scratch_len())
        ];
        let norm = 1.0 / (BLOCK as f64 * BLOCK as f64);
        let mut s = 0;
        while s < lags {
            let end = (s + BLOCK).min(x.len());
            spec.fill(Complex32::new(0.0, 0.0));
            spec[..end - s].copy_from_slice(&x[s..end]);
            self.fwd.process_with_scratch(&mut spec, &mut scratch);
            let valid = HOP.min(lags - s);
            // 1 / E_r(n), shared by every root and offset (zero for an empty window).
            for (m, w) in inv_energy.iter_mut().enumerate().take(valid) {
                let e_r = cum[s + m + ACQ_FFT] - cum[s + m];
                *w = if e_r > 0.0 { (norm / e_r) as f32 } else { 0.0 };
            }
            for (root, q, maps) in groups.iter_mut() {
                let (t, e_t) = &self.templates[*root as usize];
                // Mixing by -f is X(k + q).
                let q = q.rem_euclid(BLOCK as i64) as usize;
                let (head, tail) = spec.split_at(q);
                for ((p, tv), xv) in prod.iter_mut().zip(t).zip(tail.iter().chain(head)) {
                    *p = xv * tv;
                }
                self.inv.process_with_scratch(&mut prod, &mut scratch);
                let inv_e_t = (1.0 / e_t) as f32;
                for ((out, c), w) in metric.iter_mut().zip(&prod).zip(&inv_energy).take(valid) {
                    *out = c.norm_sqr() * w * inv_e_t;
                }
                for map in maps.iter_mut() {
                    accumulate_block(&mut map.acc, &metric[..valid], s, 1.0 - map.drift);
                }
            }
            s += HOP;
        }
        (groups.into_iter().flat_map(|(_, _, m)| m).collect(), k)
    }
}

/// Adds the metrics of stream samples `s .. s + metric.len()` to `acc` at their reference
/// lags `round(n scale) mod HALF_FRAME`. Within a block of `HOP` lags `round(n scale) - n`
/// changes by at most one (`|1 - scale|` is below 1e-3), so the block is added as at most two
/// contiguous runs (and their wraps), not lag by lag.
fn accumulate_block(acc: &mut [f32], metric: &[f32], s: usize, scale: f64) {
    let shift = |n: usize| (n as f64 * scale).round() as i64 - n as i64;
    let mut m = 0;
    while m < metric.len() {
        let d = shift(s + m);
        // The end of the run with this shift (binary search: the shift is monotonic).
        let (mut lo, mut hi) = (m, metric.len());
        while hi - lo > 1 {
            let mid = (lo + hi) / 2;
            if shift(s + mid) == d {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let start = (s as i64 + m as i64 + d).rem_euclid(HALF_FRAME as i64) as usize;
        add_wrapped(acc, &metric[m..hi], start);
        m = hi;
    }
}

/// `acc[(start + i) mod len] += v[i]`.
fn add_wrapped(acc: &mut [f32], v: &[f32], start: usize) {
    let first = (acc.len() - start).min(v.len());
    for (a, b) in acc[start..start + first].iter_mut().zip(&v[..first]) {
        *a += b;
    }
    for (a, b) in acc.iter_mut().zip(&v[first..]) {
        *a += b;
    }
}

/// Step 2: every local maximum over the threshold, strongest first, one per peak.
fn candidates(maps: &[PssMap], k: usize, p_false_alarm: f64) -> Vec<Candidate> {
    let trials = (maps.len() * HALF_FRAME) as f64;
    let t = gamma_threshold(k, p_false_alarm / trials);
    let mut out: Vec<Candidate> = Vec::new();
    for map in maps {
        let mut sorted = map.acc.clone();
        let mid = sorted.len() / 2;
        let (_, median, _) = sorted.select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
        let floor = *median as f64 / (k as f64 - 1.0 / 3.0).max(0.5);
        if floor <= 0.0 {
            continue;
        }
        let n = map.acc.len();
        for (lag, &v) in map.acc.iter().enumerate() {
            let score = v as f64 / floor;
            if score <= t {
                continue;
            }
            let local_max = (1..=PEAK_REACH)
                .all(|d| map.acc[(lag + d) % n] <= v && map.acc[(lag + n - d) % n] < v);
            if local_max {
                let (a, c) = (
                    map.acc[(lag + n - 1) % n] as f64,
                    map.acc[(lag + 1) % n] as f64,
                );
                let den = a - 2.0 * v as f64 + c;
                let lag_frac = if den < 0.0 {
                    (0.5 * (a - c) / den).clamp(-0.5, 0.5)
                } else {
                    0.0
                };
                out.push(Candidate {
                    n_id_2: map.n_id_2,
                    cfo_hz: map.cfo_hz,
                    raster_offset_hz: map.raster_offset_hz,
                    drift: map.drift,
                    lag,
                    lag_frac,
                    score,
                });
            }
        }
    }
    out.sort_by(|a, b| b.score.total_cmp(&a.score));
    let mut kept: Vec<Candidate> = Vec::new();
    // A stronger peak of the same root near the same offset is the same cell; under another
    // sampling-offset hypothesis its peak sits up to the drift difference over the stretch
    // away (and smeared), so that much lag counts as the same peak too.
    let stretch = (k * HALF_FRAME) as f64;
    for c in out {
        let same = kept.iter().any(|q| {
            let reach = PEAK_REACH + ((q.drift - c.drift).abs() * stretch).ceil() as usize;
            q.n_id_2 == c.n_id_2
                && half_frame_distance(q.lag, c.lag) <= reach
                && (q.cfo_hz - c.cfo_hz).abs() <= 1.5 * BIN_HZ * 2.0
        });
        if !same {
            kept.push(c);
        }
    }
    kept
}

/// The 62 central subcarriers of the 1.92 Msps symbol whose useful part starts at stream
/// sample `n` of `x`, with offset `f_hz` removed (phase referred to sample 0).
fn demod(x: &[Complex32], n: usize, f_hz: f64, ofdm: &Ofdm) -> Option<Vec<Complex32>> {
    let y = grid_at(x, n, f_hz, ofdm)?;
    Some((0..62).map(|i| y[pss_subcarrier(i, 6)]).collect())
}

/// Sampling-rate errors searched about the one a candidate's carrier offset implies, +-.
const DRIFT_SEARCH: f64 = 40e-6;
/// Step of that search's coarse pass (a fine pass follows at 1/20 of it).
const DRIFT_STEP: f64 = 0.1e-6;

/// The receiver's sampling-rate error measured from the timing of candidate `c`'s PSS over
/// the stretch, not inferred from its carrier offset: an rtl-sdr's tuner synthesises its
/// oscillator with a fractional-N step, so the carrier offset carries a part (kilohertz at
/// 2.6 GHz on the shared captures) that the sampling clock does not, and a drift inferred
/// from it walks the code a microsecond a second off a tracked cell.
///
/// Per half frame `j` the PSS in its window gives `P_j(delta) = |sum_k Y_k d_k* e^{j 2 pi k
/// delta / N}|^2` on a grid of 1/50 sample (the matched filter of the known symbol at a
/// delay of `delta` samples); the PSS of half frame `j` starts at `t_0 + j HALF_FRAME (1 +
/// epsilon)`, and `(t_0, epsilon)` maximise `sum_j P_j` (the non-coherent maximum-likelihood
/// estimate, as the detection itself: one noisy half frame cannot pull it), `epsilon`
/// within [`DRIFT_SEARCH`] of the candidate's. `None` with fewer than 8 half frames, or
/// when the maximum lies on the edge of that range.
fn measure_drift(
    x: &[Complex32],
    c: &Candidate,
    cfo_hz: f64,
    ofdm: &Ofdm,
) -> Result<Option<StreamClock>, LteError> {
    const GRID: f64 = 0.02;
    let d = pss_sequence(c.n_id_2)?;
    let n_fft = ofdm.fft_size() as f64;
    // Frequencies of the 62 subcarriers in subcarrier spacings (the grid skips the DC).
    let ks: Vec<f64> = (0..62)
        .map(|i| {
            let g = pss_subcarrier(i, 6) as f64;
            if g < 36.0 { g - 36.0 } else { g - 35.0 }
        })
        .collect();
    let positions = pss_positions(c, x.len(), 0);
    // Delays about each window's opening: its PSS within the peak's reach, and what the
    // drift range moves it over the stretch.
    let span = positions
        .last()
        .map_or(0.0, |p| p.0 as f64 * HALF_FRAME as f64);
    let reach = (PEAK_REACH + BACKOFF) as f64 + DRIFT_SEARCH * span + 1.0;
    let m = (2.0 * reach / GRID).round() as usize + 1;
    let delta_at = |i: usize| BACKOFF as f64 - reach + i as f64 * GRID;
    // The map |sum_k h_k e^{j 2 pi delta k / N}|^2 on the grid delta_at(i): the subcarrier
    // indices k are integers, so it is periodic in delta with period N and one inverse DFT of
    // L = N / GRID points (h_k turned to start at delta_at(0), placed at bin k mod L) gives a
    // whole period; the grid's m points read it modulo L. Exactly the direct sum, at one FFT
    // per window instead of 62 m phasors.
    let l = (n_fft / GRID).round() as usize;
    let ifft = FftPlanner::<f64>::new().plan_fft_inverse(l);
    let start = 2.0 * PI * delta_at(0) / n_fft;
    let turn: Vec<Complex64> = ks
        .iter()
        .map(|&k| Complex64::from_polar(1.0, start * k))
        .collect();
    let mut buf = vec![Complex64::new(0.0, 0.0); l];
    let mut maps: Vec<(f64, f64, Vec<f32>)> = Vec::new();
    for &(j, n) in &positions {
        let Some(y) = demod(x, n - BACKOFF, cfo_hz, ofdm) else {
            continue;
        };
        buf.fill(Complex64::new(0.0, 0.0));
        for ((a, b), (&k, t)) in y.iter().zip(&d).zip(ks.iter().zip(&turn)) {
            let v = a * b.conj();
            buf[(k as i64).rem_euclid(l as i64) as usize] +=
                Complex64::new(v.re as f64, v.im as f64) * t;
        }
        ifft.process(&mut buf);
        let p: Vec<f32> = (0..m).map(|i| buf[i % l].norm_sqr() as f32).collect();
        maps.push((j as f64, (n - BACKOFF) as f64, p));
    }
    if maps.len() < 8 {
        return Ok(None);
    }
    let (j0, w0) = (maps[0].0, maps[0].1);
    let total = |i0: f64, eps: f64| -> f64 {
        let t0 = w0 + delta_at(0) + i0 * GRID;
        maps.iter()
            .map(|(j, w, p)| {
                let delta = t0 + (j - j0) * HALF_FRAME as f64 * (1.0 + eps) - w;
                let i = ((delta - delta_at(0)) / GRID).round();
                if i >= 0.0 && (i as usize) < m {
                    p[i as usize] as f64
                } else {
                    0.0
                }
            })
            .sum()
    };
    // Coarse: 0.1 ppm and 5 grid steps; then 0.005 ppm and every grid step about the best.
    // The first window opens where the candidate's lag puts its PSS (later ones drift from
    // their openings by up to DRIFT_SEARCH span, the first by no more than the peak's reach):
    // its delay is searched within PEAK_REACH + 2 samples of BACKOFF only.
    let coarse = (DRIFT_SEARCH / DRIFT_STEP).round() as i64;
    let near = (PEAK_REACH + 2) as f64;
    let i_lo = ((reach - near) / GRID).floor().max(0.0) as usize;
    let i_hi = (((reach + near) / GRID).ceil() as usize).min(m);
    let mut best = (f64::MIN, 0.0f64, c.drift);
    for e in -coarse..=coarse {
        let eps = c.drift + e as f64 * DRIFT_STEP;
        for i0 in (i_lo..i_hi).step_by(5) {
            let v = total(i0 as f64, eps);
            if v > best.0 {
                best = (v, i0 as f64, eps);
            }
        }
    }
    if (best.2 - c.drift).abs() >= DRIFT_SEARCH - DRIFT_STEP / 2.0 {
        return Ok(None);
    }
    let (i_c, e_c) = (best.1, best.2);
    for e in -20..=20 {
        let eps = e_c + e as f64 * DRIFT_STEP / 20.0;
        for di in -5..=5 {
            let i0 = i_c + di as f64;
            if i0 < 0.0 {
                continue;
            }
            let v = total(i0, eps);
            if v > best.0 {
                best = (v, i0, eps);
            }
        }
    }
    // Each half frame's own delay against the line: a recording that lost or repeated
    // samples (a dongle's USB overrun) steps here and stays stepped.
    let t0 = w0 + delta_at(0) + best.1 * GRID;
    let mut points: Vec<(f64, f64, f64)> = maps
        .iter()
        .map(|(j, w, p)| {
            let (i, v) = p
                .iter()
                .enumerate()
                .fold((0, 0.0f32), |a, (i, &v)| if v > a.1 { (i, v) } else { a });
            let t = w + delta_at(i);
            (
                *j,
                t - t0 - (j - j0) * HALF_FRAME as f64 * (1.0 + best.2),
                v as f64,
            )
        })
        .collect();
    let mut powers: Vec<f64> = points.iter().map(|p| p.2).collect();
    powers.sort_by(f64::total_cmp);
    let floor = 0.25 * powers[powers.len() / 2];
    points.retain(|p| p.2 >= floor);
    Ok(Some(StreamClock::from_residuals(best.2, t0, &points)))
}

/// A step of at least this many samples between half frames (confirmed by the next one) is a
/// discontinuity of the recording, not noise (a strong PSS times itself to a tenth).
const STEP_SAMPLES: f64 = 1.5;

/// The stream's clock over a stretch, from one cell's PSS: the sampling-rate error and the
/// steps of a recording that lost or repeated samples.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct StreamClock {
    /// Sampling-rate error `epsilon`.
    pub epsilon: f64,
    /// (stream sample from which it holds, samples added to the timing of the stretch's
    /// first segment): one per discontinuity, in stream order.
    pub steps: Vec<(f64, f64)>,
}

impl StreamClock {
    /// From the delays `(half frame j, delay against the first line, power)` of a cell's PSS
    /// (the line starting at stream sample `t0` with `epsilon`): segments split where the
    /// delay steps by [`STEP_SAMPLES`] and the next half frame agrees (a lone outlier is
    /// dropped), then one slope fitted to every segment with an intercept each.
    fn from_residuals(epsilon: f64, t0: f64, points: &[(f64, f64, f64)]) -> Self {
        let mut segments: Vec<Vec<(f64, f64)>> = Vec::new();
        for (i, &(j, r, _)) in points.iter().enumerate() {
            let level = segments
                .last()
                .map(|s| s.iter().map(|p| p.1).sum::<f64>() / s.len() as f64);
            match level {
                None => segments.push(vec![(j, r)]),
                Some(l) if (r - l).abs() <= STEP_SAMPLES => {
                    if let Some(s) = segments.last_mut() {
                        s.push((j, r));
                    }
                }
                Some(_) => {
                    let confirmed = points
                        .get(i + 1)
                        .is_some_and(|q| (q.1 - r).abs() <= STEP_SAMPLES);
                    if confirmed {
                        segments.push(vec![(j, r)]);
                    }
                }
            }
        }
        // One slope for every segment (its own intercept each).
        let (mut sxy, mut sxx) = (0.0f64, 0.0f64);
        for s in &segments {
            let n = s.len() as f64;
            let (mj, mr) = (
                s.iter().map(|p| p.0).sum::<f64>() / n,
                s.iter().map(|p| p.1).sum::<f64>() / n,
            );
            sxy += s.iter().map(|p| (p.0 - mj) * (p.1 - mr)).sum::<f64>();
            sxx += s.iter().map(|p| (p.0 - mj).powi(2)).sum::<f64>();
        }
        let slope = if sxx > 0.0 { sxy / sxx } else { 0.0 };
        let epsilon = epsilon + slope / HALF_FRAME as f64;
        let level =
            |s: &Vec<(f64, f64)>| s.iter().map(|p| p.1 - slope * p.0).sum::<f64>() / s.len() as f64;
        let first = segments.first().map_or(0.0, level);
        let mut steps = Vec::new();
        for w in segments.windows(2) {
            let (last, next) = (w[0][w[0].len() - 1].0, w[1][0].0);
            // From midway between the last half frame of one and the first of the next.
            let at = t0 + 0.5 * (last + next) * HALF_FRAME as f64 * (1.0 + epsilon);
            steps.push((at, level(&w[1]) - first));
        }
        Self { epsilon, steps }
    }
}

/// Stream positions (1.92 Msps) of the PSS useful starts of candidate `c`, one per half frame
/// `j = 0, 1, ...`, that lie in `x` with room for an SSS `reach` samples before.
fn pss_positions(c: &Candidate, len: usize, reach: usize) -> Vec<(usize, usize)> {
    let scale = 1.0 - c.drift;
    (0..)
        .map(|j| {
            (
                j,
                ((c.lag + j * HALF_FRAME) as f64 / scale).round() as usize,
            )
        })
        .take_while(|&(_, n)| n + ACQ_FFT <= len)
        .filter(|&(_, n)| n >= reach + BACKOFF)
        .collect()
}

/// The SSS hypotheses of one test: (duplex, CP, sequence pair per `N_ID^(1)`).
struct SssHypothesis {
    duplex: DuplexMode,
    cp: CyclicPrefix,
    offset: usize,
}

/// The best SSS hypothesis of step 3 for candidate `c`: (score `62 sum_j m_j`, `N_ID^(1)`,
/// the SSS seen in the first half frame, duplex, CP, half frames used).
type SssBest = (f64, u16, SssSubframe, DuplexMode, CyclicPrefix, usize);

fn sss_test(
    x: &[Complex32],
    c: &Candidate,
    n_id_1s: &[u16],
    ofdm: &Ofdm,
) -> Result<Option<SssBest>, LteError> {
    let d = pss_sequence(c.n_id_2)?;
    let mut hyps = Vec::new();
    for duplex in [DuplexMode::Fdd, DuplexMode::Tdd] {
        for cp in [CyclicPrefix::Normal, CyclicPrefix::Extended] {
            let offset = FrameTiming::new(ACQ_FFT, cp)?.sss_to_pss(duplex);
            hyps.push(SssHypothesis { duplex, cp, offset });
        }
    }
    let reach = hyps.iter().map(|h| h.offset).max().unwrap_or(0);
    let positions = pss_positions(c, x.len(), reach);
    let k = positions.len();
    if k == 0 {
        return Ok(None);
    }
    let mut seqs = Vec::with_capacity(n_id_1s.len());
    for &n1 in n_id_1s {
        seqs.push([
            sss_sequence(n1, c.n_id_2, SssSubframe::Zero)?,
            sss_sequence(n1, c.n_id_2, SssSubframe::Five)?,
        ]);
    }
    let mut best: Option<SssBest> = None;
    for h in &hyps {
        // Per half frame j: z(k) = Y_s(k) H*(k) and its normaliser E_y E_h.
        let mut zs: Vec<(usize, Vec<Complex32>, f64)> = Vec::with_capacity(k);
        for &(j, n) in &positions {
            let (Some(yp), Some(ys)) = (
                demod(x, n - BACKOFF, c.cfo_hz, ofdm),
                demod(x, n - h.offset - BACKOFF, c.cfo_hz, ofdm),
            ) else {
                continue;
            };
            let hch: Vec<Complex32> = yp.iter().zip(&d).map(|(y, dv)| y * dv.conj()).collect();
            let e_h: f64 = hch.iter().map(|v| v.norm_sqr() as f64).sum();
            let e_y: f64 = ys.iter().map(|v| v.norm_sqr() as f64).sum();
            let z = ys.iter().zip(&hch).map(|(y, hv)| y * hv.conj()).collect();
            zs.push((j, z, (e_y * e_h).max(1e-30)));
        }
        for (i, seq) in seqs.iter().enumerate() {
            for first in 0..2usize {
                let score: f64 = zs
                    .iter()
                    .map(|(j, z, norm)| {
                        let q = &seq[(first + j) % 2];
                        let v: Complex32 = z.iter().zip(q).map(|(zv, &dv)| zv * dv).sum();
                        v.norm_sqr() as f64 / norm
                    })
                    .sum::<f64>()
                    * 62.0;
                if best.as_ref().is_none_or(|b| score > b.0) {
                    let sf = if first == 0 {
                        SssSubframe::Zero
                    } else {
                        SssSubframe::Five
                    };
                    best = Some((score, n_id_1s[i], sf, h.duplex, h.cp, zs.len()));
                }
            }
        }
    }
    Ok(best)
}

/// Step 4: the candidate's carrier offset from its PSS over the stretch, then the cyclic
/// prefixes, then the 5 ms PSS-to-PSS phase.
///
/// (a) The two halves of every SSS window (33 us apart, unambiguous within +-15 kHz), their
/// products summed coherently over the half frames: the SSS, not the PSS, whose Zadoff-Chu
/// sequence couples frequency and delay (at a lag a fraction of a sample off, the PSS halves
/// read the offset hundreds of hertz towards the coarse bin). (b) Van de Beek's CP estimate (chapter
/// Section 6.2.1) over every symbol of the stretch at the cell's frame timing, taken when it
/// moves (a) by less than a kilohertz: the cells of one network share their carrier to within
/// 0.05 ppm (TS 36.104 §6.5.1), so the other cells' prefixes hardly bias it. (c) The phase
/// from one PSS to the next (+-100 Hz), summed over the stretch. The SSS-to-PSS phase is not
/// used: eNodeBs that switch their sync signals between antennas (a 2-port cell of the shared
/// rtl-sdr captures does) leave it random from one half frame to the next.
fn refine_cfo(
    x: &[Complex32],
    c: &Candidate,
    sss: &SssBest,
    known_cfos: &[f64],
    ofdm: &Ofdm,
) -> Result<f64, LteError> {
    let (_, n_id_1, first, duplex, cp, _) = *sss;
    let timing = FrameTiming::new(ACQ_FFT, cp)?;
    let off = timing.sss_to_pss(duplex);
    let positions = pss_positions(c, x.len(), off);
    let ofdm_cp = Ofdm::new(ACQ_FFT, 6, cp)?;
    let sss_time = |sf: SssSubframe| -> Result<Vec<Complex32>, LteError> {
        let mut g = vec![Complex32::new(0.0, 0.0); 72];
        for (i, v) in sss_sequence(n_id_1, c.n_id_2, sf)?.into_iter().enumerate() {
            g[pss_subcarrier(i, 6)] = Complex32::new(v, 0.0);
        }
        let sym = ofdm_cp.modulate_symbol(1, &g)?;
        Ok(sym[ofdm_cp.cp_len(1)..].to_vec())
    };
    let templates = [sss_time(SssSubframe::Zero)?, sss_time(SssSubframe::Five)?];
    let first_i = usize::from(first == SssSubframe::Five);
    let half = ACQ_FFT / 2;
    let w = -2.0 * PI * c.cfo_hz / ACQ_RATE_HZ;
    let c64 = |v: Complex32| Complex64::new(v.re as f64, v.im as f64);
    let split: Complex64 = positions
        .iter()
        .map(|&(j, n)| {
            let t = &templates[(first_i + j) % 2];
            let u = n - off;
            let part = |a: usize, b: usize| -> Complex64 {
                (a..b)
                    .map(|i| c64(x[u + i] * t[i].conj()) * Complex64::from_polar(1.0, w * i as f64))
                    .sum()
            };
            part(half, ACQ_FFT) * part(0, half).conj()
        })
        .sum();
    let f1 = c.cfo_hz + split.arg() * ACQ_RATE_HZ / (2.0 * PI * half as f64);
    // (b) The CRS of slots 0 and 1 (and 10 and 11), 0.5 ms apart on the same subcarriers.
    let pss_sym = pss_symbols(duplex, cp)[if first == SssSubframe::Zero { 0 } else { 1 }];
    let frame_start = c.lag as f64 - timing.useful_start(pss_sym) as f64;
    let drift = c.drift;
    let f2 = match crs_slot_phase(x, frame_start, drift, n_id_1 * 3 + c.n_id_2 as u16, cp, f1)? {
        Some(d) => f1 + d,
        None => f1,
    };
    // The slot-to-slot phase repeats every 1 / 0.5 ms: with cells of the network found
    // already (their carriers within 0.05 ppm of each other, TS 36.104 §6.5.1), the repeat
    // nearest to one of theirs; otherwise the one nearest (a).
    let period = ACQ_RATE_HZ / (ofdm.slot_len() as f64 * (1.0 + drift));
    let f2 = (-3..=3)
        .map(|m| f2 + m as f64 * period)
        .min_by(|a, b| {
            let dist = |f: f64| {
                known_cfos
                    .iter()
                    .map(|k| (f - k).abs())
                    .fold(f64::INFINITY, f64::min)
            };
            dist(*a).total_cmp(&dist(*b))
        })
        .filter(|_| !known_cfos.is_empty())
        .unwrap_or(f2);
    // (c) PSS to PSS (phases referred to stream sample 0: the residual alone turns them).
    let d = pss_sequence(c.n_id_2)?;
    let h: Vec<(usize, Complex64)> = positions
        .iter()
        .filter_map(|&(j, n)| {
            let yp = demod(x, n - BACKOFF.min(n), f2, ofdm)?;
            Some((j, c64(yp.iter().zip(&d).map(|(y, dv)| y * dv.conj()).sum())))
        })
        .collect();
    let s: Complex64 = h
        .windows(2)
        .filter(|w| w[1].0 == w[0].0 + 1)
        .map(|w| w[1].1 * w[0].1.conj())
        .sum();
    if s.norm() == 0.0 {
        return Ok(f2);
    }
    let dt = HALF_FRAME as f64 / (1.0 - c.drift) / ACQ_RATE_HZ;
    Ok(f2 + s.arg() / (2.0 * PI * dt))
}

/// Residual offset (Hz, within +-1 kHz) of cell `cell_id` in `x` (1.92 Msps) after removing
/// `f_hz`, from its port-0 pilots `P_s(k) = Y_s(k) r_s*(k)` on the same subcarriers of slots
/// `s` and `s + 1` (s = 0, 10) of every frame: `arg sum P_s+1 P_s* / (2 pi 0.5 ms)`. Slots 0,
/// 1, 10 and 11 are downlink in FDD and every TDD configuration.
fn crs_slot_phase(
    x: &[Complex32],
    frame_start: f64,
    drift: f64,
    cell_id: u16,
    cp: CyclicPrefix,
    f_hz: f64,
) -> Result<Option<f64>, LteError> {
    let ofdm = Ofdm::new(ACQ_FFT, 6, cp)?;
    let frame = (20 * ofdm.slot_len()) as f64 * (1.0 + drift);
    let slot_s = ofdm.slot_len() as f64 * (1.0 + drift) / ACQ_RATE_HZ;
    let n_symb = cp.symbols_per_slot();
    let refs = CrsPilots::new(cell_id, cp)?;
    let pilots = |f0: f64, slot: usize, l: usize| -> Result<Option<Vec<Complex32>>, LteError> {
        let u = f0 + (slot * ofdm.slot_len() + ofdm.useful_offset_in_slot(l)) as f64;
        let n = u.round() as i64 - BACKOFF as i64;
        if n < 0 || n as usize + ACQ_FFT > x.len() {
            return Ok(None);
        }
        let Some(y) = grid_at(x, n as usize, f_hz, &ofdm) else {
            return Ok(None);
        };
        Ok(Some(
            refs.at(slot, l)
                .iter()
                .map(|e| y[e.k] * e.value.conj())
                .collect(),
        ))
    };
    let mut acc = Complex64::new(0.0, 0.0);
    let frames = (x.len() as f64 / frame).ceil() as i64;
    for m in -1..=frames {
        let f0 = frame_start + m as f64 * frame;
        for slot in [0usize, 10] {
            for l in [0, n_symb - 3] {
                let (Some(a), Some(b)) = (pilots(f0, slot, l)?, pilots(f0, slot + 1, l)?) else {
                    continue;
                };
                for (p, q) in a.iter().zip(&b) {
                    let v = q * p.conj();
                    acc += Complex64::new(v.re as f64, v.im as f64);
                }
            }
        }
    }
    if acc.norm() == 0.0 {
        return Ok(None);
    }
    Ok(Some(acc.arg() / (2.0 * PI * slot_s)))
}

/// The 72 central subcarriers of the symbol whose FFT window starts at `n` (1.92 Msps),
/// offset `f_hz` removed with its phase referred to sample 0.
fn grid_at(x: &[Complex32], n: usize, f_hz: f64, ofdm: &Ofdm) -> Option<Vec<Complex32>> {
    if n + ACQ_FFT > x.len() {
        return None;
    }
    let w = -2.0 * PI * f_hz / ACQ_RATE_HZ;
    let seg: Vec<Complex32> = (0..ACQ_FFT)
        .map(|i| {
            let ph = (w * (n + i) as f64).rem_euclid(2.0 * PI);
            x[n + i] * Complex32::new(ph.cos() as f32, ph.sin() as f32)
        })
        .collect();
    ofdm.demodulate_symbol(&seg).ok()
}

/// Settings of [`scan_cells`] beyond [`CellSearchConfig`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanContext<'a> {
    /// RF carrier (Hz), for the sampling offset that goes with a carrier offset.
    pub carrier_hz: Option<f64>,
    /// Only these cell identities (`None`: any).
    pub only: Option<&'a [u16]>,
    /// Carrier offsets of cells already known (the search for more stays near them).
    pub known_cfos_hz: &'a [f64],
}

/// The cells whose sync signals `samples` (at `fft_size * 15 kHz`; the first
/// `cfg.max_search_s` of them are searched) show, strongest first, after the sync symbols of
/// `cancel` (cells already tracked) are removed. Sample indices in the results are relative
/// to `samples`; `frame_start` is the first frame start at or after `-1 frame`.
pub fn scan_cells(
    samples: &[Complex32],
    fft_size: usize,
    cfg: &CellSearchConfig,
    ctx: &ScanContext<'_>,
    cancel: &[SyncInterferer],
) -> Result<ScanOutcome, LteError> {
    if fft_size == 0 || !fft_size.is_multiple_of(ACQ_FFT) {
        return Err(invalid("fft_size", fft_size, "a positive multiple of 128"));
    }
    if !(cfg.cfo_step_hz > 0.0 && cfg.max_cfo_hz >= 0.0 && cfg.max_cfo_hz <= 480e3) {
        return Err(invalid(
            "cfo search",
            format!("{} / {}", cfg.max_cfo_hz, cfg.cfo_step_hz),
            "step > 0, 0 <= max <= 480 kHz",
        ));
    }
    if !(cfg.p_false_alarm > 0.0 && cfg.p_false_alarm < 1.0) {
        return Err(invalid("p_false_alarm", cfg.p_false_alarm, "0 < p < 1"));
    }
    let ratio = fft_size / ACQ_FFT;
    let fs = fft_size as f64 * SUBCARRIER_SPACING_HZ;
    let max_len = ((cfg.max_search_s * fs) as usize).max(fft_size);
    let head = &samples[..samples.len().min(max_len)];
    let mut x = decimate(head, ratio);
    if x.len() < HALF_FRAME + ACQ_FFT {
        return Err(LteError::NotEnoughSamples {
            stage: "cell scan (one 5 ms half frame)",
            needed: (HALF_FRAME + ACQ_FFT) * ratio,
            got: samples.len(),
        });
    }
    // The DC of an 8-bit dongle (a constant over the stretch) is not a cell's.
    let mean: Complex32 = x.iter().sum::<Complex32>() / x.len() as f32;
    x.iter_mut().for_each(|v| *v -= mean);
    if !cancel.is_empty() {
        SyncCanceller::new(ACQ_FFT, cancel)?.cancel(&mut x, 0)?;
    }
    let roots: Vec<u8> = match ctx.only {
        Some(ids) => {
            let mut r: Vec<u8> = ids.iter().map(|&p| (p % 3) as u8).collect();
            r.sort_unstable();
            r.dedup();
            r
        }
        None => vec![0, 1, 2],
    };
    let correlator = PssCorrelator::new()?;
    let ofdm = Ofdm::new(ACQ_FFT, 6, CyclicPrefix::Normal)?;
    let step_bins = (cfg.cfo_step_hz / BIN_HZ).round().max(1.0);
    let step = step_bins * BIN_HZ;
    let wide: Vec<f64> = {
        let n = (cfg.max_cfo_hz / step).floor() as i64;
        (-n..=n).map(|b| b as f64 * step).collect()
    };
    let mut known_cfos: Vec<f64> = ctx.known_cfos_hz.to_vec();
    known_cfos.extend(cancel.iter().map(|c| c.doppler_hz));
    let mut found: Vec<CellSearchResult> = Vec::new();
    let mut found_crs: Vec<CrsPresence> = Vec::new();
    let mut rejected = Vec::new();
    // Candidates whose cell the CRS did not confirm (root, lag): not tried again.
    let mut refused: Vec<(u8, usize)> = Vec::new();
    // The stream's clock: a tracked cell's crystal, else measured on the first cell found
    // (one crystal and one sample stream serve every cell).
    let mut clock: Option<StreamClock> = cancel.first().map(|c| StreamClock {
        epsilon: c.drift,
        steps: Vec::new(),
    });
    while found.len() < cfg.max_cells {
        let cfos = if known_cfos.is_empty() {
            wide.clone()
        } else {
            near(&known_cfos, cfg.neighbour_cfo_hz, step)
        };
        let crystal = clock.as_ref().map(|k| k.epsilon);
        let (maps, k) = correlator.accumulate(
            &x,
            &roots,
            &cfos,
            ctx.carrier_hz,
            cfg.max_clock_ppm,
            crystal,
        );
        let cands = candidates(&maps, k, cfg.p_false_alarm);
        // Cells found or tracked already are not found again (a residue of their PSS,
        // cancelled, can still pass at another lag or offset).
        let taken: Vec<u16> = found
            .iter()
            .map(|f| f.cell_id)
            .chain(cancel.iter().map(|i| 3 * i.n_id_1 + i.n_id_2 as u16))
            .collect();
        let mut hit = None;
        for c in cands.iter().take(cfg.candidates.max(1)) {
            if found.iter().any(|f| same_cell_peak(f, c, ratio))
                || refused
                    .iter()
                    .any(|&(r, lag)| r == c.n_id_2 && half_frame_distance(lag, c.lag) <= PEAK_REACH)
            {
                continue;
            }
            let ids: Vec<u16> = identities(ctx.only, c.n_id_2)
                .into_iter()
                .filter(|&n1| !taken.contains(&(3 * n1 + c.n_id_2 as u16)))
                .collect();
            if ids.is_empty() {
                continue;
            }
            let Some(best) = sss_test(&x, c, &ids, &ofdm)? else {
                continue;
            };
            // Every hypothesis of every candidate tried counts against the false alarms.
            let hypotheses = (ids.len() * 8 * cfg.candidates.max(1)) as f64;
            let threshold = gamma_threshold(best.5, cfg.p_false_alarm / hypotheses);
            if best.0 <= threshold {
                continue;
            }
            let cfo_hz = refine_cfo(&x, c, &best, &known_cfos, &ofdm)?;
            let cell = result(
                samples,
                fft_size,
                c,
                &best,
                threshold,
                cfo_hz,
                ctx.carrier_hz,
            )?;
            let this_clock = match &clock {
                Some(k) => Some(k.clone()),
                None => measure_drift(&x, c, cell.cfo_hz, &ofdm)?,
            };
            let cell = with_clock(cell, this_clock.as_ref(), ctx.carrier_hz);
            // Confirmed by its CRS over the stretch (at 1.92 Msps), or refused.
            let steps = this_clock.as_ref().map_or(&[][..], |k| &k.steps[..]);
            let (cell, presence) = crs_identify(
                &x,
                samples,
                fft_size,
                c,
                &best,
                threshold,
                cell,
                steps,
                &known_cfos,
                cfg,
                ctx,
            )?;
            let cell = with_clock(cell, this_clock.as_ref(), ctx.carrier_hz);
            // A cell found or tracked already, recognised by its CRS: a residue of its sync
            // signals, not a new cell (and not a phantom to report).
            if presence.confirmed() && taken.contains(&cell.cell_id) {
                refused.push((c.n_id_2, c.lag));
                continue;
            }
            if presence.confirmed() {
                if clock.is_none() {
                    clock = this_clock;
                }
                hit = Some((cell, c.lag_frac, presence));
                break;
            }
            refused.push((c.n_id_2, c.lag));
            rejected.push((cell, presence));
        }
        let Some((cell, frac, presence)) = hit else {
            break;
        };
        let cfo_hz = cell.cfo_hz;
        // Cancelled at the fractional timing of its PSS peak: a regressor a sample off takes
        // out little of the symbol.
        let frame_start_s = (cell.frame_start as f64 + frac * ratio as f64) / fs;
        let interferer = SyncInterferer::new(&cell, frame_start_s, cfo_hz)
            .with_drift(cell.sampling_offset_ppm * 1e-6);
        SyncCanceller::new(ACQ_FFT, std::slice::from_ref(&interferer))?.cancel(&mut x, 0)?;
        known_cfos.push(cfo_hz);
        found.push(cell);
        found_crs.push(presence);
    }
    let discontinuities = clock.map_or_else(Vec::new, |k| {
        let mut last = 0.0;
        k.steps
            .iter()
            .map(|&(at, offset)| {
                let step = offset - last;
                last = offset;
                (at / ACQ_RATE_HZ, step / ACQ_RATE_HZ)
            })
            .collect()
    });
    Ok(ScanOutcome {
        cells: found,
        crs: found_crs,
        rejected,
        discontinuities,
    })
}

/// Step 5: the CRS of the stretch as a test of the identity. The SSS chose `cell`'s
/// `N_ID^(1)` from 62 subcarriers per half frame, where the SSS of the other cells of the
/// site (same `N_ID^(1)`, other roots) and of same-root cells leave deterministic residues;
/// the port-0 CRS has some 300 pilots per frame. Every `N_ID^(1)` of the root is tried at both
/// half-frame timings: when another identity's CRS is more coherent than the SSS's choice and
/// passes a threshold that counts all `2 x 168` hypotheses, and whose own SSS passes, the
/// cell is that identity; otherwise a more coherent rival leaves the choice refused.
#[allow(clippy::too_many_arguments)]
fn crs_identify(
    x: &[Complex32],
    samples: &[Complex32],
    fft_size: usize,
    c: &Candidate,
    best: &SssBest,
    threshold: f64,
    cell: CellSearchResult,
    steps: &[(f64, f64)],
    known_cfos: &[f64],
    cfg: &CellSearchConfig,
    ctx: &ScanContext<'_>,
) -> Result<(CellSearchResult, CrsPresence), LteError> {
    let ratio = fft_size / ACQ_FFT;
    let y = crate::cfo::mix(x, -cell.cfo_hz, ACQ_RATE_HZ);
    let drift = cell.sampling_offset_ppm * 1e-6;
    let read = |cell: &CellSearchResult| {
        CrsSymbols::new(
            &y,
            cell.frame_start.div_euclid(ratio as i64),
            drift,
            steps,
            ACQ_FFT,
            cell.duplex,
            cell.cp,
        )
    };
    let chosen = read(&cell)?.presence(cell.cell_id, 0, cfg.p_false_alarm)?;
    let ids = identities(ctx.only, c.n_id_2);
    // Every identity at both half-frame timings; and when the SSS's choice is not confirmed,
    // under every duplex and CP too (the SSS that chose a wrong identity may have chosen the
    // wrong frame structure with it).
    let structures: Vec<(DuplexMode, CyclicPrefix)> = if chosen.confirmed() {
        vec![(cell.duplex, cell.cp)]
    } else {
        let mut v = vec![(cell.duplex, cell.cp)];
        for duplex in [DuplexMode::Fdd, DuplexMode::Tdd] {
            for cp in [CyclicPrefix::Normal, CyclicPrefix::Extended] {
                if !v.contains(&(duplex, cp)) {
                    v.push((duplex, cp));
                }
            }
        }
        v
    };
    let hypotheses = (2 * structures.len() * ids.len()) as f64;
    let mut reads = Vec::with_capacity(structures.len());
    for &(duplex, cp) in &structures {
        // The same PSS, framed as this structure frames it.
        let timed = CellSearchResult {
            duplex,
            cp,
            frame_start: frame_start_of(fft_size, cell.pss_sample, duplex, cp, best.2)?,
            ..cell.clone()
        };
        reads.push((duplex, cp, read(&timed)?));
    }
    let mut rival: Option<(u16, usize, DuplexMode, CyclicPrefix, CrsPresence)> = None;
    for &n1 in &ids {
        let id = 3 * n1 + c.n_id_2 as u16;
        let mut pilots: Vec<(CyclicPrefix, CrsPilots)> = Vec::new();
        for (duplex, cp, symbols) in &reads {
            let at = match pilots.iter().position(|(q, _)| q == cp) {
                Some(i) => i,
                None => {
                    pilots.push((*cp, CrsPilots::new(id, *cp)?));
                    pilots.len() - 1
                }
            };
            for shift in [0usize, 10] {
                if n1 == cell.n_id_1 && shift == 0 && *duplex == cell.duplex && *cp == cell.cp {
                    continue;
                }
                let pr =
                    symbols.presence_of(&pilots[at].1, shift, cfg.p_false_alarm / hypotheses)?;
                if rival.is_none_or(|r| pr.coherence > r.4.coherence) {
                    rival = Some((n1, shift, *duplex, *cp, pr));
                }
            }
        }
    }
    let Some((n1, shift, duplex, cp, pr)) = rival.filter(|r| r.4.coherence > chosen.coherence)
    else {
        return Ok((cell, chosen));
    };
    // Refused, the rival's coherence the bar the choice did not clear.
    let refused = CrsPresence {
        threshold: chosen.threshold.max(pr.coherence),
        ..chosen
    };
    if !pr.confirmed() {
        // Neither identity stands out.
        return Ok((cell, refused));
    }
    // Its own SSS must stand too (one hypothesis now: the CRS chose it).
    let ofdm = Ofdm::new(ACQ_FFT, 6, CyclicPrefix::Normal)?;
    let score = sss_test(x, c, &[n1], &ofdm)?.map_or(0.0, |b| b.0);
    if score <= gamma_threshold(best.5, cfg.p_false_alarm) {
        return Ok((cell, refused));
    }
    let first = match (best.2, shift) {
        (sf, 0) => sf,
        (SssSubframe::Zero, _) => SssSubframe::Five,
        (SssSubframe::Five, _) => SssSubframe::Zero,
    };
    // The fine offset again, from this identity's SSS (the SSS-to-PSS phase of a wrong
    // sequence is noise, and so was the alias it chose).
    let sss = (score, n1, first, duplex, cp, best.5);
    let cfo_hz = refine_cfo(x, c, &sss, known_cfos, &ofdm)?;
    let cell = result(
        samples,
        fft_size,
        c,
        &sss,
        threshold,
        cfo_hz,
        ctx.carrier_hz,
    )?;
    Ok((cell, pr))
}

/// The `N_ID^(1)` of root `n_id_2` searched: those of the named cells `only`, or all 168.
fn identities(only: Option<&[u16]>, n_id_2: u8) -> Vec<u16> {
    match only {
        Some(ids) => ids
            .iter()
            .filter(|&&p| p % 3 == n_id_2 as u16)
            .map(|&p| p / 3)
            .collect(),
        None => (0..168).collect(),
    }
}

/// `cell` with the stream's sampling-rate error (and the part of its offset that is not the
/// crystal's) when both a clock and the carrier are known.
fn with_clock(
    mut cell: CellSearchResult,
    clock: Option<&StreamClock>,
    carrier_hz: Option<f64>,
) -> CellSearchResult {
    if let (Some(k), Some(fc)) = (clock, carrier_hz.filter(|f| *f > 0.0)) {
        cell.sampling_offset_ppm = k.epsilon * 1e6;
        cell.raster_offset_hz = cell.cfo_hz + k.epsilon * fc;
    }
    cell
}

/// What [`scan_cells`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanOutcome {
    /// Cells whose sync signals passed and whose CRS confirmed them, strongest first.
    pub cells: Vec<CellSearchResult>,
    /// The CRS evidence that confirmed each of `cells` (same order), read across the
    /// recording's steps.
    pub crs: Vec<CrsPresence>,
    /// Cells whose sync signals passed but whose CRS did not confirm them (phantoms of
    /// deterministic interference, or cells too weak for their CRS), with the evidence.
    pub rejected: Vec<(CellSearchResult, CrsPresence)>,
    /// Where the recording lost (positive) or repeated (negative) samples, as the first
    /// cell's PSS timing shows it: (time from the start of the stretch, s; the step, s).
    pub discontinuities: Vec<(f64, f64)>,
}

/// Offsets within `reach_hz` of each of `cfos`, on the `step` grid of the block's bins.
fn near(cfos: &[f64], reach_hz: f64, step: f64) -> Vec<f64> {
    let n = (reach_hz / step).ceil() as i64;
    let mut out: Vec<f64> = Vec::new();
    for &f in cfos {
        let centre = (f / step).round() as i64;
        for b in centre - n..=centre + n {
            let v = b as f64 * step;
            if !out.contains(&v) {
                out.push(v);
            }
        }
    }
    out
}

/// Whether candidate `c` is the PSS of cell `f` already found (its PSS was cancelled, but a
/// residue can remain).
fn same_cell_peak(f: &CellSearchResult, c: &Candidate, ratio: usize) -> bool {
    let lag = (f.pss_sample / ratio) % HALF_FRAME;
    f.n_id_2 == c.n_id_2 && half_frame_distance(lag, c.lag) <= PEAK_REACH
}

/// Distance between two lags taken modulo the half frame.
fn half_frame_distance(a: usize, b: usize) -> usize {
    let d = (a % HALF_FRAME).abs_diff(b % HALF_FRAME);
    d.min(HALF_FRAME - d)
}

/// The frame start (input-rate samples) of a cell whose PSS useful part starts at
/// `pss_sample`, in the half frame after the SSS of `first`.
fn frame_start_of(
    fft_size: usize,
    pss_sample: usize,
    duplex: DuplexMode,
    cp: CyclicPrefix,
    first: SssSubframe,
) -> Result<i64, LteError> {
    let half = if first == SssSubframe::Zero { 0 } else { 1 };
    let pss_sym = pss_symbols(duplex, cp)[half];
    let timing = FrameTiming::new(fft_size, cp)?;
    Ok(pss_sample as i64 - timing.useful_start(pss_sym) as i64)
}

/// The cell of candidate `c` with SSS hypothesis `best`, timed at the input rate.
fn result(
    samples: &[Complex32],
    fft_size: usize,
    c: &Candidate,
    best: &SssBest,
    threshold: f64,
    cfo_hz: f64,
    carrier_hz: Option<f64>,
) -> Result<CellSearchResult, LteError> {
    let (score, n_id_1, first, duplex, cp, k) = *best;
    let ratio = fft_size / ACQ_FFT;
    let pss_sample =
        crate::cell_search::refine_pss_sample(samples, fft_size, c.lag * ratio, c.n_id_2, cfo_hz)?;
    let frame_start = frame_start_of(fft_size, pss_sample, duplex, cp, first)?;
    Ok(CellSearchResult {
        cell_id: 3 * n_id_1 + c.n_id_2 as u16,
        n_id_1,
        n_id_2: c.n_id_2,
        duplex,
        cp,
        sss_subframe: first,
        pss_sample,
        frame_start,
        cfo_hz,
        pss_metric: c.score,
        // The SSS evidence as the mean normalised correlation per half frame.
        sss_metric: score / (62.0 * k.max(1) as f64),
        sss_threshold: threshold / (62.0 * k.max(1) as f64),
        half_frames: k,
        raster_offset_hz: c.raster_offset_hz,
        sampling_offset_ppm: sampling_offset(cfo_hz, c.raster_offset_hz, carrier_hz) * 1e6,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stream_clock_finds_the_steps_and_the_slope_between_them() {
        // 40 half frames: a slope of 0.01 sample per half frame, +6 samples from j = 17,
        // -2 more from j = 19, a lone outlier at j = 5 and a +-0.05 sample wobble.
        let points: Vec<(f64, f64, f64)> = (0..40)
            .map(|j| {
                let jf = j as f64;
                let step = if j >= 19 {
                    4.0
                } else if j >= 17 {
                    6.0
                } else {
                    0.0
                };
                let outlier = if j == 5 { 9.0 } else { 0.0 };
                let wobble = 0.05 * if j % 2 == 0 { 1.0 } else { -1.0 };
                (jf, 0.01 * jf + step + outlier + wobble, 1.0)
            })
            .collect();
        let k = StreamClock::from_residuals(30e-6, 1000.0, &points);
        let want = 30e-6 + 0.01 / HALF_FRAME as f64;
        assert!(
            (k.epsilon - want).abs() < 0.002 / HALF_FRAME as f64,
            "{k:?}"
        );
        assert_eq!(k.steps.len(), 2, "{k:?}");
        let h = HALF_FRAME as f64 * (1.0 + k.epsilon);
        assert!((k.steps[0].0 - (1000.0 + 16.5 * h)).abs() < 1.0, "{k:?}");
        assert!((k.steps[0].1 - 6.0).abs() < 0.1, "{k:?}");
        assert!((k.steps[1].0 - (1000.0 + 18.5 * h)).abs() < 1.0, "{k:?}");
        assert!((k.steps[1].1 - 4.0).abs() < 0.1, "{k:?}");
        // A continuous stream has no step.
        let smooth: Vec<_> = points
            .iter()
            .filter(|p| p.0 < 17.0 && p.0 != 5.0)
            .copied()
            .collect();
        assert!(
            StreamClock::from_residuals(30e-6, 0.0, &smooth)
                .steps
                .is_empty()
        );
    }

    #[test]
    fn block_accumulation_matches_lag_by_lag() {
        for &(s, scale) in &[(0usize, 1.0), (9000, 1.0 - 34e-6), (383_360, 1.0 + 73e-6)] {
            let metric: Vec<f32> = (0..HOP).map(|i| (i as f32).sin() + 2.0).collect();
            let mut fast = vec![0.0f32; HALF_FRAME];
            accumulate_block(&mut fast, &metric, s, scale);
            let mut slow = vec![0.0f32; HALF_FRAME];
            for (m, &v) in metric.iter().enumerate() {
                slow[((s + m) as f64 * scale).round() as usize % HALF_FRAME] += v;
            }
            assert_eq!(fast, slow, "s {s} scale {scale}");
        }
    }

    #[test]
    fn gamma_survival_matches_closed_forms() {
        // k = 1: exponential.
        assert!((gamma_log_survival(1, 3.0) - (-3.0)).abs() < 1e-12);
        // k = 2: e^-t (1 + t).
        let t = 5.0f64;
        assert!((gamma_log_survival(2, t) - (-t + (1.0 + t).ln())).abs() < 1e-12);
        // k = 3: e^-t (1 + t + t^2 / 2).
        assert!((gamma_log_survival(3, t) - (-t + (1.0 + t + t * t / 2.0).ln())).abs() < 1e-12);
        let th = gamma_threshold(40, 1e-9);
        assert!((gamma_log_survival(40, th) - 1e-9f64.ln()).abs() < 1e-6);
        assert!(th > 40.0);
    }
}
