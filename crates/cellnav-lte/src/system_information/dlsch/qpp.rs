//! The turbo code internal interleaver (TS 36.212 §5.1.3.2.3): the quadratic permutation
//! polynomial `Π(i) = (f1 i + f2 i^2) mod K` with `f1`, `f2` from Table 5.1.3-3 for each of
//! the 188 code block sizes `K` (40..=6144). The interleaver output is `c'_i = c_Π(i)`.

use crate::error::{LteError, invalid};

/// TS 36.212 Table 5.1.3-3: `(K, f1, f2)` for every turbo code block size, in the order of the
/// table (`i = 1..=188`). `K` runs 40..=512 in steps of 8, 528..=1024 in 16, 1056..=2048 in
/// 32 and 2112..=6144 in 64.
pub const QPP_TABLE: [(u16, u16, u16); 188] = [
    (40, 3, 10),
    (48, 7, 12),
    (56, 19, 42),
    (64, 7, 16),
    (72, 7, 18),
    (80, 11, 20),
    (88, 5, 22),
    (96, 11, 24),
    (104, 7, 26),
    (112, 41, 84),
    (120, 103, 90),
    (128, 15, 32),
    (136, 9, 34),
    (144, 17, 108),
    (152, 9, 38),
    (160, 21, 120),
    (168, 101, 84),
    (176, 21, 44),
    (184, 57, 46),
    (192, 23, 48),
    (200, 13, 50),
    (208, 27, 52),
    (216, 11, 36),
    (224, 27, 56),
    (232, 85, 58),
    (240, 29, 60),
    (248, 33, 62),
    (256, 15, 32),
    (264, 17, 198),
    (272, 33, 68),
    (280, 103, 210),
    (288, 19, 36),
    (296, 19, 74),
    (304, 37, 76),
    (312, 19, 78),
    (320, 21, 120),
    (328, 21, 82),
    (336, 115, 84),
    (344, 193, 86),
    (352, 21, 44),
    (360, 133, 90),
    (368, 81, 46),
    (376, 45, 94),
    (384, 23, 48),
    (392, 243, 98),
    (400, 151, 40),
    (408, 155, 102),
    (416, 25, 52),
    (424, 51, 106),
    (432, 47, 72),
    (440, 91, 110),
    (448, 29, 168),
    (456, 29, 114),
    (464, 247, 58),
    (472, 29, 118),
    (480, 89, 180),
    (488, 91, 122),
    (496, 157, 62),
    (504, 55, 84),
    (512, 31, 64),
    (528, 17, 66),
    (544, 35, 68),
    (560, 227, 420),
    (576, 65, 96),
    (592, 19, 74),
    (608, 37, 76),
    (624, 41, 234),
    (640, 39, 80),
    (656, 185, 82),
    (672, 43, 252),
    (688, 21, 86),
    (704, 155, 44),
    (720, 79, 120),
    (736, 139, 92),
    (752, 23, 94),
    (768, 217, 48),
    (784, 25, 98),
    (800, 17, 80),
    (816, 127, 102),
    (832, 25, 52),
    (848, 239, 106),
    (864, 17, 48),
    (880, 137, 110),
    (896, 215, 112),
    (912, 29, 114),
    (928, 15, 58),
    (944, 147, 118),
    (960, 29, 60),
    (976, 59, 122),
    (992, 65, 124),
    (1008, 55, 84),
    (1024, 31, 64),
    (1056, 17, 66),
    (1088, 171, 204),
    (1120, 67, 140),
    (1152, 35, 72),
    (1184, 19, 74),
    (1216, 39, 76),
    (1248, 19, 78),
    (1280, 199, 240),
    (1312, 21, 82),
    (1344, 211, 252),
    (1376, 21, 86),
    (1408, 43, 88),
    (1440, 149, 60),
    (1472, 45, 92),
    (1504, 49, 846),
    (1536, 71, 48),
    (1568, 13, 28),
    (1600, 17, 80),
    (1632, 25, 102),
    (1664, 183, 104),
    (1696, 55, 954),
    (1728, 127, 96),
    (1760, 27, 110),
    (1792, 29, 112),
    (1824, 29, 114),
    (1856, 57, 116),
    (1888, 45, 354),
    (1920, 31, 120),
    (1952, 59, 610),
    (1984, 185, 124),
    (2016, 113, 420),
    (2048, 31, 64),
    (2112, 17, 66),
    (2176, 171, 136),
    (2240, 209, 420),
    (2304, 253, 216),
    (2368, 367, 444),
    (2432, 265, 456),
    (2496, 181, 468),
    (2560, 39, 80),
    (2624, 27, 164),
    (2688, 127, 504),
    (2752, 143, 172),
    (2816, 43, 88),
    (2880, 29, 300),
    (2944, 45, 92),
    (3008, 157, 188),
    (3072, 47, 96),
    (3136, 13, 28),
    (3200, 111, 240),
    (3264, 443, 204),
    (3328, 51, 104),
    (3392, 51, 212),
    (3456, 451, 192),
    (3520, 257, 220),
    (3584, 57, 336),
    (3648, 313, 228),
    (3712, 271, 232),
    (3776, 179, 236),
    (3840, 331, 120),
    (3904, 363, 244),
    (3968, 375, 248),
    (4032, 127, 168),
    (4096, 31, 64),
    (4160, 33, 130),
    (4224, 43, 264),
    (4288, 33, 134),
    (4352, 477, 408),
    (4416, 35, 138),
    (4480, 233, 280),
    (4544, 357, 142),
    (4608, 337, 480),
    (4672, 37, 146),
    (4736, 71, 444),
    (4800, 71, 120),
    (4864, 37, 152),
    (4928, 39, 462),
    (4992, 127, 234),
    (5056, 39, 158),
    (5120, 39, 80),
    (5184, 31, 96),
    (5248, 113, 902),
    (5312, 41, 166),
    (5376, 251, 336),
    (5440, 43, 170),
    (5504, 21, 86),
    (5568, 43, 174),
    (5632, 45, 176),
    (5696, 45, 178),
    (5760, 161, 120),
    (5824, 89, 182),
    (5888, 323, 184),
    (5952, 47, 186),
    (6016, 23, 94),
    (6080, 47, 190),
    (6144, 263, 480),
];

/// Largest turbo code block size `Z` (TS 36.212 §5.1.2).
pub const MAX_BLOCK_BITS: usize = 6144;

/// Index into [`QPP_TABLE`] of block size `k`, or `None` if `k` is not a table size.
pub fn table_index(k: usize) -> Option<usize> {
    QPP_TABLE
        .binary_search_by_key(&k, |&(kk, _, _)| usize::from(kk))
        .ok()
}

/// The interleaver `Π(i)` for block size `k` (one of the 188 sizes of Table 5.1.3-3), as a
/// table of `k` indices: the interleaved sequence is `c'_i = c[pi[i]]`.
pub fn qpp_permutation(k: usize) -> Result<Vec<u32>, LteError> {
    let idx = table_index(k)
        .ok_or_else(|| invalid("k", k, "a turbo code block size of TS 36.212 Table 5.1.3-3"))?;
    let (_, f1, f2) = QPP_TABLE[idx];
    let (f1, f2, kk) = (u64::from(f1), u64::from(f2), k as u64);
    // Math note: Π(i+1) - Π(i) = f1 + f2 (2 i + 1) mod K, so Π is walked with two running sums
    // instead of a square per index (no overflow: every term stays below 2 K).
    let mut pi = Vec::with_capacity(k);
    let mut value = 0u64;
    let mut step = (f1 + f2) % kk;
    let step_inc = (2 * f2) % kk;
    for _ in 0..k {
        pi.push(value as u32);
        value = (value + step) % kk;
        step = (step + step_inc) % kk;
    }
    Ok(pi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_sizes_follow_the_four_step_ranges() {
        let expected: Vec<usize> = (40..=512)
            .step_by(8)
            .chain((528..=1024).step_by(16))
            .chain((1056..=2048).step_by(32))
            .chain((2112..=6144).step_by(64))
            .collect();
        let sizes: Vec<usize> = QPP_TABLE.iter().map(|&(k, _, _)| usize::from(k)).collect();
        assert_eq!(sizes, expected);
        assert_eq!(sizes.len(), 188);
    }

    #[test]
    fn every_permutation_is_a_bijection() {
        for &(k, f1, f2) in &QPP_TABLE {
            let k = usize::from(k);
            let pi = qpp_permutation(k).unwrap();
            let mut seen = vec![false; k];
            for &p in &pi {
                assert!(!seen[p as usize], "K={k} repeats {p}");
                seen[p as usize] = true;
            }
            assert!(seen.iter().all(|&s| s));
            // The recursion agrees with the direct formula.
            for i in [0usize, 1, 2, k / 3, k - 1] {
                let direct = (f1 as usize * i + f2 as usize * i * i) % k;
                assert_eq!(pi[i] as usize, direct, "K={k} i={i}");
            }
        }
    }

    #[test]
    fn spot_values() {
        // K = 40: f1 = 3, f2 = 10 -> Π(1) = 13, Π(2) = 46 mod 40 = 6, Π(3) = 99 mod 40 = 19.
        let pi = qpp_permutation(40).unwrap();
        assert_eq!(&pi[..4], &[0, 13, 6, 19]);
        // K = 6144: f1 = 263, f2 = 480 -> Π(1) = 743, Π(2) = 526 + 1920 = 2446.
        let pi = qpp_permutation(6144).unwrap();
        assert_eq!(&pi[..3], &[0, 743, 2446]);
        assert_eq!(QPP_TABLE[table_index(1024).unwrap()], (1024, 31, 64));
    }

    #[test]
    fn f1_odd_and_f2_even_as_a_qpp_requires() {
        // A QPP over K = 2^n * m permutes iff f1 is coprime to K and f2 holds every prime
        // factor of K (Sun & Takeshita, IEEE Trans. IT 51(1), 2005); with K even this forces
        // f1 odd and f2 even.
        for &(k, f1, f2) in &QPP_TABLE {
            assert_eq!(f1 % 2, 1, "K={k}");
            assert_eq!(f2 % 2, 0, "K={k}");
        }
    }

    #[test]
    fn rejects_sizes_outside_the_table() {
        for k in [0, 39, 41, 520, 6145, 6208] {
            assert!(qpp_permutation(k).is_err(), "K={k}");
        }
    }
}
