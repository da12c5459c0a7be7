//! LTE numerology: the channel bandwidths of chapter Table 4 (TS 36.104 Table 5.6-1,
//! TS 36.211 §6.2.3) and the cyclic-prefix lengths of TS 36.211 Table 6.12-1.

use crate::error::{LteError, invalid};

/// Subcarrier spacing `Delta f` (TS 36.211 §6.2.3, chapter Section 6.1.1).
pub const SUBCARRIER_SPACING_HZ: f64 = 15_000.0;
/// Subcarriers per resource block `N_sc^RB` (TS 36.211 Table 6.2.3-1, `Delta f = 15 kHz`).
pub const SUBCARRIERS_PER_RB: usize = 12;
/// Basic time unit in samples per slot at the 2048-point reference FFT (`T_slot = 15360 T_s`).
pub const TS_PER_SLOT: usize = 15_360;
/// FFT size that defines `T_s` (`T_s = 1 / (15000 * 2048)` s).
pub const REFERENCE_FFT: usize = 2048;

/// The six LTE channel bandwidths of chapter Table 4 (TS 36.104 Table 5.6-1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Bandwidth {
    /// 1.4 MHz: 6 RB, 128-point FFT, 1.92 Msps.
    Mhz1_4,
    /// 3 MHz: 15 RB, 256-point FFT, 3.84 Msps.
    Mhz3,
    /// 5 MHz: 25 RB, 512-point FFT, 7.68 Msps.
    Mhz5,
    /// 10 MHz: 50 RB, 1024-point FFT, 15.36 Msps.
    Mhz10,
    /// 15 MHz: 75 RB, 1536-point FFT, 23.04 Msps.
    Mhz15,
    /// 20 MHz: 100 RB, 2048-point FFT, 30.72 Msps.
    Mhz20,
}

impl Bandwidth {
    /// All six bandwidths, narrowest first.
    pub const ALL: [Bandwidth; 6] = [
        Bandwidth::Mhz1_4,
        Bandwidth::Mhz3,
        Bandwidth::Mhz5,
        Bandwidth::Mhz10,
        Bandwidth::Mhz15,
        Bandwidth::Mhz20,
    ];

    /// Number of downlink resource blocks `N_RB^DL`.
    pub fn n_rb(self) -> usize {
        match self {
            Bandwidth::Mhz1_4 => 6,
            Bandwidth::Mhz3 => 15,
            Bandwidth::Mhz5 => 25,
            Bandwidth::Mhz10 => 50,
            Bandwidth::Mhz15 => 75,
            Bandwidth::Mhz20 => 100,
        }
    }

    /// FFT size `N_c` of chapter Table 4.
    pub fn fft_size(self) -> usize {
        match self {
            Bandwidth::Mhz1_4 => 128,
            Bandwidth::Mhz3 => 256,
            Bandwidth::Mhz5 => 512,
            Bandwidth::Mhz10 => 1024,
            Bandwidth::Mhz15 => 1536,
            Bandwidth::Mhz20 => 2048,
        }
    }

    /// Used subcarriers `N_r = 12 N_RB` (chapter Table 4).
    pub fn used_subcarriers(self) -> usize {
        SUBCARRIERS_PER_RB * self.n_rb()
    }

    /// Sample rate `N_c * 15 kHz`.
    pub fn sample_rate_hz(self) -> f64 {
        self.fft_size() as f64 * SUBCARRIER_SPACING_HZ
    }

    /// The bandwidth with `n_rb` resource blocks.
    pub fn from_n_rb(n_rb: usize) -> Result<Self, LteError> {
        Self::ALL
            .into_iter()
            .find(|b| b.n_rb() == n_rb)
            .ok_or_else(|| invalid("n_rb", n_rb, "one of 6, 15, 25, 50, 75, 100"))
    }
}

/// Cyclic prefix length (TS 36.211 Table 6.12-1, `Delta f = 15 kHz`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CyclicPrefix {
    /// 7 symbols per slot; CP 160 `T_s` (5.21 us) on symbol 0, 144 `T_s` (4.69 us) after.
    Normal,
    /// 6 symbols per slot; CP 512 `T_s` (16.7 us).
    Extended,
}

impl CyclicPrefix {
    /// OFDM symbols per slot `N_symb^DL`.
    pub fn symbols_per_slot(self) -> usize {
        match self {
            CyclicPrefix::Normal => 7,
            CyclicPrefix::Extended => 6,
        }
    }

    /// CP length of symbol `l` of a slot in `T_s` units.
    pub fn cp_len_ts(self, l: usize) -> usize {
        match (self, l) {
            (CyclicPrefix::Normal, 0) => 160,
            (CyclicPrefix::Normal, _) => 144,
            (CyclicPrefix::Extended, _) => 512,
        }
    }

    /// `N_CP` of the CRS initialisation (TS 36.211 §6.10.1.1): 1 normal, 0 extended.
    pub fn n_cp(self) -> u32 {
        match self {
            CyclicPrefix::Normal => 1,
            CyclicPrefix::Extended => 0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table4_numerology() {
        let expect = [
            (6, 128, 72, 1.92e6),
            (15, 256, 180, 3.84e6),
            (25, 512, 300, 7.68e6),
            (50, 1024, 600, 15.36e6),
            (75, 1536, 900, 23.04e6),
            (100, 2048, 1200, 30.72e6),
        ];
        for (bw, (n_rb, n_c, n_r, fs)) in Bandwidth::ALL.iter().zip(expect) {
            assert_eq!(bw.n_rb(), n_rb);
            assert_eq!(bw.fft_size(), n_c);
            assert_eq!(bw.used_subcarriers(), n_r);
            assert_eq!(bw.sample_rate_hz(), fs);
            assert_eq!(Bandwidth::from_n_rb(n_rb), Ok(*bw));
        }
        assert!(Bandwidth::from_n_rb(7).is_err());
    }

    #[test]
    fn cp_lengths_of_table_6_12_1() {
        assert_eq!(
            (
                CyclicPrefix::Normal.cp_len_ts(0),
                CyclicPrefix::Normal.cp_len_ts(3)
            ),
            (160, 144)
        );
        assert_eq!(CyclicPrefix::Extended.cp_len_ts(5), 512);
        assert_eq!(
            (CyclicPrefix::Normal.n_cp(), CyclicPrefix::Extended.n_cp()),
            (1, 0)
        );
        assert_eq!(CyclicPrefix::Extended.symbols_per_slot(), 6);
    }
}
