//! Secondary synchronisation signal (TS 36.211 §6.11.2; chapter Section 6.1.2).
//!
//! Two length-31 m-sequences `s0^(m0)`, `s1^(m1)` interleaved and scrambled by `c0`, `c1`
//! (which depend on `N_ID^(2)`) and `z1^(m0)`, `z1^(m1)` (§6.11.2.1):
//! subframe 0: `d(2n) = s0(n) c0(n)`, `d(2n+1) = s1(n) c1(n) z1^(m0)(n)`;
//! subframe 5: `d(2n) = s1(n) c0(n)`, `d(2n+1) = s0(n) c1(n) z1^(m1)(n)`.
//! `m0, m1` come from `N_ID^(1)` (Table 6.11.2.1-1):
//! `q' = floor(N1 / 30)`, `q = floor((N1 + q'(q'+1)/2) / 30)`, `m' = N1 + q(q+1)/2`,
//! `m0 = m' mod 31`, `m1 = (m0 + floor(m'/31) + 1) mod 31`.
//! The SSS occupies the same 62 subcarriers as the PSS (§6.11.2.2).

use crate::error::{LteError, invalid};
use crate::pss::{PSS_LEN, pss_subcarrier};
use num_complex::Complex32;

/// Length of the SSS sequence.
pub const SSS_LEN: usize = 62;
/// Number of cell-identity groups `N_ID^(1)`.
pub const N_ID_1_COUNT: u16 = 168;

/// `x(0..31)` of an m-sequence with `x(0..=3) = 0, x(4) = 1` and recursion taps `taps`
/// (offsets `a` in `x(i + 5) = sum_a x(i + a) mod 2`), returned as `1 - 2 x(i)`.
fn m_sequence(taps: &[usize]) -> [i8; 31] {
    let mut x = [0u8; 31];
    x[4] = 1;
    for i in 0..26 {
        x[i + 5] = taps.iter().map(|&a| x[i + a]).sum::<u8>() % 2;
    }
    let mut out = [0i8; 31];
    for (o, &b) in out.iter_mut().zip(&x) {
        *o = 1 - 2 * b as i8;
    }
    out
}

/// `s~`: `x(i+5) = (x(i+2) + x(i)) mod 2`.
fn s_tilde() -> [i8; 31] {
    m_sequence(&[2, 0])
}
/// `c~`: `x(i+5) = (x(i+3) + x(i)) mod 2`.
fn c_tilde() -> [i8; 31] {
    m_sequence(&[3, 0])
}
/// `z~`: `x(i+5) = (x(i+4) + x(i+2) + x(i+1) + x(i)) mod 2`.
fn z_tilde() -> [i8; 31] {
    m_sequence(&[4, 2, 1, 0])
}

/// `(m0, m1)` of TS 36.211 Table 6.11.2.1-1 for `N_ID^(1)`.
pub fn sss_indices(n_id_1: u16) -> Result<(u32, u32), LteError> {
    if n_id_1 >= N_ID_1_COUNT {
        return Err(invalid("n_id_1", n_id_1, "0..=167"));
    }
    let n1 = n_id_1 as u32;
    let qp = n1 / 30;
    let q = (n1 + qp * (qp + 1) / 2) / 30;
    let mp = n1 + q * (q + 1) / 2;
    let m0 = mp % 31;
    let m1 = (m0 + mp / 31 + 1) % 31;
    Ok((m0, m1))
}

/// Which SSS of the frame: the one in subframe 0 or the one in subframe 5.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SssSubframe {
    /// Subframe 0 (slot 0 in FDD, slot 1 in TDD).
    Zero,
    /// Subframe 5 (slot 10 in FDD, slot 11 in TDD).
    Five,
}

impl SssSubframe {
    /// The subframe number, 0 or 5.
    pub fn number(self) -> usize {
        match self {
            SssSubframe::Zero => 0,
            SssSubframe::Five => 5,
        }
    }
}

/// The 62 SSS values `d(0) .. d(61)` (each +-1).
pub fn sss_sequence(n_id_1: u16, n_id_2: u8, subframe: SssSubframe) -> Result<Vec<f32>, LteError> {
    if n_id_2 > 2 {
        return Err(invalid("n_id_2", n_id_2, "0, 1 or 2"));
    }
    let (m0, m1) = sss_indices(n_id_1)?;
    let (s, c, z) = (s_tilde(), c_tilde(), z_tilde());
    let n2 = n_id_2 as usize;
    let (m0, m1) = (m0 as usize, m1 as usize);
    let mut d = vec![0.0f32; SSS_LEN];
    for n in 0..31 {
        let s0 = s[(n + m0) % 31];
        let s1 = s[(n + m1) % 31];
        let c0 = c[(n + n2) % 31];
        let c1 = c[(n + n2 + 3) % 31];
        let z1_m0 = z[(n + m0 % 8) % 31];
        let z1_m1 = z[(n + m1 % 8) % 31];
        let (even, odd) = match subframe {
            SssSubframe::Zero => (s0 * c0, s1 * c1 * z1_m0),
            SssSubframe::Five => (s1 * c0, s0 * c1 * z1_m1),
        };
        d[2 * n] = even as f32;
        d[2 * n + 1] = odd as f32;
    }
    Ok(d)
}

/// Writes the SSS into one grid symbol of `n_rb` resource blocks (same subcarriers as the PSS,
/// five zero guard subcarriers each side, §6.11.2.2).
pub fn map_sss(
    n_id_1: u16,
    n_id_2: u8,
    subframe: SssSubframe,
    grid_symbol: &mut [Complex32],
    n_rb: usize,
) -> Result<(), LteError> {
    if grid_symbol.len() != 12 * n_rb || n_rb < 6 {
        return Err(LteError::BadLength {
            field: "grid_symbol",
            got: grid_symbol.len(),
            expected: 12 * n_rb.max(6),
        });
    }
    let d = sss_sequence(n_id_1, n_id_2, subframe)?;
    for n in 0..PSS_LEN + 10 {
        grid_symbol[6 * n_rb - 36 + n] = Complex32::new(0.0, 0.0);
    }
    for (n, v) in d.into_iter().enumerate() {
        grid_symbol[pss_subcarrier(n, n_rb)] = Complex32::new(v, 0.0);
    }
    Ok(())
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)] // index loops mirror the standard's formulas
mod tests {
    use super::*;

    #[test]
    fn table_6_11_2_1_1_entries() {
        // Rows of TS 36.211 Table 6.11.2.1-1 (N_ID^(1): m0, m1).
        let rows = [
            (0, 0, 1),
            (1, 1, 2),
            (29, 29, 30),
            (30, 0, 2),
            (31, 1, 3),
            (50, 20, 22),
            (58, 28, 30),
            (59, 0, 3),
            (86, 27, 30),
            (87, 0, 4),
            (113, 26, 30),
            (114, 0, 5),
            (140, 0, 6),
            (164, 24, 30),
            (165, 0, 7),
            (167, 2, 9),
        ];
        for (n1, m0, m1) in rows {
            assert_eq!(sss_indices(n1).unwrap(), (m0, m1), "N_ID1 {n1}");
        }
        assert!(sss_indices(168).is_err());
        // Every pair is distinct and m0 != m1.
        let mut seen = std::collections::HashSet::new();
        for n1 in 0..168 {
            let (a, b) = sss_indices(n1).unwrap();
            assert_ne!(a, b);
            assert!(seen.insert((a, b)));
        }
    }

    #[test]
    fn m_sequences_have_period_31_and_balance() {
        for seq in [s_tilde(), c_tilde(), z_tilde()] {
            // An m-sequence of length 31 has 16 ones and 15 zeros: the +-1 sum is -1, and every
            // non-zero cyclic autocorrelation is -1.
            assert_eq!(seq.iter().map(|&v| v as i32).sum::<i32>(), -1);
            for shift in 1..31 {
                let r: i32 = (0..31)
                    .map(|i| (seq[i] * seq[(i + shift) % 31]) as i32)
                    .sum();
                assert_eq!(r, -1, "shift {shift}");
            }
        }
        // x(0..=4) = 0,0,0,0,1 -> the first values are +1,+1,+1,+1,-1.
        assert_eq!(&s_tilde()[..5], &[1, 1, 1, 1, -1]);
    }

    #[test]
    fn all_336_by_2_sequences_are_distinct_binary_and_weakly_correlated() {
        let mut all = Vec::new();
        for n2 in 0..3 {
            for n1 in 0..168 {
                for sf in [SssSubframe::Zero, SssSubframe::Five] {
                    let d = sss_sequence(n1, n2, sf).unwrap();
                    assert!(d.iter().all(|&v| v == 1.0 || v == -1.0));
                    all.push(d);
                }
            }
        }
        // Normalised cross-correlation between different sequences stays well below 1 (the
        // property that makes SSS detection possible); every sequence has energy 62.
        let mut worst = 0.0f32;
        for i in (0..all.len()).step_by(7) {
            for j in 0..all.len() {
                if i != j {
                    let r: f32 = all[i].iter().zip(&all[j]).map(|(a, b)| a * b).sum();
                    worst = worst.max(r.abs() / 62.0);
                }
            }
        }
        assert!(worst < 0.6, "worst {worst}");
    }

    #[test]
    fn subframe_5_swaps_the_two_m_sequences() {
        // d5(2n) c0(n) = s1(n) = d0(2n+1) / (c1(n) z1^(m0)(n)) and so on: check through the
        // definitions that the even half of subframe 5 descrambled by c0 equals s1.
        let (n1, n2) = (50u16, 0u8);
        let (m0, m1) = sss_indices(n1).unwrap();
        let d0 = sss_sequence(n1, n2, SssSubframe::Zero).unwrap();
        let d5 = sss_sequence(n1, n2, SssSubframe::Five).unwrap();
        let (s, c) = (s_tilde(), c_tilde());
        for n in 0..31 {
            let c0 = c[n % 31] as f32;
            assert_eq!(d0[2 * n] * c0, s[(n + m0 as usize) % 31] as f32);
            assert_eq!(d5[2 * n] * c0, s[(n + m1 as usize) % 31] as f32);
        }
        assert_ne!(d0, d5);
        assert!(sss_sequence(0, 3, SssSubframe::Zero).is_err());
    }

    #[test]
    fn mapping_uses_the_pss_subcarriers() {
        let mut g = vec![Complex32::new(0.0, 0.0); 600];
        map_sss(10, 2, SssSubframe::Five, &mut g, 50).unwrap();
        let nonzero: Vec<usize> = (0..600).filter(|&k| g[k].norm() > 0.0).collect();
        let expect: Vec<usize> = (0..62).map(|n| pss_subcarrier(n, 50)).collect();
        assert_eq!(nonzero, expect);
    }
}
