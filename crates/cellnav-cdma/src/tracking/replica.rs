//! The tracker's correlator: the received samples against the pulse-shaped pilot replica
//! (chapter eq. (7) with the matched filter folded into the replica), without synthesizing
//! the replica sample by sample through the general transmitter.
//!
//! Math note: the replica at sample `m` is `q[m] = sum_n c[n] p(u_m - n)`, `c[n] = c_I[n] - j
//! c_Q[n]` (chapter eq. (5)), `p` the Table 3 pulse, `u_m = m (1 + nu) / spc - tau` chips. Over
//! one code period the code Doppler `nu = f_D / f_c` (below 6e-7 for 500 Hz at 882.75 MHz) moves
//! `u` by at most 0.02 chip from a constant-rate line; the correlator uses the line through the
//! period's midpoint, `u_m = m / spc - tau_eff` with `tau_eff = tau - N nu / (2 spc)`, so that
//! for sample `m = spc k + r` the pulse weights depend only on the phase `r` and the fractional
//! part of `tau_eff`: `spc` weight sets of 15 taps, computed once per call.
//!
//! Polyphase evaluation: with `x_r[k] = x[spc k + r]` and weights `w_r[j]` on chip
//! `k + g_r + j` (`g_r` an integer lag),
//! `Z = sum_m x[m] conj(q[m]) = sum_r sum_j w_r[j] A_r(g_r + j)`, where
//! `A_r(g) = sum_k x_r[k] conj(c[k + g])` is the correlation of one sample phase with the bare
//! chips at an integer lag. Prompt, early and late need the same few lags (about 18), so a
//! period costs `spc x 18` sign-weighted dot products over the 32 768 chips: no multiplication
//! by pulse weights per sample, and straight-line loops the compiler vectorises. The replica
//! energy `sum |q|^2 = sum_r sum_{j, j'} w_r[j] w_r[j'] R(j' - j)` comes from the code's
//! periodic autocorrelation `R`, computed once.

use num_complex::Complex;

use crate::short_code::{SHORT_CODE_LENGTH, ShortCode};
use crate::transmit::Pulse;

/// Chips of padding on either side of the code table (more than the pulse half width).
#[cfg(test)]
const PAD: usize = 16;

/// Chips under the pulse for one sample: the band-limited Table 3 pulse spans 2 x 7.375 chips,
/// so at most 15 chips carry a non-zero weight.
const WINDOW: usize = 15;
/// Most lags one shared pass evaluates (delays spread wider are evaluated separately).
const MAX_LAGS: usize = 40;
/// Chips per cache block of the lag sums.
const BLOCK: usize = 512;
/// Chips between exact evaluations of the wipe-off phasors.
const ANCHOR: usize = 1024;

/// Correlates one code period with shaped pilot replicas at any delay.
#[derive(Debug, Clone)]
pub(crate) struct Correlator {
    /// `(c_I - j c_Q) / sqrt(2)` of one period (unit power, as the transmitter's replica of
    /// power 1), with `PAD` chips of wrap-around on either side (the direct reference path).
    #[cfg(test)]
    chips: Vec<Complex<f32>>,
    /// `(1 - 2 b_I[n mod L]) / sqrt(2)` and the same for Q, `n` in `0..2 L + MAX_LAGS`: any
    /// window of `L + MAX_LAGS` chips from any start is contiguous.
    sign_i: Vec<f32>,
    sign_q: Vec<f32>,
    /// `R(d) = sum_n c[n] conj(c[n + d])` (circular) for `d` in `-(WINDOW - 1)..WINDOW`, at
    /// index `d + WINDOW - 1`.
    autocorr: Vec<Complex<f64>>,
    pulse: &'static Pulse,
    samples_per_chip: usize,
    /// The wiped samples as planes: `re` of phase `r` at `[2 r L..]`, `im` at `[(2 r + 1) L..]`.
    planes: Vec<f32>,
    /// The CPU's vector extensions, detected once: the inner loops are compiled for them.
    arch: pulp::Arch,
}

/// One delay's weights: per sample phase, the first chip lag and `WINDOW` pulse weights.
struct DelayWeights {
    lags: [i64; 8],
    weights: [[f64; WINDOW]; 8],
}

impl Correlator {
    pub(crate) fn new(code: &ShortCode, samples_per_chip: usize) -> Self {
        let l = SHORT_CODE_LENGTH;
        let inv_sqrt2 = std::f32::consts::FRAC_1_SQRT_2;
        let bip = |b: u8| (1.0 - 2.0 * f32::from(b)) * inv_sqrt2;
        let period: Vec<(u8, u8)> = (0..l).map(|n| code.chip(n as u64)).collect();
        #[cfg(test)]
        let chips = (0..l + 2 * PAD)
            .map(|i| {
                let (ci, cq) = period[(i + l - PAD) % l];
                Complex::new(bip(ci), -bip(cq))
            })
            .collect();
        let sign_i: Vec<f32> = (0..2 * l + MAX_LAGS)
            .map(|n| bip(period[n % l].0))
            .collect();
        let sign_q: Vec<f32> = (0..2 * l + MAX_LAGS)
            .map(|n| bip(period[n % l].1))
            .collect();
        let c = |n: usize| Complex::new(f64::from(sign_i[n]), -f64::from(sign_q[n]));
        let autocorr = (-(WINDOW as i64 - 1)..WINDOW as i64)
            .map(|d| {
                (0..l)
                    .map(|n| c(n) * c((n as i64 + d).rem_euclid(l as i64) as usize).conj())
                    .sum()
            })
            .collect();
        Self {
            #[cfg(test)]
            chips,
            sign_i,
            sign_q,
            autocorr,
            pulse: Pulse::shared(),
            samples_per_chip,
            planes: vec![0.0; 2 * samples_per_chip * l],
            arch: pulp::Arch::new(),
        }
    }

    /// The same normalised correlation as [`Self::correlate`] for several delays at once
    /// (prompt, early, late), on samples already wiped off.
    #[cfg(test)]
    pub(crate) fn correlate_many<const K: usize>(
        &mut self,
        x: &[Complex<f32>],
        delays_chips: [f64; K],
        code_doppler_ratio: f64,
    ) -> [Complex<f64>; K] {
        self.correlate_mixed(x, 0.0, 0.0, delays_chips, code_doppler_ratio)
            .0
    }

    /// Wipes the carrier off one code period, `x[m] e^{j (theta0_rad + w_rad m)}`, and
    /// returns `sum x conj(q) / sum |q|^2` for each delay in `delays_chips` (code delay at
    /// the first sample, chips; the code runs at `1 + code_doppler_ratio` times the chip rate),
    /// with the mean sample power `|x|^2` of the period.
    pub(crate) fn correlate_mixed<const K: usize>(
        &mut self,
        samples: &[Complex<f32>],
        theta0_rad: f64,
        w_rad: f64,
        delays_chips: [f64; K],
        code_doppler_ratio: f64,
    ) -> ([Complex<f64>; K], f64) {
        let spc = self.samples_per_chip;
        let l = SHORT_CODE_LENGTH;
        debug_assert_eq!(samples.len(), spc * l);
        let power = self.wipe_into_planes(samples, theta0_rad, w_rad);
        let weights: Vec<DelayWeights> = delays_chips
            .iter()
            .map(|&d| {
                self.weights(d - samples.len() as f64 * code_doppler_ratio / (2.0 * spc as f64))
            })
            .collect();
        let lag_range = |w: &DelayWeights| {
            let lo = w.lags[..spc].iter().copied().min().unwrap_or(0);
            let hi = w.lags[..spc].iter().copied().max().unwrap_or(0) + WINDOW as i64;
            (lo, hi)
        };
        let (lo, hi) = weights
            .iter()
            .map(lag_range)
            .fold((i64::MAX, i64::MIN), |a, b| (a.0.min(b.0), a.1.max(b.1)));
        let mut out = [Complex::new(0.0f64, 0.0); K];
        if hi - lo <= MAX_LAGS as i64 {
            let sums = self.lag_sums(lo, (hi - lo) as usize);
            for (k, w) in weights.iter().enumerate() {
                out[k] = self.combine(w, lo, &sums);
            }
        } else {
            for (k, w) in weights.iter().enumerate() {
                let (lo, hi) = lag_range(w);
                let sums = self.lag_sums(lo, (hi - lo) as usize);
                out[k] = self.combine(w, lo, &sums);
            }
        }
        (out, power)
    }

    /// The carrier wipe-off straight into the sample-phase planes: phase `r` of chip `k`
    /// (sample `m = spc k + r`) is rotated by `e^{j (theta0 + w m)}`, by f64 rotation
    /// recurrences over eight interleaved chips (independent, so they vectorise) re-anchored
    /// exactly every `ANCHOR` chips. Returns the mean sample power `|x|^2`.
    fn wipe_into_planes(&mut self, samples: &[Complex<f32>], theta0_rad: f64, w_rad: f64) -> f64 {
        let arch = self.arch;
        arch.dispatch(Wipe {
            correlator: self,
            samples,
            theta0_rad,
            w_rad,
        })
    }

    #[inline(always)]
    fn wipe_body(&mut self, samples: &[Complex<f32>], theta0_rad: f64, w_rad: f64) -> f64 {
        const LANES: usize = 8;
        let spc = self.samples_per_chip;
        let l = SHORT_CODE_LENGTH;
        let step = Complex::from_polar(1.0, w_rad * (spc * LANES) as f64);
        let mut power = 0.0f64;
        let rest = &mut self.planes;
        for r in 0..spc {
            let (re, im) = rest[2 * r * l..(2 * r + 2) * l].split_at_mut(l);
            for c0 in (0..l).step_by(ANCHOR) {
                let mut p: [Complex<f64>; LANES] = std::array::from_fn(|t| {
                    Complex::from_polar(1.0, theta0_rad + w_rad * (spc * (c0 + t) + r) as f64)
                });
                let mut acc = [0.0f32; LANES];
                for k in (c0..c0 + ANCHOR).step_by(LANES) {
                    for t in 0..LANES {
                        let x = samples[spc * (k + t) + r];
                        let y = x * Complex::new(p[t].re as f32, p[t].im as f32);
                        re[k + t] = y.re;
                        im[k + t] = y.im;
                        acc[t] += x.re * x.re + x.im * x.im;
                        p[t] *= step;
                    }
                }
                power += acc.iter().map(|&a| f64::from(a)).sum::<f64>();
            }
        }
        power / samples.len() as f64
    }

    /// The weights of the replica with effective delay `tau_eff` (chips): sample `spc k + r`
    /// carries `w_r[j]` on chip `k + lags[r] + j` (mod L).
    fn weights(&self, tau_eff: f64) -> DelayWeights {
        let spc = self.samples_per_chip;
        let hw = self.pulse.half_width_chips;
        let t = tau_eff.floor();
        let f = tau_eff - t;
        let mut out = DelayWeights {
            lags: [0; 8],
            weights: [[0.0; WINDOW]; 8],
        };
        for r in 0..spc {
            let o = r as f64 / spc as f64 - f;
            let lo = (o - hw).ceil() as i64;
            out.lags[r] = lo - t as i64;
            for (j, w) in out.weights[r].iter_mut().enumerate() {
                *w = self.pulse.at(o - (lo + j as i64) as f64);
            }
        }
        out
    }

    /// `A_r(lo + g) = sum_k x_r[k] conj(c[k + lo + g])` for `g` in `0..n`, every phase `r`:
    /// `result[r * n + g]`.
    fn lag_sums(&self, lo: i64, n: usize) -> Vec<Complex<f64>> {
        self.arch.dispatch(LagSums {
            correlator: self,
            lo,
            n,
        })
    }

    #[inline(always)]
    fn lag_sums_body(&self, lo: i64, n: usize) -> Vec<Complex<f64>> {
        let spc = self.samples_per_chip;
        let l = SHORT_CODE_LENGTH;
        let base = lo.rem_euclid(l as i64) as usize;
        let mut out = vec![Complex::new(0.0f64, 0.0); spc * n];
        for b in (0..l).step_by(BLOCK) {
            let e = (b + BLOCK).min(l);
            for r in 0..spc {
                let xr = &self.planes[2 * r * l + b..2 * r * l + e];
                let xi = &self.planes[(2 * r + 1) * l + b..(2 * r + 1) * l + e];
                for g in 0..n {
                    let s = base + b + g;
                    let (re, im) = dot(
                        xr,
                        xi,
                        &self.sign_i[s..s + (e - b)],
                        &self.sign_q[s..s + (e - b)],
                    );
                    out[r * n + g] += Complex::new(f64::from(re), f64::from(im));
                }
            }
        }
        out
    }

    /// `sum x conj(q) / sum |q|^2` of one delay from the lag sums starting at lag `lo`.
    fn combine(&self, w: &DelayWeights, lo: i64, sums: &[Complex<f64>]) -> Complex<f64> {
        let spc = self.samples_per_chip;
        let n = sums.len() / spc;
        let mut z = Complex::new(0.0f64, 0.0);
        let mut energy = 0.0f64;
        for r in 0..spc {
            let g0 = (w.lags[r] - lo) as usize;
            let wr = &w.weights[r];
            for (j, &wj) in wr.iter().enumerate() {
                z += sums[r * n + g0 + j] * wj;
                for (j2, &wj2) in wr.iter().enumerate() {
                    let d = j2 as i64 - j as i64 + WINDOW as i64 - 1;
                    energy += wj * wj2 * self.autocorr[d as usize].re;
                }
            }
        }
        z / energy.max(f64::MIN_POSITIVE)
    }

    /// The direct reference of [`Self::correlate_many`]: 15-tap sums per sample.
    /// `sum x conj(q) / sum |q|^2` over one period `x` for the replica whose code delay at the
    /// first sample is `delay_chips` and whose code runs at `1 + code_doppler_ratio` times the
    /// chip rate.
    #[cfg(test)]
    pub(crate) fn correlate(
        &self,
        x: &[Complex<f32>],
        delay_chips: f64,
        code_doppler_ratio: f64,
    ) -> Complex<f64> {
        let spc = self.samples_per_chip;
        let l = SHORT_CODE_LENGTH as i64;
        let tau_eff = delay_chips - x.len() as f64 * code_doppler_ratio / (2.0 * spc as f64);
        let t = tau_eff.floor();
        let f = tau_eff - t;
        let hw = self.pulse.half_width_chips;
        // Per sample phase r: the first chip offset j_lo and the weights p(o_r - j).
        let phases: Vec<(i64, Vec<f32>)> = (0..spc)
            .map(|r| {
                let o = r as f64 / spc as f64 - f;
                let (lo, hi) = ((o - hw).ceil() as i64, (o + hw).floor() as i64);
                let w = (lo..=hi)
                    .map(|j| self.pulse.at(o - j as f64) as f32)
                    .collect();
                (lo, w)
            })
            .collect();
        let shift = (-(t as i64)).rem_euclid(l);
        let (mut z, mut e) = (Complex::new(0.0f64, 0.0), 0.0f64);
        for (k, block) in x.chunks(spc).enumerate() {
            let base = (k as i64 + shift) % l + PAD as i64;
            for (xm, (lo, w)) in block.iter().zip(&phases) {
                let start = (base + lo) as usize;
                let mut q = Complex::new(0.0f32, 0.0);
                for (c, wi) in self.chips[start..start + w.len()].iter().zip(w) {
                    q += c * *wi;
                }
                let p = xm * q.conj();
                z += Complex::new(f64::from(p.re), f64::from(p.im));
                e += f64::from(q.norm_sqr());
            }
        }
        z / e.max(f64::MIN_POSITIVE)
    }
}

// The two inner loops compiled for the CPU found at run time. They are `pulp::WithSimd`
// operations with an `#[inline(always)]` body rather than closures: a closure's body is a
// separate function that the compiler need not inline into pulp's `#[target_feature]` wrapper,
// and when it does not, the loop is built for the baseline CPU (measured: SSE2 code).

/// [`Correlator::wipe_body`] as a vectorised operation.
struct Wipe<'a, 's> {
    correlator: &'a mut Correlator,
    samples: &'s [Complex<f32>],
    theta0_rad: f64,
    w_rad: f64,
}

impl pulp::WithSimd for Wipe<'_, '_> {
    type Output = f64;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> f64 {
        self.correlator
            .wipe_body(self.samples, self.theta0_rad, self.w_rad)
    }
}

/// [`Correlator::lag_sums_body`] as a vectorised operation.
struct LagSums<'a> {
    correlator: &'a Correlator,
    lo: i64,
    n: usize,
}

impl pulp::WithSimd for LagSums<'_> {
    type Output = Vec<Complex<f64>>;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> Vec<Complex<f64>> {
        self.correlator.lag_sums_body(self.lo, self.n)
    }
}

/// `(sum xr si - xi sq, sum xi si + xr sq)`: one lag's `sum x conj(c)` over a block, with
/// `c = si - j sq`. Sixteen independent lanes so the loop vectorises.
#[inline(always)]
fn dot(xr: &[f32], xi: &[f32], si: &[f32], sq: &[f32]) -> (f32, f32) {
    const W: usize = 16;
    let (mut are, mut aim) = ([0.0f32; W], [0.0f32; W]);
    let n = xr.len() / W * W;
    for (((a, b), c), d) in xr[..n]
        .chunks_exact(W)
        .zip(xi[..n].chunks_exact(W))
        .zip(si[..n].chunks_exact(W))
        .zip(sq[..n].chunks_exact(W))
    {
        for t in 0..W {
            are[t] += a[t] * c[t] - b[t] * d[t];
            aim[t] += b[t] * c[t] + a[t] * d[t];
        }
    }
    let (mut re, mut im) = (are.iter().sum::<f32>(), aim.iter().sum::<f32>());
    for t in n..xr.len() {
        re += xr[t] * si[t] - xi[t] * sq[t];
        im += xi[t] * si[t] + xr[t] * sq[t];
    }
    (re, im)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The polyphase path equals the direct 15-tap sums (to f32 rounding) for several
    /// delays at once, across the code wrap, at 2 and 4 samples per chip; with the wipe-off
    /// folded in it equals wiping off first.
    #[test]
    fn polyphase_correlation_matches_the_direct_one() {
        let code = ShortCode::new();
        for spc in [2usize, 4] {
            let mut corr = Correlator::new(&code, spc);
            let n = SHORT_CODE_LENGTH * spc;
            // Any signal will do: a deterministic pseudo-random one.
            let mut state = 12345u64;
            let x: Vec<Complex<f32>> = (0..n)
                .map(|_| {
                    state = state.wrapping_mul(6364136223846793005).wrapping_add(1);
                    let a = ((state >> 40) as f32 / (1u64 << 24) as f32) - 0.5;
                    let b = ((state >> 16 & 0xff_ffff) as f32 / (1u64 << 24) as f32) - 0.5;
                    Complex::new(a, b)
                })
                .collect();
            for (tau, nu) in [
                (1234.37, 3e-7),
                (32767.9, 0.0),
                (0.2, -4e-7),
                (20000.5, 1e-7),
            ] {
                let d = [tau, tau - 0.625, tau + 0.625];
                let fast = corr.correlate_many(&x, d, nu);
                let (theta, w) = (
                    0.7,
                    2.0 * std::f64::consts::PI * 211.0 / (CHIP_RATE_HZ * spc as f64),
                );
                let (mixed, power) = corr.correlate_mixed(&x, theta, w, d, nu);
                let direct = x.iter().map(|v| f64::from(v.norm_sqr())).sum::<f64>() / n as f64;
                assert!(
                    (power - direct).abs() < 1e-5 * direct,
                    "{power} vs {direct}"
                );
                let wiped = corr.correlate_many(&crate::mix::mix(&x, theta, w), d, nu);
                for (a, b) in mixed.iter().zip(&wiped) {
                    assert!((a - b).norm() < 1e-6 * (1.0 + b.norm()), "{a} vs {b}");
                }
                for (k, &dk) in d.iter().enumerate() {
                    let slow = corr.correlate(&x, dk, nu);
                    assert!(
                        (fast[k] - slow).norm() < 1e-5 * (1.0 + slow.norm()) + 1e-7,
                        "spc {spc} tau {dk}: {} vs {slow}",
                        fast[k]
                    );
                }
            }
        }
    }
    use crate::short_code::CHIP_RATE_HZ;
    use crate::transmit::{ForwardLink, ReceivedTiming, synthesize};

    /// Against the general transmitter's replica: the same normalised correlation (to the
    /// code-Doppler linearisation) for delays across the code, fractional phases, 2 and 4
    /// samples per chip, with and without code Doppler.
    #[test]
    fn matches_the_synthesized_replica() {
        let code = ShortCode::new();
        for spc in [2usize, 4] {
            let n = SHORT_CODE_LENGTH * spc;
            let link = ForwardLink::pilot_only(0);
            let signal_timing = ReceivedTiming {
                sample_rate_hz: CHIP_RATE_HZ * spc as f64,
                code_delay_chips: 1234.37,
                doppler_hz: 0.0,
                code_doppler_ratio: 3e-7,
                carrier_phase_rad: 0.0,
                power: 1.0,
            };
            let x = synthesize(&code, &link, &signal_timing, n).expect("signal");
            let corr = Correlator::new(&code, spc);
            for (delay, nu) in [
                (1234.37, 3e-7),
                (1234.87, 3e-7),
                (1233.87, 0.0),
                (20000.1, 0.0),
            ] {
                let timing = ReceivedTiming {
                    code_delay_chips: delay,
                    code_doppler_ratio: nu,
                    ..signal_timing
                };
                let q = synthesize(&code, &link, &timing, n).expect("replica");
                let (mut z, mut e) = (Complex::new(0.0f64, 0.0), 0.0);
                for (a, b) in x.iter().zip(&q) {
                    let p = a * b.conj();
                    z += Complex::new(f64::from(p.re), f64::from(p.im));
                    e += f64::from(b.norm_sqr());
                }
                let reference = z / e;
                let fast = corr.correlate(&x, delay, nu);
                assert!(
                    (fast - reference).norm() < 2e-4,
                    "spc {spc}, delay {delay}: {fast} vs {reference}"
                );
            }
        }
    }
}
