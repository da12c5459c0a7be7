//! The LTE turbo encoder (TS 36.212 §5.1.3.2): a parallel concatenated convolutional code of
//! two 8-state constituent encoders with transfer function `G(D) = [1, g1(D) / g0(D)]`,
//! `g0(D) = 1 + D^2 + D^3` (13 octal, feedback), `g1(D) = 1 + D + D^3` (15 octal, parity), and
//! the QPP interleaver between them (§5.1.3.2.3). Each encoder is terminated with three tail
//! bits taken from its own feedback (§5.1.3.2.2), giving 12 tail bits spread over the three
//! output streams `d0`, `d1`, `d2`, each of length `K + 4`.
//!
//! Notation: state `s = 4 s1 + 2 s2 + s3` with `s1` the newest register bit (`D^1`). One step
//! with input `u`: feedback `a = u + s2 + s3`, parity `z = a + s1 + s3`, next state
//! `4 a + 2 s1 + s2` (all mod 2).

use crate::dlsch::qpp::qpp_permutation;
use crate::error::{LteError, invalid};

/// Trellis states of each constituent encoder (`2^3`).
pub const TURBO_STATES: usize = 8;

/// Tail bits per output stream (`d_K .. d_{K+3}`).
pub const TAIL_BITS_PER_STREAM: usize = 4;

/// Next state after input `u` from state `s` (see the module notation).
pub const fn next_state(s: usize, u: usize) -> usize {
    let (s1, s2, s3) = ((s >> 2) & 1, (s >> 1) & 1, s & 1);
    let a = u ^ s2 ^ s3;
    (a << 2) | (s1 << 1) | s2
}

/// Parity output `z` for input `u` in state `s`.
pub const fn parity(s: usize, u: usize) -> usize {
    let (s1, s2, s3) = ((s >> 2) & 1, (s >> 1) & 1, s & 1);
    (u ^ s2 ^ s3) ^ s1 ^ s3
}

/// The tail input that drives the feedback to 0 from state `s` (`u = s2 + s3`).
pub const fn tail_input(s: usize) -> usize {
    ((s >> 1) & 1) ^ (s & 1)
}

/// Runs one constituent encoder over `c` (bits 0/1) from state 0: returns the parity bits
/// `z_0 .. z_{K-1}` and the six tail bits `[x_K, z_K, x_{K+1}, z_{K+1}, x_{K+2}, z_{K+2}]`.
fn constituent(c: impl Iterator<Item = u8>, k: usize) -> (Vec<u8>, [u8; 6]) {
    let mut s = 0usize;
    let mut z = Vec::with_capacity(k);
    for u in c {
        let u = usize::from(u & 1);
        z.push(parity(s, u) as u8);
        s = next_state(s, u);
    }
    let mut tail = [0u8; 6];
    for t in 0..3 {
        let u = tail_input(s);
        tail[2 * t] = u as u8;
        tail[2 * t + 1] = parity(s, u) as u8;
        s = next_state(s, u);
    }
    debug_assert_eq!(s, 0);
    (z, tail)
}

/// Turbo-encodes one code block `c` (`K` bits, `K` from Table 5.1.3-3; filler bits already
/// set to 0). Returns `[d0, d1, d2]`, each of length `K + 4` (§5.1.3.2.1 outputs
/// `d0_k = x_k`, `d1_k = z_k`, `d2_k = z'_k`, then the tail bits of §5.1.3.2.2).
pub fn turbo_encode(c: &[u8]) -> Result<[Vec<u8>; 3], LteError> {
    let k = c.len();
    let pi = qpp_permutation(k)?;
    if let Some(&bad) = c.iter().find(|&&b| b > 1) {
        return Err(invalid("code block bit", bad, "0 or 1"));
    }
    let (z, t1) = constituent(c.iter().copied(), k);
    let (z2, t2) = constituent(pi.iter().map(|&p| c[p as usize]), k);
    let mut d0 = Vec::with_capacity(k + TAIL_BITS_PER_STREAM);
    d0.extend_from_slice(c);
    let mut d1 = z;
    let mut d2 = z2;
    // §5.1.3.2.2: with t1 = [x_K, z_K, x_K+1, z_K+1, x_K+2, z_K+2] and t2 the primed bits,
    // d0 gets x_K z_K+1 x'_K z'_K+1, d1 gets z_K x_K+2 z'_K x'_K+2, d2 gets x_K+1 z_K+2
    // x'_K+1 z'_K+2.
    d0.extend([t1[0], t1[3], t2[0], t2[3]]);
    d1.extend([t1[1], t1[4], t2[1], t2[4]]);
    d2.extend([t1[2], t1[5], t2[2], t2[5]]);
    Ok([d0, d1, d2])
}

/// Tail values of one constituent code from the three received tail streams, in the order
/// `[x_K, z_K, x_K+1, z_K+1, x_K+2, z_K+2]`: `encoder` 0 reads positions `K, K+1`, encoder 1
/// reads `K+2, K+3` (the inverse of the layout in [`turbo_encode`]).
pub fn tail_values<T: Copy>(d: [&[T]; 3], k: usize, encoder: usize) -> [T; 6] {
    let j = k + 2 * encoder;
    [
        d[0][j],
        d[1][j],
        d[2][j],
        d[0][j + 1],
        d[1][j + 1],
        d[2][j + 1],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Direct shift-register model of one constituent encoder, written from g0 = 13, g1 = 15.
    fn reference_rsc(c: &[u8]) -> Vec<u8> {
        let mut r = [0u8; 3]; // r[0] = D^1, r[1] = D^2, r[2] = D^3
        c.iter()
            .map(|&u| {
                let a = u ^ r[1] ^ r[2]; // g0 = 1 + D^2 + D^3
                let z = a ^ r[0] ^ r[2]; // g1 = 1 + D + D^3
                r = [a, r[0], r[1]];
                z
            })
            .collect()
    }

    #[test]
    fn impulse_response_of_the_constituent_code() {
        // 1 / g0 with g0 = 1 + D^2 + D^3 gives a = 1,0,1,1,1,0,0,1 (period 7); the parity
        // z_k = a_k + a_k-1 + a_k-3 is then 1,1,1,1,0,0,1,0.
        let mut c = vec![0u8; 40];
        c[0] = 1;
        let z = reference_rsc(&c);
        assert_eq!(&z[..8], &[1, 1, 1, 1, 0, 0, 1, 0]);
        let [d0, d1, _] = turbo_encode(&c).unwrap();
        assert_eq!(&d1[..40], &z[..]);
        assert_eq!(&d0[..40], &c[..]);
    }

    #[test]
    fn all_zero_block_encodes_to_zero() {
        let [d0, d1, d2] = turbo_encode(&[0u8; 6144]).unwrap();
        for d in [&d0, &d1, &d2] {
            assert_eq!(d.len(), 6148);
            assert!(d.iter().all(|&b| b == 0));
        }
    }

    #[test]
    fn matches_the_reference_and_terminates() {
        let k = 104;
        let c: Vec<u8> = (0..k).map(|i| ((i * 7 + i / 3) % 5 % 2) as u8).collect();
        let [d0, d1, d2] = turbo_encode(&c).unwrap();
        assert_eq!(&d1[..k], &reference_rsc(&c)[..]);
        let pi = qpp_permutation(k).unwrap();
        let ci: Vec<u8> = pi.iter().map(|&p| c[p as usize]).collect();
        assert_eq!(&d2[..k], &reference_rsc(&ci)[..]);
        // The tail returns each encoder to state 0: feeding the tail inputs into the reference
        // register after the data leaves it all zero.
        for (bits, enc) in [(&c, 0usize), (&ci, 1)] {
            let t = tail_values([&d0, &d1, &d2], k, enc);
            let mut r = [0u8; 3];
            for &u in bits.iter().chain([t[0], t[2], t[4]].iter()) {
                let a = u ^ r[1] ^ r[2];
                r = [a, r[0], r[1]];
            }
            assert_eq!(r, [0, 0, 0], "encoder {enc}");
        }
    }

    #[test]
    fn rejects_bad_blocks() {
        assert!(turbo_encode(&[0u8; 41]).is_err());
        assert!(turbo_encode(&[]).is_err());
        let mut c = vec![0u8; 40];
        c[3] = 2;
        assert!(turbo_encode(&c).is_err());
    }
}
