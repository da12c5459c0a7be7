//! The `n x 100 Hz` ambiguity of a cell's carrier offset, resolved from its CRS.
//!
//! The acquisition's last CFO step (the 5 ms PSS-to-PSS phase, `known_sss::pss_pair_cfo`) and
//! the 10 ms SSS tracking loops (chapter Section 6.3, eqs. 22-23) see the carrier phase only
//! every 5 or 10 ms: an offset is known modulo 200 or 100 Hz from them. The step before
//! (van de Beek's CP estimate, Section 6.2.1) decides the multiple, and another cell's CP,
//! stronger and at another offset, biases it by hundreds of Hz: a weak neighbour that is not
//! frame-synchronised with a stronger cell was tracked 100 or 200 Hz off, its code loop then
//! carrier-aided at the wrong rate (`100 Hz / f_c x c`, 16 m/s at 1.9 GHz).
//!
//! The port-0 CRS of a slot (TS 36.211 §6.10.1: symbols 0 and `N_symb - 3`, every sixth
//! subcarrier) repeat every 0.5 ms. For each hypothesis `Delta = n x 100 Hz` and each CRS
//! subcarrier of each of the two symbols, the pilots `Y(k) r*(k)` of 20 consecutive slots are
//! summed coherently after the rotation `exp(-j 2 pi Delta t)`:
//! `M(n) = sum_windows sum_k |sum_slots Y_t(k) r_t*(k) exp(-j 2 pi Delta t)|^2`.
//! The 20 samples of a subcarrier, 0.5 ms apart, sum to zero for every residual offset that is
//! a non-zero multiple of 100 Hz below 2 kHz, so the true hypothesis collects the cell's CRS
//! energy and every other one only noise and the other cells' leakage (the wrong hypotheses'
//! level, `floor`). Summing per subcarrier, not across them, leaves frequency-selective
//! channels and a timing error within the prefix without effect.
//!
//! FDD only: in TDD, uplink subframes carry no CRS and the 20-slot window loses its zeros.

use crate::cell_search::CellSearchResult;
use crate::cfo::mix;
use crate::crs::crs_elements;
use crate::error::LteError;
use crate::frame::DuplexMode;
use crate::ofdm::{Ofdm, SUBCARRIER_SPACING_HZ};
use num_complex::{Complex32, Complex64};

/// Alias spacing (Hz): `1 / 10 ms`.
pub const ALIAS_STEP_HZ: f64 = 100.0;
/// Hypotheses `-MAX_ALIAS ..= MAX_ALIAS` (x 100 Hz) are tried; 9 keeps every pair of them
/// less than 2 kHz (the slot rate, where the 20-slot sum repeats) apart.
pub const MAX_ALIAS: i32 = 9;
/// Slots per coherent window (one frame: the sum's zeros at multiples of 100 Hz).
const WINDOW_SLOTS: usize = 20;
/// How far the best hypothesis must stand above the floor, in standard deviations of the
/// floor (`floor / sqrt(bins)`), to move the offset.
const SIGNIFICANCE: f64 = 6.0;
/// How many times more energy above the floor than the current offset's the best hypothesis
/// must have to move it.
const DOMINANCE: f64 = 4.0;

/// The test of [`cfo_alias`].
#[derive(Debug, Clone, PartialEq)]
pub struct CfoAlias {
    /// What to add to the cell's CFO (Hz, a multiple of 100 Hz; 0 when the current offset is
    /// the best hypothesis or no hypothesis stands out).
    pub shift_hz: f64,
    /// `(Delta, M)` for every hypothesis.
    pub metrics: Vec<(f64, f64)>,
    /// Median of the metrics: the wrong hypotheses' level.
    pub floor: f64,
    /// Independent sums in each metric (windows x subcarriers x 2 symbols).
    pub bins: usize,
}

/// The CRS alias test for `cell` (found in `x`, samples at `fft_size x 15 kHz`, its
/// `frame_start` and `cfo_hz` relative to `x`). `None` for TDD cells and when `x` holds no
/// complete window of 20 slots.
pub fn cfo_alias(
    x: &[Complex32],
    fft_size: usize,
    cell: &CellSearchResult,
) -> Result<Option<CfoAlias>, LteError> {
    if cell.duplex != DuplexMode::Fdd {
        return Ok(None);
    }
    let fs = fft_size as f64 * SUBCARRIER_SPACING_HZ;
    let ofdm = Ofdm::new(fft_size, 6, cell.cp)?;
    let slot_len = ofdm.slot_len() as i64;
    let n_symb = cell.cp.symbols_per_slot();
    let symbols = [0, n_symb - 3];
    // A quarter of the prefix early: inside it whatever the timing's small error.
    let backoff = (ofdm.cp_len(1) / 4) as i64;
    let start_of = |j: i64, l: usize| {
        cell.frame_start + j * slot_len + ofdm.useful_offset_in_slot(l) as i64 - backoff
    };
    let inside = |s: i64| s >= 0 && s + fft_size as i64 <= x.len() as i64;
    // Slots j (relative to the frame at frame_start) whose two CRS symbols lie in x.
    let mut j = (-cell.frame_start).div_euclid(slot_len) - 1;
    while !symbols.iter().all(|&l| inside(start_of(j, l))) {
        j += 1;
        if start_of(j, 0) > x.len() as i64 {
            return Ok(None);
        }
    }
    let first = j;
    let mut slots = 0usize;
    while symbols
        .iter()
        .all(|&l| inside(start_of(first + slots as i64, l)))
    {
        slots += 1;
    }
    let windows = slots / WINDOW_SLOTS;
    if windows == 0 {
        return Ok(None);
    }
    // pilots[w][symbol][m]: (t, Y r*) for every slot of window w.
    let n_pilots = 12; // 2 per resource block of the central 6
    let mut pilots = vec![vec![vec![Vec::new(); n_pilots]; 2]; windows];
    for (w, window) in pilots.iter_mut().enumerate() {
        for s in 0..WINDOW_SLOTS {
            let j = first + (w * WINDOW_SLOTS + s) as i64;
            let ns = j.rem_euclid(20) as usize;
            for (c, &l) in symbols.iter().enumerate() {
                let st = start_of(j, l);
                // The cell's offset removed from this symbol alone, its phase at `st` restored
                // (as if the whole stretch had been mixed from its first sample).
                let seg = &x[st as usize..st as usize + fft_size];
                let v = ofdm.demodulate_symbol(&mix(seg, -cell.cfo_hz, fs))?;
                let t = st as f64 / fs;
                let phase = Complex32::from_polar(
                    1.0,
                    (-2.0 * std::f64::consts::PI * cell.cfo_hz * t)
                        .rem_euclid(2.0 * std::f64::consts::PI) as f32,
                );
                for (m, e) in crs_elements(0, ns, l, cell.cell_id, 6, cell.cp)?
                    .iter()
                    .enumerate()
                {
                    let z = v[e.k] * e.value.conj() * phase;
                    window[c][m].push((t, Complex64::new(z.re as f64, z.im as f64)));
                }
            }
        }
    }
    let metrics: Vec<(f64, f64)> = (-MAX_ALIAS..=MAX_ALIAS)
        .map(|n| {
            let delta = n as f64 * ALIAS_STEP_HZ;
            let m: f64 = pilots
                .iter()
                .flatten()
                .flatten()
                .map(|bin| {
                    bin.iter()
                        .map(|(t, z)| {
                            z * Complex64::from_polar(1.0, -2.0 * std::f64::consts::PI * delta * t)
                        })
                        .sum::<Complex64>()
                        .norm_sqr()
                })
                .sum();
            (delta, m)
        })
        .collect();
    let bins = windows * 2 * n_pilots;
    let mut sorted: Vec<f64> = metrics.iter().map(|m| m.1).collect();
    sorted.sort_by(f64::total_cmp);
    let floor = sorted[sorted.len() / 2];
    let current = metrics[MAX_ALIAS as usize].1;
    let best = metrics
        .iter()
        .copied()
        .fold((0.0, f64::MIN), |a, b| if b.1 > a.1 { b } else { a });
    let above = best.1 - floor;
    let shift_hz = if best.0 != 0.0
        && above > SIGNIFICANCE * floor / (bins as f64).sqrt()
        && above > DOMINANCE * (current - floor).max(0.0)
    {
        best.0
    } else {
        0.0
    };
    Ok(Some(CfoAlias {
        shift_hz,
        metrics,
        floor,
        bins,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ofdm::CyclicPrefix;
    use crate::sss::SssSubframe;
    use crate::transmitter::{CellConfig, build_frame, modulate_frame};

    const N: usize = 128;
    const FS: f64 = 1.92e6;

    /// Three frames of `pci` (`ports` ports summed), `delay` samples late, at `doppler_hz`.
    fn cell(pci: u16, ports: usize, delay: usize, doppler_hz: f64, gain: f32) -> Vec<Complex32> {
        let c = CellConfig::fdd_1_4_mhz(pci, CyclicPrefix::Normal, ports).unwrap();
        let mut s = vec![Complex32::new(0.0, 0.0); delay];
        for sfn in 0..4 {
            let p = modulate_frame(&build_frame(&c, sfn).unwrap(), 6, N, c.cp).unwrap();
            s.extend((0..p[0].len()).map(|i| p.iter().map(|q| q[i]).sum::<Complex32>() * gain));
        }
        mix(&s[..3 * 150 * N + delay], doppler_hz, FS)
    }

    fn found(pci: u16, frame_start: i64, cfo_hz: f64) -> CellSearchResult {
        CellSearchResult {
            cell_id: pci,
            n_id_1: pci / 3,
            n_id_2: (pci % 3) as u8,
            duplex: DuplexMode::Fdd,
            cp: CyclicPrefix::Normal,
            sss_subframe: SssSubframe::Zero,
            pss_sample: 0,
            frame_start,
            cfo_hz,
            pss_metric: 1.0,
            sss_metric: 1.0,
            sss_threshold: 0.5,
            half_frames: 1,
            raster_offset_hz: 0.0,
            sampling_offset_ppm: 0.0,
        }
    }

    /// A neighbour 6 dB below a stronger, unsynchronised cell (2.25 ms and 3.6 kHz apart, two
    /// ports) in noise: given its offset 200 Hz off (or 100 or 300 or 0), the test moves it
    /// back by exactly that; the stronger cell's own test leaves it where it is.
    #[test]
    fn the_crs_tell_a_100_hz_alias_from_the_truth() {
        let strong = cell(150, 2, 0, 1234.0, 1.0);
        let weak = cell(77, 1, 4321, -2345.0, 0.5);
        let mut rng = 7u64;
        let mut noise = || {
            // Uniform pairs (sum of 4 for a rough Gaussian), power 0.05 per component.
            let mut g = || {
                (0..4)
                    .map(|_| {
                        rng = rng
                            .wrapping_mul(6364136223846793005)
                            .wrapping_add(1442695040888963407);
                        (rng >> 11) as f64 / (1u64 << 53) as f64 - 0.5
                    })
                    .sum::<f64>() as f32
                    * 0.39
            };
            Complex32::new(g(), g())
        };
        let x: Vec<Complex32> = strong
            .iter()
            .zip(
                weak.iter()
                    .chain(std::iter::repeat(&Complex32::new(0.0, 0.0))),
            )
            .map(|(a, b)| a + b + noise())
            .collect();
        for err in [200.0, -100.0, 300.0, 0.0] {
            let t = cfo_alias(&x, N, &found(77, 4321, -2345.0 + err))
                .unwrap()
                .unwrap();
            let best = t.metrics.iter().map(|m| m.1).fold(0.0, f64::max);
            eprintln!(
                "error {err} Hz: shift {} Hz, best/floor {:.1}, bins {}",
                t.shift_hz,
                best / t.floor,
                t.bins
            );
            assert_eq!(t.shift_hz, -err);
        }
        let t = cfo_alias(&x, N, &found(150, 0, 1234.0)).unwrap().unwrap();
        assert_eq!(t.shift_hz, 0.0);
        // Not enough signal (one window's worth of noise alone): nothing moves.
        let quiet: Vec<Complex32> = (0..x.len()).map(|_| noise()).collect();
        let t = cfo_alias(&quiet, N, &found(77, 4321, 0.0))
            .unwrap()
            .unwrap();
        assert_eq!(t.shift_hz, 0.0, "{:?}", t.metrics);
        // TDD and too short a stretch: no test.
        let mut tdd = found(77, 4321, 0.0);
        tdd.duplex = DuplexMode::Tdd;
        assert!(cfo_alias(&x, N, &tdd).unwrap().is_none());
        assert!(
            cfo_alias(&x[..150 * N], N, &found(77, 4321, 0.0))
                .unwrap()
                .is_none()
        );
    }
}
