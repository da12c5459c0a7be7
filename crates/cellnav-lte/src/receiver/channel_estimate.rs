//! Channel estimation from the cell-specific reference signals (chapter eq. (24):
//! `H(k) = S*(k) R(k)` on the CRS subcarriers, using `|S(k)|^2 = 1`), per antenna port, with
//! averaging over the CRS symbols given and linear interpolation across subcarriers, plus a
//! port-presence metric: the coherence of adjacent pilot estimates (near 1 where a port
//! transmits over a channel that is smooth across 6 subcarriers, near `1/sqrt(pairs)` where its
//! "pilots" are data or noise).

use crate::crs::crs_elements;
use crate::error::LteError;
use crate::frame::SymbolIndex;
use crate::ofdm::CyclicPrefix;
use num_complex::Complex32;

/// A demodulated grid symbol with its position in the frame.
#[derive(Debug, Clone)]
pub struct GridSymbol {
    /// Slot and symbol index.
    pub index: SymbolIndex,
    /// `12 n_rb` subcarrier values.
    pub values: Vec<Complex32>,
}

/// The channel of one port across the grid.
#[derive(Debug, Clone)]
pub struct PortChannel {
    /// Interpolated channel on every subcarrier (zeros if the port had no pilot).
    pub h: Vec<Complex32>,
    /// Pilots used.
    pub pilots: usize,
    /// `|sum H_i H_{i+1}^*| / sum |H_i|^2` over pilot neighbours 6 subcarriers apart in the same
    /// symbol (0 when there are none).
    pub coherence: f32,
}

/// Estimates the channels of ports `0..n_ports` (at most 4) from the CRS in `symbols`, a grid
/// of `n_rb` resource blocks centred on DC.
pub fn estimate_channels(
    symbols: &[GridSymbol],
    cell_id: u16,
    n_rb: usize,
    cp: CyclicPrefix,
    n_ports: usize,
) -> Result<Vec<PortChannel>, LteError> {
    let n_sc = 12 * n_rb;
    (0..n_ports.min(4))
        .map(|port| {
            let mut sum = vec![Complex32::new(0.0, 0.0); n_sc];
            let mut count = vec![0u32; n_sc];
            let (mut cross, mut power) = (Complex32::new(0.0, 0.0), 0.0f32);
            for s in symbols {
                if s.values.len() != n_sc {
                    return Err(LteError::BadLength {
                        field: "symbol values",
                        got: s.values.len(),
                        expected: n_sc,
                    });
                }
                let el = crs_elements(port, s.index.slot, s.index.l, cell_id, n_rb, cp)?;
                let est: Vec<Complex32> =
                    el.iter().map(|e| s.values[e.k] * e.value.conj()).collect();
                for (e, h) in el.iter().zip(&est) {
                    sum[e.k] += h;
                    count[e.k] += 1;
                }
                for w in est.windows(2) {
                    cross += w[0] * w[1].conj();
                    power += 0.5 * (w[0].norm_sqr() + w[1].norm_sqr());
                }
            }
            let known: Vec<(usize, Complex32)> = (0..n_sc)
                .filter(|&k| count[k] > 0)
                .map(|k| (k, sum[k] / count[k] as f32))
                .collect();
            Ok(PortChannel {
                h: interpolate(&known, n_sc),
                pilots: count.iter().map(|&c| c as usize).sum(),
                coherence: if power > 0.0 {
                    cross.norm() / power
                } else {
                    0.0
                },
            })
        })
        .collect()
}

/// Linear interpolation of `(k, H)` samples (sorted by `k`) onto `0..n`, held flat beyond the
/// first and last sample.
fn interpolate(known: &[(usize, Complex32)], n: usize) -> Vec<Complex32> {
    let mut out = vec![Complex32::new(0.0, 0.0); n];
    let (Some(first), Some(last)) = (known.first(), known.last()) else {
        return out;
    };
    for (k, o) in out.iter_mut().enumerate() {
        *o = if k <= first.0 {
            first.1
        } else if k >= last.0 {
            last.1
        } else {
            let j = known.partition_point(|p| p.0 <= k);
            let (a, b) = (known[j - 1], known[j]);
            let t = (k - a.0) as f32 / (b.0 - a.0) as f32;
            a.1 * (1.0 - t) + b.1 * t
        };
    }
    out
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)] // index loops mirror the standard's formulas
mod tests {
    use super::*;

    #[test]
    fn recovers_a_linear_phase_channel_and_flags_absent_ports() {
        let (cell, n_rb, cp) = (7u16, 6usize, CyclicPrefix::Normal);
        // Channel: amplitude 0.8, a delay of 2 samples at N = 128 -> phase -2 pi 2 k / 128.
        let h_true = |k: usize| {
            Complex32::from_polar(0.8, -2.0 * std::f32::consts::PI * 2.0 * k as f32 / 128.0)
        };
        let mut symbols = Vec::new();
        for (slot, l) in [(0usize, 0usize), (0, 4), (1, 0), (1, 4)] {
            let mut v = vec![Complex32::new(0.3, -0.3); 72];
            for e in crs_elements(0, slot, l, cell, n_rb, cp).unwrap() {
                v[e.k] = h_true(e.k) * e.value;
            }
            symbols.push(GridSymbol {
                index: SymbolIndex { slot, l },
                values: v,
            });
        }
        let ch = estimate_channels(&symbols, cell, n_rb, cp, 2).unwrap();
        assert_eq!(ch[0].pilots, 48);
        assert!(ch[0].coherence > 0.95);
        // Port 1's "pilots" are the constant filler times a pseudo-random conjugate sequence.
        assert!(ch[1].coherence < 0.4, "{}", ch[1].coherence);
        // Between pilots 3 subcarriers apart the linear interpolation error of a slowly rotating
        // phasor is small.
        for k in 5..66 {
            assert!((ch[0].h[k] - h_true(k)).norm() < 0.05, "k {k}");
        }
    }

    #[test]
    fn interpolation_edges_and_empty() {
        let known = [
            (2usize, Complex32::new(1.0, 0.0)),
            (6, Complex32::new(0.0, 2.0)),
        ];
        let h = interpolate(&known, 8);
        assert_eq!(h[0], Complex32::new(1.0, 0.0));
        assert_eq!(h[4], Complex32::new(0.5, 1.0));
        assert_eq!(h[7], Complex32::new(0.0, 2.0));
        assert!(interpolate(&[], 3).iter().all(|v| v.norm() == 0.0));
    }
}
