//! OFDM modulation and demodulation of the downlink resource grid (TS 36.211 §6.12; chapter
//! Section 6.1, Figure 27 and Table 4).
//!
//! Grid convention: subcarrier index `k = 0 .. 12 N_RB` from the lowest frequency, the DC
//! subcarrier not part of the grid (§6.12: `k(-) = k + floor(N_RB N_sc / 2)` for negative
//! frequencies, `k(+) = k + floor(N_RB N_sc / 2) - 1` for positive ones). Grid index `k` sits at
//! baseband frequency `(k - 6 N_RB) * 15 kHz` for `k < 6 N_RB` and `(k - 6 N_RB + 1) * 15 kHz`
//! otherwise.
//!
//! Scaling: both directions are unitary (`1/sqrt(N)`), so a round trip is the identity and the
//! time-domain power equals the mean power per FFT bin.
//!
//! Cyclic prefixes in units of `T_s = 1/(15000 * 2048)` s (§6.12, Table 6.12-1): normal CP 160
//! for `l = 0` and 144 for `l = 1..6`; extended CP 512. At FFT size `N` they scale by `N/2048`,
//! which is an integer for every `N` that is a multiple of 128.

use crate::error::{LteError, invalid};
use num_complex::Complex32;
use rustfft::{Fft, FftPlanner};
use std::sync::Arc;

pub use crate::numerology::{
    Bandwidth, CyclicPrefix, REFERENCE_FFT, SUBCARRIER_SPACING_HZ, SUBCARRIERS_PER_RB, TS_PER_SLOT,
};

/// Maps grid subcarrier `k` (`0 .. 12 n_rb`) to its FFT bin (DC skipped, negative frequencies at
/// the top of the FFT). `fft_size` must exceed `12 n_rb` (checked by [`Ofdm::new`]).
pub(crate) fn grid_to_fft_bin(k: usize, n_rb: usize, fft_size: usize) -> usize {
    let half = 6 * n_rb;
    if k < half {
        fft_size - half + k
    } else {
        k - half + 1
    }
}

/// OFDM modulator/demodulator for one FFT size, grid width and CP length.
#[derive(Clone)]
pub struct Ofdm {
    fft_size: usize,
    n_rb: usize,
    cp: CyclicPrefix,
    forward: Arc<dyn Fft<f32>>,
    inverse: Arc<dyn Fft<f32>>,
}

impl std::fmt::Debug for Ofdm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Ofdm")
            .field("fft_size", &self.fft_size)
            .field("n_rb", &self.n_rb)
            .field("cp", &self.cp)
            .finish()
    }
}

impl Ofdm {
    /// A modem with an arbitrary FFT size (a multiple of 128, so that CP lengths are whole
    /// samples) carrying `n_rb` resource blocks (`12 n_rb < fft_size`). A receiver can use a
    /// narrow grid (e.g. the central 6 RB) on a wide FFT.
    pub fn new(fft_size: usize, n_rb: usize, cp: CyclicPrefix) -> Result<Self, LteError> {
        if fft_size == 0 || !fft_size.is_multiple_of(128) {
            return Err(invalid("fft_size", fft_size, "a positive multiple of 128"));
        }
        if n_rb == 0 || SUBCARRIERS_PER_RB * n_rb >= fft_size {
            return Err(invalid("n_rb", n_rb, "at least 1 and 12 n_rb < fft_size"));
        }
        let mut planner = FftPlanner::new();
        Ok(Self {
            fft_size,
            n_rb,
            cp,
            forward: planner.plan_fft_forward(fft_size),
            inverse: planner.plan_fft_inverse(fft_size),
        })
    }

    /// The modem of a standard bandwidth (chapter Table 4).
    pub fn for_bandwidth(bw: Bandwidth, cp: CyclicPrefix) -> Self {
        // Every Table 4 entry satisfies the checks of `new`; build directly.
        let mut planner = FftPlanner::new();
        Self {
            fft_size: bw.fft_size(),
            n_rb: bw.n_rb(),
            cp,
            forward: planner.plan_fft_forward(bw.fft_size()),
            inverse: planner.plan_fft_inverse(bw.fft_size()),
        }
    }

    /// FFT size `N_c`.
    pub fn fft_size(&self) -> usize {
        self.fft_size
    }

    /// Resource blocks in the grid.
    pub fn n_rb(&self) -> usize {
        self.n_rb
    }

    /// Subcarriers in the grid, `12 n_rb`.
    pub fn n_subcarriers(&self) -> usize {
        SUBCARRIERS_PER_RB * self.n_rb
    }

    /// Cyclic prefix type.
    pub fn cyclic_prefix(&self) -> CyclicPrefix {
        self.cp
    }

    /// Sample rate `N_c * 15 kHz`.
    pub fn sample_rate_hz(&self) -> f64 {
        self.fft_size as f64 * SUBCARRIER_SPACING_HZ
    }

    /// CP length in samples of symbol `l` of a slot.
    pub fn cp_len(&self, l: usize) -> usize {
        self.cp.cp_len_ts(l) * self.fft_size / REFERENCE_FFT
    }

    /// Samples in one slot (0.5 ms).
    pub fn slot_len(&self) -> usize {
        TS_PER_SLOT * self.fft_size / REFERENCE_FFT
    }

    /// Offset of the first CP sample of symbol `l` from the start of its slot.
    pub fn symbol_offset_in_slot(&self, l: usize) -> usize {
        (0..l).map(|i| self.cp_len(i) + self.fft_size).sum()
    }

    /// Offset of the first useful (post-CP) sample of symbol `l` from the start of its slot.
    pub fn useful_offset_in_slot(&self, l: usize) -> usize {
        self.symbol_offset_in_slot(l) + self.cp_len(l)
    }

    /// Time samples (CP then useful part) of symbol `l` of a slot carrying `grid` (length
    /// `12 n_rb`).
    pub fn modulate_symbol(
        &self,
        l: usize,
        grid: &[Complex32],
    ) -> Result<Vec<Complex32>, LteError> {
        if grid.len() != self.n_subcarriers() {
            return Err(LteError::BadLength {
                field: "grid",
                got: grid.len(),
                expected: self.n_subcarriers(),
            });
        }
        if l >= self.cp.symbols_per_slot() {
            return Err(invalid("l", l, "an OFDM symbol index within the slot"));
        }
        let mut buf = vec![Complex32::new(0.0, 0.0); self.fft_size];
        for (k, &a) in grid.iter().enumerate() {
            buf[grid_to_fft_bin(k, self.n_rb, self.fft_size)] = a;
        }
        self.inverse.process(&mut buf);
        let scale = 1.0 / (self.fft_size as f32).sqrt();
        let cp = self.cp_len(l);
        let mut out = Vec::with_capacity(cp + self.fft_size);
        out.extend(buf[self.fft_size - cp..].iter().map(|v| v * scale));
        out.extend(buf.iter().map(|v| v * scale));
        Ok(out)
    }

    /// Time samples of a whole slot from its `N_symb` grid symbols.
    pub fn modulate_slot(&self, symbols: &[Vec<Complex32>]) -> Result<Vec<Complex32>, LteError> {
        if symbols.len() != self.cp.symbols_per_slot() {
            return Err(LteError::BadLength {
                field: "symbols",
                got: symbols.len(),
                expected: self.cp.symbols_per_slot(),
            });
        }
        let mut out = Vec::with_capacity(self.slot_len());
        for (l, s) in symbols.iter().enumerate() {
            out.extend(self.modulate_symbol(l, s)?);
        }
        Ok(out)
    }

    /// FFT of one useful part (`fft_size` samples, CP already removed) mapped back to the grid.
    pub fn demodulate_symbol(&self, useful: &[Complex32]) -> Result<Vec<Complex32>, LteError> {
        if useful.len() != self.fft_size {
            return Err(LteError::BadLength {
                field: "useful",
                got: useful.len(),
                expected: self.fft_size,
            });
        }
        let mut buf = useful.to_vec();
        self.forward.process(&mut buf);
        let scale = 1.0 / (self.fft_size as f32).sqrt();
        Ok((0..self.n_subcarriers())
            .map(|k| buf[grid_to_fft_bin(k, self.n_rb, self.fft_size)] * scale)
            .collect())
    }

    /// Demodulates symbol `l` of the slot that starts at `slot_start` in `samples`.
    pub fn demodulate_at(
        &self,
        samples: &[Complex32],
        slot_start: usize,
        l: usize,
    ) -> Result<Vec<Complex32>, LteError> {
        let start = slot_start + self.useful_offset_in_slot(l);
        let end = start + self.fft_size;
        if end > samples.len() {
            return Err(LteError::NotEnoughSamples {
                stage: "OFDM demodulation",
                needed: end,
                got: samples.len(),
            });
        }
        self.demodulate_symbol(&samples[start..end])
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)] // index loops mirror the standard's formulas
mod tests {
    use super::*;

    fn test_grid(n: usize, seed: u32) -> Vec<Complex32> {
        // QPSK from a small LCG: deterministic, no dependency.
        let mut s = seed;
        (0..n)
            .map(|_| {
                s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                let re = if s & 0x100 == 0 { 1.0 } else { -1.0 };
                let im = if s & 0x10000 == 0 { 1.0 } else { -1.0 };
                Complex32::new(re, im) * std::f32::consts::FRAC_1_SQRT_2
            })
            .collect()
    }

    #[test]
    fn slots_are_half_a_millisecond_for_every_bandwidth_and_cp() {
        for bw in Bandwidth::ALL {
            for cp in [CyclicPrefix::Normal, CyclicPrefix::Extended] {
                let m = Ofdm::for_bandwidth(bw, cp);
                let total: usize = (0..cp.symbols_per_slot())
                    .map(|l| m.cp_len(l) + m.fft_size())
                    .sum();
                assert_eq!(total, m.slot_len());
                assert_eq!(m.slot_len() as f64 / m.sample_rate_hz(), 0.5e-3);
            }
        }
        // 1.4 MHz normal CP: 10 then 9 samples (5.21 us, 4.69 us), chapter Section 6.1.1.
        let m = Ofdm::for_bandwidth(Bandwidth::Mhz1_4, CyclicPrefix::Normal);
        assert_eq!((m.cp_len(0), m.cp_len(1), m.cp_len(6)), (10, 9, 9));
        assert!((m.cp_len(0) as f64 / m.sample_rate_hz() - 5.21e-6).abs() < 0.01e-6);
        assert!((m.cp_len(1) as f64 / m.sample_rate_hz() - 4.69e-6).abs() < 0.01e-6);
        let e = Ofdm::for_bandwidth(Bandwidth::Mhz15, CyclicPrefix::Extended);
        assert_eq!(e.cp_len(3), 384);
    }

    #[test]
    fn round_trip_every_bandwidth_and_cp() {
        for bw in Bandwidth::ALL {
            for cp in [CyclicPrefix::Normal, CyclicPrefix::Extended] {
                let m = Ofdm::for_bandwidth(bw, cp);
                let grids: Vec<Vec<Complex32>> = (0..cp.symbols_per_slot())
                    .map(|l| test_grid(m.n_subcarriers(), l as u32 + 7))
                    .collect();
                let slot = m.modulate_slot(&grids).unwrap();
                assert_eq!(slot.len(), m.slot_len());
                for (l, g) in grids.iter().enumerate() {
                    let sym_start = m.symbol_offset_in_slot(l);
                    let cp_len = m.cp_len(l);
                    // The CP repeats the end of the useful part.
                    for i in 0..cp_len {
                        assert!(
                            (slot[sym_start + i] - slot[sym_start + m.fft_size() + i]).norm()
                                < 1e-6
                        );
                    }
                    let back = m.demodulate_at(&slot, 0, l).unwrap();
                    let err = back
                        .iter()
                        .zip(g)
                        .map(|(a, b)| (a - b).norm())
                        .fold(0.0, f32::max);
                    assert!(err < 1e-4, "{bw:?} {cp:?} l={l} err={err}");
                }
            }
        }
    }

    #[test]
    fn dc_is_empty_and_subcarrier_frequencies_follow_6_12() {
        let m = Ofdm::for_bandwidth(Bandwidth::Mhz1_4, CyclicPrefix::Normal);
        // A single tone at grid k = 36 (first positive subcarrier) is +15 kHz: a phase advance
        // of 2 pi / 128 per sample.
        let mut g = vec![Complex32::new(0.0, 0.0); 72];
        g[36] = Complex32::new(1.0, 0.0);
        let s = m.modulate_symbol(1, &g).unwrap();
        let step = (s[20] * s[19].conj()).arg();
        assert!((step - 2.0 * std::f32::consts::PI / 128.0).abs() < 1e-4);
        g[36] = Complex32::new(0.0, 0.0);
        g[35] = Complex32::new(1.0, 0.0);
        let s = m.modulate_symbol(1, &g).unwrap();
        let step = (s[20] * s[19].conj()).arg();
        assert!((step + 2.0 * std::f32::consts::PI / 128.0).abs() < 1e-4);
        // Nothing is mapped on bin 0.
        assert!((0..72).all(|k| grid_to_fft_bin(k, 6, 128) != 0));
    }

    #[test]
    fn rejects_bad_sizes() {
        assert!(Ofdm::new(100, 6, CyclicPrefix::Normal).is_err());
        assert!(Ofdm::new(128, 11, CyclicPrefix::Normal).is_err());
        let m = Ofdm::new(1024, 6, CyclicPrefix::Normal).unwrap();
        assert!(
            m.modulate_symbol(0, &[Complex32::new(0.0, 0.0); 5])
                .is_err()
        );
        assert!(
            m.modulate_symbol(7, &[Complex32::new(0.0, 0.0); 72])
                .is_err()
        );
        assert!(m.demodulate_symbol(&[Complex32::new(0.0, 0.0); 5]).is_err());
        assert!(
            m.demodulate_at(&[Complex32::new(0.0, 0.0); 500], 0, 0)
                .is_err()
        );
    }
}
