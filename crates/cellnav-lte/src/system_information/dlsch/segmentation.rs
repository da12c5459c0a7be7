//! Code block segmentation and code block CRC attachment (TS 36.212 §5.1.2) and the inverse,
//! code block concatenation after decoding with the CRC-24B check of each block.
//!
//! Notation of the standard: `B` input bits (transport block with its CRC-24A), `Z = 6144`,
//! `L = 24` CRC bits per block when `C > 1`, `B' = B + C L`, block sizes `K+` and `K-` from
//! Table 5.1.3-3, `F` filler bits (`<NULL>`, encoded as 0) at the start of block 0.

use crate::dlsch::qpp::{MAX_BLOCK_BITS, QPP_TABLE};
use crate::error::{LteError, invalid};
use cellnav_dsp::crc::CRC24B_LTE;

/// Code block CRC length `L` when the transport block is split (§5.1.2).
pub const BLOCK_CRC_BITS: usize = 24;

/// The segmentation parameters of §5.1.2 for `B` input bits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Segmentation {
    /// Input bits `B`.
    pub b_bits: usize,
    /// Number of code blocks `C`.
    pub c: usize,
    /// Larger block size `K+`.
    pub k_plus: usize,
    /// Smaller block size `K-` (0 when `C = 1`).
    pub k_minus: usize,
    /// Number of blocks of size `K+`.
    pub c_plus: usize,
    /// Number of blocks of size `K-` (they come first).
    pub c_minus: usize,
    /// Filler bits `F` at the start of block 0.
    pub filler_bits: usize,
    /// CRC bits per block `L` (0 when `C = 1`, else 24).
    pub crc_bits: usize,
}

impl Segmentation {
    /// Computes `C`, `K+`, `K-`, `C+`, `C-`, `F` for `b_bits` input bits (§5.1.2).
    pub fn new(b_bits: usize) -> Result<Self, LteError> {
        if b_bits == 0 {
            return Err(invalid("b_bits", b_bits, "at least one bit to segment"));
        }
        let (c, crc_bits) = if b_bits <= MAX_BLOCK_BITS {
            (1, 0)
        } else {
            (
                b_bits.div_ceil(MAX_BLOCK_BITS - BLOCK_CRC_BITS),
                BLOCK_CRC_BITS,
            )
        };
        let b_prime = b_bits + c * crc_bits;
        let mut sizes = QPP_TABLE.iter().map(|&(k, _, _)| usize::from(k));
        // K+ is the smallest table size with C K+ >= B'; it exists because
        // C >= B' / Z by construction.
        let k_plus = sizes
            .clone()
            .find(|&k| c * k >= b_prime)
            .ok_or_else(|| invalid("b_bits", b_bits, "segmentable into Z = 6144 blocks"))?;
        let (k_minus, c_minus) = if c == 1 {
            (0, 0)
        } else {
            let k_minus = sizes.rfind(|&k| k < k_plus).unwrap_or(0);
            if k_minus == 0 {
                (0, 0)
            } else {
                (k_minus, (c * k_plus - b_prime) / (k_plus - k_minus))
            }
        };
        let c_plus = c - c_minus;
        let filler_bits = c_plus * k_plus + c_minus * k_minus - b_prime;
        Ok(Self {
            b_bits,
            c,
            k_plus,
            k_minus,
            c_plus,
            c_minus,
            filler_bits,
            crc_bits,
        })
    }

    /// Size `K_r` of code block `r` (the `C-` small blocks come first).
    pub fn block_size(&self, r: usize) -> usize {
        if r < self.c_minus {
            self.k_minus
        } else {
            self.k_plus
        }
    }

    /// Filler bits at the start of block `r` (`F` for block 0, else 0).
    pub fn block_filler(&self, r: usize) -> usize {
        if r == 0 { self.filler_bits } else { 0 }
    }

    /// Input bits carried by block `r` (its size less filler and CRC).
    pub fn block_payload(&self, r: usize) -> usize {
        self.block_size(r) - self.block_filler(r) - self.crc_bits
    }
}

/// Splits `b` (input bits, 0/1) into the code blocks `c_r` of §5.1.2: filler zeros first in
/// block 0, then the input bits in order, then a CRC-24B on each block when `C > 1`.
pub fn segment(b: &[u8]) -> Result<(Segmentation, Vec<Vec<u8>>), LteError> {
    let seg = Segmentation::new(b.len())?;
    let mut blocks = Vec::with_capacity(seg.c);
    let mut s = 0;
    for r in 0..seg.c {
        let k_r = seg.block_size(r);
        let mut block = Vec::with_capacity(k_r);
        // Filler bits are <NULL> in the standard; the encoder inputs them as 0 (§5.1.3.2),
        // and leading zeros leave a zero-preset CRC unchanged.
        block.resize(seg.block_filler(r), 0u8);
        let n = seg.block_payload(r);
        block.extend_from_slice(&b[s..s + n]);
        s += n;
        if seg.crc_bits > 0 {
            let crc = CRC24B_LTE.compute_bits(&block);
            block.extend(CRC24B_LTE.to_bits(crc));
        }
        blocks.push(block);
    }
    Ok((seg, blocks))
}

/// Inverse of [`segment`]: concatenates the decoded blocks' payloads back into the `B` input
/// bits and reports, per block, whether its CRC-24B holds (always `true` when `C = 1`, where
/// the transport block CRC is the only check).
pub fn desegment(seg: &Segmentation, blocks: &[Vec<u8>]) -> Result<(Vec<u8>, Vec<bool>), LteError> {
    if blocks.len() != seg.c {
        return Err(LteError::BadLength {
            field: "blocks",
            got: blocks.len(),
            expected: seg.c,
        });
    }
    let mut out = Vec::with_capacity(seg.b_bits);
    let mut ok = Vec::with_capacity(seg.c);
    for (r, block) in blocks.iter().enumerate() {
        if block.len() != seg.block_size(r) {
            return Err(LteError::BadLength {
                field: "code block",
                got: block.len(),
                expected: seg.block_size(r),
            });
        }
        let f = seg.block_filler(r);
        out.extend_from_slice(&block[f..f + seg.block_payload(r)]);
        ok.push(seg.crc_bits == 0 || CRC24B_LTE.check_bits(block));
    }
    Ok((out, ok))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bits(n: usize, seed: u32) -> Vec<u8> {
        let mut x = seed.wrapping_mul(2_654_435_761).max(1);
        (0..n)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 17;
                x ^= x << 5;
                (x & 1) as u8
            })
            .collect()
    }

    #[test]
    fn single_block_sizes() {
        // B = 40: exactly K = 40, no filler.
        let s = Segmentation::new(40).unwrap();
        assert_eq!((s.c, s.k_plus, s.filler_bits, s.crc_bits), (1, 40, 0, 0));
        // B = 16 + 24 = 40 and B = 25 (1-bit TB): K+ = 40, F = 15.
        let s = Segmentation::new(25).unwrap();
        assert_eq!((s.c, s.k_plus, s.filler_bits), (1, 40, 15));
        // B = 1000 + 24 = 1024 is a table size.
        let s = Segmentation::new(1024).unwrap();
        assert_eq!((s.c, s.k_plus, s.filler_bits), (1, 1024, 0));
        // B = 6144: the largest single block.
        let s = Segmentation::new(6144).unwrap();
        assert_eq!((s.c, s.k_plus, s.filler_bits), (1, 6144, 0));
    }

    #[test]
    fn multi_block_sizes_by_hand() {
        // B = 6145: C = ceil(6145 / 6120) = 2, B' = 6193, K+ = 3136 (2 * 3136 = 6272 >= 6193,
        // 2 * 3072 = 6144 < 6193), K- = 3072, C- = floor((6272 - 6193) / 64) = 1, C+ = 1,
        // F = 3136 + 3072 - 6193 = 15.
        let s = Segmentation::new(6145).unwrap();
        assert_eq!(
            (s.c, s.k_plus, s.k_minus, s.c_plus, s.c_minus, s.filler_bits),
            (2, 3136, 3072, 1, 1, 15)
        );
        // TBS 75376 + 24 = 75400: C = ceil(75400 / 6120) = 13, B' = 75712 = 13 * 5824, so
        // K+ = 5824, C- = 0 and F = 0.
        let s = Segmentation::new(75_400).unwrap();
        assert_eq!(s.c, 13);
        assert_eq!(s.k_plus, 5824);
        assert_eq!(s.filler_bits, 0);
        assert_eq!(
            s.c_plus * s.k_plus + s.c_minus * s.k_minus,
            75_400 + 13 * 24
        );
    }

    #[test]
    fn sizes_cover_the_input_for_many_lengths() {
        for b in (1..20_000).step_by(37).chain([6144, 6145, 12_288, 12_289]) {
            let s = Segmentation::new(b).unwrap();
            let total = s.c_plus * s.k_plus + s.c_minus * s.k_minus;
            assert_eq!(total, b + s.c * s.crc_bits + s.filler_bits, "B={b}");
            assert!(s.k_plus <= MAX_BLOCK_BITS);
            // F = (C K+ - B') mod (K+ - K-) for C > 1, K+ - B' for C = 1: always below the
            // largest step between table sizes (64) or below K = 40 for tiny inputs.
            assert!(s.filler_bits < 64, "B={b} F={}", s.filler_bits);
        }
    }

    #[test]
    fn segment_then_desegment_round_trips() {
        for b in [25, 40, 1000, 6144, 6145, 20_024, 75_400] {
            let input = bits(b, b as u32);
            let (seg, blocks) = segment(&input).unwrap();
            assert_eq!(blocks.len(), seg.c);
            for (r, blk) in blocks.iter().enumerate() {
                assert_eq!(blk.len(), seg.block_size(r));
            }
            let (out, ok) = desegment(&seg, &blocks).unwrap();
            assert_eq!(out, input);
            assert!(ok.iter().all(|&o| o));
        }
    }

    #[test]
    fn a_flipped_bit_fails_only_its_block_crc() {
        let input = bits(20_024, 7);
        let (seg, mut blocks) = segment(&input).unwrap();
        assert!(seg.c > 2);
        blocks[1][100] ^= 1;
        let (_, ok) = desegment(&seg, &blocks).unwrap();
        assert_eq!(ok.iter().filter(|&&o| !o).count(), 1);
        assert!(!ok[1]);
    }

    #[test]
    fn bad_input_is_an_error() {
        assert!(Segmentation::new(0).is_err());
        let (seg, blocks) = segment(&bits(1000, 1)).unwrap();
        assert!(desegment(&seg, &blocks[..0]).is_err());
        let mut short = blocks.clone();
        short[0].pop();
        assert!(desegment(&seg, &short).is_err());
    }
}
