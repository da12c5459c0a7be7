//! System information broadcast by the simulated eNodeB (chapter Section 6.2.2): SIB1 and the
//! SystemInformation message carrying SIB4 (the intra-frequency neighbour PCIs), each as a
//! PCFICH (CFI), an SI-RNTI PDCCH with DCI format 1A in the common search space and the PDSCH
//! it schedules, added to a frame of [`crate::transmitter::build_frame`] (FDD, or TDD in the
//! transmitter's configuration 1 frame, which SIB1's `tdd-Config` must announce).
//!
//! Schedule (TS 36.331 §5.2.1.2, §5.2.3):
//! - SIB1 in subframe 5 of every even SFN, redundancy version `RV = ceil(3 k / 2) mod 4`,
//!   `k = (SFN / 2) mod 4` (TS 36.321 §5.3.1).
//! - The SI message with SIB4 in its SI window (from SIB1: `x = (n - 1) w`, frames with
//!   `SFN mod T = floor(x / 10)`, from subframe `x mod 10`), once per period, in the first
//!   subframe of the window that is not SIB1's; `RV = ceil(3 k / 2) mod 4` with `k` the
//!   subframe's index in the window mod 4 (a single transmission at RV 2 or 3 lacks most
//!   systematic bits, so the first subframe of the window, RV 0, is the one that counts).
//! - TBS (TS 36.213 §7.1.7.2.1): `I_TBS = I_MCS`, the `N_PRB^1A` = 2 or 3 column (DCI 1A TPC
//!   LSB), the smaller that holds the message; QPSK (TS 36.213 §7.1.7.1 for SI-RNTI). The
//!   localized allocation from RB 0 is the smallest whose code rate `(TBS + 24) / G` stays at
//!   most [`MAX_CODE_RATE`].
//! - PDCCH: aggregation level 8 when the control region has 8 CCEs, else 4, on CCE 0.
//!
//! The control region (all of it but the CRS) is cleared before mapping; PHICH REGs stay empty.
//! Simplification: the first SI message should also carry SIB2 (TS 36.331 §6.3.1); the
//! simulated one carries SIB4 alone (a navigation receiver needs nothing from SIB2).

use crate::control::allocation::riv_encode;
use crate::control::dci::{Dci, Dci1A, dci_encode, pack};
use crate::control::modulation::Modulation;
use crate::control::pcfich::map_pcfich;
use crate::control::pdcch::{PdcchLayout, PdcchTx, map_pdcch};
use crate::control::pdsch::{SlotPrbs, localized, map_pdsch, pdsch_g_bits};
use crate::control::{ControlConfig, FrameStructure, SI_RNTI, SubframeGrid, control_symbols};
use crate::crs::is_crs_re;
use crate::dlsch::tbs::transport_block_size;
use crate::dlsch::{DlschConfig, encode_transport_block};
use crate::error::{LteError, invalid};
use crate::frame::{DuplexMode, SubframeKind, UlDlConfig};
use crate::transmitter::{CellConfig, FrameGrid, build_frame};
use cellnav_rrc::{
    BcchDlSchMessage, PlmnIdentity, PlmnInfo, SchedulingInfo, Sib1, Sib4, SibType, SibTypeAndInfo,
    SystemInformation,
};
use num_complex::Complex32;

/// Largest code rate the allocation is sized for. SI is sized for the cell edge (the Amarisoft
/// capture `signal.1.92M.amar.dat` sends SIB1 at `(144 + 24) / 1080` = 0.16 on all 6 PRB), so
/// 1/3 (the mother code rate); where even the whole band gives more, up to the 0.930 beyond
/// which TS 36.213 §7.1.7 lets a UE skip the PDSCH.
pub const MAX_CODE_RATE: f64 = 1.0 / 3.0;

/// What an eNodeB broadcasts besides the MIB.
#[derive(Debug, Clone, PartialEq)]
pub struct SiBroadcast {
    /// SystemInformationBlockType1 (its schedulingInfoList places SIB4).
    pub sib1: Sib1,
    /// SIB4 (intra-frequency neighbours), sent in the SI window SIB1 gives it; `None`: SIB1
    /// only.
    pub sib4: Option<Sib4>,
    /// `I_MCS` of the DCI 1A (0..=26; `I_TBS = I_MCS`, QPSK for SI-RNTI).
    pub mcs: u8,
    /// Control format indicator (1..=3) of the SI subframes.
    pub cfi: u8,
}

impl SiBroadcast {
    /// A compact SIB1 (PLMN `mcc`-`mnc`, `tac`, 28-bit `cell_identity`, band 7, SI window 5 ms,
    /// one SI message every 8 frames with SIB4) and a SIB4 listing `neighbour_pcis` (none:
    /// no SIB4), at MCS 2 and CFI 3.
    pub fn new(
        mcc: [u8; 3],
        mnc: &[u8],
        tac: u16,
        cell_identity: u32,
        neighbour_pcis: &[u16],
    ) -> Self {
        let sib1 = Sib1 {
            plmns: vec![PlmnInfo {
                identity: PlmnIdentity {
                    mcc: Some(mcc),
                    mnc: mnc.to_vec(),
                },
                reserved_for_operator_use: false,
            }],
            tac,
            cell_identity,
            cell_barred: false,
            intra_freq_reselection_allowed: true,
            csg_indication: false,
            csg_identity: None,
            q_rx_lev_min: -64,
            q_rx_lev_min_offset: None,
            p_max_dbm: None,
            freq_band: 7,
            scheduling: vec![SchedulingInfo {
                periodicity_rf: 8,
                sib_types: vec![SibType::Sib(4)],
            }],
            tdd_config: None,
            si_window_ms: 5,
            system_info_value_tag: 0,
            non_critical_extension: None,
        };
        let sib4 = (!neighbour_pcis.is_empty()).then(|| Sib4 {
            neighbours: neighbour_pcis
                .iter()
                .map(|&p| cellnav_rrc::NeighbourCell {
                    phys_cell_id: p,
                    q_offset_cell_db: 0,
                    extensions: Default::default(),
                })
                .collect(),
            black_cells: Vec::new(),
            csg_phys_cell_id_range: None,
            extensions: Default::default(),
        });
        Self {
            sib1,
            sib4,
            mcs: 2,
            cfi: 3,
        }
    }
}

/// Which message a subframe carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SiMessageKind {
    /// SystemInformationBlockType1.
    Sib1,
    /// The SystemInformation message with SIB4.
    Sib4,
}

/// One SI transmission of a frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SiTransmission {
    /// Subframe (0..=9).
    pub subframe: usize,
    /// The message.
    pub kind: SiMessageKind,
    /// Transport block size, bits.
    pub tbs_bits: usize,
    /// Resource blocks of the localized allocation (from RB 0).
    pub n_prb: usize,
    /// Redundancy version.
    pub rv: u8,
}

fn rrc(e: cellnav_rrc::RrcError) -> LteError {
    LteError::Rrc(e.to_string())
}

/// `ceil(3 k / 2) mod 4` (TS 36.321 §5.3.1).
fn rv_of(k: usize) -> u8 {
    ((3 * k).div_ceil(2) % 4) as u8
}

/// The subframe (0..=9) of frame `sfn` that carries the SI message with SIB4, if any.
pub fn sib4_subframe(sib1: &Sib1, sfn: u16) -> Option<(usize, u8)> {
    let loc = sib1.sib4_location()?;
    let t = u32::from(loc.periodicity_rf.max(1));
    for j in 0..usize::from(loc.window_ms) {
        let abs = usize::from(loc.window_start_subframe) + j;
        let (frame_off, sf) = ((abs / 10) as u32, abs % 10);
        // This frame must be `frame_off` frames after a window-opening frame.
        let start = (u32::from(sfn) + 1024 - frame_off) % 1024;
        if start % t != u32::from(loc.window_start_sfn_mod_t) {
            continue;
        }
        if sf == 5 && sfn.is_multiple_of(2) {
            continue;
        }
        return Some((sf, rv_of(j % 4)));
    }
    None
}

/// [`build_frame`] plus the system information of `si` due in frame `sfn`.
pub fn build_frame_with_si(
    cfg: &CellConfig,
    si: &SiBroadcast,
    sfn: u16,
) -> Result<(FrameGrid, Vec<SiTransmission>), LteError> {
    let mut grid = build_frame(cfg, sfn)?;
    let sent = add_system_information(&mut grid, cfg, si, sfn)?;
    Ok((grid, sent))
}

/// Writes the SIB1 / SIB4 transmissions due in frame `sfn` into `grid` (a frame of
/// [`build_frame`] for `cfg`) and says what was sent, in subframe order.
pub fn add_system_information(
    grid: &mut FrameGrid,
    cfg: &CellConfig,
    si: &SiBroadcast,
    sfn: u16,
) -> Result<Vec<SiTransmission>, LteError> {
    frame_structure(cfg, si)?;
    if sfn >= 1024 {
        return Err(invalid("sfn", sfn, "0..=1023"));
    }
    let mut sent = Vec::new();
    if sfn.is_multiple_of(2) {
        let msg = BcchDlSchMessage::Sib1(si.sib1.clone());
        let rv = rv_of(usize::from(sfn / 2) % 4);
        sent.push(place(grid, cfg, si, 5, &msg, rv, SiMessageKind::Sib1)?);
    }
    if let (Some(sib4), Some((sf, rv))) = (&si.sib4, sib4_subframe(&si.sib1, sfn)) {
        let msg = BcchDlSchMessage::SystemInformation(SystemInformation {
            sibs: vec![SibTypeAndInfo::Sib4(sib4.clone())],
            undecoded: None,
            non_critical_extension: None,
        });
        sent.push(place(grid, cfg, si, sf, &msg, rv, SiMessageKind::Sib4)?);
    }
    sent.sort_by_key(|t| t.subframe);
    Ok(sent)
}

fn bytes_to_bits(bytes: &[u8]) -> Vec<u8> {
    bytes
        .iter()
        .flat_map(|b| (0..8).rev().map(move |i| (b >> i) & 1))
        .collect()
}

/// The frame structure of the broadcast: FDD, or the TDD frame of
/// [`crate::transmitter::build_frame`] (downlink subframes 0, 4, 5 and 9, a 3-symbol DwPTS in
/// 1 and 6: uplink-downlink configuration 1, special subframe pattern 0), which SIB1's
/// `tdd-Config` must then announce.
fn frame_structure(cfg: &CellConfig, si: &SiBroadcast) -> Result<FrameStructure, LteError> {
    match (cfg.duplex, si.sib1.tdd_config) {
        (DuplexMode::Fdd, None) => Ok(FrameStructure::Fdd),
        (DuplexMode::Tdd, Some(t))
            if t.subframe_assignment == 1 && t.special_subframe_patterns == 0 =>
        {
            Ok(FrameStructure::Tdd(UlDlConfig::new(1)?))
        }
        (d, t) => Err(invalid(
            "SIB1 tdd-Config",
            format!("{t:?} on a {d:?} cell"),
            "none on FDD; subframe assignment 1, special subframes 0 on TDD (the simulated frame)",
        )),
    }
}

fn place(
    grid: &mut FrameGrid,
    cfg: &CellConfig,
    si: &SiBroadcast,
    sf: usize,
    msg: &BcchDlSchMessage,
    rv: u8,
    kind: SiMessageKind,
) -> Result<SiTransmission, LteError> {
    let n_rb = cfg.mib.bandwidth.n_rb();
    let ctl = ControlConfig {
        cell_id: cfg.cell_id,
        n_rb,
        n_ports: cfg.n_ports,
        cp: cfg.cp,
        phich_duration: cfg.mib.phich_duration,
        phich_resource: cfg.mib.phich_resource,
        frame: frame_structure(cfg, si)?,
    };
    ctl.validate()?;
    if ctl.frame.subframe_kind(sf) != SubframeKind::Downlink {
        return Err(invalid(
            "SI subframe",
            sf,
            "a downlink subframe of the TDD configuration",
        ));
    }
    let n_ctrl = control_symbols(si.cfi, n_rb)?;
    // TBS column N_PRB^1A: 2, else 3 (TS 36.213 §7.1.7.2.1).
    let mut chosen = None;
    for n_1a in [2usize, 3] {
        let tbs = transport_block_size(usize::from(si.mcs), n_1a)?;
        if let Ok(tb) = msg.encode_transport_block(tbs) {
            chosen = Some((n_1a, tbs, tb));
            break;
        }
    }
    let (n_1a, tbs, tb) = match chosen {
        Some(c) => c,
        None => {
            let len = msg.encode().map_err(rrc)?.len() * 8;
            return Err(invalid(
                "mcs",
                format!("{} (message of {len} bits)", si.mcs),
                "an I_MCS whose N_PRB^1A = 3 TBS holds the message",
            ));
        }
    };
    let mut prbs: Option<(usize, SlotPrbs, usize)> = None;
    for l in n_1a.min(n_rb)..=n_rb {
        let p = localized(&(0..l).collect::<Vec<_>>());
        let g = pdsch_g_bits(&ctl, si.cfi, sf, &p, Modulation::Qpsk)?;
        let fits = (tbs + 24) as f64 <= MAX_CODE_RATE * g as f64;
        prbs = Some((l, p, g));
        if fits {
            break;
        }
    }
    let (n_prb, prbs, g) = prbs.ok_or(invalid("n_rb", n_rb, "at least 2 resource blocks"))?;
    if (tbs + 24) as f64 > 0.93 * g as f64 {
        return Err(invalid(
            "mcs",
            si.mcs,
            "a TBS the whole band carries at a code rate of at most 0.93",
        ));
    }
    let coded = encode_transport_block(
        &bytes_to_bits(&tb),
        &DlschConfig {
            tbs_bits: tbs,
            g_bits: g,
            qm: 2,
            n_layers: if cfg.n_ports == 1 { 1 } else { 2 },
            rv,
            n_soft_bits: None,
        },
    )?;
    let layout = PdcchLayout::new(&ctl, n_ctrl, sf)?;
    let level = if layout.n_cce >= 8 { 8 } else { 4 };
    if layout.n_cce < level {
        return Err(invalid(
            "cfi",
            si.cfi,
            "a control region of at least 4 CCEs",
        ));
    }
    let dci = Dci::Format1A(Dci1A {
        distributed: false,
        riv: riv_encode(0, n_prb, n_rb)?,
        mcs: si.mcs,
        harq: 0,
        ndi: false,
        rv,
        tpc: if n_1a == 3 { 1 } else { 0 },
        dai: 0,
    });
    let dci_coded = dci_encode(&pack(&dci, n_rb, ctl.frame.duplex())?, SI_RNTI, 72 * level)?;
    let n_symb = cfg.cp.symbols_per_slot();
    let first = 2 * sf * n_symb;
    let mut subs: Vec<SubframeGrid> = grid
        .iter()
        .map(|p| p[first..first + 2 * n_symb].to_vec())
        .collect();
    let zero = Complex32::new(0.0, 0.0);
    for sub in &mut subs {
        for (l, sym) in sub.iter_mut().enumerate().take(n_ctrl) {
            for (k, v) in sym.iter_mut().enumerate() {
                if !is_crs_re(k, l, 2 * sf, cfg.cell_id, cfg.n_ports, cfg.cp) {
                    *v = zero;
                }
            }
        }
    }
    map_pcfich(&mut subs, &ctl, si.cfi, sf)?;
    map_pdcch(
        &mut subs,
        &ctl,
        &layout,
        sf,
        &[PdcchTx {
            first_cce: 0,
            bits: dci_coded,
        }],
    )?;
    map_pdsch(
        &mut subs,
        &ctl,
        si.cfi,
        sf,
        &prbs,
        SI_RNTI,
        &coded,
        Modulation::Qpsk,
    )?;
    for (port, sub) in grid.iter_mut().zip(subs) {
        for (i, sym) in sub.into_iter().enumerate() {
            port[first + i] = sym;
        }
    }
    Ok(SiTransmission {
        subframe: sf,
        kind,
        tbs_bits: tbs,
        n_prb,
        rv,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schedule_of_sib1_and_sib4() {
        let si = SiBroadcast::new([0, 0, 1], &[0, 1], 1, 0x1A2B3, &[7, 9]);
        // SI-1 of period 8 frames, window 5 ms from subframe 0: subframe 0 of SFN 0, 8, ...
        assert_eq!(sib4_subframe(&si.sib1, 0), Some((0, 0)));
        assert_eq!(sib4_subframe(&si.sib1, 8), Some((0, 0)));
        // A window opening on SIB1's subframe 5 of an even frame moves to subframe 6, RV 2.
        let mut late = si.sib1.clone();
        late.scheduling.insert(0, late.scheduling[0].clone());
        late.scheduling[0].sib_types.clear();
        assert_eq!(sib4_subframe(&late, 0), Some((6, 2)));
        assert_eq!(sib4_subframe(&late, 1), None);
        assert_eq!(sib4_subframe(&si.sib1, 3), None);
        assert_eq!((0..4).map(rv_of).collect::<Vec<_>>(), vec![0, 2, 3, 1]);
    }
}
