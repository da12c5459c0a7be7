//! Transport block size and modulation from the MCS (TS 36.213 §7.1.7): the modulation and
//! TBS index table for PDSCH (Table 7.1.7.1-1, the 64QAM table) and the transport block size
//! table for one spatial layer (Table 7.1.7.2.1-1, `I_TBS` 0..=26, `N_PRB` 1..=110).

pub use crate::dlsch::tbs_table::TBS_TABLE;
use crate::error::{LteError, invalid};

/// Largest `I_TBS` of Table 7.1.7.2.1-1 reachable with Table 7.1.7.1-1.
pub const MAX_I_TBS: usize = 26;

/// Largest `N_PRB` of Table 7.1.7.2.1-1.
pub const MAX_N_PRB: usize = 110;

/// Transport block size in bits for `i_tbs` (0..=26) and `n_prb` (1..=110) resource blocks,
/// one spatial layer (TS 36.213 Table 7.1.7.2.1-1).
pub fn transport_block_size(i_tbs: usize, n_prb: usize) -> Result<usize, LteError> {
    if i_tbs > MAX_I_TBS {
        return Err(invalid(
            "i_tbs",
            i_tbs,
            "TBS index 0..=26 (TS 36.213 Table 7.1.7.2.1-1)",
        ));
    }
    if !(1..=MAX_N_PRB).contains(&n_prb) {
        return Err(invalid(
            "n_prb",
            n_prb,
            "1..=110 resource blocks (TS 36.213 Table 7.1.7.2.1-1)",
        ));
    }
    Ok(TBS_TABLE[i_tbs][n_prb - 1] as usize)
}

/// Modulation order `Q_m` and TBS index `I_TBS` for PDSCH MCS index `i_mcs` (TS 36.213
/// Table 7.1.7.1-1): `I_MCS` 0..=9 QPSK with `I_TBS = I_MCS`, 10..=16 16QAM with
/// `I_TBS = I_MCS - 1`, 17..=28 64QAM with `I_TBS = I_MCS - 2`. `I_MCS` 29..=31 are reserved
/// (retransmissions reuse the earlier TBS) and give `Q_m` with `None` for `I_TBS`.
pub fn mcs_to_itbs(i_mcs: usize) -> Result<(usize, Option<usize>), LteError> {
    match i_mcs {
        0..=9 => Ok((2, Some(i_mcs))),
        10..=16 => Ok((4, Some(i_mcs - 1))),
        17..=28 => Ok((6, Some(i_mcs - 2))),
        29 => Ok((2, None)),
        30 => Ok((4, None)),
        31 => Ok((6, None)),
        _ => Err(invalid(
            "i_mcs",
            i_mcs,
            "MCS index 0..=31 (TS 36.213 Table 7.1.7.1-1)",
        )),
    }
}

/// Modulation order `Q_m` (2, 4 or 6) of PDSCH MCS index `i_mcs` (TS 36.213 Table 7.1.7.1-1).
pub fn modulation_order(i_mcs: usize) -> Result<usize, LteError> {
    mcs_to_itbs(i_mcs).map(|(q_m, _)| q_m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_entries() {
        assert_eq!(transport_block_size(0, 1).unwrap(), 16);
        assert_eq!(transport_block_size(0, 2).unwrap(), 32);
        assert_eq!(transport_block_size(0, 110).unwrap(), 3112);
        assert_eq!(transport_block_size(9, 6).unwrap(), 936);
        assert_eq!(transport_block_size(26, 6).unwrap(), 4392);
        assert_eq!(transport_block_size(26, 110).unwrap(), 75_376);
        // Around the single code block limit (TBS + 24 <= 6144) the sizes step from 5992 to
        // 6200 (I_TBS 3, N_PRB 102 and 106).
        assert_eq!(transport_block_size(3, 102).unwrap(), 5992);
        assert_eq!(transport_block_size(3, 106).unwrap(), 6200);
    }

    #[test]
    fn rows_and_columns_grow() {
        for (i, row) in TBS_TABLE.iter().enumerate() {
            for n in 1..MAX_N_PRB {
                // The one exception: the standard's I_TBS 6, N_PRB 1 entry (see TBS_TABLE).
                if (i, n) == (6, 1) {
                    continue;
                }
                assert!(row[n] >= row[n - 1], "I_TBS {i} N_PRB {}", n + 1);
            }
        }
        for (i, rows) in TBS_TABLE.windows(2).enumerate() {
            for (n, (lo, hi)) in rows[0].iter().zip(&rows[1]).enumerate() {
                // I_TBS 7 vs 6 at N_PRB 1: the same standard entry again.
                if (i + 1, n) == (7, 0) {
                    continue;
                }
                assert!(hi >= lo, "I_TBS {} N_PRB {}", i + 1, n + 1);
            }
        }
    }

    #[test]
    fn every_size_is_byte_aligned_and_segments_without_filler() {
        // Every entry is a whole number of bytes, and TBS + 24 splits into code blocks without
        // filler bits whenever C > 1 (TS 36.212 §5.1.2): a structural check on the
        // transcription.
        use crate::dlsch::segmentation::Segmentation;
        for row in &TBS_TABLE {
            for &tbs in row {
                assert_eq!(tbs % 8, 0);
                let seg = Segmentation::new(tbs as usize + 24).unwrap();
                if seg.c > 1 {
                    assert_eq!(seg.filler_bits, 0, "TBS {tbs}");
                }
            }
        }
    }

    #[test]
    fn mcs_table() {
        assert_eq!(mcs_to_itbs(0).unwrap(), (2, Some(0)));
        assert_eq!(mcs_to_itbs(9).unwrap(), (2, Some(9)));
        assert_eq!(mcs_to_itbs(10).unwrap(), (4, Some(9)));
        assert_eq!(mcs_to_itbs(16).unwrap(), (4, Some(15)));
        assert_eq!(mcs_to_itbs(17).unwrap(), (6, Some(15)));
        assert_eq!(mcs_to_itbs(28).unwrap(), (6, Some(26)));
        assert_eq!(mcs_to_itbs(30).unwrap(), (4, None));
        assert_eq!(modulation_order(20).unwrap(), 6);
        assert!(mcs_to_itbs(32).is_err());
    }

    #[test]
    fn out_of_table_is_an_error() {
        assert!(transport_block_size(27, 1).is_err());
        assert!(transport_block_size(0, 0).is_err());
        assert!(transport_block_size(0, 111).is_err());
    }
}
