//! DL-SCH transport channel processing (TS 36.212 §5.3.2): CRC-24A, code block segmentation
//! with CRC-24B, turbo coding, rate matching and code block concatenation, in both directions.
//!
//! # Layout
//! One stage per file, in transmit order:
//! - [`segmentation`]: code block segmentation and CRC-24B (§5.1.2), and concatenation back.
//! - [`qpp`]: the QPP turbo interleaver with Table 5.1.3-3 (§5.1.3.2.3).
//! - [`turbo`]: the PCCC encoder with trellis termination (§5.1.3.2).
//! - [`turbo_decoder`]: scaled max-log-MAP iterative decoder with CRC early stop.
//! - [`rate_match`]: sub-block interleaver, circular buffer and bit selection (§5.1.4.1).
//! - [`tbs`]: MCS -> (`Q_m`, `I_TBS`) and the transport block size table (TS 36.213 §7.1.7).
//!
//! This module chains them: transport block CRC attachment (§5.3.2.1, CRC-24A), segmentation,
//! encoding, rate matching of each block to its `E` bits and code block concatenation
//! (§5.1.5) give the `G` coded bits of a PDSCH codeword before scrambling.
//!
//! # Example
//! ```
//! use cellnav_lte::dlsch::{DlschConfig, decode_transport_block, encode_transport_block, tbs};
//!
//! let tbs_bits = tbs::transport_block_size(9, 6).unwrap(); // 936 bits
//! let cfg = DlschConfig { tbs_bits, g_bits: 2400, qm: 2, n_layers: 1, rv: 0, n_soft_bits: None };
//! let tb: Vec<u8> = (0..tbs_bits).map(|i| (i % 3 == 0) as u8).collect();
//! let coded = encode_transport_block(&tb, &cfg).unwrap();
//! // Noiseless BPSK-like LLRs: positive means bit 0.
//! let llr: Vec<f32> = coded.iter().map(|&b| if b == 0 { 1.0 } else { -1.0 }).collect();
//! let out = decode_transport_block(&llr, &cfg, 8).unwrap();
//! assert!(out.crc_ok);
//! assert_eq!(out.tb_bits, tb);
//! ```

pub mod qpp;
pub mod rate_match;
pub mod segmentation;
pub mod tbs;
mod tbs_table;
pub mod turbo;
pub mod turbo_decoder;

use crate::error::{LteError, invalid};
use cellnav_dsp::crc::{CRC24A_LTE, CRC24B_LTE};
use rate_match::{TurboRateMatcher, code_block_e, n_ir_bits};
use segmentation::{Segmentation, desegment, segment};
use turbo::turbo_encode;
use turbo_decoder::TurboDecoder;

/// Transport block CRC length (CRC-24A, TS 36.212 §5.3.2.1).
pub const TB_CRC_BITS: usize = 24;

/// Parameters of one DL-SCH transport block on one PDSCH codeword.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DlschConfig {
    /// Transport block size `A` in bits (TS 36.213 Table 7.1.7.2.1-1 for a real PDSCH).
    pub tbs_bits: usize,
    /// Coded bits `G` available on the PDSCH for this transport block.
    pub g_bits: usize,
    /// Modulation order `Q_m`: 2 (QPSK), 4 (16QAM) or 6 (64QAM).
    pub qm: usize,
    /// `N_L` of §5.1.4.1.2: 1 for a single port, 2 for transmit diversity, else the layers.
    pub n_layers: usize,
    /// Redundancy version 0..=3.
    pub rv: u8,
    /// UE soft channel bits `N_soft` (TS 36.306); `None` gives `N_cb = K_w` (the whole
    /// circular buffer). With `Some`, `N_IR` follows [`rate_match::n_ir_bits`].
    pub n_soft_bits: Option<usize>,
}

impl DlschConfig {
    fn validate(&self) -> Result<(), LteError> {
        if self.tbs_bits == 0 {
            return Err(invalid(
                "tbs_bits",
                0,
                "a transport block of at least one bit",
            ));
        }
        if ![2, 4, 6].contains(&self.qm) {
            return Err(invalid("qm", self.qm, "modulation order 2, 4 or 6"));
        }
        if !(1..=4).contains(&self.n_layers) {
            return Err(invalid("n_layers", self.n_layers, "N_L of 1..=4"));
        }
        if self.rv > 3 {
            return Err(invalid("rv", self.rv, "redundancy version 0..=3"));
        }
        let unit = self.qm * self.n_layers;
        if self.g_bits == 0 || !self.g_bits.is_multiple_of(unit) {
            return Err(invalid(
                "g_bits",
                self.g_bits,
                "a positive multiple of N_L * Q_m",
            ));
        }
        Ok(())
    }

    fn n_ir(&self) -> Option<usize> {
        self.n_soft_bits.map(n_ir_bits)
    }
}

/// Result of decoding one transport block.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DlschDecode {
    /// The `A` decoded transport block bits (also when the CRC fails).
    pub tb_bits: Vec<u8>,
    /// Whether the transport block CRC-24A holds.
    pub crc_ok: bool,
    /// Largest number of turbo iterations any code block needed.
    pub iterations: usize,
}

/// Encodes the transport block `tb_bits` (`cfg.tbs_bits` bits, 0/1) into `cfg.g_bits` coded
/// bits (before scrambling): CRC-24A, segmentation, turbo coding, rate matching and
/// concatenation (TS 36.212 §5.3.2).
pub fn encode_transport_block(tb_bits: &[u8], cfg: &DlschConfig) -> Result<Vec<u8>, LteError> {
    cfg.validate()?;
    if tb_bits.len() != cfg.tbs_bits {
        return Err(LteError::BadLength {
            field: "tb_bits",
            got: tb_bits.len(),
            expected: cfg.tbs_bits,
        });
    }
    if let Some(&bad) = tb_bits.iter().find(|&&b| b > 1) {
        return Err(invalid("tb_bits", bad, "bits 0 or 1"));
    }
    let b = CRC24A_LTE.append_bits(tb_bits);
    let (seg, blocks) = segment(&b)?;
    let mut out = Vec::with_capacity(cfg.g_bits);
    for (r, block) in blocks.iter().enumerate() {
        let [d0, d1, d2] = turbo_encode(block)?;
        let rm = TurboRateMatcher::new(block.len(), seg.block_filler(r), seg.c, cfg.n_ir())?;
        let e = code_block_e(cfg.g_bits, cfg.n_layers, cfg.qm, seg.c, r);
        out.extend(rm.rate_match([&d0, &d1, &d2], e, cfg.rv)?);
    }
    Ok(out)
}

/// Decodes `cfg.g_bits` soft values (LLRs after descrambling, positive = bit 0) into the
/// transport block, with at most `max_iterations` turbo iterations per code block.
pub fn decode_transport_block(
    llr: &[f32],
    cfg: &DlschConfig,
    max_iterations: usize,
) -> Result<DlschDecode, LteError> {
    cfg.validate()?;
    if llr.len() != cfg.g_bits {
        return Err(LteError::BadLength {
            field: "llr",
            got: llr.len(),
            expected: cfg.g_bits,
        });
    }
    if max_iterations == 0 {
        return Err(invalid("max_iterations", 0, "at least 1"));
    }
    if let Some(bad) = llr.iter().find(|v| !v.is_finite()) {
        return Err(invalid("llr", bad, "finite soft values"));
    }
    let seg = Segmentation::new(cfg.tbs_bits + TB_CRC_BITS)?;
    // Filler bits are known zeros, and so are encoder 1's parity bits over them (the encoder
    // stays in state 0 on zero input): they get a reliability above any channel value.
    let max_abs = llr.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    let known_zero = 16.0 * max_abs.max(1.0);
    let block_crc = if seg.c > 1 { &CRC24B_LTE } else { &CRC24A_LTE };
    let mut decoder: Option<TurboDecoder> = None;
    let mut blocks = Vec::with_capacity(seg.c);
    let mut offset = 0;
    let mut iterations = 0;
    let mut all_decided = true;
    for r in 0..seg.c {
        let k = seg.block_size(r);
        let f = seg.block_filler(r);
        let rm = TurboRateMatcher::new(k, f, seg.c, cfg.n_ir())?;
        let e = code_block_e(cfg.g_bits, cfg.n_layers, cfg.qm, seg.c, r);
        let mut streams = vec![0.0f32; 3 * (k + 4)];
        rm.accumulate(&llr[offset..offset + e], cfg.rv, &mut streams)?;
        offset += e;
        let d_len = k + 4;
        streams[..f].fill(known_zero);
        streams[d_len..d_len + f].fill(known_zero);
        let dec = match decoder.take() {
            Some(d) if d.block_size() == k => d,
            _ => TurboDecoder::new(k)?,
        };
        let dec = decoder.insert(dec);
        let (d0, rest) = streams.split_at(d_len);
        let (d1, d2) = rest.split_at(d_len);
        let it = dec.decode([d0, d1, d2], max_iterations, Some(block_crc))?;
        iterations = iterations.max(it);
        all_decided &= dec.undecided_bits() == 0;
        blocks.push(dec.bits().to_vec());
    }
    let (b, _block_crc_ok) = desegment(&seg, &blocks)?;
    // Ties (posterior exactly 0, e.g. erased blocks) read as zeros, which pass any zero-preset
    // CRC: they never count as a decoded block.
    let crc_ok = all_decided && CRC24A_LTE.check_bits(&b);
    let mut tb_bits = b;
    tb_bits.truncate(cfg.tbs_bits);
    Ok(DlschDecode {
        tb_bits,
        crc_ok,
        iterations,
    })
}

#[cfg(test)]
mod tests;
