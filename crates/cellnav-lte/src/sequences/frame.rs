//! Radio-frame timing for frame structure type 1 (FDD) and type 2 (TDD) (TS 36.211 §4.1,
//! §4.2; chapter Section 6.1.1, Figure 28): where every OFDM symbol, the PSS, the SSS and the
//! PBCH sit in a 10 ms frame.
//!
//! - FDD (§6.11.1.2, §6.11.2.2): PSS on the last symbol of slots 0 and 10, SSS on the symbol
//!   before it.
//! - TDD: PSS on the third symbol (`l = 2`) of subframes 1 and 6 (slots 2 and 12, in the
//!   DwPTS), SSS on the last symbol of slots 1 and 11, i.e. three symbols before the PSS.
//! - PBCH (§6.6.4): symbols `l = 0..=3` of slot 1 in both modes.
//!
//! A frame is 20 slots of `15360 T_s`; sample offsets here are at FFT size `N`
//! (`T_s`-counts times `N / 2048`).

use crate::error::{LteError, invalid};
use crate::ofdm::{CyclicPrefix, REFERENCE_FFT, TS_PER_SLOT};

/// Slots per 10 ms radio frame.
pub const SLOTS_PER_FRAME: usize = 20;

/// Duplex mode / frame structure type.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DuplexMode {
    /// Frame structure type 1 (§4.1).
    Fdd,
    /// Frame structure type 2 (§4.2).
    Tdd,
}

/// What a subframe of a TDD frame carries (TS 36.211 Table 4.2-2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SubframeKind {
    /// A downlink subframe.
    Downlink,
    /// A special subframe (DwPTS, guard period, UpPTS).
    Special,
    /// An uplink subframe.
    Uplink,
}

/// TS 36.211 Table 4.2-2, one row per uplink-downlink configuration: `D`, `S`, `U`.
const UL_DL_TABLE: [&[u8; 10]; 7] = [
    b"DSUUUDSUUU",
    b"DSUUDDSUUD",
    b"DSUDDDSUDD",
    b"DSUUUDDDDD",
    b"DSUUDDDDDD",
    b"DSUDDDDDDD",
    b"DSUUUDSUUD",
];

/// A TDD uplink-downlink configuration 0..=6 (TS 36.211 Table 4.2-2; `subframeAssignment` of
/// SIB1's `tdd-Config`, TS 36.331 §6.3.8).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct UlDlConfig(pub(crate) u8);

impl UlDlConfig {
    /// Configuration `n` (0..=6).
    pub fn new(n: u8) -> Result<Self, LteError> {
        if n > 6 {
            return Err(invalid("uplink-downlink configuration", n, "0..=6"));
        }
        Ok(Self(n))
    }

    /// The configuration number.
    pub fn number(self) -> u8 {
        self.0
    }

    /// What subframe `subframe` (taken modulo 10) carries.
    pub fn subframe_kind(self, subframe: usize) -> SubframeKind {
        match UL_DL_TABLE[usize::from(self.0)][subframe % 10] {
            b'D' => SubframeKind::Downlink,
            b'S' => SubframeKind::Special,
            _ => SubframeKind::Uplink,
        }
    }
}

/// An OFDM symbol of the frame: slot `0..20` and symbol `l` within it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SymbolIndex {
    /// Slot number `n_s`.
    pub slot: usize,
    /// Symbol `l` within the slot.
    pub l: usize,
}

/// The two PSS symbols of a frame (first half-frame first).
pub fn pss_symbols(duplex: DuplexMode, cp: CyclicPrefix) -> [SymbolIndex; 2] {
    let n = cp.symbols_per_slot();
    match duplex {
        DuplexMode::Fdd => [
            SymbolIndex { slot: 0, l: n - 1 },
            SymbolIndex { slot: 10, l: n - 1 },
        ],
        DuplexMode::Tdd => [
            SymbolIndex { slot: 2, l: 2 },
            SymbolIndex { slot: 12, l: 2 },
        ],
    }
}

/// The two SSS symbols of a frame: the first carries the subframe-0 sequence, the second the
/// subframe-5 sequence.
pub fn sss_symbols(duplex: DuplexMode, cp: CyclicPrefix) -> [SymbolIndex; 2] {
    let n = cp.symbols_per_slot();
    match duplex {
        DuplexMode::Fdd => [
            SymbolIndex { slot: 0, l: n - 2 },
            SymbolIndex { slot: 10, l: n - 2 },
        ],
        DuplexMode::Tdd => [
            SymbolIndex { slot: 1, l: n - 1 },
            SymbolIndex { slot: 11, l: n - 1 },
        ],
    }
}

/// The four PBCH symbols: slot 1, `l = 0..=3` (§6.6.4).
pub fn pbch_symbols() -> [SymbolIndex; 4] {
    [0, 1, 2, 3].map(|l| SymbolIndex { slot: 1, l })
}

/// Sample positions within a frame at one FFT size and CP length.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameTiming {
    fft_size: usize,
    cp: CyclicPrefix,
}

impl FrameTiming {
    /// Timing at FFT size `fft_size` (a multiple of 128).
    pub fn new(fft_size: usize, cp: CyclicPrefix) -> Result<Self, LteError> {
        if fft_size == 0 || !fft_size.is_multiple_of(128) {
            return Err(invalid("fft_size", fft_size, "a positive multiple of 128"));
        }
        Ok(Self { fft_size, cp })
    }

    /// FFT size.
    pub fn fft_size(&self) -> usize {
        self.fft_size
    }

    /// Cyclic prefix.
    pub fn cyclic_prefix(&self) -> CyclicPrefix {
        self.cp
    }

    fn scale(&self, ts: usize) -> usize {
        ts * self.fft_size / REFERENCE_FFT
    }

    /// Samples per slot (0.5 ms).
    pub fn slot_len(&self) -> usize {
        self.scale(TS_PER_SLOT)
    }

    /// Samples per subframe (1 ms).
    pub fn subframe_len(&self) -> usize {
        2 * self.slot_len()
    }

    /// Samples per frame (10 ms).
    pub fn frame_len(&self) -> usize {
        SLOTS_PER_FRAME * self.slot_len()
    }

    /// CP length of symbol `l` in samples.
    pub fn cp_len(&self, l: usize) -> usize {
        self.scale(self.cp.cp_len_ts(l))
    }

    /// Offset from the frame start of the first CP sample of symbol `s`.
    pub fn symbol_start(&self, s: SymbolIndex) -> usize {
        s.slot * self.slot_len()
            + (0..s.l)
                .map(|i| self.cp_len(i) + self.fft_size)
                .sum::<usize>()
    }

    /// Offset from the frame start of the first useful (post-CP) sample of symbol `s`.
    pub fn useful_start(&self, s: SymbolIndex) -> usize {
        self.symbol_start(s) + self.cp_len(s.l)
    }

    /// Samples from the useful start of an SSS to the useful start of the PSS that follows it
    /// in the same half-frame.
    pub fn sss_to_pss(&self, duplex: DuplexMode) -> usize {
        let p = pss_symbols(duplex, self.cp)[0];
        let s = sss_symbols(duplex, self.cp)[0];
        self.useful_start(p) - self.useful_start(s)
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)] // index loops mirror the standard's formulas
mod tests {
    use super::*;

    #[test]
    fn ul_dl_configurations_of_table_4_2_2() {
        // Subframes 0 and 5 are downlink, 1 special and 2 uplink in every configuration.
        for n in 0..=6 {
            let c = UlDlConfig::new(n).unwrap();
            assert_eq!(c.subframe_kind(0), SubframeKind::Downlink);
            assert_eq!(c.subframe_kind(5), SubframeKind::Downlink);
            assert_eq!(c.subframe_kind(1), SubframeKind::Special);
            assert_eq!(c.subframe_kind(2), SubframeKind::Uplink);
        }
        // Downlink subframes per frame: 2, 4, 6, 6, 7, 8, 3 (with 1 or 2 special ones).
        let dl: Vec<usize> = (0..=6)
            .map(|n| {
                let c = UlDlConfig::new(n).unwrap();
                (0..10)
                    .filter(|&s| c.subframe_kind(s) == SubframeKind::Downlink)
                    .count()
            })
            .collect();
        assert_eq!(dl, vec![2, 4, 6, 6, 7, 8, 3]);
        assert_eq!(
            UlDlConfig::new(2).unwrap().subframe_kind(6),
            SubframeKind::Special
        );
        assert_eq!(
            UlDlConfig::new(3).unwrap().subframe_kind(6),
            SubframeKind::Downlink
        );
        assert!(UlDlConfig::new(7).is_err());
    }

    #[test]
    fn fdd_pss_useful_part_at_sample_832_at_1_92_msps() {
        // srsRAN's signal.1.92M.dat (see SOURCE.md) has its PSS useful part near sample 832:
        // slot 0, symbol 6 = 10 + 128 + 5 (9 + 128) + 9.
        let t = FrameTiming::new(128, CyclicPrefix::Normal).unwrap();
        assert_eq!(
            t.useful_start(pss_symbols(DuplexMode::Fdd, CyclicPrefix::Normal)[0]),
            832
        );
        assert_eq!(t.frame_len(), 19_200);
        assert_eq!(t.sss_to_pss(DuplexMode::Fdd), 137);
    }

    #[test]
    fn sss_to_pss_distances_in_ts() {
        let t = FrameTiming::new(2048, CyclicPrefix::Normal).unwrap();
        // FDD: one normal symbol, 144 + 2048 T_s.
        assert_eq!(t.sss_to_pss(DuplexMode::Fdd), 2192);
        // TDD: three symbols and the longer first CP of slot 2: 3 * 2192 + 16.
        assert_eq!(t.sss_to_pss(DuplexMode::Tdd), 6592);
        let e = FrameTiming::new(2048, CyclicPrefix::Extended).unwrap();
        assert_eq!(e.sss_to_pss(DuplexMode::Fdd), 2560);
        assert_eq!(e.sss_to_pss(DuplexMode::Tdd), 3 * 2560);
    }

    #[test]
    fn symbol_positions() {
        let n = CyclicPrefix::Normal;
        assert_eq!(
            pss_symbols(DuplexMode::Tdd, n)[1],
            SymbolIndex { slot: 12, l: 2 }
        );
        assert_eq!(
            sss_symbols(DuplexMode::Tdd, n)[0],
            SymbolIndex { slot: 1, l: 6 }
        );
        assert_eq!(
            sss_symbols(DuplexMode::Fdd, CyclicPrefix::Extended)[1],
            SymbolIndex { slot: 10, l: 4 }
        );
        let t = FrameTiming::new(1536, n).unwrap();
        // The last symbol of a slot ends exactly at the slot boundary.
        let last = SymbolIndex { slot: 3, l: 6 };
        assert_eq!(t.useful_start(last) + 1536, 4 * t.slot_len());
        assert!(FrameTiming::new(1000, n).is_err());
        assert_eq!(pbch_symbols()[3], SymbolIndex { slot: 1, l: 3 });
    }
}
