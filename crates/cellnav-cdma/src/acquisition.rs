//! Pilot acquisition: FFT parallel code-phase search over one short code period, chapter
//! Section 5.2.2.
//!
//! For every Doppler bin `f` (from `doppler_min_hz` to `doppler_max_hz` in steps of at most
//! 12 Hz, a fraction of `1 / T_sub = 37.5 Hz`), the circular correlation of one code period
//! (`T_sub` = 26.67 ms, `N` samples) with the shaped pilot replica `q` (PN offset 0) is
//! `Z_f[tau] = sum_m r[m] e^{-j 2 pi f m / f_s} conj(q[m - tau])`, computed as
//! `IFFT(FFT(r e^{-j 2 pi f m / f_s}) conj(FFT(q)))`. The surface is split along the code
//! phase into 512 bins of 64 chips, one per PN offset (chapter Section 5.2.2).
//!
//! Math note (Doppler grid): over one period of `N` samples a Doppler of `m / T_sub` Hz is a
//! circular shift of the spectrum by `m` bins: `FFT(r e^{-j 2 pi (m / T_sub + d) t})[k] =
//! R_d[(k + m) mod N]` with `R_d = FFT(r e^{-j 2 pi d t})`. The grid is therefore
//! `f = (m + s / S) / T_sub`, `S = ceil(T_sub^-1 / doppler_step_hz)` sub-bin spectra `R_{s/S}`
//! (4 at the default 10 Hz: a 9.375 Hz step), and each Doppler bin costs one inverse FFT and a
//! product with a shifted spectrum; the search needs `S` forward and one inverse transform per
//! bin instead of a forward and an inverse per bin. The result is the same correlation
//! exactly.
//!
//! Detection statistic (Math note): without signal, `Z_f[tau]` is a sum of `N` independent
//! complex Gaussian noise samples weighted by a unit-power replica, so it is circular complex
//! Gaussian with variance `sigma^2 = N0 f_s N` and `S = |Z|^2 / sigma^2` is exponential with
//! unit mean: `P(S > gamma) = e^{-gamma}`. `sigma^2` is estimated as `median(|Z|^2) / ln 2`
//! over one Doppler row (the median of Exp(1) is `ln 2`; a few signal cells barely move it;
//! with `N = 65536` its relative standard error is about `1 / sqrt(N)` = 0.4 %). For a
//! stated probability `P_FA` of any false alarm over the `M` cells searched, the per-cell
//! probability is `p = 1 - (1 - P_FA)^{1/M}` (cells taken as independent: neighbouring cells
//! are correlated, so the true rate is at most the design) and `gamma = -ln p`.
//! With signal, `E{S} - 1 = (C/N0) T_sub` at the correct cell, which gives the C/N0 estimate
//! (biased low by the residual code-phase and Doppler offsets of the grid, up to about 1 dB).

use std::sync::Arc;

use num_complex::Complex;
use rustfft::{Fft, FftPlanner};

use crate::error::{CdmaError, invalid};
use crate::short_code::{
    CHIP_RATE_HZ, PN_OFFSET_COUNT, SHORT_CODE_LENGTH, ShortCode, pn_offset_of_code_phase,
};
use crate::transmit::{ForwardLink, ReceivedTiming, synthesize};

/// Largest Doppler step allowed (chapter Section 5.2.2: 8 to 12 Hz, well below 37.5 Hz).
pub const MAX_DOPPLER_STEP_HZ: f64 = 12.0;

/// Search parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AcquisitionConfig {
    /// Samples per chip: an integer 2..=8, so one code period is `32768 spc` samples.
    pub samples_per_chip: usize,
    /// Lowest Doppler searched, Hz (chapter: -500).
    pub doppler_min_hz: f64,
    /// Highest Doppler searched, Hz (chapter: 500).
    pub doppler_max_hz: f64,
    /// Doppler step, Hz (at most 12).
    pub doppler_step_hz: f64,
    /// Probability of at least one false alarm over the whole search.
    pub false_alarm_probability: f64,
}

impl Default for AcquisitionConfig {
    fn default() -> Self {
        Self {
            samples_per_chip: 2,
            doppler_min_hz: -500.0,
            doppler_max_hz: 500.0,
            doppler_step_hz: 10.0,
            false_alarm_probability: 1e-3,
        }
    }
}

/// One detected BTS.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AcquisitionPeak {
    /// PN offset bin of the peak.
    pub pn_offset: u16,
    /// Total code delay of the peak, chips modulo 32768 (parabolic interpolation in delay).
    pub code_phase_chips: f64,
    /// Delay beyond `64 PN` chips, in `[-32, 32)`.
    pub residual_chips: f64,
    /// Doppler bin of the peak, Hz.
    pub doppler_hz: f64,
    /// Peak statistic `|Z|^2 / sigma^2`.
    pub statistic: f64,
    /// C/N0 estimate, dB-Hz.
    pub cn0_db_hz: f64,
}

/// The result of one search.
#[derive(Debug, Clone, PartialEq)]
pub struct AcquisitionResult {
    /// Detected BTSs (at most one per PN offset), strongest first.
    pub peaks: Vec<AcquisitionPeak>,
    /// Threshold on the statistic.
    pub threshold: f64,
    /// Cells searched (code phases times Doppler bins).
    pub cells: usize,
    /// Per-PN-bin maximum statistic, for diagnostics (512 values).
    pub bin_maxima: Vec<f64>,
}

/// A prepared search: replica spectrum and FFT plans.
pub struct Acquisition {
    config: AcquisitionConfig,
    n: usize,
    replica_energy: f64,
    replica_spectrum_conj: Vec<Complex<f32>>,
    fft: Arc<dyn Fft<f32>>,
    ifft: Arc<dyn Fft<f32>>,
    /// Runs `(start, end, PN bin)` of consecutive code-phase samples in one PN-offset bin.
    bin_runs: Vec<(usize, usize, u16)>,
    /// The CPU's vector extensions, detected once.
    arch: pulp::Arch,
}

impl std::fmt::Debug for Acquisition {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Acquisition")
            .field("config", &self.config)
            .field("n", &self.n)
            .finish_non_exhaustive()
    }
}

impl Acquisition {
    /// Prepares the search (synthesises the replica and its spectrum).
    pub fn new(code: &ShortCode, config: AcquisitionConfig) -> Result<Self, CdmaError> {
        let c = config;
        if !(2..=8).contains(&c.samples_per_chip) {
            return Err(invalid(
                "samples_per_chip",
                c.samples_per_chip,
                "an integer 2..=8",
            ));
        }
        if !(c.doppler_step_hz > 0.0 && c.doppler_step_hz <= MAX_DOPPLER_STEP_HZ) {
            return Err(invalid(
                "doppler_step_hz",
                c.doppler_step_hz,
                "in (0, 12] Hz",
            ));
        }
        if !(c.doppler_min_hz.is_finite() && c.doppler_max_hz >= c.doppler_min_hz) {
            return Err(invalid(
                "doppler_max_hz",
                c.doppler_max_hz,
                "finite, >= doppler_min_hz",
            ));
        }
        if !(c.false_alarm_probability > 0.0 && c.false_alarm_probability < 1.0) {
            return Err(invalid(
                "false_alarm_probability",
                c.false_alarm_probability,
                "in (0, 1)",
            ));
        }
        let n = SHORT_CODE_LENGTH * c.samples_per_chip;
        let link = ForwardLink::pilot_only(0);
        let timing = ReceivedTiming {
            sample_rate_hz: CHIP_RATE_HZ * c.samples_per_chip as f64,
            code_delay_chips: 0.0,
            doppler_hz: 0.0,
            code_doppler_ratio: 0.0,
            carrier_phase_rad: 0.0,
            power: 1.0,
        };
        let mut replica = synthesize(code, &link, &timing, n)?;
        let replica_energy = replica.iter().map(|v| f64::from(v.norm_sqr())).sum();
        let mut planner = FftPlanner::new();
        let fft = planner.plan_fft_forward(n);
        let ifft = planner.plan_fft_inverse(n);
        fft.process(&mut replica);
        let replica_spectrum_conj = replica.iter().map(|v| v.conj()).collect();
        let mut bin_runs: Vec<(usize, usize, u16)> = Vec::new();
        for tau in 0..n {
            let b = pn_offset_of_code_phase(tau as f64 / c.samples_per_chip as f64).0;
            match bin_runs.last_mut() {
                Some(run) if run.2 == b => run.1 = tau + 1,
                _ => bin_runs.push((tau, tau + 1, b)),
            }
        }
        Ok(Self {
            config,
            n,
            replica_energy,
            replica_spectrum_conj,
            fft,
            ifft,
            bin_runs,
            arch: pulp::Arch::new(),
        })
    }

    /// Samples one search needs (one code period).
    pub fn samples_needed(&self) -> usize {
        self.n
    }

    /// `E_q = sum |q[m]|^2` of the replica (about `N`): the noise variance of `Z` is
    /// `N0 f_s E_q`.
    pub fn replica_energy(&self) -> f64 {
        self.replica_energy
    }

    /// Sub-bin spectra per FFT bin (`S` of the module's math note).
    fn sub_bins(&self) -> usize {
        let bin_hz = self.fft_bin_hz();
        (bin_hz / self.config.doppler_step_hz - 1e-9)
            .ceil()
            .max(1.0) as usize
    }

    /// `1 / T_sub`, the spacing of the FFT bins (37.5 Hz).
    fn fft_bin_hz(&self) -> f64 {
        CHIP_RATE_HZ / SHORT_CODE_LENGTH as f64
    }

    /// The Doppler bins searched as `(f, m, s)`: `f = (m + s / S) / T_sub` Hz.
    fn doppler_grid(&self) -> Vec<(f64, i64, usize)> {
        let c = &self.config;
        let sub = self.sub_bins();
        let step = self.fft_bin_hz() / sub as f64;
        let (lo, hi) = (
            (c.doppler_min_hz / step - 1e-9).ceil() as i64,
            (c.doppler_max_hz / step + 1e-9).floor() as i64,
        );
        (lo..=hi)
            .map(|k| {
                let (m, s) = (k.div_euclid(sub as i64), k.rem_euclid(sub as i64) as usize);
                (k as f64 * step, m, s)
            })
            .collect()
    }

    /// The transforms one search needs: `(forward, inverse)` FFTs of `N` points (`S` sub-bin
    /// spectra, one inverse per Doppler bin).
    pub fn transform_counts(&self) -> (usize, usize) {
        (self.sub_bins(), self.doppler_grid().len())
    }

    /// The Doppler bins searched, Hz: multiples of `37.5 / S` Hz, the largest such step not
    /// above `doppler_step_hz` (9.375 Hz at the default 10 Hz), within the configured range.
    pub fn doppler_bins(&self) -> Vec<f64> {
        self.doppler_grid().into_iter().map(|g| g.0).collect()
    }

    /// `|Z_f[tau]|^2` for one Doppler bin (length `N`).
    pub fn correlate(
        &self,
        samples: &[Complex<f32>],
        doppler_hz: f64,
    ) -> Result<Vec<f32>, CdmaError> {
        if samples.len() != self.n {
            return Err(CdmaError::InvalidLength {
                name: "acquisition samples",
                len: samples.len(),
                reason: "exactly one code period (32768 samples per chip)",
            });
        }
        let fs = CHIP_RATE_HZ * self.config.samples_per_chip as f64;
        let w = -2.0 * std::f64::consts::PI * doppler_hz / fs;
        let mut buf = crate::mix::mix(samples, 0.0, w);
        self.fft.process(&mut buf);
        buf.iter_mut()
            .zip(&self.replica_spectrum_conj)
            .for_each(|(b, r)| *b *= r);
        self.ifft.process(&mut buf);
        // rustfft does not normalise: the inverse carries a factor N.
        let scale = 1.0 / self.n as f32;
        Ok(buf.iter().map(|z| (z * scale).norm_sqr()).collect())
    }

    /// The detection threshold on `|Z|^2 / sigma^2` for the configured false-alarm
    /// probability over `cells` cells.
    pub fn threshold(&self, cells: usize) -> f64 {
        let p_cell = -(-self.config.false_alarm_probability).ln_1p() / cells as f64;
        // p = 1 - (1 - P_FA)^(1/M) = -expm1(ln(1 - P_FA) / M).
        let p = -(-p_cell).exp_m1();
        -p.ln()
    }

    /// Searches one code period of samples.
    pub fn search(&self, samples: &[Complex<f32>]) -> Result<AcquisitionResult, CdmaError> {
        if samples.len() != self.n {
            return Err(CdmaError::InvalidLength {
                name: "acquisition samples",
                len: samples.len(),
                reason: "exactly one code period (32768 samples per chip)",
            });
        }
        let grid = self.doppler_grid();
        let dopplers: Vec<f64> = grid.iter().map(|g| g.0).collect();
        let spc = self.config.samples_per_chip;
        let n = self.n;
        let cells = n * dopplers.len();
        let threshold = self.threshold(cells);
        let t_sub = SHORT_CODE_LENGTH as f64 / CHIP_RATE_HZ;
        let bins = usize::from(PN_OFFSET_COUNT);
        // Per PN bin: the best |Z|^2, its code phase and Doppler bin, and its neighbours in
        // code phase (for the interpolation).
        let mut best: Vec<Best> = vec![(f32::NEG_INFINITY, 0, 0, 0.0, 0.0); bins];
        let mut sigma2 = 0.0f64;
        // The sub-bin spectra R_{s/S} (module math note).
        let fs = CHIP_RATE_HZ * spc as f64;
        let sub = self.sub_bins();
        let mut scratch = vec![
            Complex::new(0.0f32, 0.0);
            self.fft
                .get_inplace_scratch_len()
                .max(self.ifft.get_inplace_scratch_len())
        ];
        let spectra: Vec<Vec<Complex<f32>>> = (0..sub)
            .map(|s| {
                let d_hz = s as f64 * self.fft_bin_hz() / sub as f64;
                let mut b = crate::mix::mix(samples, 0.0, -2.0 * std::f64::consts::PI * d_hz / fs);
                self.fft.process_with_scratch(&mut b, &mut scratch);
                b
            })
            .collect();
        // rustfft does not normalise: the inverse carries a factor N.
        let scale2 = 1.0 / (n as f32 * n as f32);
        // Bins that share a sub-bin spectrum run together, in pairs: a pass over the runs
        // writes both products (the replica and spectrum lines read for the first are in cache
        // for the second) while it scans the pair before.
        let mut order: Vec<usize> = (0..grid.len()).collect();
        order.sort_by_key(|&d| (grid[d].2, grid[d].1));
        let mut pairs: Vec<[Option<usize>; PAIR]> = Vec::new();
        for &d in &order {
            match pairs.last_mut() {
                Some([Some(a), b @ None]) if grid[*a].2 == grid[d].2 => *b = Some(d),
                _ => pairs.push([Some(d), None]),
            }
        }
        let arch = self.arch;
        let mut bufs: [Vec<Complex<f32>>; PAIR] =
            std::array::from_fn(|_| vec![Complex::new(0.0f32, 0.0); n]);
        // The bins whose correlations are in `bufs` (scanned while the next products are
        // written).
        let mut pending: [Option<usize>; PAIR] = [None; PAIR];
        for (i, pair) in pairs.iter().enumerate() {
            let products: [Option<Product<'_>>; PAIR] = pair.map(|d| {
                d.map(|d| Product {
                    spectrum: &spectra[grid[d].2],
                    shift: grid[d].1.rem_euclid(n as i64) as usize,
                    replica_conj: &self.replica_spectrum_conj,
                })
            });
            let [b0, b1] = &mut bufs;
            arch.dispatch(ScanThenWrite {
                bufs: [b0, b1],
                runs: &self.bin_runs,
                scan: pending,
                best: &mut best,
                scale2,
                products: [products[0].as_ref(), products[1].as_ref()],
            });
            for (slot, d) in pair.iter().enumerate() {
                if d.is_none() {
                    continue;
                }
                self.ifft
                    .process_with_scratch(&mut bufs[slot], &mut scratch);
                if i == 0 && slot == 0 {
                    let mut tmp: Vec<f32> = bufs[0].iter().map(|z| z.norm_sqr() * scale2).collect();
                    let mid = tmp.len() / 2;
                    let (_, median, _) = tmp.select_nth_unstable_by(mid, f32::total_cmp);
                    sigma2 = f64::from(*median) / std::f64::consts::LN_2;
                }
            }
            pending = *pair;
        }
        let [b0, b1] = &mut bufs;
        arch.dispatch(ScanThenWrite {
            bufs: [b0, b1],
            runs: &self.bin_runs,
            scan: pending,
            best: &mut best,
            scale2,
            products: [None, None],
        });
        if sigma2.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return Err(invalid(
                "acquisition samples",
                "all zero",
                "need noise to normalise",
            ));
        }
        let bin_maxima: Vec<f64> = best.iter().map(|b| f64::from(b.0) / sigma2).collect();
        let mut peaks: Vec<AcquisitionPeak> = best
            .iter()
            .zip(&bin_maxima)
            .filter(|(_, s)| **s > threshold)
            .map(|(&(v, tau, d, ym, yp), &s)| {
                let (ym, y0, yp) = (f64::from(ym), f64::from(v), f64::from(yp));
                let den = ym - 2.0 * y0 + yp;
                let frac = if den < 0.0 {
                    (0.5 * (ym - yp) / den).clamp(-0.5, 0.5)
                } else {
                    0.0
                };
                let phase = ((tau as f64 + frac) / spc as f64).rem_euclid(SHORT_CODE_LENGTH as f64);
                let (pn_offset, residual_chips) = pn_offset_of_code_phase(phase);
                AcquisitionPeak {
                    pn_offset,
                    code_phase_chips: phase,
                    residual_chips,
                    doppler_hz: dopplers[d],
                    statistic: s,
                    cn0_db_hz: 10.0 * ((s - 1.0).max(1e-3) / t_sub).log10(),
                }
            })
            .collect();
        peaks.sort_by(|a, b| b.statistic.total_cmp(&a.statistic));
        Ok(AcquisitionResult {
            peaks,
            threshold,
            cells,
            bin_maxima,
        })
    }
}

/// One Doppler bin's product `R[(k + shift) mod N] conj(Q[k])` (module math note).
struct Product<'a> {
    spectrum: &'a [Complex<f32>],
    shift: usize,
    replica_conj: &'a [Complex<f32>],
}

impl Product<'_> {
    /// Writes the product over `out = buf[start..start + out.len()]`, in at most two runs
    /// without a modulo.
    #[inline(always)]
    fn write(&self, out: &mut [Complex<f32>], start: usize) {
        let n = self.spectrum.len();
        let q = &self.replica_conj[start..start + out.len()];
        let j0 = (start + self.shift) % n;
        let first = out.len().min(n - j0);
        let (o1, o2) = out.split_at_mut(first);
        let (q1, q2) = q.split_at(first);
        multiply(o1, &self.spectrum[j0..j0 + first], q1);
        multiply(o2, &self.spectrum[..o2.len()], q2);
    }
}

/// Per-bin best: `(|Z|^2, code phase sample, Doppler bin, |Z|^2 before, |Z|^2 after)`.
type Best = (f32, usize, usize, f32, f32);

/// Doppler bins per pass of [`scan_then_write`].
const PAIR: usize = 2;

/// One pass over the buffers, run by run (the PN-offset bins): where `scan[i]` names the
/// Doppler bin whose correlation `bufs[i]` holds, it updates each PN bin's best; then, where
/// `products[i]` is given, the run of `bufs[i]` is overwritten with that bin's product. One
/// pass instead of two, and both products of a pair from the same cache lines, cut the memory
/// traffic of the search beyond its transforms. Neighbours of a peak at a run's edge that the
/// pass has already overwritten are kept from before.
#[inline(always)]
fn scan_then_write(
    mut bufs: [&mut [Complex<f32>]; PAIR],
    runs: &[(usize, usize, u16)],
    scan: [Option<usize>; PAIR],
    best: &mut [Best],
    scale2: f32,
    products: [Option<&Product<'_>>; PAIR],
) {
    let power = |z: Complex<f32>| z.re * z.re + z.im * z.im;
    let n = bufs[0].len();
    let first_old: [Complex<f32>; PAIR] = std::array::from_fn(|i| bufs[i][0]);
    let mut last_old: [Complex<f32>; PAIR] = std::array::from_fn(|i| bufs[i][n - 1]);
    for &(start, end, bin) in runs {
        for (slot, buf) in bufs.iter().enumerate() {
            let Some(d) = scan[slot] else { continue };
            let run = &buf[start..end];
            let peak = max_norm_sqr(run);
            let v = peak * scale2;
            let b = &mut best[usize::from(bin)];
            if v > b.0 {
                let at = start + run.iter().position(|z| power(*z) == peak).unwrap_or(0);
                let before = if at > start {
                    buf[at - 1]
                } else {
                    last_old[slot]
                };
                let after = if at + 1 < end {
                    buf[at + 1]
                } else if end < n {
                    buf[end]
                } else {
                    first_old[slot]
                };
                *b = (v, at, d, power(before) * scale2, power(after) * scale2);
            }
        }
        for (slot, buf) in bufs.iter_mut().enumerate() {
            last_old[slot] = buf[end - 1];
            if let Some(p) = products[slot] {
                p.write(&mut buf[start..end], start);
            }
        }
    }
}

/// [`scan_then_write`] compiled for the CPU found at run time: a `pulp::WithSimd` operation
/// with an `#[inline(always)]` body (a closure's body need not be inlined into pulp's
/// `#[target_feature]` wrapper, and then runs as baseline SSE2 code).
struct ScanThenWrite<'a, 'b> {
    bufs: [&'a mut [Complex<f32>]; PAIR],
    runs: &'a [(usize, usize, u16)],
    scan: [Option<usize>; PAIR],
    best: &'a mut [Best],
    scale2: f32,
    products: [Option<&'a Product<'b>>; PAIR],
}

impl pulp::WithSimd for ScanThenWrite<'_, '_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        scan_then_write(
            self.bufs,
            self.runs,
            self.scan,
            self.best,
            self.scale2,
            self.products,
        );
    }
}

/// `out[k] = a[k] b[k]` (complex), written out on the parts so the loop vectorises.
#[inline(always)]
fn multiply(out: &mut [Complex<f32>], a: &[Complex<f32>], b: &[Complex<f32>]) {
    for ((o, x), y) in out.iter_mut().zip(a).zip(b) {
        *o = Complex::new(x.re * y.re - x.im * y.im, x.re * y.im + x.im * y.re);
    }
}

/// The largest `|z|^2` of `x` (`-inf` when empty), over eight independent lanes so the loop
/// vectorises.
#[inline(always)]
fn max_norm_sqr(x: &[Complex<f32>]) -> f32 {
    const W: usize = 8;
    let mut lanes = [f32::NEG_INFINITY; W];
    let chunks = x.chunks_exact(W);
    let rest = chunks.remainder();
    for c in chunks {
        for t in 0..W {
            let p = c[t].re * c[t].re + c[t].im * c[t].im;
            lanes[t] = if p > lanes[t] { p } else { lanes[t] };
        }
    }
    let mut m = lanes
        .iter()
        .fold(f32::NEG_INFINITY, |a, &b| if b > a { b } else { a });
    for z in rest {
        let p = z.re * z.re + z.im * z.im;
        m = if p > m { p } else { m };
    }
    m
}

#[cfg(test)]
mod tests;
