//! The LTE front end of [`super::SignalSource`]: per LTE carrier of the scenario, the vehicle's
//! composite baseband from [`cellnav_sim::signal::LteSignalSource`], one frame (10 ms) at a
//! time, through its own [`cellnav_lte::receiver::LteReceiver`] (chapter Figure 30: PSS/SSS
//! search, SSS tracking loops of Section 6.2.3, pseudoranges of eq. (10)).
//!
//! Mapping (receiver -> [`ChannelFix`]):
//! - code: the cell's physical cell identity (`N_ID^cell`, TS 36.211 §6.11), which the
//!   receiver decodes from the PSS/SSS itself; the transmitter is
//!   `TransmitterId::lte(carrier_hz, pci)` with `site` = the scenario's site id, as
//!   [`crate::SimulatorSource`] names it. PCIs must be unique over the scenario's carriers
//!   (the front end names channels by PCI alone);
//! - pseudorange: the receiver's SSS-loop value `c t_F` (`t_F` the receive time of a frame
//!   start, s from sample 0), which is `rho(t_F) - c T0` modulo one frame `P = c 10 ms`
//!   (2998 km), `T0` = [`LteSignalSource::frame_epoch_offset_s`]: the same convention as the
//!   CDMA front end, so [`super::Unwrapper`] and the common-offset argument of the parent
//!   module apply unchanged. Not the CRS-corrected value: at the default 1.92 Msps the
//!   receiver sees the central 6 RB only and the synthesis has no multipath, so the CRS
//!   first-peak correction (Section 6.2.4) would add cost and nothing else;
//! - instants: each cell's frame starts fall at their own times (up to 10 ms apart), so every
//!   pseudorange is carried to the nearest 10 ms boundary of the receiver clock `t_g` with
//!   its channel's Doppler, `rho(t_g) = rho(t_F) - lambda f_D (t_g - t_F)` (at most 5 ms: the
//!   error `rho'' dt^2 / 2` is below 0.1 mm), and the fixes of one boundary form one
//!   [`FixGroup`]. The receiver reports every frame (100 Hz); the agent's 10 Hz epochs fall
//!   on these boundaries;
//! - sigma: the receiver's chapter eq. (41) value at its C/N0 estimate, with the scenario's
//!   `[receiver.lte]` DLL bandwidth `b_n_hz` and correlator spacing `t_eml_chips` (so it is
//!   the sigma the measurement-level simulator draws from for an eNodeB with
//!   `crs_timing = false`, `W` = the SSS's 945 kHz); C/N0, Doppler and lock time: the
//!   receiver's.
//!
//! # Which cells the receiver looks for
//! The receiver's blind search yields the strongest cell only; further cells are searched for
//! by identity (chapter Section 6.2.2). An eNodeB broadcasts SIB1 and SIB4 (TS 36.331 §6.2.2;
//! SIB4 lists the carrier's other eNodeBs of the scenario) whenever the sample rate holds its
//! whole band (its PDCCH spans all of it: 1.4 MHz cells at 1.92 Msps); SIB1 carries the test
//! PLMN 001-01, TAC 1 and the PCI as cell identity. [`NeighbourList::Auto`] (the default)
//! then gives the receiver no identities on such a carrier: it learns them from the serving
//! cell's SIB4, as a handset does. On a carrier whose cells do not broadcast SI at this rate
//! (the 10 and 20 MHz cells of Section 6.4.2) it is given the carrier's PCIs from the
//! scenario, as from a cell list of the mapper's almanac.
//!
//! Loop settings and warm-up: a channel's fixes are held back until it has tracked
//! [`SETTLE_BANDWIDTH_PRODUCT`]` / b_n_hz` seconds (1.4 s at 5 Hz): the DLL's pull-in from the
//! acquisition's timing (a fraction of a 156 m sample at 1.92 Msps) is not over before, as a
//! receiver reports a channel only once its loops have converged. A scenario whose run is
//! shorter than that is refused (the chapter's 0.001 Hz of Section 6.4.2 would take two hours;
//! the signal-level scenarios use 5 Hz). The DLL is not carrier aided (an acquisition CFO of
//! a weak neighbour can be off by a multiple of 100 Hz, see the receiver).

use std::collections::BTreeMap;

use anyhow::{Context, bail, ensure};
use cellnav_geo::SPEED_OF_LIGHT_M_S;
use cellnav_lte::numerology::Bandwidth;
use cellnav_lte::receiver::{LteReceiver, ReceiverConfig, ReceiverEvent};
use cellnav_lte::tracking::TrackingConfig;
use cellnav_proto::ids::{System, TransmitterId};
use cellnav_sim::Scenario;
use cellnav_sim::scenario::bts::lte_subcarriers_used;
use cellnav_sim::signal::{LteSiCell, LteSignalConfig, LteSignalSource};
use num_complex::Complex32;

use super::{ChannelFix, FixGroup, Frontend};

/// Default sample rate (Hz): chapter Table 4's 1.92 Msps, the 6 RB the receiver tracks on.
pub const SAMPLE_RATE_HZ: f64 = 1.92e6;
/// One frame, the ambiguity of the pseudoranges and the interval of the fix groups (s).
pub const FRAME_S: f64 = 10e-3;
/// `B_n T_settle` of the DLL warm-up: `cellnav-sim`'s `signal_lte` test finds the 5 Hz loop
/// within its eq. (41) budget after 1.4 s.
pub const SETTLE_BANDWIDTH_PRODUCT: f64 = 7.0;
/// A fix group of boundary `t_g` is complete once this much past `t_g` is processed (s): the
/// frame starts it takes are within half a frame of `t_g`, and the receiver reports a frame
/// once its subframe 0 is in.
const COMPLETE_AFTER_S: f64 = 1.5 * FRAME_S + 2e-3;

/// Which PCIs the receiver is given to search for by identity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum NeighbourList {
    /// None where the carrier's eNodeBs broadcast SI (SIB4 tells), else the scenario's.
    #[default]
    Auto,
    /// Every PCI of the carrier from the scenario.
    Scenario,
    /// None: only the blind search and, with SI decoding, SIB4.
    None,
}

/// Settings of [`LteFrontend`].
#[derive(Debug, Clone, PartialEq)]
pub struct LteOptions {
    /// Complex sample rate of synthesis and receiver (Hz), a chapter Table 4 rate. Default
    /// [`SAMPLE_RATE_HZ`].
    pub sample_rate_hz: f64,
    /// eNodeBs whose band fits the rate broadcast SIB1 and SIB4 (default true).
    pub broadcast_si: bool,
    /// The receiver decodes the serving cell's SIB1 and SIB4 and searches for the SIB4
    /// neighbours (default true).
    pub decode_si: bool,
    /// Identities given to the receiver (default [`NeighbourList::Auto`]).
    pub neighbours: NeighbourList,
}

impl Default for LteOptions {
    fn default() -> Self {
        Self {
            sample_rate_hz: SAMPLE_RATE_HZ,
            broadcast_si: true,
            decode_si: true,
            neighbours: NeighbourList::Auto,
        }
    }
}

/// One carrier: its synthesis and its receiver.
struct Carrier {
    synth: LteSignalSource,
    rx: LteReceiver,
    /// `c / f_c` (m).
    wavelength_m: f64,
}

/// The LTE front end (see the module).
pub struct LteFrontend {
    carriers: Vec<Carrier>,
    buf: Vec<Complex32>,
    fs: f64,
    tx_ids: BTreeMap<u16, TransmitterId>,
    /// PCI -> index into `carriers`.
    carrier_of: BTreeMap<u16, usize>,
    /// Boundary index `round(t_F / 10 ms)` -> fixes carried to it.
    pending: BTreeMap<i64, Vec<(ChannelFix, f64)>>,
    samples_done: u64,
    /// Fixes of a channel that has tracked less than this are held back (s).
    settle_s: f64,
    /// Wall time spent in synthesis and in the receivers (s).
    pub(crate) wall_s: (f64, f64),
    /// Every receiver event so far (cell found, MIB, SI, lost), pseudoranges left out.
    log: Vec<ReceiverEvent>,
}

impl std::fmt::Debug for LteFrontend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LteFrontend")
            .field("carriers", &self.carriers.len())
            .field("fs", &self.fs)
            .field("tx_ids", &self.tx_ids)
            .field("samples_done", &self.samples_done)
            .finish_non_exhaustive()
    }
}

/// Resource blocks of a chapter Table 4 bandwidth (MHz).
fn n_rb_of_mhz(mhz: f64) -> Option<usize> {
    lte_subcarriers_used(mhz).map(|n| n as usize / 12)
}

/// The receiver's acquisitions, system information and losses in the agent's log.
fn log_event(e: &ReceiverEvent) {
    match e {
        ReceiverEvent::CellFound(c) => {
            tracing::info!(pci = c.cell_id, cfo_hz = c.cfo_hz, "lte cell found");
        }
        ReceiverEvent::SystemInformation { cell_id, info } => tracing::info!(
            pci = cell_id,
            plmns = ?info.plmns(),
            neighbours = ?info.neighbour_pcis(),
            "lte system information decoded"
        ),
        ReceiverEvent::Lost {
            cell_id, reason, ..
        } => tracing::warn!(pci = cell_id, reason = %reason, "lte cell lost"),
        ReceiverEvent::Unconfirmed { cell, confirmation } => tracing::info!(
            pci = cell.cell_id,
            crs_coherence = confirmation.crs.coherence,
            crs_threshold = confirmation.crs.threshold,
            "lte cell seen in its sync signals, not confirmed by its MIB or CRS"
        ),
        ReceiverEvent::Discontinuity { time_s, step_s } => tracing::warn!(
            time_s,
            step_us = step_s * 1e6,
            "lte: the IQ stream lost or repeated samples"
        ),
        ReceiverEvent::Mib { .. } | ReceiverEvent::Pseudorange(_) => {}
    }
}

impl LteFrontend {
    /// The front end of vehicle `vehicle` on every LTE carrier of `scenario`, with the
    /// default [`LteOptions`].
    pub fn new(scenario: &Scenario, vehicle: &str) -> anyhow::Result<Self> {
        Self::with_options(scenario, vehicle, &LteOptions::default())
    }

    /// The same with `options`.
    pub fn with_options(
        scenario: &Scenario,
        vehicle: &str,
        options: &LteOptions,
    ) -> anyhow::Result<Self> {
        let fs = options.sample_rate_hz;
        let Some(rate_bw) = Bandwidth::ALL
            .into_iter()
            .find(|b| (b.sample_rate_hz() - fs).abs() < 1e-6 * fs)
        else {
            bail!(
                "lte sample_rate_hz {fs}: not a chapter Table 4 rate (1.92, 3.84, ... 30.72 Msps)"
            );
        };
        let lte = &scenario.receiver.lte;
        ensure!(
            lte.t_eml_chips > 0.0 && lte.t_eml_chips < 2.0,
            "receiver.lte.t_eml_chips {}: the receiver's correlators need 0 < spacing < 2 chips",
            lte.t_eml_chips
        );
        ensure!(
            lte.b_n_hz > 0.0 && lte.b_n_hz * FRAME_S < 0.5,
            "receiver.lte.b_n_hz {}: the receiver's DLL needs 0 < B_n < 50 Hz",
            lte.b_n_hz
        );
        let settle_s = SETTLE_BANDWIDTH_PRODUCT / lte.b_n_hz;
        ensure!(
            settle_s < scenario.duration_s,
            "receiver.lte.b_n_hz {}: the DLL settles in about {settle_s:.0} s, longer than the \
             scenario's {} s; the signal level needs a wider loop (e.g. 5 Hz)",
            lte.b_n_hz,
            scenario.duration_s
        );
        let mut carriers_hz: Vec<f64> = Vec::new();
        for b in &scenario.bts {
            if b.system == cellnav_sim::System::Lte
                && !carriers_hz.iter().any(|c| (c - b.carrier_hz).abs() < 1.0)
            {
                carriers_hz.push(b.carrier_hz);
            }
        }
        ensure!(
            !carriers_hz.is_empty(),
            "scenario {:?}: no lte eNodeB to synthesise",
            scenario.name
        );
        let mut carriers = Vec::new();
        let mut tx_ids = BTreeMap::new();
        let mut carrier_of = BTreeMap::new();
        for (k, &carrier_hz) in carriers_hz.iter().enumerate() {
            let mut cfg = LteSignalConfig::new(vehicle);
            cfg.sample_rate_hz = Some(fs);
            cfg.carrier_hz = Some(carrier_hz);
            cfg.block_samples = Some((fs * FRAME_S).round() as usize);
            // Which cells of the carrier broadcast SI (their whole band within the rate).
            let plain = LteSignalSource::new(scenario, &cfg)
                .with_context(|| format!("lte signal synthesis at {carrier_hz} Hz"))?;
            let mut si_cells = Vec::new();
            let mut all_si = true;
            for (tx, pci) in plain.transmitters() {
                let mhz = scenario
                    .bts
                    .iter()
                    .find(|b| b.id == tx.site)
                    .and_then(|b| b.lte_bandwidth_mhz)
                    .unwrap_or(20.0);
                let fits = n_rb_of_mhz(mhz).is_some_and(|n| n <= rate_bw.n_rb());
                if options.broadcast_si && fits {
                    si_cells.push(LteSiCell {
                        pci,
                        mcc: [0, 0, 1],
                        mnc: vec![0, 1],
                        tac: 1,
                        cell_identity: u32::from(pci),
                    });
                } else {
                    all_si = false;
                }
            }
            let synth = if si_cells.is_empty() {
                plain
            } else {
                cfg.system_information = si_cells;
                LteSignalSource::new(scenario, &cfg)
                    .with_context(|| format!("lte signal synthesis at {carrier_hz} Hz"))?
            };
            let pcis: Vec<u16> = synth.transmitters().iter().map(|t| t.1).collect();
            let mut rc = ReceiverConfig::new(fs);
            rc.neighbour_pcis = match options.neighbours {
                NeighbourList::Auto if all_si && options.decode_si => Vec::new(),
                NeighbourList::Auto | NeighbourList::Scenario => pcis.clone(),
                NeighbourList::None => Vec::new(),
            };
            rc.pseudorange_rate_hz = 1.0 / FRAME_S;
            rc.crs_timing = false;
            rc.si_decode_s = if options.decode_si && all_si {
                rc.si_decode_s
            } else {
                0.0
            };
            rc.tracking = TrackingConfig {
                dll_bandwidth_hz: lte.b_n_hz,
                early_late_chips: lte.t_eml_chips,
                ..TrackingConfig::default()
            };
            let rx = LteReceiver::new(rc).context("lte receiver")?;
            let carrier_whole_hz = synth.carrier_hz().round() as u64;
            for (tx, pci) in synth.transmitters() {
                let mut id = TransmitterId::lte(carrier_whole_hz, pci);
                id.site = Some(tx.site.clone());
                id.validate().with_context(|| format!("transmitter {tx}"))?;
                if tx_ids.insert(pci, id).is_some() {
                    bail!(
                        "scenario {:?}: PCI {pci} is used twice (transmitter {tx}); the \
                         signal-level LTE source names its channels by PCI",
                        scenario.name
                    );
                }
                carrier_of.insert(pci, k);
            }
            carriers.push(Carrier {
                wavelength_m: SPEED_OF_LIGHT_M_S / synth.carrier_hz(),
                synth,
                rx,
            });
        }
        let n = (fs * FRAME_S).round() as usize;
        Ok(Self {
            carriers,
            buf: vec![Complex32::new(0.0, 0.0); n],
            fs,
            tx_ids,
            carrier_of,
            pending: BTreeMap::new(),
            samples_done: 0,
            settle_s,
            wall_s: (0.0, 0.0),
            log: Vec::new(),
        })
    }

    /// The receivers' events so far other than pseudoranges (cells found, MIBs, system
    /// information, losses), in order per carrier.
    pub fn events(&self) -> &[ReceiverEvent] {
        &self.log
    }

    /// Wall time spent in synthesis and in the receivers so far (s).
    pub fn wall_s(&self) -> (f64, f64) {
        self.wall_s
    }

    /// PCIs the receivers track, in the order found.
    pub fn tracked_pcis(&self) -> Vec<u16> {
        self.carriers
            .iter()
            .flat_map(|c| c.rx.cells())
            .filter(|c| c.tracking)
            .map(|c| c.cell.cell_id)
            .collect()
    }

    fn add(&mut self, k: usize, events: Vec<ReceiverEvent>) {
        let lambda = self.carriers[k].wavelength_m;
        for e in events {
            let ReceiverEvent::Pseudorange(p) = e else {
                log_event(&e);
                // The serving cell's global identity, from its SIB1, on its measurements.
                if let ReceiverEvent::SystemInformation { cell_id, info } = &e
                    && self.carrier_of.get(cell_id) == Some(&k)
                    && let Some(id) = self.tx_ids.get_mut(cell_id)
                {
                    id.global_id = info.global_cell_id();
                }
                self.log.push(e);
                continue;
            };
            if self.carrier_of.get(&p.cell_id) != Some(&k) {
                continue; // a PCI the scenario does not have on this carrier
            }
            if p.lock_time_s < self.settle_s {
                continue; // the DLL is still pulling in
            }
            let slot = (p.code_start_s / FRAME_S).round() as i64;
            let dt = slot as f64 * FRAME_S - p.code_start_s;
            let fix = ChannelFix {
                code: p.cell_id,
                pseudorange_m: p.pseudorange_m - lambda * p.doppler_hz * dt,
                sigma_m: p.sigma_m,
                cn0_db_hz: p.cn0_db_hz,
                doppler_hz: p.doppler_hz,
                lock_time_s: (p.lock_time_s + dt).max(0.0),
            };
            let fixes = self.pending.entry(slot).or_default();
            // A frame start drifting across a half-frame mark can put two frames of a cell
            // on one boundary: keep the nearer.
            match fixes.iter_mut().find(|(f, _)| f.code == fix.code) {
                Some(old) if old.1.abs() > dt.abs() => *old = (fix, dt),
                Some(_) => {}
                None => fixes.push((fix, dt)),
            }
        }
    }
}

impl Frontend for LteFrontend {
    fn advance(&mut self) -> anyhow::Result<Option<Vec<FixGroup>>> {
        for k in 0..self.carriers.len() {
            let c = &mut self.carriers[k];
            let t = std::time::Instant::now();
            if c.synth.fill_block(&mut self.buf).is_none() {
                return Ok(None);
            }
            let t1 = std::time::Instant::now();
            let events = c.rx.push(&self.buf).context("lte receiver")?;
            self.wall_s.0 += (t1 - t).as_secs_f64();
            self.wall_s.1 += t1.elapsed().as_secs_f64();
            self.add(k, events);
        }
        self.samples_done += self.buf.len() as u64;
        let done_s = self.processed_s();
        let mut groups = Vec::new();
        while let Some((&slot, _)) = self.pending.first_key_value() {
            let t_s = slot as f64 * FRAME_S;
            if t_s + COMPLETE_AFTER_S > done_s {
                break;
            }
            let fixes = self.pending.remove(&slot).unwrap_or_default();
            let mut fixes: Vec<ChannelFix> = fixes.into_iter().map(|f| f.0).collect();
            fixes.sort_by_key(|f| f.code);
            groups.push(FixGroup { t_s, fixes });
        }
        Ok(Some(groups))
    }

    fn processed_s(&self) -> f64 {
        self.samples_done as f64 / self.fs
    }

    fn period_m(&self) -> f64 {
        SPEED_OF_LIGHT_M_S * FRAME_S
    }

    fn measurement_interval_s(&self) -> f64 {
        FRAME_S
    }

    fn carrier_hz(&self) -> f64 {
        self.carriers
            .first()
            .map_or(f64::NAN, |c| c.synth.carrier_hz())
    }

    fn wavelength_m(&self, code: u16) -> f64 {
        self.carrier_of
            .get(&code)
            .and_then(|&k| self.carriers.get(k))
            .map_or(SPEED_OF_LIGHT_M_S / self.carrier_hz(), |c| c.wavelength_m)
    }

    fn system(&self) -> System {
        System::Lte
    }

    fn transmitter(&self, code: u16) -> Option<&TransmitterId> {
        self.tx_ids.get(&code)
    }

    fn code_epoch_offset_m(&self) -> f64 {
        self.carriers
            .first()
            .map_or(0.0, |c| SPEED_OF_LIGHT_M_S * c.synth.frame_epoch_offset_s())
    }
}
