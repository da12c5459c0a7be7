//! What the receiver's stages report and are configured with: the receiver settings, the state
//! of a cell, what confirmed it, a pseudorange epoch, the receiver's events and a cell's
//! system information. A leaf module (as `cellnav-cdma`'s `receiver/events.rs`): the
//! receiver, its per-cell `channel` and its system-information stage all use these types, and
//! none of them is used here, so the three no longer import one another in a loop.

use crate::acquisition::{CellSearchConfig, CellSearchResult};
use crate::crs_detect::{CrsPresence, CrsReport};
use crate::pbch_rx::MibDecode;
use crate::tracking::TrackingConfig;
use cellnav_rrc::{Sib1, Sib4};

/// Receiver settings.
#[derive(Debug, Clone, PartialEq)]
pub struct ReceiverConfig {
    /// Input complex sample rate, Hz (at least 1.92 Msps).
    pub sample_rate_hz: f64,
    /// Cells searched for by identity once a first cell is tracked (chapter Section 6.2.2:
    /// neighbour identities from the SIB overcome the near-far effect).
    pub neighbour_pcis: Vec<u16>,
    /// Pseudorange output rate, Hz (default 10; at most one per frame, 100 Hz).
    pub pseudorange_rate_hz: f64,
    /// Cell search settings.
    pub search: CellSearchConfig,
    /// Search with [`crate::scan`] (every half frame of `search.max_search_s` combined, every
    /// cell on the carrier, sampling offset from the carrier offset, each cell confirmed by its
    /// MIB CRC or its CRS before it is reported) instead of the single-window search of
    /// [`crate::cell_search`] (default false; `cellnav rx lte` turns it on, with 200 ms and
    /// +-200 kHz, for real captures).
    pub scan: bool,
    /// Loop settings.
    pub tracking: TrackingConfig,
    /// Whether to add the CRS first-peak timing to the pseudoranges (default true).
    pub crs_timing: bool,
    /// Time constant of the smoothing of the CRS-corrected code start time (s, default 1; 0:
    /// this epoch's SSS time plus its `tau` alone): a Hatch filter carried from epoch to epoch
    /// by the carrier (`tracking.carrier_hz` given) or else by the SSS loop. The smoothed
    /// correction is fed back: the next epoch's CRS are read at the SSS loop's frame start plus
    /// it (chapter Section 6.2.4: "the term tau gets added to t_s,k+1 in the SSS generator
    /// block").
    pub crs_smoothing_s: f64,
    /// Cancel the PSS and SSS of the cells already tracked before correlating another cell's
    /// SSS and before searching for more cells ([`crate::sync_cancel`]; default true).
    pub cancel_sync: bool,
    /// A cell is declared lost (and searched for again) after `loss_epochs` consecutive frames
    /// below this C/N0 (default 20 dB-Hz: a prompt SNR of 0 dB per 10 ms correlation).
    pub loss_cn0_db_hz: f64,
    /// See `loss_cn0_db_hz` (default 50 frames, 0.5 s).
    pub loss_epochs: usize,
    /// Interval between searches for cells not yet tracked, s (default 1).
    pub research_interval_s: f64,
    /// How long the first (serving) cell's SIB1 and SIB4 are looked for after its MIB, s of
    /// stream (default 2: SIB1 repeats every 20 ms, SI messages every 80 ms to 5.12 s,
    /// TS 36.331 §5.2.1.2, §6.2.2 si-Periodicity); 0 turns SI decoding off. The SIB4
    /// neighbours are searched for like `neighbour_pcis`.
    pub si_decode_s: f64,
}

impl ReceiverConfig {
    /// Defaults for input at `sample_rate_hz`.
    pub fn new(sample_rate_hz: f64) -> Self {
        Self {
            sample_rate_hz,
            neighbour_pcis: Vec::new(),
            pseudorange_rate_hz: 10.0,
            search: CellSearchConfig::default(),
            scan: false,
            tracking: TrackingConfig::default(),
            crs_timing: true,
            crs_smoothing_s: 1.0,
            cancel_sync: true,
            loss_cn0_db_hz: 20.0,
            loss_epochs: 50,
            research_interval_s: 1.0,
            si_decode_s: 2.0,
        }
    }
}

/// What the receiver knows about one cell.
#[derive(Debug, Clone, PartialEq)]
pub struct CellStatus {
    /// Acquisition result (processing-rate sample indices from the first sample).
    pub cell: CellSearchResult,
    /// The MIB, when it decoded.
    pub mib: Option<MibDecode>,
    /// Port count and bandwidth from the CRS alone (`crs_detect`), when the MIB did not
    /// decode (e.g. a recording without slot 1).
    pub crs: Option<CrsReport>,
    /// What confirmed the cell beyond its PSS/SSS.
    pub confirmation: Confirmation,
    /// Latest C/N0, dB-Hz (after the first tracking epoch).
    pub cn0_db_hz: Option<f64>,
    /// Latest Doppler (carrier offset) estimate, Hz.
    pub doppler_hz: f64,
    /// Time tracked, s.
    pub lock_time_s: f64,
    /// False once the channel is lost.
    pub tracking: bool,
    /// SIB1 / SIB4 of the cell, when decoded (the first cell only).
    pub system_information: Option<SystemInfo>,
    /// CRS corrections rejected since the cell was found: first peaks beyond the 2 us the
    /// smoothing takes (interference or noise, not the channel).
    pub crs_rejected: usize,
}

/// What confirmed a cell found by its synchronisation signals: its MIB CRC (where its PBCH is
/// in the band received: always, it is on the central 6 RB) and the coherence of its CRS over
/// the search stretch ([`crate::crs_detect::crs_presence`]). A cell is reported only when one
/// of them holds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Confirmation {
    /// The MIB decoded with a good CRC (masked for the port count found).
    pub mib_crc: bool,
    /// Port-0 CRS coherence over the stretch, with its threshold.
    pub crs: CrsPresence,
}

impl Confirmation {
    /// Whether anything beyond the sync signals confirms the cell.
    pub fn confirmed(&self) -> bool {
        self.mib_crc || self.crs.confirmed()
    }

    /// `"MIB+CRS"`, `"MIB"`, `"CRS"` or `"none"`.
    pub fn label(&self) -> &'static str {
        match (self.mib_crc, self.crs.confirmed()) {
            (true, true) => "MIB+CRS",
            (true, false) => "MIB",
            (false, true) => "CRS",
            (false, false) => "none",
        }
    }
}

/// One pseudorange measurement.
#[derive(Debug, Clone, PartialEq)]
pub struct PseudorangeEpoch {
    /// Physical cell identity.
    pub cell_id: u16,
    /// Receive time of the frame start from the SSS loop, s from the first sample.
    pub code_start_s: f64,
    /// `c * code_start_s` (SSS timing), m.
    pub pseudorange_m: f64,
    /// Chapter eq. (41) standard deviation at the current C/N0, m.
    pub sigma_m: f64,
    /// CRS-aided pseudorange: `c` times the smoothed CRS-corrected code start time (chapter
    /// Section 6.2.4, [`ReceiverConfig::crs_smoothing_s`]), m.
    pub crs_pseudorange_m: Option<f64>,
    /// Standard deviation of `crs_pseudorange_m` (m): the scatter of the CRS-corrected times
    /// about their prediction, reduced by the smoother's white-noise gain `sqrt(k / (2 - k))`
    /// (`k` the smoothing gain per epoch).
    pub crs_sigma_m: Option<f64>,
    /// This epoch's own CRS correction `tau` before smoothing: the first-peak TOA minus the
    /// SSS frame start, s.
    pub crs_tau_s: Option<f64>,
    /// C/N0, dB-Hz.
    pub cn0_db_hz: f64,
    /// Doppler estimate, Hz.
    pub doppler_hz: f64,
    /// Time tracked, s.
    pub lock_time_s: f64,
}

/// Receiver output.
#[derive(Debug, Clone, PartialEq)]
pub enum ReceiverEvent {
    /// A new cell was acquired (and confirmed).
    CellFound(CellSearchResult),
    /// The sync signals showed a cell that neither its MIB nor its CRS confirmed: not
    /// tracked, not reported as a cell.
    Unconfirmed {
        /// What the scan found.
        cell: CellSearchResult,
        /// The evidence it lacked.
        confirmation: Confirmation,
    },
    /// Its MIB decoded.
    Mib {
        /// Physical cell identity.
        cell_id: u16,
        /// The decoded MIB, port count and SFN.
        decode: MibDecode,
    },
    /// The cell's SIB1 decoded, or then its SIB4 (neighbours found in SIB4 are searched for).
    SystemInformation {
        /// Physical cell identity.
        cell_id: u16,
        /// SIB1 and, once decoded, SIB4.
        info: SystemInfo,
    },
    /// Tracking stopped (C/N0 below the threshold for too long, or the loop failed).
    Lost {
        /// Physical cell identity.
        cell_id: u16,
        /// When, s.
        time_s: f64,
        /// Why.
        reason: String,
    },
    /// The recording lost (positive step) or repeated (negative) samples here, as a cell's
    /// PSS timing over a search stretch shows it (a dongle's USB overrun): the cells tracked
    /// across it lose their code lock and are found again.
    Discontinuity {
        /// Where, s from the first sample.
        time_s: f64,
        /// The step of the sample stream's timing, s.
        step_s: f64,
    },
    /// A pseudorange.
    Pseudorange(PseudorangeEpoch),
}

/// What a cell broadcasts about itself and its neighbours.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SystemInfo {
    /// SystemInformationBlockType1.
    pub sib1: Sib1,
    /// SIB4 (intra-frequency neighbours), once decoded.
    pub sib4: Option<Sib4>,
}

impl SystemInfo {
    /// The PCIs SIB4 lists (empty without SIB4).
    pub fn neighbour_pcis(&self) -> Vec<u16> {
        self.sib4
            .as_ref()
            .map_or_else(Vec::new, Sib4::neighbour_ids)
    }

    /// `"MCC-MNC"` of each PLMN of SIB1 (TS 36.331 §6.3.4).
    pub fn plmns(&self) -> Vec<String> {
        self.sib1
            .mcc_mnc()
            .into_iter()
            .map(|(mcc, mnc)| format!("{mcc}-{mnc}"))
            .collect()
    }

    /// The cell's global identity (E-UTRAN CGI, TS 36.331 §6.3.4 `CellGlobalIdEUTRA`: the first
    /// PLMN of SIB1 and the 28-bit `cellIdentity`) as `"ecgi:MCC-MNC-ECI"`, ECI in decimal;
    /// `None` when SIB1 lists no PLMN.
    pub fn global_cell_id(&self) -> Option<String> {
        let (mcc, mnc) = self.sib1.mcc_mnc().into_iter().next()?;
        Some(format!("ecgi:{mcc}-{mnc}-{}", self.sib1.cell_identity))
    }

    /// Whether nothing more is expected: SIB1, and SIB4 when SIB1 schedules it.
    pub fn complete(&self) -> bool {
        self.sib4.is_some() || self.sib1.sib4_location().is_none()
    }
}
