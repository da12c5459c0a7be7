//! Downlink control and shared channels (TS 36.211 §6.7-§6.9, §6.4; TS 36.212 §5.3.3-§5.3.4;
//! TS 36.213 §7.1, §9.1.1): PCFICH, PHICH groups, PDCCH and DCI, PDSCH, in both directions.
//!
//! Grids here are one subframe per antenna port: `grid[symbol][k]` with `symbol = 0 .. 2
//! N_symb` (slot 0 then slot 1) and `k = 0 .. 12 N_RB` from the lowest frequency (the
//! convention of [`crate::ofdm`]).
//!
//! # Layout
//! - [`reg`]: resource-element groups of the control region (§6.2.4).
//! - [`pcfich`]: the control format indicator (§6.7, TS 36.212 §5.3.4).
//! - [`phich`]: PHICH groups and their REGs (§6.9).
//! - [`pdcch`]: CCEs, quadruplet interleaving, scrambling, common search space (§6.8,
//!   TS 36.213 §9.1.1).
//! - [`dci`]: DCI formats 1A and 1C and their coding (TS 36.212 §5.3.3).
//! - [`allocation`]: resource allocation type 2, RIV (TS 36.213 §7.1.6.3).
//! - [`equalizer`]: CRS channel estimate of a subframe, SFBC combining, per-symbol SNR.
//! - [`modulation`]: QPSK/16QAM/64QAM mapper and max-log soft demapper (§7.1).
//! - [`pdsch`]: PDSCH resource elements, modulation, scrambling, precoding, equalisation
//!   (§6.3-§6.4, §7.1).
//! - [`decode`]: system information from one demodulated subframe (CFI, SI-RNTI DCI, PDSCH).

pub mod allocation;
pub mod dci;
pub mod decode;
pub mod equalizer;
pub mod modulation;
pub mod pcfich;
pub mod pdcch;
pub mod pdsch;
pub mod phich;
pub mod reg;

use crate::crs::{MAX_CELL_ID, N_RB_MAX};
use crate::error::{LteError, invalid};
use crate::frame::{DuplexMode, SubframeKind, UlDlConfig};
use crate::mib::{PhichDuration, PhichResource};
use crate::ofdm::CyclicPrefix;
use num_complex::Complex32;

/// One subframe of one antenna port: `grid[symbol][k]`, `2 N_symb` symbols of `12 N_RB` values.
pub type SubframeGrid = Vec<Vec<Complex32>>;

/// SI-RNTI, the RNTI of system information (TS 36.321 Table 7.1-1).
pub const SI_RNTI: u16 = 0xFFFF;

/// The frame structure the control channels are laid out in. TDD changes the DCI sizes (TS
/// 36.212 §5.3.3.1.3: a 4-bit HARQ process number and a 2-bit downlink assignment index in
/// format 1A; §5.3.3.1.1: a 2-bit UL index or DAI in format 0), the PHICH groups of each
/// subframe (TS 36.211 §6.9, Table 6.9-1: `m_i N_group`) and where the SSS sits in the PDSCH
/// (§6.11: the last symbol of subframes 0 and 5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FrameStructure {
    /// Frame structure type 1.
    #[default]
    Fdd,
    /// Frame structure type 2 with its uplink-downlink configuration (SIB1's `tdd-Config`;
    /// before SIB1 a receiver tries the configurations of [`tdd_hypotheses`]).
    Tdd(UlDlConfig),
}

impl FrameStructure {
    /// FDD or TDD.
    pub fn duplex(self) -> DuplexMode {
        match self {
            Self::Fdd => DuplexMode::Fdd,
            Self::Tdd(_) => DuplexMode::Tdd,
        }
    }

    /// What subframe `subframe` carries (every FDD downlink subframe is a downlink one).
    pub fn subframe_kind(self, subframe: usize) -> SubframeKind {
        match self {
            Self::Fdd => SubframeKind::Downlink,
            Self::Tdd(c) => c.subframe_kind(subframe),
        }
    }
}

/// Before SIB1 tells a TDD cell's uplink-downlink configuration, the control region of a
/// downlink subframe depends on it only through `m_i` of TS 36.211 Table 6.9-1, which takes
/// at most three values in a subframe: one configuration for each (subframe 5: configuration
/// 1 gives `m_5 = 0`, 6 gives 1, 0 gives 2; subframe 0: 1 gives 0, 3 gives 1, 0 gives 2). The
/// common case first (configurations 1-5 have `m_0 = m_5 = 0` but for 3's `m_0`).
pub fn tdd_hypotheses(subframe: usize) -> Vec<UlDlConfig> {
    let mut seen = Vec::new();
    let mut out = Vec::new();
    for n in [1, 2, 3, 4, 5, 6, 0] {
        let c = UlDlConfig(n);
        if c.subframe_kind(subframe) == SubframeKind::Uplink {
            continue;
        }
        let m = phich::phich_m(FrameStructure::Tdd(c), subframe);
        if !seen.contains(&m) {
            seen.push(m);
            out.push(c);
        }
    }
    out
}

/// What the control channels of a cell depend on: identity, bandwidth, ports, CP, the PHICH
/// configuration of the MIB and the frame structure.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ControlConfig {
    /// Physical cell identity `N_ID^cell` (0..=503).
    pub cell_id: u16,
    /// Downlink resource blocks `N_RB^DL` (6..=110).
    pub n_rb: usize,
    /// Cell-specific reference signal ports (1, 2 or 4).
    pub n_ports: usize,
    /// Cyclic prefix.
    pub cp: CyclicPrefix,
    /// `phich-Duration` of the MIB.
    pub phich_duration: PhichDuration,
    /// `phich-Resource` of the MIB (`N_g`).
    pub phich_resource: PhichResource,
    /// FDD, or TDD with its uplink-downlink configuration.
    pub frame: FrameStructure,
}

impl ControlConfig {
    /// Checks the ranges (cell identity, `6 <= N_RB <= 110`, 1/2/4 ports).
    pub fn validate(&self) -> Result<(), LteError> {
        if self.cell_id > MAX_CELL_ID {
            return Err(invalid("cell_id", self.cell_id, "0..=503"));
        }
        if !(6..=N_RB_MAX).contains(&self.n_rb) {
            return Err(invalid("n_rb", self.n_rb, "6..=110"));
        }
        if ![1, 2, 4].contains(&self.n_ports) {
            return Err(invalid("n_ports", self.n_ports, "1, 2 or 4"));
        }
        Ok(())
    }

    /// Symbols per slot `N_symb^DL`.
    pub fn symbols_per_slot(&self) -> usize {
        self.cp.symbols_per_slot()
    }

    /// Subcarriers `12 N_RB`.
    pub fn n_subcarriers(&self) -> usize {
        12 * self.n_rb
    }
}

/// OFDM symbols of the control region for a CFI (TS 36.211 Table 6.7-1, non-MBSFN subframes):
/// `CFI` symbols when `N_RB > 10`, `CFI + 1` when `N_RB <= 10`.
pub fn control_symbols(cfi: u8, n_rb: usize) -> Result<usize, LteError> {
    if !(1..=3).contains(&cfi) {
        return Err(invalid("cfi", cfi, "1..=3"));
    }
    Ok(if n_rb <= 10 {
        cfi as usize + 1
    } else {
        cfi as usize
    })
}

/// Checks that a subframe grid has `2 N_symb` symbols (or `N_symb`, the first slot only, when
/// `first_slot_ok`) of `12 N_RB` values.
pub(crate) fn check_grid(grid: &[Vec<Complex32>], cfg: &ControlConfig) -> Result<(), LteError> {
    check_grid_slots(grid, cfg, true)
}

/// [`check_grid`] with the choice of accepting a first-slot-only grid.
pub(crate) fn check_grid_slots(
    grid: &[Vec<Complex32>],
    cfg: &ControlConfig,
    first_slot_ok: bool,
) -> Result<(), LteError> {
    let n_sym = 2 * cfg.symbols_per_slot();
    if grid.len() != n_sym && !(first_slot_ok && grid.len() == n_sym / 2) {
        return Err(LteError::BadLength {
            field: "grid symbols",
            got: grid.len(),
            expected: n_sym,
        });
    }
    if let Some(s) = grid.iter().find(|s| s.len() != cfg.n_subcarriers()) {
        return Err(LteError::BadLength {
            field: "grid symbol values",
            got: s.len(),
            expected: cfg.n_subcarriers(),
        });
    }
    Ok(())
}

/// Checks a subframe number (0..=9).
pub(crate) fn check_subframe(subframe: usize) -> Result<(), LteError> {
    if subframe >= 10 {
        return Err(invalid("subframe", subframe, "0..=9"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn control_region_of_table_6_7_1() {
        assert_eq!(control_symbols(1, 6), Ok(2));
        assert_eq!(control_symbols(3, 6), Ok(4));
        assert_eq!(control_symbols(2, 50), Ok(2));
        assert!(control_symbols(0, 50).is_err());
        assert!(control_symbols(4, 50).is_err());
    }
}
