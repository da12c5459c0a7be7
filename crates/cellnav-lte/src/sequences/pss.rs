//! Primary synchronisation signal (TS 36.211 §6.11.1; chapter Section 6.1.2).
//!
//! `d_u(n) = exp(-j pi u n (n + 1) / 63)` for `n = 0..=30` and
//! `d_u(n) = exp(-j pi u (n + 1) (n + 2) / 63)` for `n = 31..=61`, with the Zadoff-Chu root
//! `u = 25, 29, 34` for `N_ID^(2) = 0, 1, 2` (Table 6.11.1.1-1). Mapping (§6.11.1.2):
//! `a_{k,l} = d(n)`, `k = n - 31 + N_RB N_sc / 2`, so `d(0..=30)` sit on the 31 subcarriers
//! below DC and `d(31..=61)` on the 31 above it; the DC (the element `n = 31` of the length-63
//! Zadoff-Chu sequence) is not transmitted.

use crate::error::{LteError, invalid};
use crate::ofdm::{CyclicPrefix, Ofdm};
use num_complex::Complex32;

/// Length of the PSS sequence.
pub const PSS_LEN: usize = 62;

/// Zadoff-Chu root for `N_ID^(2)` (TS 36.211 Table 6.11.1.1-1).
pub fn pss_root(n_id_2: u8) -> Result<u32, LteError> {
    match n_id_2 {
        0 => Ok(25),
        1 => Ok(29),
        2 => Ok(34),
        _ => Err(invalid("n_id_2", n_id_2, "0, 1 or 2")),
    }
}

/// The 62 PSS values `d(0) .. d(61)` for `N_ID^(2)`.
pub fn pss_sequence(n_id_2: u8) -> Result<Vec<Complex32>, LteError> {
    let u = pss_root(n_id_2)? as u64;
    Ok((0..PSS_LEN as u64)
        .map(|n| {
            let prod = if n <= 30 {
                n * (n + 1)
            } else {
                (n + 1) * (n + 2)
            };
            // exp(-j pi u prod / 63) depends on u*prod mod 126 only: exact argument reduction.
            let r = (u * prod) % 126;
            let phase = -std::f64::consts::PI * r as f64 / 63.0;
            Complex32::new(phase.cos() as f32, phase.sin() as f32)
        })
        .collect())
}

/// Grid subcarrier of `d(n)` for a grid of `n_rb >= 6` resource blocks (§6.11.1.2).
pub(crate) fn pss_subcarrier(n: usize, n_rb: usize) -> usize {
    n + 6 * n_rb - 31
}

/// Writes the PSS into one grid symbol of `n_rb` resource blocks (the 5 reserved subcarriers
/// on each side, `n = -5..-1, 62..66`, are set to zero as §6.11.1.2 requires).
pub fn map_pss(n_id_2: u8, grid_symbol: &mut [Complex32], n_rb: usize) -> Result<(), LteError> {
    if grid_symbol.len() != 12 * n_rb || n_rb < 6 {
        return Err(LteError::BadLength {
            field: "grid_symbol",
            got: grid_symbol.len(),
            expected: 12 * n_rb.max(6),
        });
    }
    let d = pss_sequence(n_id_2)?;
    for n in 0..PSS_LEN + 10 {
        grid_symbol[6 * n_rb - 36 + n] = Complex32::new(0.0, 0.0);
    }
    for (n, v) in d.into_iter().enumerate() {
        grid_symbol[pss_subcarrier(n, n_rb)] = v;
    }
    Ok(())
}

/// The useful part (no CP) of the PSS OFDM symbol at FFT size `fft_size`, with nothing else in
/// the symbol: the matched-filter template `s_PSS(n)` of chapter eq. (20).
pub fn pss_time_domain(n_id_2: u8, fft_size: usize) -> Result<Vec<Complex32>, LteError> {
    let ofdm = Ofdm::new(fft_size, 6, CyclicPrefix::Normal)?;
    let mut g = vec![Complex32::new(0.0, 0.0); 72];
    map_pss(n_id_2, &mut g, 6)?;
    // Symbol 1 has a 144 T_s CP; drop it to keep the useful part.
    let sym = ofdm.modulate_symbol(1, &g)?;
    Ok(sym[ofdm.cp_len(1)..].to_vec())
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)] // index loops mirror the standard's formulas
mod tests {
    use super::*;

    #[test]
    fn roots_and_unit_modulus() {
        assert_eq!(
            (
                pss_root(0).unwrap(),
                pss_root(1).unwrap(),
                pss_root(2).unwrap()
            ),
            (25, 29, 34)
        );
        assert!(pss_root(3).is_err());
        for id in 0..3 {
            let d = pss_sequence(id).unwrap();
            assert_eq!(d.len(), 62);
            assert!(d.iter().all(|v| (v.norm() - 1.0).abs() < 1e-6));
        }
    }

    #[test]
    fn matches_the_length_63_zadoff_chu_with_its_middle_element_removed() {
        // Independent form: x_u(m) = exp(-j pi u m (m + 1) / 63), m = 0..62; the PSS is x_u with
        // m = 31 punctured (that element sits on DC).
        for id in 0..3u8 {
            let u = pss_root(id).unwrap() as f64;
            let zc: Vec<Complex32> = (0..63)
                .map(|m| {
                    let p = -std::f64::consts::PI * u * (m * (m + 1)) as f64 / 63.0;
                    Complex32::new(p.cos() as f32, p.sin() as f32)
                })
                .collect();
            let d = pss_sequence(id).unwrap();
            for n in 0..62 {
                let m = if n < 31 { n } else { n + 1 };
                assert!((d[n] - zc[m]).norm() < 1e-4, "id {id} n {n}");
            }
        }
        // First elements: d(0) = 1 for every root, d(1) = exp(-j 2 pi u / 63).
        let d = pss_sequence(0).unwrap();
        assert!((d[0] - Complex32::new(1.0, 0.0)).norm() < 1e-6);
        let p = -2.0 * std::f64::consts::PI * 25.0 / 63.0;
        assert!((d[1] - Complex32::new(p.cos() as f32, p.sin() as f32)).norm() < 1e-6);
    }

    #[test]
    fn mapping_leaves_dc_and_guard_empty() {
        for n_rb in [6usize, 25, 100] {
            let mut g = vec![Complex32::new(9.0, 0.0); 12 * n_rb];
            map_pss(1, &mut g, n_rb).unwrap();
            let d = pss_sequence(1).unwrap();
            // d(30) just below DC, d(31) just above (grid index 6 N_RB is the first positive
            // subcarrier, see ofdm.rs).
            assert_eq!(g[6 * n_rb - 1], d[30]);
            assert_eq!(g[6 * n_rb], d[31]);
            for k in (6 * n_rb - 36)..(6 * n_rb - 31) {
                assert_eq!(g[k], Complex32::new(0.0, 0.0));
            }
            for k in (6 * n_rb + 31)..(6 * n_rb + 36) {
                assert_eq!(g[k], Complex32::new(0.0, 0.0));
            }
            if n_rb > 6 {
                assert_eq!(g[0], Complex32::new(9.0, 0.0));
            }
        }
        assert!(map_pss(0, &mut [Complex32::new(0.0, 0.0); 10], 6).is_err());
    }

    #[test]
    fn time_domain_templates_follow_parseval_and_zadoff_chu_cross_correlation() {
        let t: Vec<Vec<Complex32>> = (0..3).map(|i| pss_time_domain(i, 128).unwrap()).collect();
        let d: Vec<Vec<Complex32>> = (0..3).map(|i| pss_sequence(i).unwrap()).collect();
        let e: f32 = t[0].iter().map(|v| v.norm_sqr()).sum();
        // Energy: 62 unit subcarriers through a unitary IFFT.
        assert!((e - 62.0).abs() < 1e-3);
        for a in 0..3 {
            for b in 0..3 {
                let ct: Complex32 = t[a].iter().zip(&t[b]).map(|(x, y)| x * y.conj()).sum();
                let cf: Complex32 = d[a].iter().zip(&d[b]).map(|(x, y)| x * y.conj()).sum();
                assert!((ct - cf).norm() < 1e-3, "Parseval {a} {b}");
                let rho = ct.norm() / e;
                // Full-length ZC: |sum_m exp(-j pi (u_a - u_b) m (m + 1) / 63)| is a Gauss sum,
                // sqrt(63) when gcd(u_a - u_b, 63) = 1 (roots 25/29, 29/34), and 9 sqrt(7)
                // for 25/34 (difference 9). Removing the DC element moves it by at most 1.
                let bound = match (a.min(b), a.max(b)) {
                    (x, y) if x == y => {
                        assert!((rho - 1.0).abs() < 1e-5);
                        continue;
                    }
                    (0, 2) => 9.0 * 7f32.sqrt() + 1.0,
                    _ => 63f32.sqrt() + 1.0,
                };
                assert!(rho <= bound / 62.0, "{a} {b} {rho}");
            }
        }
    }
}
