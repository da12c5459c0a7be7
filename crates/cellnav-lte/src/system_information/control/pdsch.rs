//! Physical downlink shared channel, single codeword, antenna ports 0-3 (TS 36.211 §6.3-§6.4),
//! FDD and TDD; the PRBs of each slot are given (localized: the same in both slots; distributed: from
//! [`super::allocation::distributed_prbs`]).
//!
//! - Resource elements (§6.3.5, §6.4): in each assigned PRB, the symbols after the control
//!   region, not used by the CRS of the cell's ports, nor by the PBCH (subframe 0, slot 1,
//!   `l = 0..=3`, the 72 central subcarriers) nor by the PSS/SSS (subframes 0 and 5, the last
//!   two symbols of the first slot, the 72 central subcarriers; TDD: the last symbol of the
//!   second slot of subframes 0 and 5, the third of subframes 1 and 6); filled in increasing `k`, then
//!   `l`, slot 0 first.
//! - Scrambling (§6.3.1): `c_init = n_RNTI 2^14 + q 2^13 + floor(n_s / 2) 2^9 + N_ID^cell`.
//! - Modulation (§7.1, [`super::modulation`]); layer mapping and precoding: one port, or
//!   transmit diversity for 2/4 ports (§6.3.3.3, §6.3.4.3; with four ports two `<NULL>`
//!   symbols pad `M_symb` to a multiple of 4 and are not mapped).
//! - Receive: [`super::equalizer`] (CRS estimate constant over the subframe), max-log soft
//!   demapping, descrambling; the soft values go to `crate::dlsch::decode_transport_block`.

use super::equalizer::{SubframeChannel, equalize};
use super::modulation::{Modulation, demodulate_soft, modulate};
use super::{ControlConfig, FrameStructure, SubframeGrid, control_symbols};
use crate::crs::is_crs_re;
use crate::error::{LteError, invalid};
use crate::gold::gold_sequence;
use crate::transmit_diversity::precode;
use num_complex::Complex32;

/// The PRBs of an allocation in the two slots of the subframe.
pub type SlotPrbs = [Vec<usize>; 2];

/// A localized allocation: the same PRBs in both slots (TS 36.211 §6.2.3.1).
pub fn localized(prbs: &[usize]) -> SlotPrbs {
    [prbs.to_vec(), prbs.to_vec()]
}

fn sorted_prbs(prbs: &[usize], n_rb: usize) -> Result<Vec<usize>, LteError> {
    let mut sorted = prbs.to_vec();
    sorted.sort_unstable();
    sorted.dedup();
    if sorted.len() != prbs.len() || sorted.last().is_some_and(|&p| p >= n_rb) || prbs.is_empty() {
        return Err(invalid(
            "prbs",
            format!("{prbs:?}"),
            "distinct PRBs below N_RB",
        ));
    }
    Ok(sorted)
}

/// The PDSCH resource elements of an allocation: `(symbol in subframe, k)` in mapping order.
pub fn pdsch_elements(
    cfg: &ControlConfig,
    cfi: u8,
    subframe: usize,
    prbs: &SlotPrbs,
) -> Result<Vec<(usize, usize)>, LteError> {
    cfg.validate()?;
    super::check_subframe(subframe)?;
    let n_ctrl = control_symbols(cfi, cfg.n_rb)?;
    let slot_prbs = [
        sorted_prbs(&prbs[0], cfg.n_rb)?,
        sorted_prbs(&prbs[1], cfg.n_rb)?,
    ];
    let n_symb = cfg.symbols_per_slot();
    let centre = (6 * cfg.n_rb - 36)..(6 * cfg.n_rb + 36);
    let mut out = Vec::new();
    for (slot, prbs) in slot_prbs.iter().enumerate() {
        let ns = 2 * subframe + slot;
        for l in 0..n_symb {
            if slot == 0 && l < n_ctrl {
                continue;
            }
            let pbch = subframe == 0 && slot == 1 && l < 4;
            let sync = match cfg.frame {
                FrameStructure::Fdd => {
                    (subframe == 0 || subframe == 5) && slot == 0 && l + 2 >= n_symb
                }
                // SSS on the last symbol of subframes 0 and 5, PSS on the third of the DwPTS of
                // subframes 1 and 6 (TS 36.211 §6.11.1.2, §6.11.2.2).
                FrameStructure::Tdd(_) => {
                    ((subframe == 0 || subframe == 5) && slot == 1 && l + 1 == n_symb)
                        || ((subframe == 1 || subframe == 6) && slot == 0 && l == 2)
                }
            };
            for &prb in prbs {
                for k in 12 * prb..12 * prb + 12 {
                    if (pbch || sync) && centre.contains(&k) {
                        continue;
                    }
                    if is_crs_re(k, l, ns, cfg.cell_id, cfg.n_ports, cfg.cp) {
                        continue;
                    }
                    out.push((slot * n_symb + l, k));
                }
            }
        }
    }
    Ok(out)
}

/// Coded bits `G = N_RE Q_m` the allocation carries.
pub fn pdsch_g_bits(
    cfg: &ControlConfig,
    cfi: u8,
    subframe: usize,
    prbs: &SlotPrbs,
    m: Modulation,
) -> Result<usize, LteError> {
    Ok(pdsch_elements(cfg, cfi, subframe, prbs)?.len() * m.bits_per_symbol())
}

/// Scrambling `c_init` (§6.3.1) of codeword `q` in subframe `subframe`.
pub fn pdsch_c_init(rnti: u16, q: u32, subframe: usize, cell_id: u16) -> u32 {
    (u32::from(rnti) << 14) + (q << 13) + ((subframe as u32) << 9) + u32::from(cell_id)
}

/// Modulation symbols per port padded for the layer mapping (§6.3.3.3).
fn padded_len(n: usize, n_ports: usize) -> usize {
    if n_ports == 4 { n.div_ceil(4) * 4 } else { n }
}

/// Writes `G` coded bits (`bits`, before scrambling) of an RNTI's PDSCH into the per-port grids.
#[allow(clippy::too_many_arguments)] // the standard's parameter list
pub fn map_pdsch(
    grids: &mut [SubframeGrid],
    cfg: &ControlConfig,
    cfi: u8,
    subframe: usize,
    prbs: &SlotPrbs,
    rnti: u16,
    bits: &[u8],
    m: Modulation,
) -> Result<(), LteError> {
    let res = pdsch_elements(cfg, cfi, subframe, prbs)?;
    if grids.len() != cfg.n_ports {
        return Err(LteError::BadLength {
            field: "grids (ports)",
            got: grids.len(),
            expected: cfg.n_ports,
        });
    }
    let g = res.len() * m.bits_per_symbol();
    if bits.len() != g {
        return Err(LteError::BadLength {
            field: "PDSCH bits",
            got: bits.len(),
            expected: g,
        });
    }
    let c = gold_sequence(pdsch_c_init(rnti, 0, subframe, cfg.cell_id), g);
    let scrambled: Vec<u8> = bits.iter().zip(&c).map(|(b, c)| (b & 1) ^ c).collect();
    let mut d = modulate(&scrambled, m)?;
    d.resize(padded_len(d.len(), cfg.n_ports), Complex32::new(0.0, 0.0));
    let y = precode(&d, cfg.n_ports)?;
    for (grid, yp) in grids.iter_mut().zip(&y) {
        for (&(s, k), v) in res.iter().zip(yp) {
            grid[s][k] = *v;
        }
    }
    Ok(())
}

/// The `G` descrambled soft values (positive = bit 0) of an RNTI's PDSCH in a received grid.
#[allow(clippy::too_many_arguments)] // the standard's parameter list
pub fn pdsch_soft_bits(
    grid: &[Vec<Complex32>],
    ch: &SubframeChannel,
    cfg: &ControlConfig,
    cfi: u8,
    subframe: usize,
    prbs: &SlotPrbs,
    rnti: u16,
    m: Modulation,
) -> Result<Vec<f32>, LteError> {
    super::check_grid_slots(grid, cfg, false)?;
    let res = pdsch_elements(cfg, cfi, subframe, prbs)?;
    let n = res.len();
    let padded = padded_len(n, cfg.n_ports);
    let mut r: Vec<Complex32> = res.iter().map(|&(s, k)| grid[s][k]).collect();
    let mut ks: Vec<usize> = res.iter().map(|&(_, k)| k).collect();
    let last_k = ks.last().copied().unwrap_or(0);
    r.resize(padded, Complex32::new(0.0, 0.0));
    ks.resize(padded, last_k);
    let e = equalize(&r, &ks, ch, cfg.n_ports)?;
    let soft = demodulate_soft(&e.symbols[..n], &e.snr[..n], m)?;
    let c = gold_sequence(pdsch_c_init(rnti, 0, subframe, cfg.cell_id), soft.len());
    Ok(soft
        .iter()
        .zip(&c)
        .map(|(s, &ci)| if ci == 1 { -s } else { *s })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mib::{PhichDuration, PhichResource};
    use crate::ofdm::CyclicPrefix;

    fn cfg(n_rb: usize, n_ports: usize) -> ControlConfig {
        ControlConfig {
            cell_id: 1,
            n_rb,
            n_ports,
            cp: CyclicPrefix::Normal,
            phich_duration: PhichDuration::Normal,
            phich_resource: PhichResource::One,
            frame: FrameStructure::Fdd,
        }
    }

    #[test]
    fn element_counts() {
        // One PRB, 1 port, CFI 1 on 50 RB (1 control symbol), subframe 1: 13 symbols of 12
        // minus 6 CRS elements (l = 4 of slot 0; l = 0, 4 of slot 1) -> 150.
        let all: Vec<usize> = vec![3];
        assert_eq!(
            pdsch_elements(&cfg(50, 1), 1, 1, &localized(&all))
                .unwrap()
                .len(),
            150
        );
        // 2 ports: 12 CRS elements after the control region -> 144.
        assert_eq!(
            pdsch_elements(&cfg(50, 2), 1, 1, &localized(&all))
                .unwrap()
                .len(),
            144
        );
        // 6 RB, 1 port, CFI 3 (4 control symbols), subframe 5 (PSS/SSS take all of l = 5, 6):
        // slot 0 keeps l = 4 (10 per PRB); slot 1: 7 * 12 - 4 = 80 -> 90 per PRB.
        let six: Vec<usize> = (0..6).collect();
        assert_eq!(
            pdsch_elements(&cfg(6, 1), 3, 5, &localized(&six))
                .unwrap()
                .len(),
            540
        );
        // Subframe 0 also loses l = 0..=3 of slot 1 (PBCH): 10 + 34 = 44 per PRB.
        assert_eq!(
            pdsch_elements(&cfg(6, 1), 3, 0, &localized(&six))
                .unwrap()
                .len(),
            264
        );
        // TDD, subframe 5: slot 0 keeps l = 4..=6 (3 * 12 - 2 CRS = 34 per PRB); slot 1 loses
        // only its last symbol to the SSS (6 * 12 - 4 CRS = 68): 102 per PRB.
        let tdd = ControlConfig {
            frame: FrameStructure::Tdd(crate::frame::UlDlConfig::new(2).unwrap()),
            ..cfg(6, 1)
        };
        assert_eq!(
            pdsch_elements(&tdd, 3, 5, &localized(&six)).unwrap().len(),
            612
        );
        // Subframe 0 also loses l = 0..=3 of slot 1 (PBCH): slot 1 keeps l = 4, 5 (22), 56.
        assert_eq!(
            pdsch_elements(&tdd, 3, 0, &localized(&six)).unwrap().len(),
            336
        );
        let order = pdsch_elements(&cfg(6, 1), 3, 5, &localized(&[4, 5])).unwrap();
        assert_eq!(order[0], (4, 48));
        assert!(pdsch_elements(&cfg(6, 1), 3, 5, &localized(&[6])).is_err());
        assert!(pdsch_elements(&cfg(6, 1), 3, 5, &localized(&[1, 1])).is_err());
        assert!(pdsch_elements(&cfg(6, 1), 0, 5, &localized(&[1])).is_err());
        assert!(pdsch_elements(&cfg(6, 1), 1, 10, &localized(&[1])).is_err());
        assert_eq!(pdsch_c_init(0xFFFF, 0, 5, 1), (0xFFFF << 14) + (5 << 9) + 1);
    }
}
