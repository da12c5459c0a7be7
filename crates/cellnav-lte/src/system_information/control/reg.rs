//! Resource-element groups (TS 36.211 §6.2.4), the unit onto which PCFICH, PHICH and PDCCH
//! map symbol quadruplets.
//!
//! In the control region of the first slot each resource block holds, per OFDM symbol:
//! - symbols with cell-specific reference signals (`l = 0` always; `l = 1` with four ports;
//!   `l = 3` with the extended CP): two REGs of six elements, `k0 + 0..=5` and `k0 + 6..=11`,
//!   each with four elements left once the reference-signal elements are removed;
//! - other symbols: three REGs of four elements, `k0 + 0..=3`, `4..=7`, `8..=11`.
//!
//! With a single CRS port the elements of ports 0 and 1 are both treated as reference
//! elements (§6.2.4: "cell-specific reference signals shall be assumed to be present on
//! antenna ports 0 and 1"). A REG is identified by its lowest subcarrier `k0` and symbol `l`.

use super::{ControlConfig, SubframeGrid};
use crate::crs::is_crs_re;
use crate::error::{LteError, invalid};
use num_complex::Complex32;

/// One resource-element group of the control region.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Reg {
    /// OFDM symbol `l` in the first slot (0..=3).
    pub l: usize,
    /// Lowest subcarrier of the group (its identifying `k'`).
    pub k0: usize,
    /// The four data elements in increasing `k` (a quadruplet's order of mapping).
    pub res: [usize; 4],
}

/// Ports assumed for REG construction: two when the cell has one (§6.2.4).
fn reg_ports(n_ports: usize) -> usize {
    n_ports.max(2)
}

/// The REGs of control symbol `l` (0..=3) in increasing frequency.
pub fn symbol_regs(cfg: &ControlConfig, l: usize) -> Result<Vec<Reg>, LteError> {
    cfg.validate()?;
    if l > 3 || l >= cfg.symbols_per_slot() {
        return Err(invalid("l", l, "a control-region symbol 0..=3"));
    }
    let ports = reg_ports(cfg.n_ports);
    let reserved = |k: usize| is_crs_re(k, l, 0, cfg.cell_id, ports, cfg.cp);
    let has_rs = (0..6).any(reserved);
    let width = if has_rs { 6 } else { 4 };
    let mut regs = Vec::with_capacity(cfg.n_subcarriers() / width);
    for k0 in (0..cfg.n_subcarriers()).step_by(width) {
        let free: Vec<usize> = (k0..k0 + width).filter(|&k| !reserved(k)).collect();
        let res: [usize; 4] = free
            .as_slice()
            .try_into()
            .map_err(|_| LteError::BadLength {
                field: "REG data elements",
                got: free.len(),
                expected: 4,
            })?;
        regs.push(Reg { l, k0, res });
    }
    Ok(regs)
}

/// The REGs of the first `n_symbols` symbols (1..=4), one list per symbol.
pub fn control_regs(cfg: &ControlConfig, n_symbols: usize) -> Result<Vec<Vec<Reg>>, LteError> {
    if !(1..=4).contains(&n_symbols) {
        return Err(invalid("n_symbols", n_symbols, "1..=4 control symbols"));
    }
    (0..n_symbols).map(|l| symbol_regs(cfg, l)).collect()
}

/// Writes per-port quadruplets onto REGs: `y[p][4 i + j]` goes to element `res[j]` of
/// `regs[i]` in `grids[p]` (TS 36.211 §6.2.4 quadruplet mapping).
pub fn put_quadruplets(
    grids: &mut [SubframeGrid],
    regs: &[Reg],
    y: &[Vec<Complex32>],
) -> Result<(), LteError> {
    if y.len() != grids.len() || y.iter().any(|p| p.len() != 4 * regs.len()) {
        return Err(LteError::BadLength {
            field: "quadruplet symbols",
            got: y.first().map_or(0, Vec::len),
            expected: 4 * regs.len(),
        });
    }
    for (grid, yp) in grids.iter_mut().zip(y) {
        for (reg, q) in regs.iter().zip(yp.chunks_exact(4)) {
            let row = grid
                .get_mut(reg.l)
                .ok_or(invalid("reg.l", reg.l, "a grid symbol"))?;
            for (&k, &v) in reg.res.iter().zip(q) {
                *row.get_mut(k)
                    .ok_or(invalid("reg k", k, "a grid subcarrier"))? = v;
            }
        }
    }
    Ok(())
}

/// Reads the `4 regs.len()` received elements of `regs` from one subframe grid, quadruplet by
/// quadruplet.
pub fn gather_quadruplets(
    grid: &[Vec<Complex32>],
    regs: &[Reg],
) -> Result<Vec<Complex32>, LteError> {
    let mut out = Vec::with_capacity(4 * regs.len());
    for reg in regs {
        let row = grid
            .get(reg.l)
            .ok_or(invalid("reg.l", reg.l, "a grid symbol"))?;
        for &k in &reg.res {
            out.push(*row.get(k).ok_or(invalid("reg k", k, "a grid subcarrier"))?);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mib::{PhichDuration, PhichResource};
    use crate::ofdm::CyclicPrefix;

    fn cfg(cell_id: u16, n_rb: usize, n_ports: usize, cp: CyclicPrefix) -> ControlConfig {
        ControlConfig {
            cell_id,
            n_rb,
            n_ports,
            cp,
            phich_duration: PhichDuration::Normal,
            phich_resource: PhichResource::One,
            frame: super::super::FrameStructure::Fdd,
        }
    }

    #[test]
    fn counts_per_resource_block() {
        let n = CyclicPrefix::Normal;
        for ports in [1, 2] {
            let r = control_regs(&cfg(1, 6, ports, n), 4).unwrap();
            let counts: Vec<usize> = r.iter().map(Vec::len).collect();
            assert_eq!(counts, [12, 18, 18, 18]);
        }
        let r = control_regs(&cfg(1, 6, 4, n), 4).unwrap();
        assert_eq!(r.iter().map(Vec::len).collect::<Vec<_>>(), [12, 12, 18, 18]);
        let e = control_regs(&cfg(1, 6, 2, CyclicPrefix::Extended), 4).unwrap();
        assert_eq!(e.iter().map(Vec::len).collect::<Vec<_>>(), [12, 18, 18, 12]);
    }

    #[test]
    fn reference_elements_are_skipped() {
        // Cell 1: v_shift = 1; ports 0/1 at k mod 6 = 1 and 4 on l = 0, also with one port.
        let r = symbol_regs(&cfg(1, 6, 1, CyclicPrefix::Normal), 0).unwrap();
        assert_eq!(
            r[0],
            Reg {
                l: 0,
                k0: 0,
                res: [0, 2, 3, 5]
            }
        );
        assert_eq!(
            r[1],
            Reg {
                l: 0,
                k0: 6,
                res: [6, 8, 9, 11]
            }
        );
        let r = symbol_regs(&cfg(150, 50, 2, CyclicPrefix::Normal), 2).unwrap();
        assert_eq!(
            r[1],
            Reg {
                l: 2,
                k0: 4,
                res: [4, 5, 6, 7]
            }
        );
        // Four ports, l = 1, cell 150 (v_shift 0): ports 2/3 at k mod 6 = 0 and 3.
        let r = symbol_regs(&cfg(150, 50, 4, CyclicPrefix::Normal), 1).unwrap();
        assert_eq!(r[0].res, [1, 2, 4, 5]);
        assert!(symbol_regs(&cfg(150, 50, 4, CyclicPrefix::Normal), 4).is_err());
        assert!(control_regs(&cfg(150, 50, 3, CyclicPrefix::Normal), 1).is_err());
        assert!(control_regs(&cfg(150, 50, 2, CyclicPrefix::Normal), 5).is_err());
    }
}
