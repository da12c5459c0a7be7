//! Physical downlink control channel (TS 36.211 §6.8) and the common search space
//! (TS 36.213 §9.1.1).
//!
//! - CCEs (§6.8.1): `N_CCE = floor(N_REG / 9)`, `N_REG` the REGs of the control region not
//!   used by PCFICH or PHICH. CCE `n` carries bits `72 n .. 72 n + 71` of the multiplexed
//!   block, which is filled with `<NIL>` up to `8 N_REG` bits (§6.8.2).
//! - Scrambling (§6.8.2): `c_init = floor(n_s / 2) 2^9 + N_ID^cell` over the whole block.
//! - QPSK, layer mapping and precoding for transmit diversity (§6.8.3-§6.8.4); `<NIL>` symbols
//!   are sent with zero power.
//! - Mapping (§6.8.5): quadruplets `z(i)` permuted by the sub-block interleaver of TS 36.212
//!   §5.1.4.2.1 (`<NULL>` removed), cyclically shifted, `w_bar(i) = w((i + N_ID^cell) mod
//!   M_quad)`, and written on the free REGs in the order "`k'` outer, `l'` inner".
//! - Common search space: `Y_k = 0`, aggregation `L = 4` (4 candidates) and `L = 8` (2
//!   candidates), candidate `m` on CCEs `L ((m mod floor(N_CCE / L))) + i`.

use super::equalizer::{SubframeChannel, equalize};
use super::modulation::{Modulation, demodulate_soft};
use super::pcfich::pcfich_regs;
use super::phich::phich_regs;
use super::reg::{Reg, control_regs, gather_quadruplets};
use super::{ControlConfig, SubframeGrid};
use crate::error::{LteError, invalid};
use crate::gold::gold_sequence;
use crate::pbch::qpsk;
use crate::rate_match::subblock_interleaver_pattern;
use crate::transmit_diversity::precode;
use num_complex::Complex32;

/// Bits per CCE (9 REGs of 4 QPSK symbols).
pub const CCE_BITS: usize = 72;

/// The PDCCH resources of one control-region size.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PdcchLayout {
    /// Free REGs in mapping order (`k'` outer, `l'` inner).
    pub regs: Vec<Reg>,
    /// For each REG of `regs`, the quadruplet index `i` of `z(i)` it carries.
    pub quad_of_reg: Vec<usize>,
    /// Number of CCEs `N_CCE`.
    pub n_cce: usize,
}

impl PdcchLayout {
    /// The layout for `n_symbols` control symbols (1..=4) of subframe `subframe` (whose
    /// PHICH groups depend on it in TDD).
    pub fn new(cfg: &ControlConfig, n_symbols: usize, subframe: usize) -> Result<Self, LteError> {
        let used: Vec<Reg> = pcfich_regs(cfg)?
            .into_iter()
            .chain(phich_regs(cfg, subframe)?)
            .collect();
        let mut regs: Vec<Reg> = control_regs(cfg, n_symbols)?
            .into_iter()
            .flatten()
            .filter(|r| !used.contains(r))
            .collect();
        regs.sort_by_key(|r| (r.k0, r.l));
        let m_quad = regs.len();
        let perm: Vec<usize> = subblock_interleaver_pattern(m_quad)
            .into_iter()
            .flatten()
            .collect();
        let shift = cfg.cell_id as usize;
        let quad_of_reg = (0..m_quad).map(|m| perm[(m + shift) % m_quad]).collect();
        Ok(Self {
            n_cce: m_quad / 9,
            regs,
            quad_of_reg,
        })
    }

    /// Quadruplets `M_quad = N_REG`.
    pub fn m_quad(&self) -> usize {
        self.regs.len()
    }
}

/// Scrambling `c_init` of subframe `subframe` (§6.8.2, `floor(n_s / 2) = subframe`).
pub fn pdcch_c_init(cell_id: u16, subframe: usize) -> u32 {
    ((subframe as u32) << 9) + u32::from(cell_id)
}

/// One PDCCH to transmit: its first CCE and its `72 L` coded bits.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PdcchTx {
    /// First CCE `n_CCE`.
    pub first_cce: usize,
    /// Rate-matched DCI bits (a multiple of 72).
    pub bits: Vec<u8>,
}

/// Writes the PDCCHs into the per-port grids of subframe `subframe` (unused CCEs stay
/// `<NIL>`, zero power).
pub fn map_pdcch(
    grids: &mut [SubframeGrid],
    cfg: &ControlConfig,
    layout: &PdcchLayout,
    subframe: usize,
    pdcchs: &[PdcchTx],
) -> Result<(), LteError> {
    super::check_subframe(subframe)?;
    if grids.len() != cfg.n_ports {
        return Err(LteError::BadLength {
            field: "grids (ports)",
            got: grids.len(),
            expected: cfg.n_ports,
        });
    }
    let total = 8 * layout.m_quad();
    let mut block: Vec<Option<u8>> = vec![None; total];
    for p in pdcchs {
        let start = p.first_cce * CCE_BITS;
        if p.bits.is_empty()
            || !p.bits.len().is_multiple_of(CCE_BITS)
            || start + p.bits.len() > 9 * 8 * layout.n_cce
        {
            return Err(invalid(
                "PDCCH CCEs",
                format!("{} + {} bits", p.first_cce, p.bits.len()),
                "whole CCEs inside N_CCE",
            ));
        }
        for (i, &b) in p.bits.iter().enumerate() {
            if block[start + i].replace(b & 1).is_some() {
                return Err(invalid("first_cce", p.first_cce, "PDCCHs on disjoint CCEs"));
            }
        }
    }
    let c = gold_sequence(pdcch_c_init(cfg.cell_id, subframe), total);
    let zero = Complex32::new(0.0, 0.0);
    let d: Vec<Complex32> = block
        .chunks_exact(2)
        .zip(c.chunks_exact(2))
        .map(|(b, c)| match (b[0], b[1]) {
            (Some(b0), Some(b1)) => qpsk(&[b0 ^ c[0], b1 ^ c[1]])[0],
            _ => zero,
        })
        .collect();
    let y = precode(&d, cfg.n_ports)?;
    for (m, reg) in layout.regs.iter().enumerate() {
        let q = layout.quad_of_reg[m];
        for (grid, yp) in grids.iter_mut().zip(&y) {
            for (j, &k) in reg.res.iter().enumerate() {
                grid[reg.l][k] = yp[4 * q + j];
            }
        }
    }
    Ok(())
}

/// The `8 M_quad` descrambled soft bits of the control region (positive = 0), in CCE order.
pub fn pdcch_soft_bits(
    grid: &[Vec<Complex32>],
    ch: &SubframeChannel,
    cfg: &ControlConfig,
    layout: &PdcchLayout,
    subframe: usize,
) -> Result<Vec<f32>, LteError> {
    super::check_subframe(subframe)?;
    super::check_grid(grid, cfg)?;
    let r = gather_quadruplets(grid, &layout.regs)?;
    let ks: Vec<usize> = layout.regs.iter().flat_map(|g| g.res).collect();
    let e = equalize(&r, &ks, ch, cfg.n_ports)?;
    let soft_reg = demodulate_soft(&e.symbols, &e.snr, Modulation::Qpsk)?;
    let total = 8 * layout.m_quad();
    let mut soft = vec![0.0f32; total];
    for (m, &q) in layout.quad_of_reg.iter().enumerate() {
        soft[8 * q..8 * q + 8].copy_from_slice(&soft_reg[8 * m..8 * m + 8]);
    }
    let c = gold_sequence(pdcch_c_init(cfg.cell_id, subframe), total);
    for (s, &ci) in soft.iter_mut().zip(&c) {
        if ci == 1 {
            *s = -*s;
        }
    }
    Ok(soft)
}

/// A PDCCH candidate: first CCE and aggregation level.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Candidate {
    /// First CCE.
    pub first_cce: usize,
    /// Aggregation level `L` (CCEs).
    pub level: usize,
}

/// The distinct candidates of the common search space for `n_cce` CCEs (TS 36.213 §9.1.1).
pub fn common_search_space(n_cce: usize) -> Vec<Candidate> {
    let mut out = Vec::new();
    for (level, m_count) in [(4usize, 4usize), (8, 2)] {
        let slots = n_cce / level;
        if slots == 0 {
            continue;
        }
        for m in 0..m_count {
            let c = Candidate {
                first_cce: level * (m % slots),
                level,
            };
            if !out.contains(&c) {
                out.push(c);
            }
        }
    }
    out
}

/// The soft bits of one candidate out of [`pdcch_soft_bits`].
pub fn candidate_bits(soft: &[f32], c: Candidate) -> Result<&[f32], LteError> {
    let (a, b) = (c.first_cce * CCE_BITS, (c.first_cce + c.level) * CCE_BITS);
    soft.get(a..b).ok_or(invalid(
        "candidate",
        format!("{c:?}"),
        "CCEs inside the control region",
    ))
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
            frame: super::super::FrameStructure::Fdd,
        }
    }

    #[test]
    fn cce_counts() {
        // 6 RB, 4 symbols, one port: 66 REGs - 4 PCFICH - 3 PHICH = 59 -> 6 CCEs.
        let l = PdcchLayout::new(&cfg(6, 1), 4, 0).unwrap();
        assert_eq!((l.m_quad(), l.n_cce), (59, 6));
        // 50 RB, 2 symbols, 2 ports: 100 + 150 - 4 - 21 = 225 -> 25 CCEs.
        let l = PdcchLayout::new(&cfg(50, 2), 2, 0).unwrap();
        assert_eq!((l.m_quad(), l.n_cce), (225, 25));
        let mut q = l.quad_of_reg.clone();
        q.sort_unstable();
        assert_eq!(q, (0..225).collect::<Vec<_>>());
        // Mapping order: k' outer, l' inner.
        assert!(
            l.regs
                .windows(2)
                .all(|w| (w[0].k0, w[0].l) < (w[1].k0, w[1].l))
        );
    }

    #[test]
    fn search_space() {
        let s = common_search_space(25);
        assert_eq!(s.len(), 6);
        assert_eq!(
            s[3],
            Candidate {
                first_cce: 12,
                level: 4
            }
        );
        assert_eq!(
            s[5],
            Candidate {
                first_cce: 8,
                level: 8
            }
        );
        assert_eq!(
            common_search_space(6),
            vec![Candidate {
                first_cce: 0,
                level: 4
            }]
        );
        assert!(common_search_space(3).is_empty());
        assert!(
            candidate_bits(
                &[0.0; 72 * 6],
                Candidate {
                    first_cce: 4,
                    level: 4
                }
            )
            .is_err()
        );
    }
}
