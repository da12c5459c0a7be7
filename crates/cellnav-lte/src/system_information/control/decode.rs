//! System information from one demodulated subframe: CFI from the PCFICH, the SI-RNTI DCI
//! (formats 1A and 1C) by blind decoding of the common search space, then the PDSCH it
//! schedules through the DL-SCH decoder (`crate::dlsch`) into transport-block bytes (see
//! [`si_schedule`] for what the DCI gives).
//!
//! The subframe grid comes from [`demodulate_subframe`]: FFT windows at the frame timing of
//! [`crate::cell_search::search_cell`] (carrier offset removed), advanced by a quarter of the
//! CP into the prefix as [`crate::pbch_rx`] does; the resulting linear phase is part of the CRS
//! channel estimate.

use super::allocation::{Allocation, distributed_prbs};
use super::dci::{Dci, DciFormat, dci_bits, dci_decode, unpack};
use super::equalizer::{SubframeChannel, estimate_subframe_channel};
use super::modulation::Modulation;
use super::pcfich::{PcfichDecode, decode_pcfich};
use super::pdcch::{Candidate, PdcchLayout, candidate_bits, common_search_space, pdcch_soft_bits};
use super::pdsch::{SlotPrbs, localized, pdsch_soft_bits};
use super::{
    ControlConfig, FrameStructure, SI_RNTI, SubframeGrid, control_symbols, tdd_hypotheses,
};
use crate::cell_search::CellSearchResult;
use crate::cfo::mix;
use crate::dlsch::tbs::transport_block_size;
use crate::dlsch::{DlschConfig, decode_transport_block};
use crate::error::{LteError, invalid};
use crate::frame::{DuplexMode, FrameTiming, SubframeKind, UlDlConfig};
use crate::ofdm::{CyclicPrefix, Ofdm};
use crate::pbch_rx::MibDecode;
use num_complex::Complex32;

/// Demodulates subframe `subframe` (0..=9) of the frame starting at sample `frame_start` into a
/// `2 N_symb x 12 n_rb` grid. A frame start before the buffer uses the next frame's subframe
/// when this one is not inside it.
pub fn demodulate_subframe(
    samples: &[Complex32],
    frame_start: i64,
    fft_size: usize,
    n_rb: usize,
    cp: CyclicPrefix,
    subframe: usize,
) -> Result<SubframeGrid, LteError> {
    demodulate_slots(samples, frame_start, fft_size, n_rb, cp, subframe, 2)
}

/// The first slot only of subframe `subframe` (`N_symb` symbols): enough for the PCFICH and
/// the PDCCH when a recording holds no more.
pub fn demodulate_first_slot(
    samples: &[Complex32],
    frame_start: i64,
    fft_size: usize,
    n_rb: usize,
    cp: CyclicPrefix,
    subframe: usize,
) -> Result<SubframeGrid, LteError> {
    demodulate_slots(samples, frame_start, fft_size, n_rb, cp, subframe, 1)
}

fn demodulate_slots(
    samples: &[Complex32],
    frame_start: i64,
    fft_size: usize,
    n_rb: usize,
    cp: CyclicPrefix,
    subframe: usize,
    n_slots: usize,
) -> Result<SubframeGrid, LteError> {
    super::check_subframe(subframe)?;
    let ofdm = Ofdm::new(fft_size, n_rb, cp)?;
    let timing = FrameTiming::new(fft_size, cp)?;
    let sub_len = timing.subframe_len() as i64;
    let backoff = ofdm.cp_len(1) as i64 / 4;
    let mut start = frame_start + subframe as i64 * sub_len;
    // The first FFT window (symbol 0, after its CP, advanced by `backoff`) must be inside.
    while start + ofdm.cp_len(0) as i64 - backoff < 0 {
        start += timing.frame_len() as i64;
    }
    let end = start + (n_slots * ofdm.slot_len()) as i64 - backoff;
    if end > samples.len() as i64 {
        return Err(LteError::NotEnoughSamples {
            stage: "PDSCH subframe",
            needed: end as usize,
            got: samples.len(),
        });
    }
    let n_symb = cp.symbols_per_slot();
    let mut grid = Vec::with_capacity(n_slots * n_symb);
    for slot in 0..n_slots {
        for l in 0..n_symb {
            let w = (start + (slot * ofdm.slot_len() + ofdm.useful_offset_in_slot(l)) as i64
                - backoff) as usize;
            grid.push(ofdm.demodulate_symbol(&samples[w..w + fft_size])?);
        }
    }
    Ok(grid)
}

/// An SI-RNTI DCI found by blind decoding.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DciFound {
    /// The parsed DCI.
    pub dci: Dci,
    /// Where it was.
    pub candidate: Candidate,
}

/// Blind decoding of the common search space for `rnti`, formats 1A then 1C.
pub fn find_dci(
    grid: &[Vec<Complex32>],
    ch: &SubframeChannel,
    cfg: &ControlConfig,
    cfi: u8,
    subframe: usize,
    rnti: u16,
) -> Result<Option<DciFound>, LteError> {
    let layout = PdcchLayout::new(cfg, control_symbols(cfi, cfg.n_rb)?, subframe)?;
    let soft = pdcch_soft_bits(grid, ch, cfg, &layout, subframe)?;
    for candidate in common_search_space(layout.n_cce) {
        let bits = candidate_bits(&soft, candidate)?;
        for format in [DciFormat::Format1A, DciFormat::Format1C] {
            let a = dci_bits(format, cfg.n_rb, cfg.frame.duplex())?;
            if let Some(payload) = dci_decode(bits, a, rnti)? {
                // A payload whose fields do not parse (format 0 flag) is not this format.
                if let Ok(dci) = unpack(&payload, format, cfg.n_rb, cfg.frame.duplex()) {
                    return Ok(Some(DciFound { dci, candidate }));
                }
            }
        }
    }
    Ok(None)
}

/// The control part of a subframe: CFI and the SI-RNTI DCI.
#[derive(Debug, Clone, PartialEq)]
pub struct SiControl {
    /// PCFICH decode.
    pub pcfich: PcfichDecode,
    /// The SI-RNTI DCI.
    pub dci: DciFound,
}

/// CFI and SI-RNTI DCI of a subframe grid (Err `DciNotFound` when no candidate checks).
pub fn decode_si_control(
    grid: &[Vec<Complex32>],
    cfg: &ControlConfig,
    subframe: usize,
) -> Result<(SiControl, SubframeChannel), LteError> {
    cfg.validate()?;
    let ch = estimate_subframe_channel(grid, cfg, subframe)?;
    let pcfich = decode_pcfich(grid, &ch, cfg, subframe)?;
    let n_cce = PdcchLayout::new(cfg, control_symbols(pcfich.cfi, cfg.n_rb)?, subframe)?.n_cce;
    let dci =
        find_dci(grid, &ch, cfg, pcfich.cfi, subframe, SI_RNTI)?.ok_or(LteError::DciNotFound {
            rnti: SI_RNTI,
            candidates: common_search_space(n_cce).len(),
        })?;
    Ok((SiControl { pcfich, dci }, ch))
}

/// Turbo iterations allowed per code block (the decoder stops early on a good CRC).
pub const MAX_TURBO_ITERATIONS: usize = 8;

/// System information decoded from one subframe.
#[derive(Debug, Clone, PartialEq)]
pub struct SiDecode {
    /// Control format indicator.
    pub cfi: u8,
    /// The PCFICH decode (with its confidence).
    pub pcfich: PcfichDecode,
    /// The SI-RNTI DCI and its PDCCH candidate.
    pub dci: DciFound,
    /// The virtual resource blocks of the PDSCH.
    pub allocation: Allocation,
    /// Their physical resource blocks in slots 0 and 1.
    pub prbs: SlotPrbs,
    /// Transport block size in bits.
    pub tbs_bits: usize,
    /// The transport block, MSB first per byte (`tbs_bits` is a multiple of 8 for every TBS of
    /// TS 36.213 Table 7.1.7.2.1-1 and Table 7.1.7.2.3-1).
    pub tb_bytes: Vec<u8>,
    /// Whether the CRC-24A of the transport block holds.
    pub crc_ok: bool,
}

/// What an SI-RNTI DCI schedules on the PDSCH.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SiSchedule {
    /// The virtual resource blocks.
    pub allocation: Allocation,
    /// Their physical resource blocks in slots 0 and 1.
    pub prbs: SlotPrbs,
    /// Transport block size in bits.
    pub tbs_bits: usize,
    /// Redundancy versions to try, in order.
    pub rvs: Vec<u8>,
}

/// The PDSCH a DCI gives for SI-RNTI (TS 36.213 §7.1.6.3, §7.1.7: QPSK; format 1A:
/// `I_TBS = I_MCS` in column `N_PRB^1A`, localized or distributed, the gap of a distributed
/// allocation on 50 RB or more in the NDI bit; format 1C: distributed, TBS of Table
/// 7.1.7.2.3-1). Format 1C carries no RV: the RV of SI messages follows the SFN and the SI
/// window (TS 36.321 §5.3.1), which a single subframe does not tell, so all four are tried.
pub fn si_schedule(dci: &Dci, n_rb: usize) -> Result<SiSchedule, LteError> {
    let distributed = |a: Allocation, gap2: bool| -> Result<SlotPrbs, LteError> {
        let vrbs: Vec<usize> = (a.start..a.start + a.length).collect();
        distributed_prbs(&vrbs, n_rb, gap2)
    };
    match dci {
        Dci::Format1A(d) => {
            let allocation = d.allocation(n_rb)?;
            let prbs = if d.distributed {
                distributed(allocation, n_rb >= 50 && d.ndi)?
            } else {
                let v: Vec<usize> =
                    (allocation.start..allocation.start + allocation.length).collect();
                localized(&v)
            };
            Ok(SiSchedule {
                allocation,
                prbs,
                tbs_bits: transport_block_size(usize::from(d.mcs), d.n_prb_1a())?,
                rvs: vec![d.rv],
            })
        }
        Dci::Format1C(d) => {
            let allocation = d.allocation(n_rb)?;
            Ok(SiSchedule {
                allocation,
                prbs: distributed(allocation, d.gap2)?,
                tbs_bits: d.tbs_bits(),
                rvs: vec![0, 2, 3, 1],
            })
        }
    }
}

/// Decodes CFI, the SI-RNTI DCI and the PDSCH it schedules from a demodulated subframe grid
/// (`2 N_symb` symbols, carrier offset removed).
pub fn decode_system_information(
    grid: &[Vec<Complex32>],
    cfg: &ControlConfig,
    subframe: usize,
) -> Result<SiDecode, LteError> {
    check_inputs(grid, cfg, subframe)?;
    super::check_grid_slots(grid, cfg, false)?;
    let (ctl, ch) = decode_si_control(grid, cfg, subframe)?;
    let cfi = ctl.pcfich.cfi;
    let sched = si_schedule(&ctl.dci.dci, cfg.n_rb)?;
    let llr = pdsch_soft_bits(
        grid,
        &ch,
        cfg,
        cfi,
        subframe,
        &sched.prbs,
        SI_RNTI,
        Modulation::Qpsk,
    )?;
    let mut best = None;
    for &rv in &sched.rvs {
        let dl = DlschConfig {
            tbs_bits: sched.tbs_bits,
            g_bits: llr.len(),
            qm: 2,
            n_layers: if cfg.n_ports == 1 { 1 } else { 2 },
            rv,
            n_soft_bits: None,
        };
        let tb = decode_transport_block(&llr, &dl, MAX_TURBO_ITERATIONS)?;
        let ok = tb.crc_ok;
        if best.is_none() || ok {
            best = Some(tb);
        }
        if ok {
            break;
        }
    }
    let tb = best.ok_or(invalid("rvs", "none", "at least one redundancy version"))?;
    Ok(SiDecode {
        cfi,
        pcfich: ctl.pcfich,
        dci: ctl.dci,
        allocation: sched.allocation,
        prbs: sched.prbs,
        tbs_bits: sched.tbs_bits,
        tb_bytes: bits_to_bytes(&tb.tb_bits),
        crc_ok: tb.crc_ok,
    })
}

/// Every system-information transport block of a buffer: removes the carrier offset of
/// `cell`, demodulates each subframe whose 1 ms lies in the buffer (frame timing of `cell`) and
/// runs [`decode_system_information`] on it. Subframes without an SI-RNTI DCI (or whose
/// decoding fails) are skipped; bad parameters are an `Err`.
pub fn find_system_information(
    samples: &[Complex32],
    fft_size: usize,
    cell: &CellSearchResult,
    mib: &MibDecode,
) -> Result<Vec<(usize, SiDecode)>, LteError> {
    find_system_information_in(samples, fft_size, cell, mib, None, |_| true)
}

/// [`find_system_information`] on the subframes (0..=9 in the frame) `wanted` accepts only:
/// SIB1 is only ever in subframe 5 (TS 36.331 §5.2.1.2), so until it is known the other nine
/// need no PDCCH search. Each subframe is mixed on its own (the carrier offset's phase restarts
/// per subframe, which the CRS channel estimates absorb).
///
/// A TDD cell's uplink-downlink configuration `ul_dl` (SIB1's `tdd-Config`) says which
/// subframes are downlink and how many PHICH groups each holds; without it only subframes 0
/// and 5 (downlink in every configuration) are decoded, under each PHICH hypothesis of
/// [`tdd_hypotheses`] until a DCI's CRC checks. Special subframes (DwPTS) are not decoded.
pub fn find_system_information_in(
    samples: &[Complex32],
    fft_size: usize,
    cell: &CellSearchResult,
    mib: &MibDecode,
    ul_dl: Option<UlDlConfig>,
    wanted: impl Fn(usize) -> bool,
) -> Result<Vec<(usize, SiDecode)>, LteError> {
    let base = ControlConfig {
        cell_id: cell.cell_id,
        n_rb: mib.mib.bandwidth.n_rb(),
        n_ports: mib.n_ports,
        cp: cell.cp,
        phich_duration: mib.mib.phich_duration,
        phich_resource: mib.mib.phich_resource,
        frame: FrameStructure::Fdd,
    };
    base.validate()?;
    // The frame structures to try in a subframe (none: not a downlink subframe).
    let structures = |subframe: usize| -> Vec<FrameStructure> {
        match (cell.duplex, ul_dl) {
            (DuplexMode::Fdd, _) => vec![FrameStructure::Fdd],
            (DuplexMode::Tdd, Some(c)) => {
                if c.subframe_kind(subframe) == SubframeKind::Downlink {
                    vec![FrameStructure::Tdd(c)]
                } else {
                    Vec::new()
                }
            }
            (DuplexMode::Tdd, None) if subframe == 0 || subframe == 5 => tdd_hypotheses(subframe)
                .into_iter()
                .map(FrameStructure::Tdd)
                .collect(),
            (DuplexMode::Tdd, None) => Vec::new(),
        }
    };
    let timing = FrameTiming::new(fft_size, cell.cp)?;
    let fs = fft_size as f64 * crate::ofdm::SUBCARRIER_SPACING_HZ;
    let sub_len = timing.subframe_len() as i64;
    let mut start = cell.frame_start.rem_euclid(timing.frame_len() as i64);
    // Back to the earliest subframe boundary inside the buffer.
    start %= sub_len;
    let mut out = Vec::new();
    while start + sub_len <= samples.len() as i64 {
        let subframe =
            ((start - cell.frame_start).rem_euclid(timing.frame_len() as i64) / sub_len) as usize;
        let tries = if wanted(subframe) {
            structures(subframe)
        } else {
            Vec::new()
        };
        if !tries.is_empty() {
            // This subframe and a quarter of the one before (the FFT windows' backoff).
            let a = (start - sub_len / 4).max(0);
            let y = mix(
                &samples[a as usize..(start + sub_len) as usize],
                -cell.cfo_hz,
                fs,
            );
            let frame_start = start - a - subframe as i64 * sub_len;
            if let Ok(grid) =
                demodulate_subframe(&y, frame_start, fft_size, base.n_rb, base.cp, subframe)
                && let Some(si) = tries.into_iter().find_map(|frame| {
                    decode_system_information(&grid, &ControlConfig { frame, ..base }, subframe)
                        .ok()
                })
            {
                out.push((subframe, si));
            }
        }
        start += sub_len;
    }
    Ok(out)
}

/// Packs bits MSB first (a final partial byte is zero-padded).
pub fn bits_to_bytes(bits: &[u8]) -> Vec<u8> {
    bits.chunks(8)
        .map(|c| {
            c.iter()
                .enumerate()
                .fold(0u8, |a, (i, &b)| a | ((b & 1) << (7 - i)))
        })
        .collect()
}

/// Checks that a grid was built for the configuration (used by callers before decoding).
pub fn check_inputs(
    grid: &[Vec<Complex32>],
    cfg: &ControlConfig,
    subframe: usize,
) -> Result<(), LteError> {
    cfg.validate()?;
    super::check_subframe(subframe)?;
    super::check_grid(grid, cfg)?;
    if grid
        .iter()
        .flatten()
        .any(|v| !v.re.is_finite() || !v.im.is_finite())
    {
        return Err(invalid("grid", "non-finite value", "finite samples"));
    }
    Ok(())
}
