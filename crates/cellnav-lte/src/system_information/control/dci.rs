//! Downlink control information formats 1A and 1C (TS 36.212 §5.3.3.1.3, §5.3.3.1.4), their
//! channel coding (§5.3.3.2-§5.3.3.4) and resource allocation type 2 (TS 36.213 §7.1.6.3).
//!
//! Coding: `A` payload bits -> CRC-16 whose 16 parity bits are XORed with the RNTI, MSB first
//! (§5.3.3.2) -> tail-biting convolutional code `K = 7`, rate 1/3 (§5.1.3.1) -> rate matching
//! to `E = 72 L` bits for aggregation level `L` (§5.1.4.2).
//!
//! Sizes (FDD): format 0 is `14 + ceil(log2(N_RB (N_RB + 1) / 2))` bits and format 1A
//! `15 + ceil(log2(N_RB (N_RB + 1) / 2))`; TDD adds 2 bits to format 0 (UL index or downlink
//! assignment index, §5.3.3.1.1) and 3 to format 1A (a fourth HARQ-process bit and the 2-bit
//! downlink assignment index after the TPC command, §5.3.3.1.3); 1A is zero-padded up to
//! format 0 when shorter, then
//! both get one more zero when the size is one of the ambiguous sizes of Table 5.3.3.1.2-1
//! ({12, 14, 16, 20, 24, 26, 32, 40, 44, 56}). Format 1C is `[1 gap bit if N_RB >= 50] +
//! ceil(log2(N'_VRB (N'_VRB + 1) / 2)) + 5`, `N'_VRB = floor(N_VRB,gap1 / N_step)`
//! (TS 36.213 Table 7.1.6.3-1: `N_step = 2` below 50 RB, else 4; TS 36.211 Table 6.2.3.2-1 for
//! `N_gap`).

use super::allocation::{Allocation, check_n_rb, n_step, n_vrb_distributed, riv_decode};
use crate::error::{LteError, invalid};
use crate::frame::DuplexMode;
use crate::pbch::{LTE_CONV_GENERATORS, LTE_CONV_K};
use crate::rate_match::{rate_dematch, rate_match};
use cellnav_dsp::conv::ConvCode;
use cellnav_dsp::crc::CRC16_LTE;

/// The ambiguous payload sizes of TS 36.212 Table 5.3.3.1.2-1.
const AMBIGUOUS_SIZES: [usize; 10] = [12, 14, 16, 20, 24, 26, 32, 40, 44, 56];

/// A DCI format this module handles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DciFormat {
    /// Compact scheduling of one PDSCH codeword (§5.3.3.1.3).
    Format1A,
    /// Very compact scheduling (§5.3.3.1.4).
    Format1C,
}

fn ceil_log2(x: usize) -> usize {
    (usize::BITS - x.saturating_sub(1).leading_zeros()) as usize
}

/// Bits of the resource-block field of format 1A/0: `ceil(log2(N_RB (N_RB + 1) / 2))`.
fn riv_bits(n: usize) -> usize {
    ceil_log2(n * (n + 1) / 2)
}

/// Extra bits TDD gives formats 0 and 1A.
fn tdd_bits(duplex: DuplexMode, fdd: usize, tdd: usize) -> usize {
    match duplex {
        DuplexMode::Fdd => fdd,
        DuplexMode::Tdd => tdd,
    }
}

/// Payload size of DCI format 0 (before padding to 1A).
pub fn format0_bits(n_rb: usize, duplex: DuplexMode) -> Result<usize, LteError> {
    check_n_rb(n_rb)?;
    Ok(14 + tdd_bits(duplex, 0, 2) + riv_bits(n_rb))
}

/// HARQ process number bits of format 1A: 3 (FDD), 4 (TDD).
fn harq_bits(duplex: DuplexMode) -> usize {
    tdd_bits(duplex, 3, 4)
}

/// Payload size `A` of a format for an `n_rb` downlink, padding included.
pub fn dci_bits(format: DciFormat, n_rb: usize, duplex: DuplexMode) -> Result<usize, LteError> {
    check_n_rb(n_rb)?;
    Ok(match format {
        DciFormat::Format1A => {
            let own = 15 + tdd_bits(duplex, 0, 3) + riv_bits(n_rb);
            let mut a = own.max(format0_bits(n_rb, duplex)?);
            if AMBIGUOUS_SIZES.contains(&a) {
                a += 1;
            }
            a
        }
        DciFormat::Format1C => {
            let n = n_vrb_distributed(n_rb, false)? / n_step(n_rb);
            usize::from(n_rb >= 50) + riv_bits(n) + 5
        }
    })
}

/// Fields of DCI format 1A.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dci1A {
    /// Localized (false) or distributed (true) VRB assignment.
    pub distributed: bool,
    /// Resource indication value.
    pub riv: u32,
    /// Modulation and coding scheme `I_MCS` (0..=31).
    pub mcs: u8,
    /// HARQ process number (0..=7 FDD, 0..=15 TDD; reserved for SI-RNTI).
    pub harq: u8,
    /// New data indicator (for SI-RNTI with `N_RB >= 50` and a distributed allocation: the
    /// gap, 1 = `N_gap,2`).
    pub ndi: bool,
    /// Redundancy version (0..=3).
    pub rv: u8,
    /// TPC command for PUCCH (0..=3). For SI/P/RA-RNTI its MSB is reserved and its LSB selects
    /// `N_PRB^1A` = 2 (0) or 3 (1) (TS 36.212 §5.3.3.1.3, TS 36.213 §7.1.7.2.1).
    pub tpc: u8,
    /// Downlink assignment index (0..=3; TDD only, 0 on FDD).
    pub dai: u8,
}

impl Dci1A {
    /// `N_PRB^1A` column of the TBS table for SI/P/RA-RNTI: 2 or 3 (the TPC LSB).
    pub fn n_prb_1a(&self) -> usize {
        if self.tpc & 1 == 1 { 3 } else { 2 }
    }

    /// The allocation the RIV gives over `N_RB^DL` (TS 36.213 §7.1.6.3).
    pub fn allocation(&self, n_rb: usize) -> Result<Allocation, LteError> {
        riv_decode(self.riv, n_rb)
    }
}

/// Fields of DCI format 1C.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dci1C {
    /// Gap value (1 = `N_gap,2`; only present for `N_RB >= 50`).
    pub gap2: bool,
    /// Resource indication value over `N'_VRB` in steps of `N_step`.
    pub riv: u32,
    /// TBS index `I_TBS` (0..=31) of TS 36.213 Table 7.1.7.2.3-1.
    pub tbs_index: u8,
}

/// TS 36.213 Table 7.1.7.2.3-1: transport block sizes of format 1C.
pub const TBS_1C: [usize; 32] = [
    40, 56, 72, 120, 136, 144, 176, 208, 224, 256, 280, 296, 328, 336, 392, 488, 552, 600, 632,
    696, 776, 840, 904, 1000, 1064, 1128, 1224, 1288, 1384, 1480, 1608, 1736,
];

impl Dci1C {
    /// Transport block size in bits (Table 7.1.7.2.3-1).
    pub fn tbs_bits(&self) -> usize {
        TBS_1C[self.tbs_index as usize % 32]
    }

    /// The allocation in virtual resource blocks: `L_CRBs = L' N_step`, `RB_start = RB'_start
    /// N_step`, RIV over `N'_VRB = floor(N_VRB^DL / N_step)` (TS 36.213 §7.1.6.3).
    pub fn allocation(&self, n_rb: usize) -> Result<Allocation, LteError> {
        let step = n_step(n_rb);
        let a = riv_decode(self.riv, n_vrb_distributed(n_rb, self.gap2)? / step)?;
        Ok(Allocation {
            start: a.start * step,
            length: a.length * step,
        })
    }
}

/// A parsed DCI.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dci {
    /// Format 1A.
    Format1A(Dci1A),
    /// Format 1C.
    Format1C(Dci1C),
}

fn push(out: &mut Vec<u8>, v: u32, n: usize) {
    out.extend((0..n).rev().map(|i| ((v >> i) & 1) as u8));
}

fn take(bits: &[u8], pos: &mut usize, n: usize) -> u32 {
    let v = bits[*pos..*pos + n]
        .iter()
        .fold(0u32, |a, &b| (a << 1) | u32::from(b & 1));
    *pos += n;
    v
}

/// Packs a DCI into its `A` payload bits for an `n_rb` downlink.
pub fn pack(dci: &Dci, n_rb: usize, duplex: DuplexMode) -> Result<Vec<u8>, LteError> {
    let mut b = Vec::new();
    match dci {
        Dci::Format1A(d) => {
            let size = dci_bits(DciFormat::Format1A, n_rb, duplex)?;
            b.push(1); // flag: format 1A
            b.push(u8::from(d.distributed));
            push(&mut b, d.riv, riv_bits(n_rb));
            push(&mut b, u32::from(d.mcs), 5);
            push(&mut b, u32::from(d.harq), harq_bits(duplex));
            b.push(u8::from(d.ndi));
            push(&mut b, u32::from(d.rv), 2);
            push(&mut b, u32::from(d.tpc), 2);
            if duplex == DuplexMode::Tdd {
                push(&mut b, u32::from(d.dai), 2);
            }
            b.resize(size, 0);
        }
        Dci::Format1C(d) => {
            dci_bits(DciFormat::Format1C, n_rb, duplex)?;
            if n_rb >= 50 {
                b.push(u8::from(d.gap2));
            }
            let n = n_vrb_distributed(n_rb, false)? / n_step(n_rb);
            push(&mut b, d.riv, riv_bits(n));
            push(&mut b, u32::from(d.tbs_index), 5);
        }
    }
    Ok(b)
}

/// Parses `bits` as a payload of `format`. Format 1A needs its flag bit set (a format 0 of the
/// same size is an `Err`).
pub fn unpack(
    bits: &[u8],
    format: DciFormat,
    n_rb: usize,
    duplex: DuplexMode,
) -> Result<Dci, LteError> {
    let size = dci_bits(format, n_rb, duplex)?;
    if bits.len() != size {
        return Err(LteError::BadLength {
            field: "DCI bits",
            got: bits.len(),
            expected: size,
        });
    }
    let mut p = 0;
    Ok(match format {
        DciFormat::Format1A => {
            if take(bits, &mut p, 1) != 1 {
                return Err(invalid("format 0/1A flag", 0, "1 for format 1A"));
            }
            Dci::Format1A(Dci1A {
                distributed: take(bits, &mut p, 1) == 1,
                riv: take(bits, &mut p, riv_bits(n_rb)),
                mcs: take(bits, &mut p, 5) as u8,
                harq: take(bits, &mut p, harq_bits(duplex)) as u8,
                ndi: take(bits, &mut p, 1) == 1,
                rv: take(bits, &mut p, 2) as u8,
                tpc: take(bits, &mut p, 2) as u8,
                dai: match duplex {
                    DuplexMode::Fdd => 0,
                    DuplexMode::Tdd => take(bits, &mut p, 2) as u8,
                },
            })
        }
        DciFormat::Format1C => {
            let gap2 = n_rb >= 50 && take(bits, &mut p, 1) == 1;
            let n = n_vrb_distributed(n_rb, false)? / n_step(n_rb);
            Dci::Format1C(Dci1C {
                gap2,
                riv: take(bits, &mut p, riv_bits(n)),
                tbs_index: take(bits, &mut p, 5) as u8,
            })
        }
    })
}

fn conv_code() -> Result<ConvCode, LteError> {
    ConvCode::new(LTE_CONV_K, &LTE_CONV_GENERATORS).map_err(|e| LteError::Dsp(e.to_string()))
}

fn masked_crc(payload: &[u8], rnti: u16) -> Vec<u8> {
    let crc = CRC16_LTE.compute_bits(payload) as u16 ^ rnti;
    (0..16).rev().map(|i| ((crc >> i) & 1) as u8).collect()
}

/// Encodes payload bits for `rnti` into `e_bits` (= 72 L) rate-matched bits.
pub fn dci_encode(payload: &[u8], rnti: u16, e_bits: usize) -> Result<Vec<u8>, LteError> {
    if payload.is_empty() {
        return Err(LteError::BadLength {
            field: "DCI payload",
            got: 0,
            expected: 1,
        });
    }
    if e_bits == 0 || !e_bits.is_multiple_of(72) {
        return Err(invalid("e_bits", e_bits, "72 L for an aggregation level L"));
    }
    let mut c: Vec<u8> = payload.iter().map(|&b| u8::from(b != 0)).collect();
    c.extend(masked_crc(payload, rnti));
    rate_match(&conv_code()?.encode_tail_biting(&c), e_bits)
}

/// Decodes `soft` (72 L descrambled soft values, positive = 0) as an `a_bits` payload for
/// `rnti`: `Some(payload)` when the RNTI-masked CRC checks.
pub fn dci_decode(soft: &[f32], a_bits: usize, rnti: u16) -> Result<Option<Vec<u8>>, LteError> {
    if a_bits == 0 || soft.is_empty() {
        return Err(LteError::BadLength {
            field: "DCI soft bits",
            got: soft.len(),
            expected: 72,
        });
    }
    let coded = rate_dematch(soft, a_bits + 16);
    let bits = conv_code()?
        .decode_tail_biting(&coded)
        .map_err(|e| LteError::Dsp(e.to_string()))?;
    let (payload, crc) = bits.split_at(a_bits);
    Ok((masked_crc(payload, rnti) == crc).then(|| payload.to_vec()))
}

#[cfg(test)]
mod tests {
    use super::*;

    const FDD: DuplexMode = DuplexMode::Fdd;
    const TDD: DuplexMode = DuplexMode::Tdd;

    #[test]
    fn sizes_for_every_bandwidth() {
        // (N_RB, 1A, 1C): 1A padded off the ambiguous sizes 20, 24, 26.
        for (n_rb, a, c) in [
            (6, 21, 8),
            (15, 22, 10),
            (25, 25, 12),
            (50, 27, 13),
            (75, 27, 14),
            (100, 28, 15),
        ] {
            assert_eq!(
                dci_bits(DciFormat::Format1A, n_rb, FDD).unwrap(),
                a,
                "1A {n_rb}"
            );
            assert_eq!(
                dci_bits(DciFormat::Format1C, n_rb, FDD).unwrap(),
                c,
                "1C {n_rb}"
            );
        }
        assert!(dci_bits(DciFormat::Format1A, 5, FDD).is_err());
        // TDD, counted field by field from §5.3.3.1.3 (flag 1, localized/distributed 1, RIV,
        // MCS 5, HARQ 4, NDI 1, RV 2, TPC 2, DAI 2): 18 + RIV bits, none of them ambiguous
        // and all longer than TDD format 0 (16 + RIV bits); format 1C is the same as FDD.
        for (n_rb, riv, a) in [
            (6, 5, 23),
            (15, 7, 25),
            (25, 9, 27),
            (50, 11, 29),
            (75, 12, 30),
            (100, 13, 31),
        ] {
            assert_eq!(riv_bits(n_rb), riv);
            assert_eq!(
                dci_bits(DciFormat::Format1A, n_rb, TDD).unwrap(),
                a,
                "TDD 1A {n_rb}"
            );
            assert_eq!(
                dci_bits(DciFormat::Format1C, n_rb, TDD).unwrap(),
                dci_bits(DciFormat::Format1C, n_rb, FDD).unwrap()
            );
        }
    }

    #[test]
    fn pack_unpack_and_coding() {
        let d = Dci::Format1A(Dci1A {
            distributed: false,
            riv: 11,
            mcs: 2,
            harq: 0,
            ndi: false,
            rv: 0,
            tpc: 1,
            dai: 0,
        });
        let bits = pack(&d, 6, FDD).unwrap();
        assert_eq!(bits.len(), 21);
        assert_eq!(&bits[..7], &[1, 0, 0, 1, 0, 1, 1]);
        assert_eq!(unpack(&bits, DciFormat::Format1A, 6, FDD).unwrap(), d);
        let e = dci_encode(&bits, 0xFFFF, 288).unwrap();
        let soft: Vec<f32> = e.iter().map(|&b| 1.0 - 2.0 * f32::from(b)).collect();
        assert_eq!(dci_decode(&soft, 21, 0xFFFF).unwrap(), Some(bits.clone()));
        assert_eq!(dci_decode(&soft, 21, 0xFFFE).unwrap(), None);
        let c = Dci::Format1C(Dci1C {
            gap2: true,
            riv: 20,
            tbs_index: 5,
        });
        let cb = pack(&c, 50, FDD).unwrap();
        assert_eq!(unpack(&cb, DciFormat::Format1C, 50, FDD).unwrap(), c);
        let Dci::Format1C(c1) = c else { unreachable!() };
        // N_VRB,gap2 = 36 for 50 RB, N' = 9; RIV 20 = 9 * 2 + 2 -> L' 3, start' 2.
        assert_eq!(
            c1.allocation(50).unwrap(),
            Allocation {
                start: 8,
                length: 12
            }
        );
        assert_eq!(c1.tbs_bits(), 144);
        let mut f0 = bits.clone();
        f0[0] = 0;
        assert!(unpack(&f0, DciFormat::Format1A, 6, FDD).is_err());
        assert!(unpack(&bits[..20], DciFormat::Format1A, 6, FDD).is_err());
        assert!(dci_encode(&bits, 1, 100).is_err());
        // TDD: HARQ 4 bits, DAI after the TPC; the FDD payload does not parse as TDD.
        let t = Dci::Format1A(Dci1A {
            harq: 9,
            dai: 2,
            ..match d {
                Dci::Format1A(a) => a,
                Dci::Format1C(_) => unreachable!(),
            }
        });
        let tb = pack(&t, 6, TDD).unwrap();
        assert_eq!(tb.len(), 23);
        // flag, distributed, RIV 01011, MCS 00010, HARQ 1001, NDI 0, RV 00, TPC 01, DAI 10.
        assert_eq!(
            tb,
            [
                1, 0, 0, 1, 0, 1, 1, 0, 0, 0, 1, 0, 1, 0, 0, 1, 0, 0, 0, 0, 1, 1, 0
            ]
        );
        assert_eq!(unpack(&tb, DciFormat::Format1A, 6, TDD).unwrap(), t);
        assert!(unpack(&bits, DciFormat::Format1A, 6, TDD).is_err());
    }
}
