//! The length-31 Gold sequence `c(n)` of TS 36.211 §7.2, used for CRS (§6.10.1.1) and PBCH
//! scrambling (§6.6.1).
//!
//! `c(n) = (x1(n + N_C) + x2(n + N_C)) mod 2` with `N_C = 1600`,
//! `x1(n + 31) = (x1(n + 3) + x1(n)) mod 2`, `x1(0) = 1`, `x1(1..=30) = 0`,
//! `x2(n + 31) = (x2(n + 3) + x2(n + 2) + x2(n + 1) + x2(n)) mod 2`,
//! `c_init = sum_i x2(i) 2^i`.

/// Offset `N_C` of TS 36.211 §7.2.
pub const GOLD_NC: usize = 1600;

/// A running generator of `c(n)`: the two registers hold `x(n) .. x(n + 30)` in bits 0..=30.
#[derive(Debug, Clone)]
pub struct GoldSequence {
    x1: u32,
    x2: u32,
}

impl GoldSequence {
    /// A generator positioned at `c(0)` for the given `c_init` (only its 31 low bits count).
    pub fn new(c_init: u32) -> Self {
        let mut g = Self {
            x1: 1,
            x2: c_init & 0x7FFF_FFFF,
        };
        for _ in 0..GOLD_NC {
            g.step();
        }
        g
    }

    fn step(&mut self) {
        // x1(n+31) = x1(n+3) ^ x1(n); x2(n+31) = x2(n+3) ^ x2(n+2) ^ x2(n+1) ^ x2(n).
        let n1 = ((self.x1 >> 3) ^ self.x1) & 1;
        let n2 = ((self.x2 >> 3) ^ (self.x2 >> 2) ^ (self.x2 >> 1) ^ self.x2) & 1;
        self.x1 = (self.x1 >> 1) | (n1 << 30);
        self.x2 = (self.x2 >> 1) | (n2 << 30);
    }

    /// The next bit `c(n)` (0 or 1).
    pub fn next_bit(&mut self) -> u8 {
        let c = ((self.x1 ^ self.x2) & 1) as u8;
        self.step();
        c
    }

    /// Skips `n` bits.
    pub fn skip(&mut self, n: usize) {
        for _ in 0..n {
            self.step();
        }
    }
}

/// The first `len` bits `c(0) .. c(len - 1)` for `c_init`.
pub fn gold_sequence(c_init: u32, len: usize) -> Vec<u8> {
    let mut g = GoldSequence::new(c_init);
    (0..len).map(|_| g.next_bit()).collect()
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)] // index loops mirror the standard's formulas
mod tests {
    use super::*;

    /// Straight transcription of TS 36.211 §7.2 with whole arrays (independent of the
    /// register implementation above).
    fn reference(c_init: u32, len: usize) -> Vec<u8> {
        let total = GOLD_NC + len + 31;
        let mut x1 = vec![0u8; total];
        let mut x2 = vec![0u8; total];
        x1[0] = 1;
        for (i, x) in x2.iter_mut().enumerate().take(31) {
            *x = ((c_init >> i) & 1) as u8;
        }
        for n in 0..total - 31 {
            x1[n + 31] = (x1[n + 3] + x1[n]) % 2;
            x2[n + 31] = (x2[n + 3] + x2[n + 2] + x2[n + 1] + x2[n]) % 2;
        }
        (0..len)
            .map(|n| (x1[n + GOLD_NC] + x2[n + GOLD_NC]) % 2)
            .collect()
    }

    #[test]
    fn matches_array_transcription_of_the_standard() {
        for c_init in [
            0u32,
            1,
            150,
            0x7FFF_FFFF,
            2_u32.pow(10) * 15 * 301 + 301,
            12_345_678,
        ] {
            assert_eq!(
                gold_sequence(c_init, 2000),
                reference(c_init, 2000),
                "c_init {c_init}"
            );
        }
    }

    #[test]
    fn skip_equals_discarding_bits() {
        let full = gold_sequence(777, 600);
        let mut g = GoldSequence::new(777);
        g.skip(480);
        let tail: Vec<u8> = (0..120).map(|_| g.next_bit()).collect();
        assert_eq!(&full[480..], &tail[..]);
    }
}
