//! Iterative decoder for the LTE turbo code of [`super::turbo`] (TS 36.212 §5.1.3.2).
//!
//! Algorithm: **scaled max-log-MAP** (BCJR in the log domain with `max*` replaced by `max`,
//! Robertson, Villebrun & Hoeher, ICC 1995), the extrinsic values exchanged between the two
//! constituent decoders multiplied by [`EXTRINSIC_SCALE`] = 0.7 (Vogt & Finger, "Improving the
//! max-log-MAP turbo decoder", Electronics Letters 36(23), 2000, which recovers most of the
//! ~0.3-0.5 dB max-log loss). Max-log is invariant to a common scale of the inputs, so the
//! channel LLRs need no noise-variance normalisation.
//!
//! Soft values are LLRs `ln P(b = 0) / P(b = 1)` (positive means bit 0, as everywhere in the
//! crate). After each full iteration the hard decisions are checked against the code block CRC
//! (CRC-24B for a segmented transport block, CRC-24A when the block is the whole transport
//! block) and decoding stops early when it holds.
//!
//! Notation: `α_k(s)`, `β_k(s)` forward/backward state metrics, branch metric
//! `γ_k(s, u) = ±(L_sys + L_a)/2 ± L_par/2` (sign `+` for bit 0). The decoder allocates its
//! buffers once per block size; the trellis loops use fixed `[f32; 8]` state vectors.

use crate::dlsch::qpp::qpp_permutation;
use crate::dlsch::turbo::{
    TAIL_BITS_PER_STREAM, TURBO_STATES, next_state, parity, tail_input, tail_values,
};
use crate::error::{LteError, invalid};
use cellnav_dsp::crc::CrcSpec;

/// Scale applied to the extrinsic LLRs passed between the constituent decoders (Vogt &
/// Finger 2000 found a constant factor of about 0.7 best for max-log-MAP).
pub const EXTRINSIC_SCALE: f32 = 0.7;

const NEG: f32 = f32::NEG_INFINITY;

/// For each next state `s'`, its two predecessors `(s, u, p)` (input and parity bit on the
/// branch): with `s' = (a, s1, s2)` the predecessor is `(s1, s2, s3)` for `s3` in {0, 1}.
const PREV: [[(usize, usize, usize); 2]; TURBO_STATES] = {
    let mut t = [[(0, 0, 0); 2]; TURBO_STATES];
    let mut sp = 0;
    while sp < TURBO_STATES {
        let (a, s1, s2) = ((sp >> 2) & 1, (sp >> 1) & 1, sp & 1);
        let mut s3 = 0;
        while s3 < 2 {
            let s = (s1 << 2) | (s2 << 1) | s3;
            let u = a ^ s2 ^ s3;
            t[sp][s3] = (s, u, parity(s, u));
            s3 += 1;
        }
        sp += 1;
    }
    t
};

/// [`PREV`] with the branch as an index `2 u + p` into the metrics of [`gammas`].
const PREV_G: [[(usize, usize); 2]; TURBO_STATES] = {
    let mut t = [[(0, 0); 2]; TURBO_STATES];
    let mut sp = 0;
    while sp < TURBO_STATES {
        let mut j = 0;
        while j < 2 {
            let (s, u, p) = PREV[sp][j];
            t[sp][j] = (s, 2 * u + p);
            j += 1;
        }
        sp += 1;
    }
    t
};

/// For each state `s` and input `u`: `(next state, parity bit)`.
const NEXT: [[(usize, usize); 2]; TURBO_STATES] = {
    let mut t = [[(0, 0); 2]; TURBO_STATES];
    let mut s = 0;
    while s < TURBO_STATES {
        t[s][0] = (next_state(s, 0), parity(s, 0));
        t[s][1] = (next_state(s, 1), parity(s, 1));
        s += 1;
    }
    t
};

/// `max` without NaN handling (inputs are finite or -inf), one `maxss` instruction.
#[inline(always)]
fn fmax(a: f32, b: f32) -> f32 {
    if a > b { a } else { b }
}

#[inline(always)]
fn signed(bit: usize, half: f32) -> f32 {
    if bit == 0 { half } else { -half }
}

/// One max-log-MAP pass of a constituent code. `lin` = systematic + a-priori LLRs, `par` =
/// parity LLRs (both length `K`), `tail` = the six tail LLRs `[x_K, z_K, .., z_K+2]`.
/// Writes the extrinsic LLRs `L(u_k) - lin_k` into `ext`; `alpha` is scratch of length `K`.
fn siso(lin: &[f32], par: &[f32], tail: &[f32; 6], alpha: &mut [[f32; 8]], ext: &mut [f32]) {
    // Forward recursion from state 0; α_k is stored before step k. The four branch metrics
    // of a step are γ[2 u + p] = ±L_sys/2 ± L_par/2.
    let mut a = [NEG; TURBO_STATES];
    a[0] = 0.0;
    for ((al, &l), &p) in alpha.iter_mut().zip(lin).zip(par) {
        *al = a;
        let g = gammas(l, p);
        let mut next = [0.0f32; TURBO_STATES];
        for (n, &[(s0, g0), (s1, g1)]) in next.iter_mut().zip(&PREV_G) {
            *n = fmax(a[s0] + g[g0], a[s1] + g[g1]);
        }
        // State 0 is reachable at every step (the all-zero path), so it is finite.
        let norm = next[0];
        for v in next.iter_mut() {
            *v -= norm;
        }
        a = next;
    }
    // Backward recursion through the three forced tail steps to state 0 (§5.1.3.2.2).
    let mut b = [NEG; TURBO_STATES];
    b[0] = 0.0;
    for t in (0..3).rev() {
        let (hx, hz) = (0.5 * tail[2 * t], 0.5 * tail[2 * t + 1]);
        let mut prev = [0.0f32; TURBO_STATES];
        for (s, p) in prev.iter_mut().enumerate() {
            let u = tail_input(s);
            let (n, z) = NEXT[s][u];
            *p = b[n] + signed(u, hx) + signed(z, hz);
        }
        let norm = prev[0];
        for v in prev.iter_mut() {
            *v -= norm;
        }
        b = prev;
    }
    // Backward recursion over the data with the extrinsic output at each step.
    for (((e, ak), &l), &p) in ext.iter_mut().zip(alpha.iter()).zip(lin).zip(par).rev() {
        let hs = 0.5 * l;
        let hp = 0.5 * p;
        let mut m0 = [0.0f32; TURBO_STATES];
        let mut m1 = [0.0f32; TURBO_STATES];
        let mut prev = [0.0f32; TURBO_STATES];
        for s in 0..TURBO_STATES {
            let [(n0, z0), (n1, z1)] = NEXT[s];
            let q0 = b[n0] + signed(z0, hp);
            let q1 = b[n1] + signed(z1, hp);
            m0[s] = ak[s] + q0;
            m1[s] = ak[s] + q1;
            prev[s] = fmax(q0 + hs, q1 - hs);
        }
        *e = tree_max(m0) - tree_max(m1);
        let norm = prev[0];
        for v in prev.iter_mut() {
            *v -= norm;
        }
        b = prev;
    }
}

/// Branch metrics `[γ(0,0), γ(0,1), γ(1,0), γ(1,1)]` (index `2 u + p`) from the systematic
/// (+ a-priori) and parity LLRs.
#[inline(always)]
fn gammas(l: f32, p: f32) -> [f32; 4] {
    let (hs, hp) = (0.5 * l, 0.5 * p);
    [hs + hp, hs - hp, hp - hs, -hs - hp]
}

/// Maximum of eight values as a tree of pairwise maxima (not a chain of dependent steps).
#[inline(always)]
fn tree_max(m: [f32; 8]) -> f32 {
    let a = [
        fmax(m[0], m[4]),
        fmax(m[1], m[5]),
        fmax(m[2], m[6]),
        fmax(m[3], m[7]),
    ];
    fmax(fmax(a[0], a[2]), fmax(a[1], a[3]))
}

/// A turbo decoder for one block size `K`, holding its interleaver and scratch buffers.
#[derive(Debug, Clone)]
pub struct TurboDecoder {
    k: usize,
    pi: Vec<u32>,
    alpha: Vec<[f32; 8]>,
    la1: Vec<f32>,
    lin: Vec<f32>,
    ext: Vec<f32>,
    lin2: Vec<f32>,
    ext2: Vec<f32>,
    bits: Vec<u8>,
    undecided: usize,
}

impl TurboDecoder {
    /// Decoder for block size `k` (one of the sizes of TS 36.212 Table 5.1.3-3).
    pub fn new(k: usize) -> Result<Self, LteError> {
        let pi = qpp_permutation(k)?;
        Ok(Self {
            k,
            pi,
            alpha: vec![[0.0; 8]; k],
            la1: vec![0.0; k],
            lin: vec![0.0; k],
            ext: vec![0.0; k],
            lin2: vec![0.0; k],
            ext2: vec![0.0; k],
            bits: vec![0; k],
            undecided: 0,
        })
    }

    /// Block size `K`.
    pub fn block_size(&self) -> usize {
        self.k
    }

    /// Hard decisions of the last [`decode`](Self::decode), `K` bits.
    pub fn bits(&self) -> &[u8] {
        &self.bits
    }

    /// Bits of the last [`decode`](Self::decode) whose posterior LLR was exactly 0 (no
    /// information, e.g. an all-erased block): they read as 0, and since the all-zero word
    /// satisfies any zero-preset CRC, a block with such ties is never reported as decoded.
    pub fn undecided_bits(&self) -> usize {
        self.undecided
    }

    /// Decodes the three received streams `d` (LLRs, each `K + 4` long, positive = 0) with at
    /// most `max_iterations` full iterations; with `stop_crc` set, stops after the first
    /// iteration whose hard decisions satisfy that CRC over the whole block (and none is a tie,
    /// see [`undecided_bits`](Self::undecided_bits)). Returns the number of iterations run;
    /// the decisions are in [`bits`](Self::bits).
    pub fn decode(
        &mut self,
        d: [&[f32]; 3],
        max_iterations: usize,
        stop_crc: Option<&CrcSpec>,
    ) -> Result<usize, LteError> {
        let k = self.k;
        for s in d {
            if s.len() != k + TAIL_BITS_PER_STREAM {
                return Err(LteError::BadLength {
                    field: "turbo stream",
                    got: s.len(),
                    expected: k + TAIL_BITS_PER_STREAM,
                });
            }
        }
        if max_iterations == 0 {
            return Err(invalid("max_iterations", 0, "at least 1"));
        }
        let (sys, par1, par2) = (&d[0][..k], &d[1][..k], &d[2][..k]);
        let tail1 = tail_values(d, k, 0);
        let tail2 = tail_values(d, k, 1);
        self.la1.fill(0.0);
        for it in 1..=max_iterations {
            for ((l, &s), &a) in self.lin.iter_mut().zip(sys).zip(&self.la1) {
                *l = s + a;
            }
            siso(&self.lin, par1, &tail1, &mut self.alpha, &mut self.ext);
            // Decoder 2 sees the interleaved systematic and scaled extrinsic: c'_i = c_Π(i).
            for (l2, &p) in self.lin2.iter_mut().zip(&self.pi) {
                let p = p as usize;
                *l2 = sys[p] + EXTRINSIC_SCALE * self.ext[p];
            }
            siso(&self.lin2, par2, &tail2, &mut self.alpha, &mut self.ext2);
            let mut undecided = 0;
            for ((&p, &l2), &e2) in self.pi.iter().zip(&self.lin2).zip(&self.ext2) {
                let p = p as usize;
                self.la1[p] = EXTRINSIC_SCALE * e2;
                // Posterior = systematic + a-priori from decoder 1 + decoder 2's extrinsic.
                let post = l2 + e2;
                self.bits[p] = u8::from(post < 0.0);
                undecided += usize::from(post == 0.0);
            }
            self.undecided = undecided;
            if let Some(crc) = stop_crc
                && undecided == 0
                && crc.check_bits(&self.bits)
            {
                return Ok(it);
            }
            if it == max_iterations {
                return Ok(it);
            }
        }
        Ok(max_iterations)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dlsch::turbo::turbo_encode;
    use cellnav_dsp::crc::{CRC24A_LTE, CRC24B_LTE};

    fn bits(n: usize, seed: u64) -> Vec<u8> {
        let mut x = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        (0..n)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                (x >> 33) as u8 & 1
            })
            .collect()
    }

    fn to_llr(d: &[u8], mag: f32) -> Vec<f32> {
        d.iter().map(|&b| if b == 0 { mag } else { -mag }).collect()
    }

    #[test]
    fn noiseless_blocks_decode_in_one_iteration() {
        for k in [40, 1024, 6144] {
            let mut c = bits(k - 24, k as u64);
            c = CRC24B_LTE.append_bits(&c);
            let [d0, d1, d2] = turbo_encode(&c).unwrap();
            let l: Vec<Vec<f32>> = [d0, d1, d2].iter().map(|d| to_llr(d, 4.0)).collect();
            let mut dec = TurboDecoder::new(k).unwrap();
            let it = dec
                .decode([&l[0], &l[1], &l[2]], 8, Some(&CRC24B_LTE))
                .unwrap();
            assert_eq!(it, 1, "K={k}");
            assert_eq!(dec.bits(), &c[..]);
        }
    }

    #[test]
    fn corrects_errors_that_hard_decisions_cannot() {
        // Flip the sign of ~6% of all coded LLRs at random: a BSC with p = 0.06, capacity
        // 1 - H(0.06) = 0.67 > 1/3. With a constant magnitude the signs are the exact LLRs up
        // to a scale, which max-log ignores.
        let k = 1024;
        let c = CRC24A_LTE.append_bits(&bits(k - 24, 3));
        let [d0, d1, d2] = turbo_encode(&c).unwrap();
        let mut l: Vec<Vec<f32>> = [d0, d1, d2].iter().map(|d| to_llr(d, 1.0)).collect();
        let mut x = 0x2545_F491_4F6C_DD1Du64;
        let mut flips = 0;
        for s in l.iter_mut() {
            for v in s.iter_mut() {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                if x % 100 < 6 {
                    *v = -*v;
                    flips += 1;
                }
            }
        }
        assert!(flips > 120, "{flips}");
        let mut dec = TurboDecoder::new(k).unwrap();
        let it = dec
            .decode([&l[0], &l[1], &l[2]], 8, Some(&CRC24A_LTE))
            .unwrap();
        assert_eq!(dec.bits(), &c[..], "after {it} iterations");
        let sys_errors = (0..k).filter(|&i| (l[0][i] < 0.0) != (c[i] == 1)).count();
        assert!(sys_errors > 40);
    }

    #[test]
    fn runs_all_iterations_without_a_crc() {
        let k = 40;
        let c = bits(k, 9);
        let [d0, d1, d2] = turbo_encode(&c).unwrap();
        let l: Vec<Vec<f32>> = [d0, d1, d2].iter().map(|d| to_llr(d, 2.0)).collect();
        let mut dec = TurboDecoder::new(k).unwrap();
        assert_eq!(dec.decode([&l[0], &l[1], &l[2]], 5, None).unwrap(), 5);
        assert_eq!(dec.bits(), &c[..]);
    }

    #[test]
    fn erased_block_is_not_a_crc_pass() {
        // All-zero LLRs decide the all-zero word, which satisfies CRC-24B; the ties must stop
        // it from counting as decoded.
        let zeros = vec![0.0f32; 1028];
        let mut dec = TurboDecoder::new(1024).unwrap();
        let it = dec
            .decode([&zeros, &zeros, &zeros], 3, Some(&CRC24B_LTE))
            .unwrap();
        assert_eq!(it, 3);
        assert_eq!(dec.undecided_bits(), 1024);
        assert!(CRC24B_LTE.check_bits(dec.bits()));
    }

    #[test]
    fn bad_lengths_and_zero_iterations_are_errors() {
        let mut dec = TurboDecoder::new(40).unwrap();
        let ok = vec![0.0f32; 44];
        let short = vec![0.0f32; 43];
        assert!(dec.decode([&ok, &short, &ok], 4, None).is_err());
        assert!(dec.decode([&ok, &ok, &ok], 0, None).is_err());
        assert!(TurboDecoder::new(41).is_err());
    }
}
