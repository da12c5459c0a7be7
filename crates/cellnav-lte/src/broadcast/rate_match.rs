//! Rate matching for convolutionally coded transport channels (TS 36.212 §5.1.4.2): the
//! sub-block interleaver of §5.1.4.2.1 on each of the three coded streams, bit collection,
//! and circular repetition to `E` bits (§5.1.4.2.2). The receive side accumulates soft values
//! of every repetition back onto the `3 D` coded bits.

use crate::error::LteError;

/// Columns of the sub-block interleaver `C_subblock^CC`.
pub const SUBBLOCK_COLUMNS: usize = 32;

/// Inter-column permutation for convolutional codes (TS 36.212 Table 5.1.4-2).
pub const CC_COLUMN_PERMUTATION: [usize; 32] = [
    1, 17, 9, 25, 5, 21, 13, 29, 3, 19, 11, 27, 7, 23, 15, 31, 0, 16, 8, 24, 4, 20, 12, 28, 2, 18,
    10, 26, 6, 22, 14, 30,
];

/// For a stream of `d` bits: the interleaver output positions, each `Some(i)` (input bit `i`)
/// or `None` (a dummy bit), length `R * 32` with `R = ceil(d / 32)`.
pub fn subblock_interleaver_pattern(d: usize) -> Vec<Option<usize>> {
    let rows = d.div_ceil(SUBBLOCK_COLUMNS);
    let n_dummy = rows * SUBBLOCK_COLUMNS - d;
    // Matrix written row by row with N_D leading dummies; read out column by column after
    // permuting columns: v_k = y[P(floor(k / R)) + C (k mod R)].
    (0..rows * SUBBLOCK_COLUMNS)
        .map(|k| {
            let col = CC_COLUMN_PERMUTATION[k / rows];
            let row = k % rows;
            let idx = row * SUBBLOCK_COLUMNS + col;
            idx.checked_sub(n_dummy)
        })
        .collect()
}

/// For `3 d` coded bits in encoder order (`d0(0) d1(0) d2(0) d0(1) ...`, the order of
/// `cellnav_dsp::conv`), the coded-bit index that each of the `e` rate-matched bits carries.
pub fn rate_match_map(d: usize, e: usize) -> Vec<usize> {
    let pattern = subblock_interleaver_pattern(d);
    // Circular buffer w: the interleaved streams 0, 1, 2 one after the other (§5.1.4.2.2).
    let w: Vec<usize> = (0..3)
        .flat_map(|stream| {
            pattern
                .iter()
                .filter_map(move |p| p.map(|i| 3 * i + stream))
        })
        .collect();
    if w.is_empty() {
        return Vec::new();
    }
    (0..e).map(|k| w[k % w.len()]).collect()
}

/// Rate-matches `coded` (length `3 d`, encoder order) to `e` bits.
pub fn rate_match(coded: &[u8], e: usize) -> Result<Vec<u8>, LteError> {
    if !coded.len().is_multiple_of(3) || coded.is_empty() {
        return Err(LteError::BadLength {
            field: "coded",
            got: coded.len(),
            expected: 3 * coded.len().div_ceil(3).max(1),
        });
    }
    Ok(rate_match_map(coded.len() / 3, e)
        .into_iter()
        .map(|i| coded[i])
        .collect())
}

/// Inverse of [`rate_match`] on soft values: sums the soft values of every repetition onto the
/// `3 d` coded positions (erasures are `0.0`).
pub fn rate_dematch(soft: &[f32], d: usize) -> Vec<f32> {
    let mut out = vec![0.0f32; 3 * d];
    for (s, i) in soft.iter().zip(rate_match_map(d, soft.len())) {
        out[i] += s;
    }
    out
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)] // index loops mirror the standard's formulas
mod tests {
    use super::*;

    #[test]
    fn interleaver_for_the_40_bit_bch() {
        // D = 40: R = 2 rows, N_D = 24 dummies. Row 0 holds 24 dummies then y(24..32) = bits
        // 0..8; row 1 holds bits 8..40. Column P(0) = 1 is read first: row 0 col 1 is a dummy,
        // row 1 col 1 is bit 8 + 1 = 9.
        let p = subblock_interleaver_pattern(40);
        assert_eq!(p.len(), 64);
        assert_eq!(p.iter().filter(|x| x.is_none()).count(), 24);
        assert_eq!((p[0], p[1]), (None, Some(9)));
        // Column 17 (third and fourth outputs): row 0 col 17 dummy, row 1 col 17 = bit 25.
        assert_eq!((p[2], p[3]), (None, Some(25)));
        // Column 25: row 0 col 25 = y(25) = bit 1, row 1 = bit 33.
        assert_eq!((p[6], p[7]), (Some(1), Some(33)));
        // Every input bit appears exactly once.
        let mut seen: Vec<usize> = p.iter().flatten().copied().collect();
        seen.sort_unstable();
        assert_eq!(seen, (0..40).collect::<Vec<_>>());
    }

    #[test]
    fn pbch_rate_matching_repeats_every_coded_bit_16_times() {
        let m = rate_match_map(40, 1920);
        let mut count = vec![0; 120];
        for i in &m {
            count[*i] += 1;
        }
        assert!(count.iter().all(|&c| c == 16));
        // The first 40 bits are stream 0 (positions 3 i).
        assert!(m[..40].iter().all(|i| i % 3 == 0));
        assert!(m[40..80].iter().all(|i| i % 3 == 1));
        // Extended CP: 1728 = 14.4 repetitions.
        assert_eq!(rate_match_map(40, 1728).len(), 1728);
    }

    #[test]
    fn dematch_inverts_match() {
        let coded: Vec<u8> = (0..120).map(|i| ((i * 7 + i / 5) % 2) as u8).collect();
        let e = rate_match(&coded, 1920).unwrap();
        let soft: Vec<f32> = e.iter().map(|&b| 1.0 - 2.0 * b as f32).collect();
        let back = rate_dematch(&soft, 40);
        for (b, s) in coded.iter().zip(&back) {
            assert_eq!(*s, if *b == 0 { 16.0 } else { -16.0 });
        }
        assert!(rate_match(&[0, 1], 10).is_err());
    }
}
