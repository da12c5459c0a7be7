//! A downlink transmitter for simulation and tests: builds the resource grids of whole radio
//! frames (PSS, SSS, CRS for every port, PBCH with transmit diversity, QPSK filler on the other
//! elements) and OFDM-modulates them per antenna port.
//!
//! PSS, SSS and filler go out on port 0 only. In TDD, uplink/downlink configuration 1
//! (`D S U U D D S U U D`, TS 36.211 Table 4.2-2) with a 3-symbol DwPTS (special subframe
//! configuration 0, Table 4.2-1): uplink subframes and the rest of the special subframes are
//! left empty.

use crate::crs::{crs_elements, is_crs_re};
use crate::error::{LteError, invalid};
use crate::frame::{DuplexMode, SLOTS_PER_FRAME, pss_symbols, sss_symbols};
use crate::mib::{Mib, PhichDuration, PhichResource};
use crate::ofdm::{Bandwidth, CyclicPrefix, Ofdm};
use crate::pbch::{bch_encode, pbch_bits_per_frame, qpsk};
use crate::pbch_mapping::{pbch_grid_subcarrier, pbch_resource_elements};
use crate::pss::map_pss;
use crate::sss::{SssSubframe, map_sss};
use crate::transmit_diversity::precode;
use num_complex::Complex32;

/// What an eNodeB transmits.
#[derive(Debug, Clone)]
pub struct CellConfig {
    /// Physical cell identity `N_ID^cell` (0..=503).
    pub cell_id: u16,
    /// Cyclic prefix.
    pub cp: CyclicPrefix,
    /// Duplex mode.
    pub duplex: DuplexMode,
    /// CRS / PBCH antenna ports (1, 2 or 4).
    pub n_ports: usize,
    /// MIB content (its bandwidth sets the grid width).
    pub mib: Mib,
}

impl CellConfig {
    /// A 1.4 MHz (6 RB) FDD cell `cell_id` with `n_ports` ports and cyclic prefix `cp`, its
    /// MIB at PHICH duration normal, Ng = 1, SFN 0: the smallest cell, for tests and examples.
    pub fn fdd_1_4_mhz(cell_id: u16, cp: CyclicPrefix, n_ports: usize) -> Result<Self, LteError> {
        Ok(Self {
            cell_id,
            cp,
            duplex: DuplexMode::Fdd,
            n_ports,
            mib: Mib::new(
                Bandwidth::Mhz1_4,
                PhichDuration::Normal,
                PhichResource::One,
                0,
            )?,
        })
    }
}

/// Per-port resource grids of one frame: `grid[port][slot * N_symb + l][k]`.
pub type FrameGrid = Vec<Vec<Vec<Complex32>>>;

fn symbol_is_downlink(duplex: DuplexMode, slot: usize, l: usize) -> bool {
    match duplex {
        DuplexMode::Fdd => true,
        DuplexMode::Tdd => match slot / 2 {
            0 | 4 | 5 | 9 => true,
            1 | 6 => slot.is_multiple_of(2) && l < 3,
            _ => false,
        },
    }
}

/// Builds the grids of the frame with system frame number `sfn` (the filler is a
/// deterministic function of `sfn`).
pub fn build_frame(cfg: &CellConfig, sfn: u16) -> Result<FrameGrid, LteError> {
    if ![1, 2, 4].contains(&cfg.n_ports) {
        return Err(invalid("n_ports", cfg.n_ports, "1, 2 or 4"));
    }
    let n_rb = cfg.mib.bandwidth.n_rb();
    let n_sc = 12 * n_rb;
    let n_symb = cfg.cp.symbols_per_slot();
    let zero = Complex32::new(0.0, 0.0);
    let mut grid = vec![vec![vec![zero; n_sc]; SLOTS_PER_FRAME * n_symb]; cfg.n_ports];
    let n_id_2 = (cfg.cell_id % 3) as u8;
    let n_id_1 = cfg.cell_id / 3;
    // Filler first; everything else overwrites it.
    let mut s = 0x9E37_79B9u32 ^ sfn as u32 ^ ((cfg.cell_id as u32) << 16);
    for slot in 0..SLOTS_PER_FRAME {
        for l in 0..n_symb {
            if !symbol_is_downlink(cfg.duplex, slot, l) {
                continue;
            }
            let pbch_symbol = slot == 1 && l < 4;
            for (k, re) in grid[0][slot * n_symb + l].iter_mut().enumerate() {
                let reserved = if pbch_symbol {
                    is_crs_re(k, l, slot, cfg.cell_id, 4, cfg.cp)
                } else {
                    is_crs_re(k, l, slot, cfg.cell_id, cfg.n_ports, cfg.cp)
                };
                if !reserved {
                    s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                    let bits = [((s >> 13) & 1) as u8, ((s >> 23) & 1) as u8];
                    *re = qpsk(&bits)[0];
                }
            }
        }
    }
    for (half, (p, q)) in pss_symbols(cfg.duplex, cfg.cp)
        .iter()
        .zip(sss_symbols(cfg.duplex, cfg.cp).iter())
        .enumerate()
    {
        map_pss(n_id_2, &mut grid[0][p.slot * n_symb + p.l], n_rb)?;
        let sf = if half == 0 {
            SssSubframe::Zero
        } else {
            SssSubframe::Five
        };
        map_sss(
            n_id_1,
            n_id_2,
            sf,
            &mut grid[0][q.slot * n_symb + q.l],
            n_rb,
        )?;
    }
    for (port, port_grid) in grid.iter_mut().enumerate() {
        for slot in 0..SLOTS_PER_FRAME {
            for l in 0..n_symb {
                if !symbol_is_downlink(cfg.duplex, slot, l) {
                    continue;
                }
                for e in crs_elements(port, slot, l, cfg.cell_id, n_rb, cfg.cp)? {
                    port_grid[slot * n_symb + l][e.k] = e.value;
                }
            }
        }
    }
    // PBCH: this frame's quarter of the 40 ms block.
    let bits = bch_encode(&cfg.mib.to_bits(), cfg.n_ports, cfg.cell_id, cfg.cp)?;
    let q = pbch_bits_per_frame(cfg.cp);
    let part = (sfn as usize % 4) * q;
    let d = qpsk(&bits[part..part + q]);
    let y = precode(&d, cfg.n_ports)?;
    for (i, re) in pbch_resource_elements(cfg.cell_id, cfg.cp)
        .into_iter()
        .enumerate()
    {
        let k = pbch_grid_subcarrier(re, n_rb)?;
        for (port, port_grid) in grid.iter_mut().enumerate() {
            port_grid[n_symb + re.l][k] = y[port][i];
        }
    }
    Ok(grid)
}

/// OFDM-modulates a frame grid per port at FFT size `fft_size` (at least the bandwidth's).
pub fn modulate_frame(
    grid: &FrameGrid,
    n_rb: usize,
    fft_size: usize,
    cp: CyclicPrefix,
) -> Result<Vec<Vec<Complex32>>, LteError> {
    let ofdm = Ofdm::new(fft_size, n_rb, cp)?;
    let n_symb = cp.symbols_per_slot();
    grid.iter()
        .map(|port| {
            let mut out = Vec::with_capacity(SLOTS_PER_FRAME * ofdm.slot_len());
            for slot in port.chunks(n_symb) {
                out.extend(ofdm.modulate_slot(slot)?);
            }
            Ok(out)
        })
        .collect()
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)] // index loops mirror the standard's formulas
mod tests {
    use super::*;
    use crate::mib::{PhichDuration, PhichResource};
    use crate::ofdm::Bandwidth;

    fn cfg(duplex: DuplexMode, n_ports: usize) -> CellConfig {
        CellConfig {
            cell_id: 150,
            cp: CyclicPrefix::Normal,
            duplex,
            n_ports,
            mib: Mib::new(
                Bandwidth::Mhz1_4,
                PhichDuration::Normal,
                PhichResource::One,
                28,
            )
            .unwrap(),
        }
    }

    #[test]
    fn sync_signals_sit_where_the_frame_says() {
        for duplex in [DuplexMode::Fdd, DuplexMode::Tdd] {
            let g = build_frame(&cfg(duplex, 2), 28).unwrap();
            let p = pss_symbols(duplex, CyclicPrefix::Normal)[0];
            let pss = crate::pss::pss_sequence(0).unwrap();
            assert_eq!(g[0][p.slot * 7 + p.l][5], pss[0]);
            let s = sss_symbols(duplex, CyclicPrefix::Normal)[1];
            let sss = crate::sss::sss_sequence(50, 0, SssSubframe::Five).unwrap();
            assert_eq!(g[0][s.slot * 7 + s.l][5].re, sss[0]);
            // Port 1 carries only CRS and PBCH.
            assert_eq!(g[1][p.slot * 7 + p.l][5], Complex32::new(0.0, 0.0));
        }
        // TDD uplink subframe 2 is empty.
        let g = build_frame(&cfg(DuplexMode::Tdd, 1), 0).unwrap();
        assert!(g[0][4 * 7..6 * 7].iter().flatten().all(|v| v.norm() == 0.0));
        assert!(build_frame(&cfg(DuplexMode::Fdd, 3), 0).is_err());
    }

    #[test]
    fn modulated_frame_is_ten_ms() {
        let c = cfg(DuplexMode::Fdd, 4);
        let g = build_frame(&c, 1).unwrap();
        let x = modulate_frame(&g, 6, 256, CyclicPrefix::Normal).unwrap();
        assert_eq!(x.len(), 4);
        assert_eq!(x[0].len(), 38_400);
    }
}
