//! PBCH resource-element mapping (TS 36.211 §6.6.4): the 72 subcarriers around DC of symbols
//! `l = 0..=3` of slot 1 in subframe 0, skipping the elements reserved for the CRS of antenna
//! ports 0-3 whatever the actual port count, filled in increasing order of first `k`, then `l`.

use crate::crs::is_crs_re;
use crate::error::{LteError, invalid};
use crate::ofdm::CyclicPrefix;

/// Subcarriers spanned by the PBCH (6 resource blocks).
pub const PBCH_SUBCARRIERS: usize = 72;

/// One PBCH resource element: symbol `l` of slot 1 and subcarrier `k'` within the central 72
/// (grid subcarrier `k = 6 N_RB - 36 + k'`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PbchRe {
    /// OFDM symbol in slot 1 (0..=3).
    pub l: usize,
    /// Subcarrier within the central 72 (0..72).
    pub k: usize,
}

/// The PBCH elements of one frame in mapping order: 240 (normal CP) or 216 (extended CP).
pub fn pbch_resource_elements(cell_id: u16, cp: CyclicPrefix) -> Vec<PbchRe> {
    // k' and the grid k differ by 6 (N_RB - 6), a multiple of 6, so the CRS test on k' is exact.
    (0..4)
        .flat_map(|l| (0..PBCH_SUBCARRIERS).map(move |k| PbchRe { l, k }))
        .filter(|re| !is_crs_re(re.k, re.l, 1, cell_id, 4, cp))
        .collect()
}

/// Grid subcarrier of a PBCH element in a grid of `n_rb` (at least 6) resource blocks.
pub fn pbch_grid_subcarrier(re: PbchRe, n_rb: usize) -> Result<usize, LteError> {
    if n_rb < 6 || re.k >= PBCH_SUBCARRIERS {
        return Err(invalid(
            "n_rb / k'",
            format!("{n_rb} / {}", re.k),
            "n_rb >= 6 and k' < 72",
        ));
    }
    Ok(6 * n_rb - 36 + re.k)
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)] // index loops mirror the standard's formulas
mod tests {
    use super::*;
    use crate::pbch::pbch_bits_per_frame;

    #[test]
    fn counts_match_the_rate_matched_length() {
        for cp in [CyclicPrefix::Normal, CyclicPrefix::Extended] {
            for cell in [0u16, 1, 2, 150, 503] {
                let re = pbch_resource_elements(cell, cp);
                assert_eq!(2 * re.len(), pbch_bits_per_frame(cp), "{cp:?} cell {cell}");
            }
        }
    }

    #[test]
    fn skips_crs_positions_and_keeps_order() {
        // Cell 150: v_shift = 0, so k' = 0, 3, 6, ... are reserved in symbols 0 and 1.
        let re = pbch_resource_elements(150, CyclicPrefix::Normal);
        assert_eq!(re[0], PbchRe { l: 0, k: 1 });
        assert_eq!(re[1], PbchRe { l: 0, k: 2 });
        assert_eq!(re[2], PbchRe { l: 0, k: 4 });
        assert_eq!(re[48], PbchRe { l: 1, k: 1 });
        assert_eq!(re[96], PbchRe { l: 2, k: 0 });
        assert_eq!(re[239], PbchRe { l: 3, k: 71 });
        // Cell 1: v_shift = 1, reserved k' = 1, 4, ...
        let re1 = pbch_resource_elements(1, CyclicPrefix::Normal);
        assert_eq!(
            (re1[0], re1[1], re1[2]),
            (
                PbchRe { l: 0, k: 0 },
                PbchRe { l: 0, k: 2 },
                PbchRe { l: 0, k: 3 }
            )
        );
        assert_eq!(pbch_grid_subcarrier(PbchRe { l: 0, k: 0 }, 50), Ok(264));
        assert!(pbch_grid_subcarrier(PbchRe { l: 0, k: 0 }, 5).is_err());
    }
}
