//! The master information block (TS 36.331 §6.2.2 `MasterInformationBlock`; chapter Section
//! 6.2.2, "MIB Decoding").
//!
//! 24 bits, ASN.1 unaligned PER, first field first:
//! `dl-Bandwidth` ENUMERATED {n6, n15, n25, n50, n75, n100} (3 bits), `phich-Config`
//! (`phich-Duration` ENUMERATED {normal, extended}, 1 bit; `phich-Resource` ENUMERATED
//! {oneSixth, half, one, two}, 2 bits), `systemFrameNumber` BIT STRING (SIZE (8)) = the 8 most
//! significant bits of the 10-bit SFN, and 10 bits that Release 8 calls `spare` (Release 13
//! reuses 5 of them for `schedulingInfoSIB1-BR-r13`; kept here as raw bits). The two least
//! significant SFN bits are not transmitted: they are the position of the frame within the
//! 40 ms PBCH period (TS 36.211 §6.6.1).

use crate::error::{LteError, invalid};
use crate::ofdm::Bandwidth;

/// Bits in a MIB.
pub const MIB_BITS: usize = 24;

/// PHICH duration (TS 36.211 Table 6.9.3-1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PhichDuration {
    /// One OFDM symbol.
    Normal,
    /// Two or three OFDM symbols.
    Extended,
}

/// PHICH resource `N_g` (TS 36.211 §6.9).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PhichResource {
    /// `N_g = 1/6`.
    OneSixth,
    /// `N_g = 1/2`.
    Half,
    /// `N_g = 1`.
    One,
    /// `N_g = 2`.
    Two,
}

impl PhichResource {
    /// `N_g` as a number.
    pub fn ng(self) -> f64 {
        match self {
            PhichResource::OneSixth => 1.0 / 6.0,
            PhichResource::Half => 0.5,
            PhichResource::One => 1.0,
            PhichResource::Two => 2.0,
        }
    }
}

/// A decoded master information block.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Mib {
    /// `dl-Bandwidth`.
    pub bandwidth: Bandwidth,
    /// `phich-Duration`.
    pub phich_duration: PhichDuration,
    /// `phich-Resource`.
    pub phich_resource: PhichResource,
    /// `systemFrameNumber`: SFN >> 2 (0..=255).
    pub sfn_msb: u8,
    /// The 10 trailing bits (`spare`, or `schedulingInfoSIB1-BR-r13` + spare), MSB first.
    pub spare: u16,
}

fn push_bits(out: &mut Vec<u8>, value: u32, n: usize) {
    for i in (0..n).rev() {
        out.push(((value >> i) & 1) as u8);
    }
}

fn read_bits(bits: &[u8]) -> u32 {
    bits.iter().fold(0, |acc, &b| (acc << 1) | (b & 1) as u32)
}

impl Mib {
    /// The MIB of a frame with system frame number `sfn` (0..=1023); only `sfn >> 2` is carried.
    pub fn new(
        bandwidth: Bandwidth,
        phich_duration: PhichDuration,
        phich_resource: PhichResource,
        sfn: u16,
    ) -> Result<Self, LteError> {
        if sfn > 1023 {
            return Err(invalid("sfn", sfn, "0..=1023"));
        }
        Ok(Self {
            bandwidth,
            phich_duration,
            phich_resource,
            sfn_msb: (sfn >> 2) as u8,
            spare: 0,
        })
    }

    /// The 24 payload bits, first transmitted first.
    pub fn to_bits(&self) -> Vec<u8> {
        let bw = Bandwidth::ALL
            .iter()
            .position(|b| *b == self.bandwidth)
            .unwrap_or(0) as u32;
        let dur = match self.phich_duration {
            PhichDuration::Normal => 0,
            PhichDuration::Extended => 1,
        };
        let res = match self.phich_resource {
            PhichResource::OneSixth => 0,
            PhichResource::Half => 1,
            PhichResource::One => 2,
            PhichResource::Two => 3,
        };
        let mut out = Vec::with_capacity(MIB_BITS);
        push_bits(&mut out, bw, 3);
        push_bits(&mut out, dur, 1);
        push_bits(&mut out, res, 2);
        push_bits(&mut out, self.sfn_msb as u32, 8);
        push_bits(&mut out, (self.spare & 0x3FF) as u32, 10);
        out
    }

    /// Parses 24 payload bits. Fails on a `dl-Bandwidth` code 6 or 7 (not defined).
    pub fn from_bits(bits: &[u8]) -> Result<Self, LteError> {
        if bits.len() != MIB_BITS {
            return Err(LteError::BadLength {
                field: "mib bits",
                got: bits.len(),
                expected: MIB_BITS,
            });
        }
        let bw_code = read_bits(&bits[0..3]) as usize;
        let bandwidth = *Bandwidth::ALL
            .get(bw_code)
            .ok_or_else(|| invalid("dl-Bandwidth", bw_code, "codes 0..=5 (n6..n100)"))?;
        let phich_duration = if bits[3] == 0 {
            PhichDuration::Normal
        } else {
            PhichDuration::Extended
        };
        let phich_resource = match read_bits(&bits[4..6]) {
            0 => PhichResource::OneSixth,
            1 => PhichResource::Half,
            2 => PhichResource::One,
            _ => PhichResource::Two,
        };
        Ok(Self {
            bandwidth,
            phich_duration,
            phich_resource,
            sfn_msb: read_bits(&bits[6..14]) as u8,
            spare: read_bits(&bits[14..24]) as u16,
        })
    }

    /// The full 10-bit SFN given the frame's position `block_offset` (0..=3) in the 40 ms PBCH
    /// period.
    pub fn sfn(&self, block_offset: usize) -> u16 {
        ((self.sfn_msb as u16) << 2) | (block_offset as u16 & 3)
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)] // index loops mirror the standard's formulas
mod tests {
    use super::*;

    fn bits(s: &str) -> Vec<u8> {
        s.bytes().map(|b| b - b'0').collect()
    }

    #[test]
    fn srsran_reference_payload() {
        // SOURCE.md of the srsRAN recordings: 011010000001110000000000 = n50, normal PHICH,
        // Ng = 1, SFN 28 (8 MSBs = 7).
        let m = Mib::from_bits(&bits("011010000001110000000000")).unwrap();
        assert_eq!(m.bandwidth, Bandwidth::Mhz10);
        assert_eq!(m.phich_duration, PhichDuration::Normal);
        assert_eq!(m.phich_resource, PhichResource::One);
        assert_eq!(m.sfn_msb, 7);
        assert_eq!(m.sfn(0), 28);
        assert_eq!(m.spare, 0);
        let again = Mib::new(
            Bandwidth::Mhz10,
            PhichDuration::Normal,
            PhichResource::One,
            28,
        )
        .unwrap();
        assert_eq!(again.to_bits(), bits("011010000001110000000000"));
    }

    #[test]
    fn round_trip_and_rejections() {
        for (i, bw) in Bandwidth::ALL.iter().enumerate() {
            let m = Mib {
                bandwidth: *bw,
                phich_duration: PhichDuration::Extended,
                phich_resource: PhichResource::Half,
                sfn_msb: 200 + i as u8,
                spare: 0x2A5,
            };
            assert_eq!(Mib::from_bits(&m.to_bits()).unwrap(), m);
        }
        assert!(Mib::from_bits(&bits("110000000000000000000000")).is_err());
        assert!(Mib::from_bits(&[0; 23]).is_err());
        assert!(
            Mib::new(
                Bandwidth::Mhz1_4,
                PhichDuration::Normal,
                PhichResource::Two,
                1024
            )
            .is_err()
        );
        assert!((PhichResource::OneSixth.ng() - 1.0 / 6.0).abs() < 1e-12);
    }
}
