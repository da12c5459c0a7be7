//! Rate matching for turbo coded transport channels (TS 36.212 §5.1.4.1): the sub-block
//! interleaver of §5.1.4.1.1 on the three streams `d0`, `d1`, `d2` (the `d2` stream with the
//! shifted permutation `π(k)`), bit collection into the circular buffer `w` of length
//! `K_w = 3 K_Π`, and bit selection of §5.1.4.1.2 from `k0` (set by the redundancy version) over
//! the first `N_cb` positions, skipping `<NULL>`s (dummy and filler bits). The receive side
//! adds the soft values of every selected bit (repetitions add) back onto the streams.

use crate::error::{LteError, invalid};

/// Columns of the sub-block interleaver `C_subblock^TC` (§5.1.4.1.1).
pub const SUBBLOCK_COLUMNS: usize = 32;

/// Inter-column permutation pattern `P(j)` for turbo codes (TS 36.212 Table 5.1.4-1).
pub const TC_COLUMN_PERMUTATION: [usize; 32] = [
    0, 16, 8, 24, 4, 20, 12, 28, 2, 18, 10, 26, 6, 22, 14, 30, 1, 17, 9, 25, 5, 21, 13, 29, 3, 19,
    11, 27, 7, 23, 15, 31,
];

/// `M_limit` of §5.1.4.1.2.
pub const M_LIMIT: usize = 8;

/// Downlink HARQ processes `M_DL_HARQ` assumed for FDD (TS 36.213 §7: 8 for FDD).
pub const M_DL_HARQ_FDD: usize = 8;

const NULL: u32 = u32::MAX;

/// `N_IR = floor(N_soft / (K_C K_MIMO min(M_DL_HARQ, M_limit)))` (TS 36.212 §5.1.4.1.2) for a
/// UE with `n_soft` soft channel bits (TS 36.306 Table 4.1-1), with `K_MIMO = 1` (no spatial
/// multiplexing: transmission modes 1 and 2) and `M_DL_HARQ = 8` (FDD). `K_C` follows the
/// standard's rule: 5 for `N_soft = 35982720`, 2 for `N_soft = 3654144`, else 1.
pub fn n_ir_bits(n_soft: usize) -> usize {
    let k_c = match n_soft {
        35_982_720 => 5,
        3_654_144 => 2,
        _ => 1,
    };
    n_soft / (k_c * M_DL_HARQ_FDD.min(M_LIMIT))
}

/// Bits `E` of code block `r` of `c` (§5.1.4.1.2): `G' = G / (N_L Q_m)`, `γ = G' mod C`,
/// `E = N_L Q_m floor(G'/C)` for `r <= C - γ - 1`, else `N_L Q_m ceil(G'/C)`.
pub fn code_block_e(g_bits: usize, n_l: usize, q_m: usize, c: usize, r: usize) -> usize {
    let g_prime = g_bits / (n_l * q_m);
    let gamma = g_prime % c;
    if r + gamma < c {
        n_l * q_m * (g_prime / c)
    } else {
        n_l * q_m * g_prime.div_ceil(c)
    }
}

/// The circular buffer of one code block: which stream bit each of the first `N_cb`
/// positions of `w` holds.
#[derive(Debug, Clone)]
pub struct TurboRateMatcher {
    d_len: usize,
    r_tc: usize,
    n_cb: usize,
    /// For `w_j`, `j < N_cb`: `stream * D + index`, or `NULL`.
    map: Vec<u32>,
}

impl TurboRateMatcher {
    /// Circular buffer for a block of `k` bits of which the first `filler` are filler bits,
    /// with `N_cb = K_w` (`n_ir = None`) or `N_cb = min(floor(N_IR / C), K_w)` (§5.1.4.1.2).
    pub fn new(k: usize, filler: usize, c: usize, n_ir: Option<usize>) -> Result<Self, LteError> {
        if filler >= k {
            return Err(invalid(
                "filler",
                filler,
                "fewer filler bits than the block size",
            ));
        }
        if c == 0 {
            return Err(invalid("c", c, "at least one code block"));
        }
        let d_len = k + 4;
        let r_tc = d_len.div_ceil(SUBBLOCK_COLUMNS);
        let k_pi = r_tc * SUBBLOCK_COLUMNS;
        let n_dummy = k_pi - d_len;
        let k_w = 3 * k_pi;
        let n_cb = n_ir.map_or(k_w, |n| (n / c).min(k_w));
        // v_k^(i) = y^(i)_{perm(k)} with y the stream after N_D leading dummies (§5.1.4.1.1).
        let entry = |stream: usize, kk: usize| -> u32 {
            let base = TC_COLUMN_PERMUTATION[kk / r_tc] + SUBBLOCK_COLUMNS * (kk % r_tc);
            let y = if stream == 2 { (base + 1) % k_pi } else { base };
            match y.checked_sub(n_dummy) {
                Some(i) if stream == 2 || i >= filler => (stream * d_len + i) as u32,
                _ => NULL,
            }
        };
        let mut map = Vec::with_capacity(k_w);
        map.extend((0..k_pi).map(|kk| entry(0, kk)));
        for kk in 0..k_pi {
            map.push(entry(1, kk));
            map.push(entry(2, kk));
        }
        map.truncate(n_cb);
        if map.iter().all(|&m| m == NULL) {
            return Err(invalid(
                "n_ir",
                n_cb,
                "a soft buffer holding at least one coded bit",
            ));
        }
        Ok(Self {
            d_len,
            r_tc,
            n_cb,
            map,
        })
    }

    /// Circular buffer length `N_cb`.
    pub fn n_cb(&self) -> usize {
        self.n_cb
    }

    /// Stream length `D = K + 4`.
    pub fn stream_len(&self) -> usize {
        self.d_len
    }

    /// Starting position `k0 = R_TC (2 ceil(N_cb / (8 R_TC)) rv + 2)` (§5.1.4.1.2).
    pub fn k0(&self, rv: u8) -> usize {
        self.r_tc * (2 * self.n_cb.div_ceil(8 * self.r_tc) * usize::from(rv) + 2)
    }

    /// The stream position (`stream * D + index`) of each of the `e` output bits for `rv`.
    fn selection(&self, e: usize, rv: u8) -> impl Iterator<Item = usize> + '_ {
        let k0 = self.k0(rv);
        (0..)
            .map(move |j| self.map[(k0 + j) % self.n_cb])
            .filter(|&m| m != NULL)
            .take(e)
            .map(|m| m as usize)
    }

    fn check_rv(rv: u8) -> Result<(), LteError> {
        if rv > 3 {
            return Err(invalid("rv", rv, "redundancy version 0..=3"));
        }
        Ok(())
    }

    /// Selects `e` bits for redundancy version `rv` from the streams `d` (each `K + 4`).
    pub fn rate_match(&self, d: [&[u8]; 3], e: usize, rv: u8) -> Result<Vec<u8>, LteError> {
        Self::check_rv(rv)?;
        for s in d {
            if s.len() != self.d_len {
                return Err(LteError::BadLength {
                    field: "turbo stream",
                    got: s.len(),
                    expected: self.d_len,
                });
            }
        }
        Ok(self
            .selection(e, rv)
            .map(|m| d[m / self.d_len][m % self.d_len])
            .collect())
    }

    /// Adds the soft values `soft` (one per selected bit, redundancy version `rv`) onto
    /// `streams` (`3 (K + 4)` values: `d0`, then `d1`, then `d2`). Repeated bits add; bits
    /// never selected keep their value (0 = erasure on a fresh buffer).
    pub fn accumulate(&self, soft: &[f32], rv: u8, streams: &mut [f32]) -> Result<(), LteError> {
        Self::check_rv(rv)?;
        if streams.len() != 3 * self.d_len {
            return Err(LteError::BadLength {
                field: "soft streams",
                got: streams.len(),
                expected: 3 * self.d_len,
            });
        }
        for (m, &v) in self.selection(soft.len(), rv).zip(soft) {
            streams[m] += v;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn e_splits_g_as_the_standard_says() {
        // G = 1000 QPSK single layer, C = 3: G' = 500, γ = 2: E = 332, 334, 334.
        let e: Vec<usize> = (0..3).map(|r| code_block_e(1000, 1, 2, 3, r)).collect();
        assert_eq!(e, vec![332, 334, 334]);
        assert_eq!(e.iter().sum::<usize>(), 1000);
        // Transmit diversity with 16QAM: multiples of N_L Q_m = 8.
        let e: Vec<usize> = (0..2).map(|r| code_block_e(8 * 101, 2, 4, 2, r)).collect();
        assert_eq!(e, vec![400, 408]);
    }

    #[test]
    fn buffer_holds_every_coded_bit_once() {
        for (k, f) in [(40, 0), (40, 15), (1024, 0), (6144, 0), (3072, 7)] {
            let rm = TurboRateMatcher::new(k, f, 1, None).unwrap();
            let k_pi = (k + 4).div_ceil(32) * 32;
            assert_eq!(rm.n_cb(), 3 * k_pi);
            let mut seen = vec![0u32; 3 * (k + 4)];
            for &m in rm.map.iter().filter(|&&m| m != NULL) {
                seen[m as usize] += 1;
            }
            // Every bit once except the filler bits of d0 and d1, never.
            for (i, &n) in seen.iter().enumerate() {
                let (stream, idx) = (i / (k + 4), i % (k + 4));
                let expected = u32::from(!(stream < 2 && idx < f));
                assert_eq!(n, expected, "K={k} F={f} stream {stream} index {idx}");
            }
        }
    }

    #[test]
    fn interleaver_spot_values() {
        // K = 40: D = 44, R = 2, K_Π = 64, N_D = 20. v0_0 = y_P(0) = y_0 (dummy),
        // v0_1 = y_32 = d0_12, v0_2 = y_16 (dummy), v0_3 = y_48 = d0_28. For d2,
        // π(0) = 1 (dummy), π(1) = 33 -> d2_13.
        let rm = TurboRateMatcher::new(40, 0, 1, None).unwrap();
        assert_eq!(&rm.map[..4], &[NULL, 12, NULL, 28]);
        assert_eq!(rm.map[64 + 1], NULL); // v2_0
        assert_eq!(rm.map[64 + 3], 2 * 44 + 13); // v2_1
        assert_eq!(rm.map[64 + 2], 44 + 12); // v1_1
        // k0 for rv = 0 is 2 R_TC = 4; rv = 2 with N_cb = 192: 2 (2 ceil(192/16) 2 + 2) = 100.
        assert_eq!(rm.k0(0), 4);
        assert_eq!(rm.k0(2), 100);
    }

    #[test]
    fn repetition_accumulates_and_limited_buffer_wraps_early() {
        let k = 40;
        let rm = TurboRateMatcher::new(k, 0, 1, None).unwrap();
        let d: Vec<Vec<u8>> = (0..3)
            .map(|s| (0..44).map(|i| ((i + s) % 2) as u8).collect())
            .collect();
        let n_bits = 3 * 44;
        let out = rm.rate_match([&d[0], &d[1], &d[2]], 2 * n_bits, 0).unwrap();
        assert_eq!(&out[..n_bits], &out[n_bits..]);
        let mut acc = vec![0.0f32; n_bits];
        rm.accumulate(&vec![1.0; 2 * n_bits + 5], 0, &mut acc)
            .unwrap();
        assert_eq!(acc.iter().sum::<f32>(), (2 * n_bits + 5) as f32);
        assert!(acc.iter().all(|&a| a == 2.0 || a == 3.0));
        // N_IR = 100 with one block: N_cb = 100 < K_w = 192, so only the bits in w_0..w_99
        // are ever sent.
        let small = TurboRateMatcher::new(k, 0, 1, Some(100)).unwrap();
        assert_eq!(small.n_cb(), 100);
        let mut acc = vec![0.0f32; n_bits];
        small.accumulate(&vec![1.0; 400], 1, &mut acc).unwrap();
        let sent = acc.iter().filter(|&&a| a > 0.0).count();
        assert_eq!(sent, small.map.iter().filter(|&&m| m != NULL).count());
        assert!(sent < n_bits);
    }

    #[test]
    fn n_ir_follows_the_formula() {
        // Category 1 (N_soft = 250368, TS 36.306): N_IR = 250368 / 8 = 31296.
        assert_eq!(n_ir_bits(250_368), 31_296);
        assert_eq!(n_ir_bits(3_654_144), 3_654_144 / 16);
    }

    #[test]
    fn bad_arguments_are_errors() {
        assert!(TurboRateMatcher::new(40, 40, 1, None).is_err());
        assert!(TurboRateMatcher::new(40, 0, 0, None).is_err());
        assert!(TurboRateMatcher::new(40, 0, 1, Some(0)).is_err());
        let rm = TurboRateMatcher::new(40, 0, 1, None).unwrap();
        let d = vec![0u8; 44];
        assert!(rm.rate_match([&d, &d, &d[..43]], 10, 0).is_err());
        assert!(rm.rate_match([&d, &d, &d], 10, 4).is_err());
        assert!(rm.accumulate(&[1.0], 0, &mut [0.0; 10]).is_err());
    }
}
