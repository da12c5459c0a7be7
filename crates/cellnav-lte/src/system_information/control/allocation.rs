//! Resource allocation type 2 (TS 36.213 §7.1.6.3): the resource indication value (RIV) of
//! DCI formats 1A and 1C, and the distributed-allocation sizes they depend on (TS 36.211
//! §6.2.3.2 Table 6.2.3.2-1 for `N_gap`, TS 36.213 Table 7.1.6.3-1 for `N_step`).
//!
//! `RIV = N (L - 1) + RB_start` when `L - 1 <= floor(N / 2)`, else
//! `RIV = N (N - L + 1) + (N - 1 - RB_start)`, over `N = N_RB^DL` (format 1A) or
//! `N'_VRB = floor(N_VRB^DL / N_step)` in units of `N_step` blocks (format 1C). Distributed
//! allocations then map virtual to physical blocks per slot ([`distributed_prbs`]).

use crate::error::{LteError, invalid};

pub(crate) fn check_n_rb(n_rb: usize) -> Result<(), LteError> {
    if !(6..=110).contains(&n_rb) {
        return Err(invalid("n_rb", n_rb, "6..=110"));
    }
    Ok(())
}

/// `N_gap,1` and `N_gap,2` (TS 36.211 Table 6.2.3.2-1; `N_gap,2` only for 50 RB and more).
pub fn n_gap(n_rb: usize) -> Result<(usize, Option<usize>), LteError> {
    check_n_rb(n_rb)?;
    Ok(match n_rb {
        6..=10 => (n_rb.div_ceil(2), None),
        11 => (4, None),
        12..=19 => (8, None),
        20..=26 => (12, None),
        27..=44 => (18, None),
        45..=49 => (27, None),
        50..=63 => (27, Some(9)),
        64..=79 => (32, Some(16)),
        _ => (48, Some(16)),
    })
}

/// `N_VRB^DL` of distributed allocations for gap 1 or gap 2 (TS 36.211 §6.2.3.2).
pub fn n_vrb_distributed(n_rb: usize, gap2: bool) -> Result<usize, LteError> {
    let (g1, g2) = n_gap(n_rb)?;
    if gap2 {
        let g2 = g2.ok_or(invalid("gap", "N_gap,2", "only defined for N_RB >= 50"))?;
        Ok((n_rb / (2 * g2)) * 2 * g2)
    } else {
        Ok(2 * g1.min(n_rb - g1))
    }
}

/// `N_step^RB` of format 1C (TS 36.213 Table 7.1.6.3-1).
pub fn n_step(n_rb: usize) -> usize {
    if n_rb < 50 { 2 } else { 4 }
}

/// A contiguous allocation of resource type 2: `length` (virtual) resource blocks from `start`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Allocation {
    /// First virtual resource block `RB_start`.
    pub start: usize,
    /// Number of virtual resource blocks `L_CRBs`.
    pub length: usize,
}

/// RIV of TS 36.213 §7.1.6.3 for `length` blocks from `start` among `n`.
pub fn riv_encode(start: usize, length: usize, n: usize) -> Result<u32, LteError> {
    if length == 0 || start + length > n {
        return Err(invalid(
            "allocation",
            format!("{start}+{length}"),
            "1 <= L and start + L <= N",
        ));
    }
    Ok(if length - 1 <= n / 2 {
        n * (length - 1) + start
    } else {
        n * (n - length + 1) + (n - 1 - start)
    } as u32)
}

/// Inverse of [`riv_encode`].
pub fn riv_decode(riv: u32, n: usize) -> Result<Allocation, LteError> {
    let r = riv as usize;
    if n == 0 || r >= n * (n + 1) / 2 {
        return Err(invalid("riv", riv, "below N (N + 1) / 2"));
    }
    let (a, b) = (r / n, r % n);
    let (start, length) = if a + b < n {
        (b, a + 1)
    } else {
        (n - 1 - b, n - a + 1)
    };
    if start + length > n {
        return Err(invalid("riv", riv, "an allocation inside the band"));
    }
    Ok(Allocation { start, length })
}

/// Resource block group size `P` (TS 36.213 Table 7.1.6.1-1).
pub fn rbg_size(n_rb: usize) -> usize {
    match n_rb {
        0..=10 => 1,
        11..=26 => 2,
        27..=63 => 3,
        _ => 4,
    }
}

/// The PRBs of distributed VRBs `vrbs` in the two slots of a subframe (TS 36.211 §6.2.3.2):
/// the block interleaver of `N_row = ceil(N~_VRB / 4P) P` rows and 4 columns with
/// `N_null = 4 N_row - N~_VRB` nulls, `N~_VRB = N_VRB^DL` (gap 1) or `2 N_gap` (gap 2), in
/// closed form: with `v = n_VRB mod N~_VRB` and `o = N~_VRB floor(n_VRB / N~_VRB)`,
/// `n' = 2 N_row (v mod 2) + floor(v / 2) + o`, `n'' = N_row (v mod 4) + floor(v / 4) + o`;
/// even slot `n~ = n' - N_row` (`v >= N~ - N_null`, `v` odd), `n' - N_row + N_null / 2`
/// (`v >= N~ - N_null`, `v` even), `n'' - N_null / 2` (`v < N~ - N_null`, `v mod 4 >= 2`),
/// else `n''`; odd slot `(n~_even + N~ / 2) mod N~ + o`; finally `n_PRB = n~` below `N~ / 2`,
/// else `n~ + N_gap - N~ / 2`.
pub fn distributed_prbs(
    vrbs: &[usize],
    n_rb: usize,
    gap2: bool,
) -> Result<[Vec<usize>; 2], LteError> {
    let (g1, g2) = n_gap(n_rb)?;
    let n_vrb = n_vrb_distributed(n_rb, gap2)?;
    let (gap, tilde) = if gap2 {
        let g = g2.ok_or(invalid("gap", "N_gap,2", "only defined for N_RB >= 50"))?;
        (g, 2 * g)
    } else {
        (g1, n_vrb)
    };
    let p = rbg_size(n_rb);
    let n_row = tilde.div_ceil(4 * p) * p;
    let n_null = 4 * n_row - tilde;
    let to_prb = |t: usize| {
        if t < tilde / 2 {
            t
        } else {
            t + gap - tilde / 2
        }
    };
    let mut out = [
        Vec::with_capacity(vrbs.len()),
        Vec::with_capacity(vrbs.len()),
    ];
    for &n in vrbs {
        if n >= n_vrb {
            return Err(invalid(
                "VRB",
                n,
                "below N_VRB^DL of the distributed allocation",
            ));
        }
        let (v, o) = (n % tilde, tilde * (n / tilde));
        let n1 = 2 * n_row * (v % 2) + v / 2 + o;
        let n2 = n_row * (v % 4) + v / 4 + o;
        let tail = n_null != 0 && v >= tilde - n_null;
        let even = match (tail, v % 2, v % 4) {
            (true, 1, _) => n1 - n_row,
            (true, _, _) => n1 - n_row + n_null / 2,
            (false, _, m) if n_null != 0 && m >= 2 => n2 - n_null / 2,
            _ => n2,
        };
        let odd = (even - o + tilde / 2) % tilde + o;
        out[0].push(to_prb(even));
        out[1].push(to_prb(odd));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn riv_round_trip_and_examples() {
        // 6 RB: RIV 11 = 6 (6 - 6 + 1) + (6 - 1 - 0): all six blocks.
        assert_eq!(
            riv_decode(11, 6).unwrap(),
            Allocation {
                start: 0,
                length: 6
            }
        );
        assert_eq!(
            riv_decode(7, 6).unwrap(),
            Allocation {
                start: 1,
                length: 2
            }
        );
        for n in [6usize, 25, 50] {
            let mut seen = std::collections::HashSet::new();
            for len in 1..=n {
                for start in 0..=n - len {
                    let r = riv_encode(start, len, n).unwrap();
                    assert!(seen.insert(r));
                    assert_eq!(riv_decode(r, n).unwrap(), Allocation { start, length: len });
                }
            }
            assert_eq!(seen.len(), n * (n + 1) / 2);
        }
        assert!(riv_decode(21, 6).is_err());
        assert!(riv_encode(5, 2, 6).is_err());
    }

    #[test]
    fn gaps_and_distributed_sizes() {
        assert_eq!(n_gap(6).unwrap(), (3, None));
        assert_eq!(n_gap(50).unwrap(), (27, Some(9)));
        assert_eq!(n_vrb_distributed(50, false).unwrap(), 46);
        assert_eq!(n_vrb_distributed(50, true).unwrap(), 36);
        assert_eq!(n_vrb_distributed(100, true).unwrap(), 96);
        assert!(n_vrb_distributed(25, true).is_err());
        assert_eq!((n_step(25), n_step(50)), (2, 4));
    }

    #[test]
    fn distributed_mapping_of_six_blocks() {
        // 6 RB: N~ = 6, P = 1, N_row = 2, N_null = 2. The interleaver written row by row
        // (0 1 2 3 / 4 - 5 -) and read by column gives PRB order 0 4 1 2 5 3 in the even slot,
        // i.e. VRB 0..6 -> PRB 0 2 3 5 1 4; the odd slot adds N~/2 = 3 modulo 6; N_gap = 3 so
        // no gap shift.
        let vrbs: Vec<usize> = (0..6).collect();
        let [even, odd] = distributed_prbs(&vrbs, 6, false).unwrap();
        assert_eq!(even, [0, 2, 3, 5, 1, 4]);
        assert_eq!(odd, [3, 5, 0, 2, 4, 1]);
        assert!(distributed_prbs(&[6], 6, false).is_err());
    }

    #[test]
    fn distributed_mapping_is_one_to_one_and_leaves_the_gap() {
        for n_rb in [6usize, 15, 25, 50, 75, 100] {
            for gap2 in [false, true] {
                let Ok(n_vrb) = n_vrb_distributed(n_rb, gap2) else {
                    continue;
                };
                let vrbs: Vec<usize> = (0..n_vrb).collect();
                let slots = distributed_prbs(&vrbs, n_rb, gap2).unwrap();
                for prbs in &slots {
                    let mut s = prbs.clone();
                    s.sort_unstable();
                    s.dedup();
                    assert_eq!(s.len(), n_vrb, "n_rb {n_rb} gap2 {gap2}");
                    assert!(s.iter().all(|&p| p < n_rb));
                }
                // Each VRB hops by N_gap-related distance between slots: never the same PRB
                // when the gap exceeds zero.
                assert!(slots[0].iter().zip(&slots[1]).all(|(a, b)| a != b));
            }
        }
    }
}
