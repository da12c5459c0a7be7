//! Cell-specific reference signals (TS 36.211 §6.10.1; chapter Section 6.1.2, eq. (18)).
//!
//! Sequence (§6.10.1.1): `r_{l,ns}(m) = (1 - 2c(2m))/sqrt(2) + j (1 - 2c(2m+1))/sqrt(2)`,
//! `m = 0 .. 2 N_RB^max - 1`, with the Gold sequence `c` of §7.2 initialised by
//! `c_init = 2^10 (7 (ns + 1) + l + 1)(2 N_ID + 1) + 2 N_ID + N_CP`.
//! Mapping (§6.10.1.2): `a_{k,l}^(p) = r_{l,ns}(m')`, `k = 6m + (v + v_shift) mod 6`,
//! `m = 0 .. 2 N_RB - 1`, `m' = m + N_RB^max - N_RB`; ports 0 and 1 use `l = 0` and
//! `l = N_symb - 3`, ports 2 and 3 use `l = 1`; `v_shift = N_ID mod 6`;
//! `v = 0 (p=0, l=0), 3 (p=0, l!=0), 3 (p=1, l=0), 0 (p=1, l!=0), 3 (ns mod 2) (p=2),
//! 3 + 3 (ns mod 2) (p=3)`.
//!
//! Because `m'` is offset by `N_RB^max - N_RB`, the value on a subcarrier depends only on its
//! distance from DC: a receiver that knows only the central 6 RB uses the same values.

use crate::error::{LteError, invalid};
use crate::gold::gold_sequence;
use crate::ofdm::CyclicPrefix;
use num_complex::Complex32;

/// `N_RB^max,DL` (TS 36.211 §6.2.1).
pub const N_RB_MAX: usize = 110;
/// Largest physical cell identity, `N_ID^cell = 3 N_ID^(1) + N_ID^(2) <= 503`.
pub const MAX_CELL_ID: u16 = 503;

fn check_cell(cell_id: u16) -> Result<(), LteError> {
    if cell_id > MAX_CELL_ID {
        return Err(invalid("cell_id", cell_id, "0..=503"));
    }
    Ok(())
}

/// `c_init` of the CRS sequence for slot `ns` (0..=19) and symbol `l` (§6.10.1.1).
pub fn crs_c_init(ns: usize, l: usize, cell_id: u16, cp: CyclicPrefix) -> Result<u32, LteError> {
    check_cell(cell_id)?;
    if ns >= 20 {
        return Err(invalid("ns", ns, "slot number 0..=19"));
    }
    if l >= cp.symbols_per_slot() {
        return Err(invalid("l", l, "an OFDM symbol index within the slot"));
    }
    let n = cell_id as u32;
    Ok((1 << 10) * (7 * (ns as u32 + 1) + l as u32 + 1) * (2 * n + 1) + 2 * n + cp.n_cp())
}

/// The full-width sequence `r_{l,ns}(0 .. 2 N_RB^max)`.
pub fn crs_sequence(
    ns: usize,
    l: usize,
    cell_id: u16,
    cp: CyclicPrefix,
) -> Result<Vec<Complex32>, LteError> {
    let c = gold_sequence(crs_c_init(ns, l, cell_id, cp)?, 4 * N_RB_MAX);
    let a = std::f32::consts::FRAC_1_SQRT_2;
    Ok((0..2 * N_RB_MAX)
        .map(|m| {
            Complex32::new(
                a * (1.0 - 2.0 * c[2 * m] as f32),
                a * (1.0 - 2.0 * c[2 * m + 1] as f32),
            )
        })
        .collect())
}

/// The frequency shift `v` for port `p` on symbol `l` of slot `ns`, or `None` if that symbol
/// carries no CRS of port `p` (§6.10.1.2).
pub fn crs_v(port: usize, l: usize, ns: usize, cp: CyclicPrefix) -> Option<usize> {
    let last = cp.symbols_per_slot() - 3;
    match port {
        0 if l == 0 => Some(0),
        0 if l == last => Some(3),
        1 if l == 0 => Some(3),
        1 if l == last => Some(0),
        2 if l == 1 => Some(3 * (ns % 2)),
        3 if l == 1 => Some(3 + 3 * (ns % 2)),
        _ => None,
    }
}

/// One CRS resource element: grid subcarrier and value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CrsElement {
    /// Grid subcarrier `k` (0 .. 12 N_RB).
    pub k: usize,
    /// Reference value `r_{l,ns}(m')`.
    pub value: Complex32,
}

/// The CRS elements of port `port` (0..=3) on symbol `l` of slot `ns` for a grid of `n_rb`
/// resource blocks (empty when that symbol carries no CRS of that port).
pub fn crs_elements(
    port: usize,
    ns: usize,
    l: usize,
    cell_id: u16,
    n_rb: usize,
    cp: CyclicPrefix,
) -> Result<Vec<CrsElement>, LteError> {
    if port > 3 {
        return Err(invalid("port", port, "0..=3"));
    }
    if n_rb == 0 || n_rb > N_RB_MAX {
        return Err(invalid("n_rb", n_rb, "1..=110"));
    }
    let r = crs_sequence(ns, l, cell_id, cp)?;
    let Some(v) = crs_v(port, l, ns, cp) else {
        return Ok(Vec::new());
    };
    let v_shift = cell_id as usize % 6;
    Ok((0..2 * n_rb)
        .map(|m| CrsElement {
            k: 6 * m + (v + v_shift) % 6,
            value: r[m + N_RB_MAX - n_rb],
        })
        .collect())
}

/// True when `(k, l)` of a slot is reserved for CRS of any of ports `0..n_ports` (used to skip
/// REs in PBCH mapping, §6.6.4, which always assumes four ports).
pub fn is_crs_re(
    k: usize,
    l: usize,
    ns: usize,
    cell_id: u16,
    n_ports: usize,
    cp: CyclicPrefix,
) -> bool {
    let v_shift = cell_id as usize % 6;
    (0..n_ports.min(4)).any(|p| crs_v(p, l, ns, cp).is_some_and(|v| k % 6 == (v + v_shift) % 6))
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)] // index loops mirror the standard's formulas
mod tests {
    use super::*;
    use crate::gold::GoldSequence;

    #[test]
    fn c_init_formula() {
        // ns = 0, l = 0, N_ID = 0, normal CP: 2^10 * 8 * 1 + 0 + 1.
        assert_eq!(crs_c_init(0, 0, 0, CyclicPrefix::Normal).unwrap(), 8193);
        // ns = 1, l = 4, N_ID = 150, extended CP -> l = 4 invalid for extended? (6 symbols: ok).
        assert_eq!(
            crs_c_init(1, 4, 150, CyclicPrefix::Extended).unwrap(),
            1024 * (14 + 5) * 301 + 300
        );
        assert!(crs_c_init(20, 0, 1, CyclicPrefix::Normal).is_err());
        assert!(crs_c_init(0, 6, 1, CyclicPrefix::Extended).is_err());
        assert!(crs_c_init(0, 0, 504, CyclicPrefix::Normal).is_err());
    }

    #[test]
    fn sequence_is_qpsk_of_the_gold_bits() {
        let r = crs_sequence(3, 4, 150, CyclicPrefix::Normal).unwrap();
        let mut g = GoldSequence::new(crs_c_init(3, 4, 150, CyclicPrefix::Normal).unwrap());
        for v in &r {
            let (b0, b1) = (g.next_bit(), g.next_bit());
            assert!((v.re - (1.0 - 2.0 * b0 as f32) / 2f32.sqrt()).abs() < 1e-6);
            assert!((v.im - (1.0 - 2.0 * b1 as f32) / 2f32.sqrt()).abs() < 1e-6);
            assert!((v.norm() - 1.0).abs() < 1e-6);
        }
    }

    #[test]
    fn symbols_and_shifts_of_each_port() {
        let n = CyclicPrefix::Normal;
        assert_eq!(
            (crs_v(0, 0, 0, n), crs_v(0, 4, 0, n), crs_v(0, 1, 0, n)),
            (Some(0), Some(3), None)
        );
        assert_eq!((crs_v(1, 0, 0, n), crs_v(1, 4, 0, n)), (Some(3), Some(0)));
        assert_eq!((crs_v(2, 1, 0, n), crs_v(2, 1, 1, n)), (Some(0), Some(3)));
        assert_eq!((crs_v(3, 1, 0, n), crs_v(3, 1, 1, n)), (Some(3), Some(6)));
        let e = CyclicPrefix::Extended;
        assert_eq!((crs_v(0, 3, 0, e), crs_v(0, 4, 0, e)), (Some(3), None));
    }

    #[test]
    fn element_positions_and_centre_invariance() {
        let cell = 151; // v_shift = 1
        let p0 = crs_elements(0, 0, 0, cell, 50, CyclicPrefix::Normal).unwrap();
        assert_eq!(p0.len(), 100);
        assert!(p0.iter().enumerate().all(|(m, e)| e.k == 6 * m + 1));
        let p1 = crs_elements(1, 0, 0, cell, 50, CyclicPrefix::Normal).unwrap();
        assert!(p1.iter().enumerate().all(|(m, e)| e.k == 6 * m + 4));
        assert!(
            crs_elements(2, 0, 0, cell, 50, CyclicPrefix::Normal)
                .unwrap()
                .is_empty()
        );
        // Central 6 RB of a 50-RB grid carry the same values as a 6-RB grid.
        let narrow = crs_elements(0, 0, 0, cell, 6, CyclicPrefix::Normal).unwrap();
        for (i, e) in narrow.iter().enumerate() {
            let wide = p0[i + 44];
            assert_eq!(wide.k - 264, e.k);
            assert_eq!(wide.value, e.value);
        }
        assert!(crs_elements(4, 0, 0, cell, 6, CyclicPrefix::Normal).is_err());
        assert!(crs_elements(0, 0, 0, cell, 111, CyclicPrefix::Normal).is_err());
    }

    #[test]
    fn reserved_re_test_matches_element_lists() {
        let cell = 150;
        for l in 0..7 {
            for k in 0..72 {
                let listed = (0..4).any(|p| {
                    crs_elements(p, 1, l, cell, 6, CyclicPrefix::Normal)
                        .unwrap()
                        .iter()
                        .any(|e| e.k == k)
                });
                assert_eq!(
                    is_crs_re(k, l, 1, cell, 4, CyclicPrefix::Normal),
                    listed,
                    "k {k} l {l}"
                );
            }
        }
    }
}
