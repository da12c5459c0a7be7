//! Physical control format indicator channel (TS 36.211 §6.7; TS 36.212 §5.3.4).
//!
//! Transmit: CFI -> 32-bit code word (TS 36.212 Table 5.3.4-1) -> scrambling with
//! `c_init = (floor(n_s / 2) + 1)(2 N_ID^cell + 1) 2^9 + N_ID^cell` (§6.7.1) -> QPSK (16
//! symbols) -> transmit diversity for 2/4 ports (§6.7.3) -> four quadruplets on four REGs of
//! symbol 0 (§6.7.4): quadruplet `i` on the REG whose representative subcarrier is
//! `k_bar + floor(i N_RB / 2) N_sc^RB / 2` (mod `N_RB N_sc^RB`), `k_bar = (N_sc^RB / 2)
//! (N_ID^cell mod 2 N_RB)`.
//! Receive: equalise, soft-demap, descramble, correlate with the three code words.

use super::equalizer::{SubframeChannel, equalize};
use super::reg::{Reg, gather_quadruplets, put_quadruplets, symbol_regs};
use super::{ControlConfig, SubframeGrid};
use crate::error::{LteError, invalid};
use crate::gold::gold_sequence;
use crate::pbch::{qpsk, qpsk_soft};
use crate::transmit_diversity::precode;

/// Bits of the CFI code word.
pub const CFI_BITS: usize = 32;

/// The CFI code word `<b0 .. b31>` for CFI 1..=3 (TS 36.212 Table 5.3.4-1): the 3-bit patterns
/// `011`, `101`, `110` repeated and cut to 32 bits.
pub fn cfi_codeword(cfi: u8) -> Result<[u8; CFI_BITS], LteError> {
    let pattern: [u8; 3] = match cfi {
        1 => [0, 1, 1],
        2 => [1, 0, 1],
        3 => [1, 1, 0],
        _ => return Err(invalid("cfi", cfi, "1..=3")),
    };
    Ok(std::array::from_fn(|i| pattern[i % 3]))
}

/// Scrambling `c_init` of subframe `subframe` (§6.7.1, `n_s = 2 subframe`).
pub fn pcfich_c_init(cell_id: u16, subframe: usize) -> u32 {
    let n = u32::from(cell_id);
    (subframe as u32 + 1) * (2 * n + 1) * (1 << 9) + n
}

/// The four REGs of the PCFICH in quadruplet order (§6.7.4).
pub fn pcfich_regs(cfg: &ControlConfig) -> Result<[Reg; 4], LteError> {
    let regs = symbol_regs(cfg, 0)?;
    let n_sc = cfg.n_subcarriers();
    let k_bar = 6 * (cfg.cell_id as usize % (2 * cfg.n_rb));
    let mut out = [regs[0]; 4];
    for (i, o) in out.iter_mut().enumerate() {
        let k = (k_bar + (i * cfg.n_rb / 2) * 6) % n_sc;
        *o = *regs
            .iter()
            .find(|r| r.k0 == k)
            .ok_or(invalid("PCFICH k", k, "a REG of symbol 0"))?;
    }
    Ok(out)
}

/// Writes the PCFICH of `cfi` into the per-port grids of subframe `subframe`.
pub fn map_pcfich(
    grids: &mut [SubframeGrid],
    cfg: &ControlConfig,
    cfi: u8,
    subframe: usize,
) -> Result<(), LteError> {
    super::check_subframe(subframe)?;
    if grids.len() != cfg.n_ports {
        return Err(LteError::BadLength {
            field: "grids (ports)",
            got: grids.len(),
            expected: cfg.n_ports,
        });
    }
    let c = gold_sequence(pcfich_c_init(cfg.cell_id, subframe), CFI_BITS);
    let b: Vec<u8> = cfi_codeword(cfi)?
        .iter()
        .zip(&c)
        .map(|(a, b)| a ^ b)
        .collect();
    let y = precode(&qpsk(&b), cfg.n_ports)?;
    put_quadruplets(grids, &pcfich_regs(cfg)?, &y)
}

/// A decoded CFI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PcfichDecode {
    /// The control format indicator (1..=3).
    pub cfi: u8,
    /// Normalised correlation of the soft bits with the chosen code word, `sum LLR (1 - 2 b) /
    /// sum |LLR|` (1 for a noiseless match, about 0 for noise).
    pub correlation: f32,
    /// The same correlation minus that of the runner-up code word (the confidence margin).
    pub margin: f32,
}

/// Decodes the PCFICH of a received subframe grid with the subframe's channel estimate.
pub fn decode_pcfich(
    grid: &[Vec<num_complex::Complex32>],
    ch: &SubframeChannel,
    cfg: &ControlConfig,
    subframe: usize,
) -> Result<PcfichDecode, LteError> {
    super::check_subframe(subframe)?;
    super::check_grid(grid, cfg)?;
    let regs = pcfich_regs(cfg)?;
    let r = gather_quadruplets(grid, &regs)?;
    let ks: Vec<usize> = regs.iter().flat_map(|g| g.res).collect();
    let e = equalize(&r, &ks, ch, cfg.n_ports)?;
    let soft: Vec<f32> = qpsk_soft(&e.symbols)
        .iter()
        .enumerate()
        .map(|(i, s)| s * e.snr[i / 2])
        .collect();
    let c = gold_sequence(pcfich_c_init(cfg.cell_id, subframe), CFI_BITS);
    let llr: Vec<f32> = soft
        .iter()
        .zip(&c)
        .map(|(s, &ci)| if ci == 1 { -s } else { *s })
        .collect();
    let total = llr
        .iter()
        .map(|v| v.abs())
        .sum::<f32>()
        .max(f32::MIN_POSITIVE);
    let mut scores = Vec::with_capacity(3);
    for cfi in 1..=3u8 {
        let w = cfi_codeword(cfi)?;
        let s: f32 = llr
            .iter()
            .zip(w)
            .map(|(l, b)| l * (1.0 - 2.0 * f32::from(b)))
            .sum();
        scores.push((cfi, s / total));
    }
    scores.sort_by(|a, b| b.1.total_cmp(&a.1));
    Ok(PcfichDecode {
        cfi: scores[0].0,
        correlation: scores[0].1,
        margin: scores[0].1 - scores[1].1,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mib::{PhichDuration, PhichResource};
    use crate::ofdm::CyclicPrefix;

    #[test]
    fn code_words_of_table_5_3_4_1() {
        let w1 = cfi_codeword(1).unwrap();
        assert_eq!(&w1[..6], &[0, 1, 1, 0, 1, 1]);
        assert_eq!(&w1[30..], &[0, 1]);
        assert_eq!(&cfi_codeword(2).unwrap()[29..], &[1, 1, 0]);
        assert_eq!(&cfi_codeword(3).unwrap()[30..], &[1, 1]);
        assert!(cfi_codeword(4).is_err());
        assert_eq!(pcfich_c_init(150, 0), 301 * 512 + 150);
    }

    #[test]
    fn reg_positions_of_6_7_4() {
        let cfg = ControlConfig {
            cell_id: 150,
            n_rb: 50,
            n_ports: 2,
            cp: CyclicPrefix::Normal,
            phich_duration: PhichDuration::Normal,
            phich_resource: PhichResource::One,
            frame: super::super::FrameStructure::Fdd,
        };
        // k_bar = 6 (150 mod 100) = 300; steps of floor(i 50 / 2) 6 = 150 i.
        let k: Vec<usize> = pcfich_regs(&cfg).unwrap().iter().map(|r| r.k0).collect();
        assert_eq!(k, [300, 450, 0, 150]);
        let small = ControlConfig {
            cell_id: 1,
            n_rb: 6,
            ..cfg
        };
        let k: Vec<usize> = pcfich_regs(&small).unwrap().iter().map(|r| r.k0).collect();
        assert_eq!(k, [6, 24, 42, 60]);
    }
}
