//! The cdma2000 front end of [`super::SignalSource`]: the vehicle's composite baseband from
//! [`cellnav_sim::signal::CdmaSignalSource`], one short-code period at a time, through
//! [`cellnav_cdma::receiver::Receiver`] (chapter Section 5.2, Figure 12).
//!
//! The receiver labels a channel by the PN offset its code phase would have at zero delay
//! from its sample 0; with the receiver clock bias and the code epoch `c T0` that label is not
//! the BTS's PILOT_PN. The channel's true PN offset comes from its Sync Channel Message
//! (chapter Figure 15); until one is decoded the channel's pseudoranges are held back. The
//! receiver's pseudorange has the *label*'s offset removed (`rho = c (tau - 64 PN) T_c`), so
//! relabelling adds `64 (label - PILOT_PN) T_c c`.
//!
//! Loop settings are the scenario's (`[receiver.cdma]`: `b_n_hz` the DLL bandwidth,
//! `t_eml_chips` the early-minus-late spacing; chapter Section 5.2.3), so the receiver's
//! eq. (17) sigma is the one the measurement-level simulator draws its noise from.

use std::collections::BTreeMap;

use anyhow::Context;
use cellnav_cdma::receiver::{Receiver, ReceiverConfig, ReceiverEvent};
use cellnav_cdma::short_code::{CHIP_RATE_HZ, SHORT_CODE_LENGTH};
use cellnav_geo::SPEED_OF_LIGHT_M_S;
use cellnav_proto::ids::{System, TransmitterId};
use cellnav_sim::Scenario;
use cellnav_sim::signal::{CdmaSignalConfig, CdmaSignalSource};
use num_complex::Complex32;

use super::{ChannelFix, FixGroup, Frontend};

/// Samples per chip of the synthesis and the receiver (the receiver's minimum: the fastest).
pub const SAMPLES_PER_CHIP: f64 = 2.0;

/// The receiver's channel labels mapped to their decoded PILOT_PNs (module docs): one
/// bookkeeping for the simulated front end here and the live one (`crate::live_source`).
#[derive(Debug, Clone, Default)]
pub struct PnLabels(BTreeMap<u16, u16>);

/// A receiver event once its channel is identified.
#[derive(Debug, Clone, PartialEq)]
pub enum PnEvent {
    /// A pseudorange under the BTS's PILOT_PN, relabelled, at the receiver's sample index.
    Fix {
        /// Sample of the measurement (the receiver's count).
        sample_index: u64,
        /// The measurement.
        fix: ChannelFix,
    },
    /// The channel of this PILOT_PN lost lock.
    Lost(u16),
}

impl PnLabels {
    /// Takes one receiver event: a Sync Channel Message names its channel's PILOT_PN, a loss
    /// of lock forgets it, a pseudorange of a named channel comes back relabelled by
    /// `64 (label - PILOT_PN) T_c c`; pseudoranges of channels not yet named are held back
    /// (`None`), as are the other events.
    pub fn handle(&mut self, e: ReceiverEvent) -> Option<PnEvent> {
        match e {
            ReceiverEvent::SyncMessage {
                pn_offset, message, ..
            } => {
                self.0.insert(pn_offset, message.pilot_pn);
                None
            }
            ReceiverEvent::LostLock { pn_offset, .. } => {
                self.0.remove(&pn_offset).map(PnEvent::Lost)
            }
            ReceiverEvent::Pseudorange(p) => {
                let &pn = self.0.get(&p.pn_offset)?;
                let chip_m = SPEED_OF_LIGHT_M_S / CHIP_RATE_HZ;
                let relabel_m = 64.0 * chip_m * (f64::from(p.pn_offset) - f64::from(pn));
                Some(PnEvent::Fix {
                    sample_index: p.sample_index,
                    fix: ChannelFix {
                        code: pn,
                        pseudorange_m: p.pseudorange_m + relabel_m,
                        sigma_m: p.sigma_m,
                        cn0_db_hz: p.cn0_db_hz,
                        doppler_hz: p.doppler_hz,
                        lock_time_s: p.lock_time_s,
                    },
                })
            }
            _ => None,
        }
    }
}

/// The CDMA front end.
pub struct CdmaFrontend {
    synth: CdmaSignalSource,
    rx: Receiver,
    buf: Vec<Complex32>,
    labels: PnLabels,
    tx_ids: BTreeMap<u16, TransmitterId>,
    samples_done: u64,
}

impl std::fmt::Debug for CdmaFrontend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CdmaFrontend")
            .field("rx", &self.rx)
            .field("labels", &self.labels)
            .field("samples_done", &self.samples_done)
            .finish_non_exhaustive()
    }
}

impl CdmaFrontend {
    /// The front end of vehicle `vehicle` on the scenario's first CDMA carrier, at
    /// [`SAMPLES_PER_CHIP`].
    pub fn new(scenario: &Scenario, vehicle: &str) -> anyhow::Result<Self> {
        Self::with_samples_per_chip(scenario, vehicle, SAMPLES_PER_CHIP)
    }

    /// The same at `samples_per_chip` (an integer 2..=8, the receiver's range).
    pub fn with_samples_per_chip(
        scenario: &Scenario,
        vehicle: &str,
        samples_per_chip: f64,
    ) -> anyhow::Result<Self> {
        let fs = samples_per_chip * CHIP_RATE_HZ;
        let mut cfg = CdmaSignalConfig::new(vehicle);
        cfg.sample_rate_hz = fs;
        let synth = CdmaSignalSource::new(scenario, &cfg).context("cdma signal synthesis")?;
        let mut rx_cfg = ReceiverConfig::new(fs, synth.carrier_hz());
        rx_cfg.tracking.dll_bandwidth_hz = scenario.receiver.cdma.b_n_hz;
        rx_cfg.tracking.early_late_spacing_chips = scenario.receiver.cdma.t_eml_chips;
        let rx = Receiver::new(rx_cfg).context("cdma receiver")?;
        let carrier_hz = synth.carrier_hz().round() as u64;
        let mut tx_ids = BTreeMap::new();
        for (tx, pn) in synth.transmitters() {
            let mut id = TransmitterId::cdma(carrier_hz, pn);
            id.site = Some(tx.site.clone());
            id.validate().with_context(|| format!("transmitter {tx}"))?;
            tx_ids.insert(pn, id);
        }
        let n = rx.samples_per_block();
        Ok(Self {
            synth,
            rx,
            buf: vec![Complex32::new(0.0, 0.0); n],
            labels: PnLabels::default(),
            tx_ids,
            samples_done: 0,
        })
    }
}

impl Frontend for CdmaFrontend {
    fn advance(&mut self) -> anyhow::Result<Option<Vec<FixGroup>>> {
        if self.synth.fill_block(&mut self.buf).is_none() {
            return Ok(None);
        }
        self.samples_done += self.buf.len() as u64;
        let events = self.rx.push(&self.buf).context("cdma receiver")?;
        let fs = self.synth.sample_rate_hz();
        let mut groups: Vec<FixGroup> = Vec::new();
        for e in events {
            if let Some(PnEvent::Fix { sample_index, fix }) = self.labels.handle(e) {
                let t_s = sample_index as f64 / fs;
                match groups.last_mut() {
                    Some(g) if g.t_s == t_s => g.fixes.push(fix),
                    _ => groups.push(FixGroup {
                        t_s,
                        fixes: vec![fix],
                    }),
                }
            }
        }
        Ok(Some(groups))
    }

    fn processed_s(&self) -> f64 {
        self.samples_done as f64 / self.synth.sample_rate_hz()
    }

    fn period_m(&self) -> f64 {
        SPEED_OF_LIGHT_M_S * SHORT_CODE_LENGTH as f64 / CHIP_RATE_HZ
    }

    fn measurement_interval_s(&self) -> f64 {
        SHORT_CODE_LENGTH as f64 / CHIP_RATE_HZ
    }

    fn carrier_hz(&self) -> f64 {
        self.synth.carrier_hz()
    }

    fn system(&self) -> System {
        System::Cdma
    }

    fn transmitter(&self, code: u16) -> Option<&TransmitterId> {
        self.tx_ids.get(&code)
    }

    fn code_epoch_offset_m(&self) -> f64 {
        SPEED_OF_LIGHT_M_S * self.synth.code_epoch_offset_s()
    }
}
