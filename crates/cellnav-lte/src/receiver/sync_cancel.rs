//! Cancellation of the synchronisation signals of cells already tracked (successive
//! interference cancellation of the PSS and SSS).
//!
//! LTE's frequency reuse is one (chapter Section 6.3), and eNodeBs synchronised to GPS send
//! their PSS and SSS in the same OFDM symbols (TS 36.211 §6.11: the last two symbols of slots 0
//! and 10 in FDD): at the SSS a tracked cell sees little but the other cells' SSS, which its
//! correlation with a 62-chip sequence suppresses only by `10 log10(62)` = 18 dB, and which
//! beats with it at their Doppler difference. For a static receiver that difference is the
//! eNodeB clock drifts', a few hertz, inside a 5 Hz DLL: the interference becomes a slowly
//! wandering timing error that eq. (41), derived for white noise, does not describe. The
//! chapter's own remedy for neighbour identification is the SIB (Section 6.2.2); the remedy here
//! is the one a receiver that knows the interferers can apply: both sequences are known, the
//! tracking loops give their timing and carrier frequency, so each cell's sync symbols are
//! rebuilt and subtracted before the others are correlated (and before cells are searched for).
//!
//! One symbol of one cell: the 62 values of its PSS or SSS on the central subcarriers
//! (`pss_subcarrier`), delayed by the fraction of a sample of its useful start `u` (a phase ramp
//! `e^{-j 2 pi f_k frac(u) / f_s}`), OFDM-modulated with its cyclic prefix, turned at the cell's
//! Doppler; its complex amplitude is a least-squares fit (no carrier phase or power
//! prediction needed), and the fitted symbol, prefix included, is subtracted. The tracking
//! loops fit over their correlation window alone, placed inside every nearby cell's prefix,
//! where the cells' data on other subcarriers and their neighbouring symbols are orthogonal
//! to the sync symbols (fitted over the five symbols around it, a same-root neighbour 3 us
//! away was left at about -15 dB); the search fits over its whole stretch. The fit also takes
//! the projection of other signals onto this symbol: about `1 / 62` of their power (-18 dB),
//! so what is removed from another cell is itself 36 dB down.

use crate::acquisition::CellSearchResult;
use crate::crs_timing::subcarrier_freq_hz;
use crate::error::LteError;
use crate::frame::{DuplexMode, FrameTiming, SymbolIndex, pss_symbols, sss_symbols};
use crate::ofdm::{CyclicPrefix, Ofdm, SUBCARRIER_SPACING_HZ};
use crate::pss::{pss_sequence, pss_subcarrier};
use crate::sss::{SssSubframe, sss_sequence};
use num_complex::{Complex32, Complex64};

/// What is known of a tracked cell: its identity and its loops' state.
#[derive(Debug, Clone, PartialEq)]
pub struct SyncInterferer {
    /// `N_ID^(1)`.
    pub n_id_1: u16,
    /// `N_ID^(2)`.
    pub n_id_2: u8,
    /// Duplex mode.
    pub duplex: DuplexMode,
    /// Cyclic prefix.
    pub cp: CyclicPrefix,
    /// A frame start of the cell (s from stream sample 0); the others are 10 ms apart.
    pub frame_start_s: f64,
    /// Its carrier offset (Hz).
    pub doppler_hz: f64,
    /// Sampling-rate error of the receiver against this cell: its frames are
    /// `10 ms (1 + drift)` of stream time apart (0 for an exact clock; `-f_D / f_c` when one
    /// crystal makes the receiver's oscillator and sampling clock).
    pub drift: f64,
}

impl SyncInterferer {
    /// The cell of `cell` with its tracker's frame start and Doppler.
    pub fn new(cell: &CellSearchResult, frame_start_s: f64, doppler_hz: f64) -> Self {
        Self {
            n_id_1: cell.n_id_1,
            n_id_2: cell.n_id_2,
            duplex: cell.duplex,
            cp: cell.cp,
            frame_start_s,
            doppler_hz,
            drift: 0.0,
        }
    }

    /// The same cell with its frames `10 ms (1 + drift)` apart.
    pub fn with_drift(mut self, drift: f64) -> Self {
        self.drift = drift;
        self
    }
}

/// The four sync symbols of one cell per frame, precomputed at one FFT size.
#[derive(Debug, Clone)]
struct CellSymbols {
    cell: SyncInterferer,
    /// (offset of the useful start from the frame start in samples, CP length, 62 values).
    symbols: Vec<(usize, usize, Vec<Complex32>)>,
}

/// Removes the PSS and SSS of tracked cells from stretches of samples.
#[derive(Debug, Clone)]
pub struct SyncCanceller {
    ofdm: Ofdm,
    fft_size: usize,
    cells: Vec<CellSymbols>,
}

fn subframe_of(s: SymbolIndex) -> SssSubframe {
    if s.slot < 10 {
        SssSubframe::Zero
    } else {
        SssSubframe::Five
    }
}

impl SyncCanceller {
    /// A canceller for samples at `fft_size * 15 kHz` and the cells `cells`.
    pub fn new(fft_size: usize, cells: &[SyncInterferer]) -> Result<Self, LteError> {
        let ofdm = Ofdm::new(fft_size, 6, CyclicPrefix::Normal)?;
        let mut out = Vec::with_capacity(cells.len());
        for c in cells {
            let timing = FrameTiming::new(fft_size, c.cp)?;
            let pss: Vec<Complex32> = pss_sequence(c.n_id_2)?;
            let mut symbols = Vec::with_capacity(4);
            for s in sss_symbols(c.duplex, c.cp) {
                let d = sss_sequence(c.n_id_1, c.n_id_2, subframe_of(s))?;
                let v = d.iter().map(|&x| Complex32::new(x, 0.0)).collect();
                symbols.push((timing.useful_start(s), timing.cp_len(s.l), v));
            }
            for s in pss_symbols(c.duplex, c.cp) {
                symbols.push((timing.useful_start(s), timing.cp_len(s.l), pss.clone()));
            }
            out.push(CellSymbols {
                cell: c.clone(),
                symbols,
            });
        }
        Ok(Self {
            ofdm,
            fft_size,
            cells: out,
        })
    }

    /// Cells cancelled.
    pub fn len(&self) -> usize {
        self.cells.len()
    }

    /// Whether there is nothing to cancel.
    pub fn is_empty(&self) -> bool {
        self.cells.is_empty()
    }

    /// For every cell, the useful start (fractional stream sample) and prefix length of its
    /// sync symbol nearest stream sample `near`.
    pub fn nearest_symbols(&self, near: f64) -> Vec<(f64, usize)> {
        let n = self.fft_size;
        let fs = n as f64 * SUBCARRIER_SPACING_HZ;
        let frame = (150 * n) as f64;
        self.cells
            .iter()
            .filter_map(|c| {
                let f0 = c.cell.frame_start_s * fs;
                let frame = frame * (1.0 + c.cell.drift);
                c.symbols
                    .iter()
                    .map(|(off, cp, _)| {
                        let base = f0 + *off as f64;
                        let m = ((near - base) / frame).round();
                        (base + m * frame, *cp)
                    })
                    .min_by(|a, b| (a.0 - near).abs().total_cmp(&(b.0 - near).abs()))
            })
            .collect()
    }

    /// Subtracts every cell's sync symbols that lie in `x` (stream samples `start ..
    /// start + x.len()`; symbols with less than half their useful part in `x` are left alone).
    pub fn cancel(&self, x: &mut [Complex32], start: usize) -> Result<(), LteError> {
        self.cancel_keeping(x, start, None, None)
    }

    /// [`SyncCanceller::cancel`], with the sync symbols of `keep` (the cell being tracked)
    /// fitted alongside but left in: all amplitudes come from one least-squares fit,
    /// `min ||x - sum_a g_a r_a||^2`, so that a symbol's amplitude does not take in the
    /// projection of another that shares chips with it (SSS sequences with a common
    /// m-sequence half correlate up to 0.5).
    ///
    /// `fit` (indices into `x`; default all of it) restricts the samples the fit is made over:
    /// an FFT window inside every cell's prefix, where each symbol is a cyclic shift and the
    /// cells' data on other subcarriers, and their neighbouring symbols, are orthogonal to
    /// the sync symbols and leave the amplitudes alone. The subtraction covers all of `x`.
    pub fn cancel_keeping(
        &self,
        x: &mut [Complex32],
        start: usize,
        keep: Option<&SyncInterferer>,
        fit: Option<std::ops::Range<usize>>,
    ) -> Result<(), LteError> {
        let fit = fit.unwrap_or(0..x.len());
        let (fit_lo, fit_hi) = (fit.start as i64, fit.end.min(x.len()) as i64);
        let kept = match keep {
            Some(k) => Some(Self::new(self.fft_size, std::slice::from_ref(k))?),
            None => None,
        };
        let mut regressors = Vec::new();
        self.regressors(x.len(), start, false, &mut regressors)?;
        if regressors.is_empty() {
            return Ok(());
        }
        if let Some(k) = &kept {
            k.regressors(x.len(), start, true, &mut regressors)?;
        }
        let m = regressors.len();
        let to64 = |v: Complex32| Complex64::new(v.re as f64, v.im as f64);
        // Normal equations G g = b, G_ab = <r_a, r_b>, b_a = <r_a, x>.
        let mut g = vec![Complex64::new(0.0, 0.0); m * m];
        let mut b = vec![Complex64::new(0.0, 0.0); m];
        for (a, ra) in regressors.iter().enumerate() {
            for (i, &v) in ra.samples.iter().enumerate() {
                let s = ra.first + i as i64;
                if s >= fit_lo && s < fit_hi {
                    b[a] += to64(v).conj() * to64(x[s as usize]);
                }
            }
            for (c, rc) in regressors.iter().enumerate().skip(a) {
                let lo = ra.first.max(rc.first).max(fit_lo);
                let hi = (ra.first + ra.samples.len() as i64)
                    .min(rc.first + rc.samples.len() as i64)
                    .min(fit_hi);
                let mut acc = Complex64::new(0.0, 0.0);
                for s in lo..hi {
                    let va = ra.samples[(s - ra.first) as usize];
                    let vc = rc.samples[(s - rc.first) as usize];
                    acc += to64(va).conj() * to64(vc);
                }
                g[a * m + c] = acc;
                g[c * m + a] = acc.conj();
            }
        }
        let Some(amp) = solve(&mut g, &mut b, m) else {
            return Ok(());
        };
        for (ra, gain) in regressors.iter().zip(amp) {
            if ra.kept {
                continue;
            }
            let gain = Complex32::new(gain.re as f32, gain.im as f32);
            for (i, &v) in ra.samples.iter().enumerate() {
                let s = ra.first + i as i64;
                if s >= 0 && (s as usize) < x.len() {
                    x[s as usize] -= gain * v;
                }
            }
        }
        Ok(())
    }

    /// The unit-amplitude waveforms of every sync symbol with at least half its useful part in
    /// `len` samples from stream sample `start` (positions relative to `start`).
    fn regressors(
        &self,
        len: usize,
        start: usize,
        kept: bool,
        out: &mut Vec<Regressor>,
    ) -> Result<(), LteError> {
        let n = self.fft_size;
        let fs = n as f64 * SUBCARRIER_SPACING_HZ;
        let frame = (150 * n) as f64;
        let (lo, hi) = (start as f64, (start + len) as f64);
        for c in &self.cells {
            let f0 = c.cell.frame_start_s * fs;
            let frame = frame * (1.0 + c.cell.drift);
            let first = ((lo - f0) / frame).floor() as i64 - 1;
            let last = ((hi - f0) / frame).ceil() as i64;
            for m in first..=last {
                for (off, cp, values) in &c.symbols {
                    let u = f0 + m as f64 * frame + *off as f64;
                    // At least half the useful part inside.
                    let inside = (u + n as f64).min(hi) - u.max(lo);
                    if inside < (n / 2) as f64 {
                        continue;
                    }
                    let (first, samples) = self.waveform(u, *cp, values, c.cell.doppler_hz, fs)?;
                    out.push(Regressor {
                        first: first - start as i64,
                        samples,
                        kept,
                    });
                }
            }
        }
        Ok(())
    }

    /// One sync symbol at unit amplitude: its first stream sample (prefix included) and its
    /// `CP + N` samples.
    fn waveform(
        &self,
        u: f64,
        cp: usize,
        values: &[Complex32],
        doppler_hz: f64,
        fs: f64,
    ) -> Result<(i64, Vec<Complex32>), LteError> {
        let n = self.fft_size;
        let u_int = u.floor();
        let frac = u - u_int;
        let mut grid = vec![Complex32::new(0.0, 0.0); 72];
        for (i, v) in values.iter().enumerate() {
            let k = pss_subcarrier(i, 6);
            let ph = -2.0 * std::f64::consts::PI * subcarrier_freq_hz(k, 6) * frac / fs;
            grid[k] = v * Complex32::new(ph.cos() as f32, ph.sin() as f32);
        }
        // The useful part; the prefix is rebuilt at this symbol's length (the waveform is
        // N-periodic).
        let sym = self.ofdm.modulate_symbol(1, &grid)?;
        let useful = &sym[sym.len() - n..];
        let w = 2.0 * std::f64::consts::PI * doppler_hz / fs;
        let samples = (0..cp + n)
            .map(|i| {
                let v = useful[(i + n - cp) % n];
                let ph = w * (i as f64 - cp as f64);
                v * Complex32::new(ph.cos() as f32, ph.sin() as f32)
            })
            .collect();
        Ok((u_int as i64 - cp as i64, samples))
    }
}

/// One fitted symbol: its waveform from sample `first` (relative to the stretch).
struct Regressor {
    first: i64,
    samples: Vec<Complex32>,
    /// Fitted but not subtracted (the tracked cell's own).
    kept: bool,
}

/// Solves the Hermitian system `G g = b` (`m x m`, row-major) by Gaussian elimination with
/// partial pivoting, a relative diagonal load of 1e-9 keeping it regular; `None` when it is
/// singular anyway.
fn solve(g: &mut [Complex64], b: &mut [Complex64], m: usize) -> Option<Vec<Complex64>> {
    let trace: f64 = (0..m).map(|i| g[i * m + i].re).sum::<f64>() / m as f64;
    for i in 0..m {
        g[i * m + i] += trace * 1e-9;
    }
    for col in 0..m {
        let piv =
            (col..m).max_by(|&a, &c| g[a * m + col].norm().total_cmp(&g[c * m + col].norm()))?;
        if g[piv * m + col].norm() <= trace * 1e-12 {
            return None;
        }
        if piv != col {
            for k in 0..m {
                g.swap(piv * m + k, col * m + k);
            }
            b.swap(piv, col);
        }
        let d = g[col * m + col];
        for r in col + 1..m {
            let f = g[r * m + col] / d;
            if f.norm() == 0.0 {
                continue;
            }
            for k in col..m {
                let v = g[col * m + k];
                g[r * m + k] -= f * v;
            }
            let v = b[col];
            b[r] -= f * v;
        }
    }
    let mut out = vec![Complex64::new(0.0, 0.0); m];
    for r in (0..m).rev() {
        let mut acc = b[r];
        for k in r + 1..m {
            acc -= g[r * m + k] * out[k];
        }
        out[r] = acc / g[r * m + r];
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::transmitter::{CellConfig, build_frame, modulate_frame};

    const N: usize = 128;
    const FS: f64 = 1.92e6;

    /// Two frames of `pci` starting `delay` samples into a buffer of `len`.
    fn signal(pci: u16, delay: usize, len: usize, gain: Complex32) -> Vec<Complex32> {
        let mut x = vec![Complex32::new(0.0, 0.0); len];
        let c = CellConfig::fdd_1_4_mhz(pci, CyclicPrefix::Normal, 1).unwrap();
        let mut s = Vec::new();
        for sfn in 0..2 {
            s.extend(
                modulate_frame(&build_frame(&c, sfn).unwrap(), 6, N, c.cp)
                    .unwrap()
                    .remove(0),
            );
        }
        for (i, v) in s.into_iter().enumerate() {
            if delay + i < len {
                x[delay + i] = v * gain;
            }
        }
        x
    }

    /// |correlation|^2 of the subframe-0 SSS of `pci` at frame start `start` (second frame).
    fn sss_power(x: &[Complex32], pci: u16, start: usize) -> f64 {
        let ofdm = Ofdm::new(N, 6, CyclicPrefix::Normal).unwrap();
        let t = FrameTiming::new(N, CyclicPrefix::Normal).unwrap();
        let u =
            start + 150 * N + t.useful_start(sss_symbols(DuplexMode::Fdd, CyclicPrefix::Normal)[0]);
        let y = ofdm.demodulate_symbol(&x[u..u + N]).unwrap();
        let d = sss_sequence(pci / 3, (pci % 3) as u8, SssSubframe::Zero).unwrap();
        let c: Complex32 = (0..62).map(|i| y[pss_subcarrier(i, 6)] * d[i]).sum();
        c.norm_sqr() as f64
    }

    fn interferer(pci: u16, start: usize) -> SyncInterferer {
        SyncInterferer {
            n_id_1: pci / 3,
            n_id_2: (pci % 3) as u8,
            duplex: DuplexMode::Fdd,
            cp: CyclicPrefix::Normal,
            frame_start_s: start as f64 / FS,
            doppler_hz: 0.0,
            drift: 0.0,
        }
    }

    /// Cell 216 and cell 489 (the same PSS root) 5 samples apart, 216 8.6 dB stronger:
    /// with 216's sync symbols cancelled, what is left of 216 (the output minus 489's signal)
    /// correlates with 216's SSS more than 35 dB below 216 itself when 489 is fitted jointly
    /// (kept), 25 dB when 216 is fitted alone, and
    /// 489's is what it would be alone, within 0.2 dB when it is fitted jointly (kept), 1 dB
    /// when 216 is fitted alone.
    #[test]
    fn a_tracked_cells_sync_symbols_go_and_the_others_stay() {
        let len = 2 * 150 * N + 4000;
        let (a, b) = (1000usize, 1005usize);
        let weak = signal(489, b, len, Complex32::new(0.3, 0.5));
        let x: Vec<Complex32> = signal(216, a, len, Complex32::new(1.2, -1.0))
            .into_iter()
            .zip(&weak)
            .map(|(p, q)| p + q)
            .collect();
        // 216's own SSS correlation, and 489's as it would be alone.
        let residual_of_216 = |y: &[Complex32]| -> Vec<Complex32> {
            y.iter().zip(&weak).map(|(p, q)| p - q).collect()
        };
        let (strong, alone) = (
            sss_power(&residual_of_216(&x), 216, a),
            sss_power(&weak, 489, b),
        );
        let c = SyncCanceller::new(N, &[interferer(216, a)]).unwrap();
        assert_eq!((c.len(), c.is_empty()), (1, false));
        let keep = interferer(489, b);
        for kept in [None, Some(&keep)] {
            let mut y = x.clone();
            c.cancel_keeping(&mut y, 0, kept, None).unwrap();
            let drop_db = 10.0 * (strong / sss_power(&residual_of_216(&y), 216, a)).log10();
            let change_db = 10.0 * (sss_power(&y, 489, b) / alone).log10();
            eprintln!(
                "kept {}: 216 down {drop_db:.1} dB, 489 {change_db:.2} dB from alone",
                kept.is_some()
            );
            // Measured 39.2 dB jointly, 30.6 dB alone (216's fit then takes in 489's projection).
            let floor = if kept.is_some() { 35.0 } else { 25.0 };
            assert!(drop_db > floor, "{kept:?}: 216 down {drop_db:.1} dB");
            // Fitted alone, 216's amplitudes take in 489's projection onto them (the PSS is
            // the same sequence 5 samples away); fitted jointly they do not.
            let bound = if kept.is_some() { 0.2 } else { 1.0 };
            assert!(
                change_db.abs() < bound,
                "{kept:?}: 489 {change_db:.2} dB from alone"
            );
        }
        // Only part of a stretch: symbols cut to less than half their useful part are left.
        let mut y = x[..a + 5].to_vec();
        c.cancel(&mut y, 0).unwrap();
        assert_eq!(y, x[..a + 5].to_vec());
        let nearest = c.nearest_symbols((a + 150 * N) as f64);
        assert_eq!(nearest.len(), 1);
    }
}
