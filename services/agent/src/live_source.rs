//! [`LiveSource`]: the cdma2000 or LTE receiver on live IQ blocks from a front end on the same
//! host (`cellnav-frontend`, iceoryx2 shared memory; issue 4 item 5, issue 5 item 4).
//!
//! The source subscribes to the front end's service `cellnav/iq/{service}`
//! ([`cellnav_frontend::IqSubscriber`]); any number of agents can subscribe to one front end.
//! Each block's samples are read where they lie in shared memory
//! ([`cellnav_frontend::ReceivedBlock::complex_samples`], a `&[Complex32]` view of the
//! payload: no copy on the agent's side before the receiver) and pushed into the receiver:
//! [`cellnav_cdma::receiver::Receiver`] (chapter Section 5.2, Figure 12) or
//! [`cellnav_lte::receiver::LteReceiver`] (chapter Figure 30).
//!
//! # Block headers
//! Every block's header is checked before its samples are used: the payload length against
//! `sample_count`, the sample rate and centre frequency (finite, positive, and equal to the
//! configured ones when configured; constant within a stream), and the source format (a
//! known code; the configured one when configured). The shared-memory payload is always
//! complex f32 whatever the source file's format was. A refused block degrades the source's
//! health with the reason (and the error is logged once per stream); the rest of that stream
//! is skipped, and a later stream that passes is used.
//!
//! # Continuity
//! A receiver run covers one stretch of gap-free samples of one stream. A new stream (a
//! restarted front end), a gap in the sequence numbers or in `first_sample_index`, or a
//! timestamp that disagrees with the sample count by more than [`TIMESTAMP_TOLERANCE_NS`]
//! ends the run: the gap is logged (warning) and counted ([`LiveStats`]), and the receiver is
//! restarted on the next block (its loops cannot bridge missing samples; a restarted
//! receiver acquires again, chapter Section 5.2.1). Blocks a dead front end left in the
//! queue are dropped.
//!
//! # Epochs
//! Epochs are on a grid of the configured rate in GPS time, from the block timestamps
//! (`t0` = GPS time of the run's first sample; receiver time `t` = `t0 + n / f_s`). An
//! epoch at `t_k` carries, for every channel with a measurement on each side of `t_k` (at
//! most 1.5 measurement intervals apart: 26.67 ms CDMA, 10 ms LTE), the pseudorange
//! interpolated linearly to `t_k` (the error is `rho'' dt^2 / 8`, below 1 mm); channels
//! without both sides are left out of that epoch. An epoch is out once the samples to
//! `t_k + 3` intervals are processed. Epoch times only increase: after a restart, the grid
//! resumes after the last epoch sent.
//!
//! Mapping (receiver -> wire), as [`crate::SignalSource`] does it:
//! - transmitter: CDMA `TransmitterId::cdma(f_c, PILOT_PN)` with the PN offset of the
//!   channel's decoded Sync Channel Message (chapter Figure 15; held back until one is
//!   decoded, and relabelled by `64 (label - PILOT_PN) T_c c`), LTE `TransmitterId::lte(f_c,
//!   PCI)`; `f_c` is the header's centre frequency; no site (the live source has no map);
//! - pseudorange: the receiver's (LTE: with the CRS timing correction when present), plus
//!   the code epoch of the run's first sample from its GPS timestamp, `c (t0 mod T_a)`
//!   (`T_a` = 2 s for cdma2000, whose short code is aligned with even seconds of system time,
//!   TIA/EIA-95-B §1.2; 10 ms for LTE frames, TS 36.211 §4.1, which assumes frame timing
//!   aligned with GPS time as in synchronised networks), then placed on one branch with
//!   [`Unwrapper`]. With a front end whose timestamps are GPS time, that makes the
//!   pseudoranges the same quantity across receiver restarts (`rho` modulo the ambiguity
//!   period, chapter eq. (3)), instead of one arbitrary offset per run;
//! - sigma, C/N0, Doppler, lock time: the receiver's; no carrier phase.
//!
//! # Role and GNSS
//! The live source has no GNSS input: its epochs carry no fix, and its vehicle is a navigator
//! (a mapper needs its own GNSS state, chapter Section 4.1; `cellnav-agent` refuses `--role
//! mapper` with `--frontend`).
//!
//! # Health
//! [`LiveSource::health`] gives a `watch` channel of [`SourceHealth`] for
//! [`crate::serve_with_health`]: degraded before the first accepted block, when the front end's
//! process is gone (iceoryx2 node monitoring, checked every `liveness_interval`), when no block
//! came for `stall_timeout`, or when a header is refused; healthy again at the next accepted
//! block. The source keeps its subscription throughout, so a restarted front end is received
//! again. Once a health receiver was taken and every one is dropped (the agent stopped), the
//! source ends.

use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::str::FromStr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError, mpsc};
use std::time::{Duration, Instant};

use anyhow::{Context, anyhow};
use cellnav_cdma::receiver::{Receiver as CdmaReceiver, ReceiverConfig as CdmaReceiverConfig};
use cellnav_cdma::short_code::{CHIP_RATE_HZ, SHORT_CODE_LENGTH};
use cellnav_dsp::iq::SampleFormat;
use cellnav_frontend::block::format_from_code;
use cellnav_frontend::{
    FrontEndState, IqBlockHeader, IqSubscriber, ReceivedBlock, ServiceConfig, SubscriberEvent,
};
use cellnav_geo::SPEED_OF_LIGHT_M_S;
use cellnav_lte::receiver::{
    LteReceiver, ReceiverConfig as LteReceiverConfig, ReceiverEvent as LteEvent,
};
use cellnav_proto::ids::{Role, System, TransmitterId};
use cellnav_proto::messages::PseudorangeMeasurement;
use num_complex::Complex32;
use serde::Serialize;
use tokio::sync::watch;

use crate::serve::SourceHealth;
use crate::signal_source::cdma::{PnEvent, PnLabels};
use crate::signal_source::lte::SETTLE_BANDWIDTH_PRODUCT;
use crate::signal_source::{ChannelFix, Unwrapper};
use crate::source::{AgentEpoch, MeasurementSource};

/// A block timestamp further than this from `t0 + n / f_s` breaks continuity (ns).
pub const TIMESTAMP_TOLERANCE_NS: i64 = 1_000;

/// Default epoch rate (Hz): the chapter's experiments' 10 Hz.
pub const DEFAULT_EPOCH_RATE_HZ: f64 = 10.0;

/// Default time without a block before the source is degraded.
pub const DEFAULT_STALL_TIMEOUT: Duration = Duration::from_secs(1);

/// Default interval between checks that the front end's process is alive.
pub const DEFAULT_LIVENESS_INTERVAL: Duration = Duration::from_millis(100);

/// Default LTE DLL noise bandwidth (Hz): the scenarios' value for moving vehicles. (The
/// chapter's 0.001 Hz for a static receiver pulls in over hours, see [`LiveConfig`].)
pub const DEFAULT_LTE_DLL_BANDWIDTH_HZ: f64 = 5.0;

/// Sleep between empty polls of the subscriber (iceoryx2 needs a receive at least every
/// `subscriber_buffer_blocks` blocks, see `cellnav_frontend`).
const IDLE_POLL: Duration = Duration::from_millis(1);

/// The receiver a live source runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LiveSystem {
    /// cdma2000 pilots ([`cellnav_cdma::receiver::Receiver`]).
    Cdma,
    /// LTE cells ([`cellnav_lte::receiver::LteReceiver`]).
    Lte,
}

impl FromStr for LiveSystem {
    type Err = anyhow::Error;
    fn from_str(s: &str) -> anyhow::Result<Self> {
        match s {
            "cdma" => Ok(Self::Cdma),
            "lte" => Ok(Self::Lte),
            _ => Err(anyhow!("system {s:?}: expected cdma or lte")),
        }
    }
}

impl From<LiveSystem> for System {
    fn from(s: LiveSystem) -> Self {
        match s {
            LiveSystem::Cdma => System::Cdma,
            LiveSystem::Lte => System::Lte,
        }
    }
}

/// Settings of a [`LiveSource`].
#[derive(Debug, Clone, PartialEq)]
pub struct LiveConfig {
    /// Front-end service name (`cellnav/iq/{service}`).
    pub service: String,
    /// Receiver to run.
    pub system: LiveSystem,
    /// Expected sample rate (Hz); `None` accepts the front end's.
    pub sample_rate_hz: Option<f64>,
    /// Expected RF centre frequency (Hz); `None` accepts the front end's.
    pub center_frequency_hz: Option<f64>,
    /// Expected source format; `None` accepts any known one.
    pub source_format: Option<SampleFormat>,
    /// Epoch rate (Hz). Default [`DEFAULT_EPOCH_RATE_HZ`].
    pub epoch_rate_hz: f64,
    /// No block for this long degrades the source. Default [`DEFAULT_STALL_TIMEOUT`].
    pub stall_timeout: Duration,
    /// Front-end liveness check interval. Default [`DEFAULT_LIVENESS_INTERVAL`].
    pub liveness_interval: Duration,
    /// The service's settings (they must match the front end's: subscribers, buffer).
    pub service_config: ServiceConfig,
    /// LTE: neighbour cells searched for by identity (chapter Section 6.2.2).
    pub lte_neighbour_pcis: Vec<u16>,
    /// LTE: DLL noise bandwidth (Hz, chapter Section 6.3). A cell's pseudoranges are held back
    /// for its first `SETTLE_BANDWIDTH_PRODUCT / B` s of lock (1.4 s at the default 5 Hz),
    /// while the loop pulls in from the acquisition's timing: the receiver's sigma is the
    /// settled loop's and would understate the error before.
    pub lte_dll_bandwidth_hz: f64,
}

impl LiveConfig {
    /// Defaults for `system` on front end `service`.
    pub fn new(service: &str, system: LiveSystem) -> Self {
        Self {
            service: service.to_owned(),
            system,
            sample_rate_hz: None,
            center_frequency_hz: None,
            source_format: None,
            epoch_rate_hz: DEFAULT_EPOCH_RATE_HZ,
            stall_timeout: DEFAULT_STALL_TIMEOUT,
            liveness_interval: DEFAULT_LIVENESS_INTERVAL,
            service_config: ServiceConfig::new(service),
            lte_neighbour_pcis: Vec::new(),
            lte_dll_bandwidth_hz: DEFAULT_LTE_DLL_BANDWIDTH_HZ,
        }
    }

    /// Checks the settings; the error names the field.
    pub fn validate(&self) -> anyhow::Result<()> {
        self.service_config
            .iceoryx_service_name()
            .context("front-end service")?;
        if self.service_config.service != self.service {
            anyhow::bail!(
                "service {:?} and service_config.service {:?} differ",
                self.service,
                self.service_config.service
            );
        }
        for (name, v) in [
            ("sample_rate_hz", self.sample_rate_hz),
            ("center_frequency_hz", self.center_frequency_hz),
        ] {
            if let Some(v) = v
                && !(v.is_finite() && v > 0.0)
            {
                anyhow::bail!("{name} {v} must be a finite number > 0");
            }
        }
        if !(self.epoch_rate_hz > 0.0 && self.epoch_rate_hz <= 100.0) {
            anyhow::bail!("epoch_rate_hz {} must be in (0, 100]", self.epoch_rate_hz);
        }
        if self.stall_timeout.is_zero() || self.liveness_interval.is_zero() {
            anyhow::bail!("stall_timeout and liveness_interval must be > 0");
        }
        // Chapter eq. (41)'s loop: 2 B T_sub < 1 with T_sub one 10 ms frame.
        if !(self.lte_dll_bandwidth_hz > 0.0 && self.lte_dll_bandwidth_hz < 50.0) {
            anyhow::bail!(
                "lte_dll_bandwidth_hz {} must be in (0, 50) Hz",
                self.lte_dll_bandwidth_hz
            );
        }
        if let Some(p) = self.lte_neighbour_pcis.iter().find(|&&p| p > 503) {
            anyhow::bail!("lte_neighbour_pcis: {p} is not a PCI (0..=503)");
        }
        Ok(())
    }

    fn period_ns(&self) -> i64 {
        (1e9 / self.epoch_rate_hz).round() as i64
    }
}

/// Checks a block's header against the configuration and its payload length (see the
/// module); the error says which field is wrong and both values.
pub fn check_header(h: &IqBlockHeader, payload_len: usize, cfg: &LiveConfig) -> Result<(), String> {
    if h.sample_count as usize != payload_len {
        return Err(format!(
            "block {}: header sample_count {} but {payload_len} samples",
            h.sequence, h.sample_count
        ));
    }
    if !(h.sample_rate_hz.is_finite() && h.sample_rate_hz > 0.0) {
        return Err(format!(
            "sample rate {} Hz is not a positive number",
            h.sample_rate_hz
        ));
    }
    if let Some(want) = cfg.sample_rate_hz
        && (h.sample_rate_hz - want).abs() > 1e-6 * want
    {
        return Err(format!(
            "sample rate {} Hz, configured {want} Hz",
            h.sample_rate_hz
        ));
    }
    if !(h.center_frequency_hz.is_finite() && h.center_frequency_hz > 0.0) {
        return Err(format!(
            "centre frequency {} Hz is not a positive number",
            h.center_frequency_hz
        ));
    }
    if let Some(want) = cfg.center_frequency_hz
        && (h.center_frequency_hz - want).abs() > 1.0
    {
        return Err(format!(
            "centre frequency {} Hz, configured {want} Hz",
            h.center_frequency_hz
        ));
    }
    let Some(format) = format_from_code(h.source_format) else {
        return Err(format!("unknown source format code {}", h.source_format));
    };
    if let Some(want) = cfg.source_format
        && want != format
    {
        return Err(format!("source format {format}, configured {want}"));
    }
    Ok(())
}

/// Counters of a live source (see [`LiveSource::stats`]).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct LiveStats {
    /// Blocks pushed into a receiver.
    pub blocks: u64,
    /// Samples pushed.
    pub samples: u64,
    /// Receiver runs started (streams, and restarts after gaps).
    pub receiver_runs: u64,
    /// Discontinuities inside a stream (sequence, sample index or timestamp).
    pub gaps: u64,
    /// Blocks missing in those gaps (from the sequence numbers).
    pub missed_blocks: u64,
    /// Blocks refused for their header.
    pub refused_blocks: u64,
    /// Blocks of a dead front end dropped after its loss was seen.
    pub stale_blocks: u64,
    /// Times the front end's process was found gone.
    pub front_end_losses: u64,
    /// Times no block came for the stall timeout.
    pub stalls: u64,
    /// Epochs produced.
    pub epochs: u64,
    /// Pseudoranges in them.
    pub pseudoranges: u64,
    /// The last refusal or receiver error.
    pub last_error: Option<String>,
}

/// One channel's measurement at a receiver instant.
#[derive(Debug, Clone, PartialEq)]
struct Meas {
    /// Receiver time (s from the run's first sample).
    t_s: f64,
    fix: ChannelFix,
}

/// What a receiver push produced.
enum RxOut {
    Fix(u16, Meas),
    Lost(u16),
    /// A cell's decoded global identity (LTE: the ECGI of its SIB1).
    GlobalId(u16, String),
}

/// The receiver of one run.
enum Rx {
    Cdma {
        rx: Box<CdmaReceiver>,
        /// Receiver label -> decoded PILOT_PN.
        labels: PnLabels,
    },
    Lte {
        rx: Box<LteReceiver>,
        /// Lock time before a cell's pseudoranges are passed on (s).
        settle_s: f64,
    },
}

impl Rx {
    fn new(cfg: &LiveConfig, fs: f64, fc: f64) -> anyhow::Result<Self> {
        Ok(match cfg.system {
            LiveSystem::Cdma => {
                let rx = CdmaReceiver::new(CdmaReceiverConfig::new(fs, fc)).with_context(|| {
                    format!("front end at {fs} Hz: the cdma2000 receiver cannot run on it")
                })?;
                Self::Cdma {
                    rx: Box::new(rx),
                    labels: PnLabels::default(),
                }
            }
            LiveSystem::Lte => {
                let mut c = LteReceiverConfig::new(fs);
                c.pseudorange_rate_hz = 100.0; // every frame: interpolation over 10 ms
                c.neighbour_pcis.clone_from(&cfg.lte_neighbour_pcis);
                c.tracking.dll_bandwidth_hz = cfg.lte_dll_bandwidth_hz;
                let rx = LteReceiver::new(c).with_context(|| {
                    format!("front end at {fs} Hz: the LTE receiver cannot run on it")
                })?;
                Self::Lte {
                    rx: Box::new(rx),
                    settle_s: SETTLE_BANDWIDTH_PRODUCT / cfg.lte_dll_bandwidth_hz,
                }
            }
        })
    }

    /// Ambiguity period of the pseudoranges (m).
    fn period_m(&self) -> f64 {
        match self {
            Self::Cdma { .. } => SPEED_OF_LIGHT_M_S * SHORT_CODE_LENGTH as f64 / CHIP_RATE_HZ,
            Self::Lte { .. } => SPEED_OF_LIGHT_M_S * 0.01,
        }
    }

    /// Interval between a channel's measurements (s).
    fn interval_s(&self) -> f64 {
        match self {
            Self::Cdma { .. } => SHORT_CODE_LENGTH as f64 / CHIP_RATE_HZ,
            Self::Lte { .. } => 0.01,
        }
    }

    /// Period in GPS time with which the transmitters' codes are aligned (ns).
    fn alignment_ns(&self) -> i64 {
        match self {
            Self::Cdma { .. } => 2_000_000_000,
            Self::Lte { .. } => 10_000_000,
        }
    }

    fn push(&mut self, x: &[Complex32], fs: f64) -> anyhow::Result<Vec<RxOut>> {
        let mut out = Vec::new();
        match self {
            Self::Cdma { rx, labels } => {
                for e in rx.push(x).context("cdma receiver")? {
                    match labels.handle(e) {
                        Some(PnEvent::Lost(pn)) => out.push(RxOut::Lost(pn)),
                        Some(PnEvent::Fix { sample_index, fix }) => out.push(RxOut::Fix(
                            fix.code,
                            Meas {
                                t_s: sample_index as f64 / fs,
                                fix,
                            },
                        )),
                        None => {}
                    }
                }
            }
            Self::Lte { rx, settle_s } => {
                for e in rx.push(x).context("LTE receiver")? {
                    match e {
                        LteEvent::Lost { cell_id, .. } => out.push(RxOut::Lost(cell_id)),
                        LteEvent::SystemInformation { cell_id, info } => {
                            if let Some(id) = info.global_cell_id() {
                                out.push(RxOut::GlobalId(cell_id, id));
                            }
                        }
                        // The DLL is still pulling in.
                        LteEvent::Pseudorange(p) if p.lock_time_s < *settle_s => {}
                        LteEvent::Pseudorange(p) => out.push(RxOut::Fix(
                            p.cell_id,
                            Meas {
                                t_s: p.code_start_s,
                                fix: ChannelFix {
                                    code: p.cell_id,
                                    // The tracked (SSS) pseudorange, whose sigma eq. (41)
                                    // gives; the per-frame CRS correction is not smoothed
                                    // and scatters several times that (issue 5 note).
                                    pseudorange_m: p.pseudorange_m,
                                    sigma_m: p.sigma_m,
                                    cn0_db_hz: p.cn0_db_hz,
                                    doppler_hz: p.doppler_hz,
                                    lock_time_s: p.lock_time_s,
                                },
                            },
                        )),
                        _ => {}
                    }
                }
            }
        }
        Ok(out)
    }
}

/// One receiver run over gap-free samples of one stream.
struct Run {
    stream_id: u64,
    next_sequence: u64,
    next_sample: u64,
    first_sample: u64,
    sample_rate_hz: f64,
    center_frequency_hz: f64,
    source_format: u32,
    /// GPS time of the run's first sample (ns).
    t0_ns: i64,
    samples: u64,
    rx: Rx,
    history: BTreeMap<u16, VecDeque<Meas>>,
    /// Decoded global identities by channel code (kept when a channel is lost).
    global_ids: BTreeMap<u16, String>,
    unwrapper: Unwrapper,
    next_epoch_ns: i64,
}

impl Run {
    fn start(cfg: &LiveConfig, h: &IqBlockHeader, after_ns: Option<i64>) -> anyhow::Result<Self> {
        let rx = Rx::new(cfg, h.sample_rate_hz, h.center_frequency_hz)?;
        let period = cfg.period_ns();
        let from = after_ns.map_or(h.timestamp_gps_ns, |t| {
            t.saturating_add(1).max(h.timestamp_gps_ns)
        });
        Ok(Self {
            stream_id: h.stream_id,
            next_sequence: h.sequence,
            next_sample: h.first_sample_index,
            first_sample: h.first_sample_index,
            sample_rate_hz: h.sample_rate_hz,
            center_frequency_hz: h.center_frequency_hz,
            source_format: h.source_format,
            t0_ns: h.timestamp_gps_ns,
            samples: 0,
            unwrapper: Unwrapper::new(rx.period_m()),
            rx,
            history: BTreeMap::new(),
            global_ids: BTreeMap::new(),
            // The first multiple of the period at or after `from`.
            next_epoch_ns: from.div_euclid(period) * period
                + if from.rem_euclid(period) == 0 {
                    0
                } else {
                    period
                },
        })
    }

    /// Why `h` does not continue this run, if it does not.
    fn discontinuity(&self, h: &IqBlockHeader) -> Option<String> {
        if h.stream_id != self.stream_id {
            return Some(format!("new stream {} (front end restarted)", h.stream_id));
        }
        if h.sequence != self.next_sequence {
            return Some(format!(
                "sequence {} after {} ({} blocks missing)",
                h.sequence,
                self.next_sequence.wrapping_sub(1),
                h.sequence.saturating_sub(self.next_sequence)
            ));
        }
        if h.first_sample_index != self.next_sample {
            return Some(format!(
                "first sample {} where {} was next",
                h.first_sample_index, self.next_sample
            ));
        }
        if h.sample_rate_hz != self.sample_rate_hz
            || h.center_frequency_hz != self.center_frequency_hz
            || h.source_format != self.source_format
        {
            return Some("sample rate, centre frequency or format changed".into());
        }
        let n = (h.first_sample_index - self.first_sample) as f64;
        let predicted = self.t0_ns as f64 + n / self.sample_rate_hz * 1e9;
        let off = h.timestamp_gps_ns as f64 - predicted;
        if off.abs() > TIMESTAMP_TOLERANCE_NS as f64 {
            return Some(format!("timestamp {} ns off the sample count", off.round()));
        }
        None
    }

    fn push(&mut self, h: &IqBlockHeader, x: &[Complex32]) -> anyhow::Result<()> {
        self.next_sequence = h.sequence + 1;
        self.next_sample = h.first_sample_index + x.len() as u64;
        for out in self.rx.push(x, self.sample_rate_hz)? {
            match out {
                RxOut::Fix(code, m) => self.history.entry(code).or_default().push_back(m),
                RxOut::Lost(code) => {
                    self.history.remove(&code);
                }
                RxOut::GlobalId(code, id) => {
                    self.global_ids.insert(code, id);
                }
            }
        }
        self.samples += x.len() as u64;
        Ok(())
    }

    /// Receiver time of GPS time `t_ns` (s).
    fn rx_time_s(&self, t_ns: i64) -> f64 {
        (t_ns - self.t0_ns) as f64 * 1e-9
    }

    /// Every epoch whose measurements are all in.
    fn ready_epochs(&mut self, period_ns: i64) -> Vec<AgentEpoch> {
        let interval = self.rx.interval_s();
        let processed_s = self.samples as f64 / self.sample_rate_hz;
        let mut epochs = Vec::new();
        while processed_s >= self.rx_time_s(self.next_epoch_ns) + 3.0 * interval {
            let t_ns = self.next_epoch_ns;
            epochs.push(AgentEpoch {
                time_ns: t_ns,
                pseudoranges: self.pseudoranges_at(self.rx_time_s(t_ns)),
                gnss: None,
                imu: None,
            });
            self.next_epoch_ns += period_ns;
        }
        // Keep, per channel, the last measurement before the next epoch and what follows.
        let next_s = self.rx_time_s(self.next_epoch_ns);
        for h in self.history.values_mut() {
            while h.len() > 1 && h.get(1).is_some_and(|m| m.t_s <= next_s) {
                h.pop_front();
            }
        }
        self.history.retain(|_, h| !h.is_empty());
        epochs
    }

    fn pseudoranges_at(&mut self, t_s: f64) -> Vec<PseudorangeMeasurement> {
        let p = self.rx.period_m();
        let max_gap = 1.5 * self.rx.interval_s();
        let carrier_hz = self.center_frequency_hz.round() as u64;
        let system = match self.rx {
            Rx::Cdma { .. } => LiveSystem::Cdma,
            Rx::Lte { .. } => LiveSystem::Lte,
        };
        // The code epoch of the run's first sample (see the module).
        let align = self.rx.alignment_ns();
        let epoch_offset_m = SPEED_OF_LIGHT_M_S * self.t0_ns.rem_euclid(align) as f64 * 1e-9;
        let mut picked: Vec<(TransmitterId, ChannelFix, f64)> = Vec::new();
        for (&code, h) in &self.history {
            let Some((a, b)) = h
                .iter()
                .zip(h.iter().skip(1))
                .find(|(a, b)| a.t_s <= t_s && t_s <= b.t_s)
            else {
                continue;
            };
            let span = b.t_s - a.t_s;
            if !(span > 0.0 && span <= max_gap) {
                continue;
            }
            let frac = (t_s - a.t_s) / span;
            let d = crate::signal_source::unwrap::wrap_half_open(
                b.fix.pseudorange_m - a.fix.pseudorange_m,
                p,
            );
            let value = a.fix.pseudorange_m + frac * d + epoch_offset_m;
            let near = if frac <= 0.5 { a } else { b };
            let mut fix = near.fix.clone();
            fix.lock_time_s = (a.fix.lock_time_s + (t_s - a.t_s)).max(0.0);
            let mut tx = match system {
                LiveSystem::Cdma => TransmitterId::cdma(carrier_hz, code),
                LiveSystem::Lte => TransmitterId::lte(carrier_hz, code),
            };
            tx.global_id = self.global_ids.get(&code).cloned();
            if tx.validate().is_err() {
                continue;
            }
            picked.push((tx, fix, value));
        }
        let mut raw: Vec<f64> = picked.iter().map(|(_, _, v)| *v).collect();
        let reference = picked
            .iter()
            .enumerate()
            .max_by(|x, y| x.1.1.lock_time_s.total_cmp(&y.1.1.lock_time_s))
            .map_or(0, |(i, _)| i);
        self.unwrapper.unwrap(&mut raw, reference);
        picked
            .into_iter()
            .zip(raw)
            .map(|((tx, f, _), pr)| PseudorangeMeasurement {
                tx,
                pseudorange_m: pr,
                sigma_m: f.sigma_m,
                cn0_db_hz: f.cn0_db_hz,
                doppler_hz: f.doppler_hz,
                carrier_phase_cycles: None,
                lock_time_s: f.lock_time_s,
            })
            .collect()
    }
}

/// Epochs the worker may run ahead of the agent.
const EPOCH_QUEUE: usize = 64;

/// The receiver on a front end's live blocks as a [`MeasurementSource`] (see the module).
///
/// The iceoryx2 subscriber is not `Send`: it lives on a worker thread of its own (created
/// there, with the receiver), which hands epochs to [`MeasurementSource::next_epoch`] over a
/// bounded channel. The worker ends when the source is dropped, or once a health receiver was
/// taken and all are dropped.
pub struct LiveSource {
    cfg: LiveConfig,
    epochs: mpsc::Receiver<AgentEpoch>,
    /// A receiver kept to hand out clones (the worker holds the sender).
    health: watch::Receiver<SourceHealth>,
    health_taken: Arc<AtomicBool>,
    stop: Arc<AtomicBool>,
    stats: Arc<Mutex<LiveStats>>,
}

impl std::fmt::Debug for LiveSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveSource")
            .field("cfg", &self.cfg)
            .field("health", &*self.health.borrow())
            .finish_non_exhaustive()
    }
}

impl LiveSource {
    /// Subscribes to the front end (creating its service when no front end has yet), after
    /// removing the iceoryx2 resources of dead processes on this host, and starts the worker.
    pub fn new(cfg: LiveConfig) -> anyhow::Result<Self> {
        cfg.validate()?;
        let (w_health, health) = watch::channel(SourceHealth::Degraded(format!(
            "waiting for front end {:?}",
            cfg.service
        )));
        let health_taken = Arc::new(AtomicBool::new(false));
        let stop = Arc::new(AtomicBool::new(false));
        let stats = Arc::new(Mutex::new(LiveStats::default()));
        let (out, epochs) = mpsc::sync_channel(EPOCH_QUEUE);
        let (ready_tx, ready_rx) = mpsc::channel::<anyhow::Result<()>>();
        let worker_cfg = cfg.clone();
        let (w_taken, w_stop, w_stats) = (
            Arc::clone(&health_taken),
            Arc::clone(&stop),
            Arc::clone(&stats),
        );
        std::thread::Builder::new()
            .name("cellnav-live-source".into())
            .spawn(move || {
                match cellnav_frontend::remove_stale_resources() {
                    Ok(0) => {}
                    Ok(n) => tracing::info!(
                        nodes = n,
                        "removed stale iceoryx2 resources of dead processes"
                    ),
                    Err(e) => {
                        tracing::warn!(error = %e, "could not check for stale iceoryx2 resources")
                    }
                }
                let sub = match IqSubscriber::new(
                    &worker_cfg.service_config,
                    worker_cfg.liveness_interval,
                )
                .with_context(|| format!("subscribing to front end {:?}", worker_cfg.service))
                {
                    Ok(sub) => sub,
                    Err(e) => {
                        let _ = ready_tx.send(Err(e));
                        return;
                    }
                };
                let _ = ready_tx.send(Ok(()));
                Worker {
                    cfg: worker_cfg,
                    sub,
                    run: None,
                    dead_streams: BTreeSet::new(),
                    refused: None,
                    last_block: None,
                    last_epoch_ns: None,
                    health: w_health,
                    health_taken: w_taken,
                    stop: w_stop,
                    stats: w_stats,
                    out,
                }
                .run();
            })
            .map_err(|e| anyhow!("starting the live source thread: {e}"))?;
        ready_rx
            .recv()
            .map_err(|_| anyhow!("the live source thread ended before subscribing"))??;
        Ok(Self {
            cfg,
            epochs,
            health,
            health_taken,
            stop,
            stats,
        })
    }

    /// The source's health (for [`crate::serve_with_health`]).
    pub fn health(&mut self) -> watch::Receiver<SourceHealth> {
        self.health_taken.store(true, Ordering::Relaxed);
        self.health.clone()
    }

    /// The counters, shared (clone the handle before boxing the source).
    pub fn stats(&self) -> Arc<Mutex<LiveStats>> {
        Arc::clone(&self.stats)
    }
}

impl Drop for LiveSource {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}

impl MeasurementSource for LiveSource {
    fn next_epoch(&mut self) -> Option<AgentEpoch> {
        self.epochs.recv().ok()
    }

    fn period_ns(&self) -> i64 {
        self.cfg.period_ns()
    }

    fn role(&self) -> Option<Role> {
        Some(Role::Navigator)
    }

    fn systems(&self) -> Vec<System> {
        vec![self.cfg.system.into()]
    }
}

/// The worker thread's state: the subscriber, the receiver run, health and counters.
struct Worker {
    cfg: LiveConfig,
    sub: IqSubscriber,
    run: Option<Run>,
    /// Streams of front ends seen dead: their leftover blocks are dropped.
    dead_streams: BTreeSet<u64>,
    /// The stream whose header was refused, and why.
    refused: Option<(u64, String)>,
    last_block: Option<Instant>,
    last_epoch_ns: Option<i64>,
    health: watch::Sender<SourceHealth>,
    health_taken: Arc<AtomicBool>,
    stop: Arc<AtomicBool>,
    stats: Arc<Mutex<LiveStats>>,
    out: mpsc::SyncSender<AgentEpoch>,
}

impl Worker {
    fn run(mut self) {
        loop {
            if self.stop.load(Ordering::Relaxed)
                || (self.health_taken.load(Ordering::Relaxed) && self.health.receiver_count() <= 1)
            {
                return; // the source was dropped, or the agent stopped
            }
            match self.step() {
                Ok(Some(epochs)) => {
                    for e in epochs {
                        if self.out.send(e).is_err() {
                            return;
                        }
                    }
                }
                Ok(None) => std::thread::sleep(IDLE_POLL),
                Err(e) => {
                    let why = format!("front end {:?}: subscriber failed: {e:#}", self.cfg.service);
                    tracing::error!(reason = %why, "IQ subscriber");
                    self.stat(|s| s.last_error = Some(why.clone()));
                    self.set_health(SourceHealth::Degraded(why));
                    std::thread::sleep(self.cfg.liveness_interval);
                }
            }
        }
    }

    fn stat(&self, f: impl FnOnce(&mut LiveStats)) {
        f(&mut self.stats.lock().unwrap_or_else(PoisonError::into_inner));
    }

    fn set_health(&self, h: SourceHealth) {
        self.health.send_if_modified(|now| {
            if *now == h {
                return false;
            }
            match &h {
                SourceHealth::Healthy => {
                    tracing::info!(service = %self.cfg.service, "front end healthy")
                }
                SourceHealth::Degraded(why) => {
                    tracing::warn!(service = %self.cfg.service, reason = %why, "front end degraded")
                }
            }
            *now = h;
            true
        });
    }

    fn healthy(&self) -> bool {
        *self.health.borrow() == SourceHealth::Healthy
    }

    /// Feeds one block; returns the epochs it completed.
    fn on_block(&mut self, b: &ReceivedBlock) -> Vec<AgentEpoch> {
        let h = *b.header();
        if self.dead_streams.contains(&h.stream_id) {
            self.stat(|s| s.stale_blocks += 1);
            return Vec::new();
        }
        if let Some((stream, _)) = &self.refused
            && *stream == h.stream_id
        {
            self.stat(|s| s.refused_blocks += 1);
            return Vec::new();
        }
        let samples = b.complex_samples();
        if let Err(why) = check_header(&h, samples.len(), &self.cfg) {
            self.refuse(
                h.stream_id,
                format!("front end {:?}: {why}", self.cfg.service),
            );
            return Vec::new();
        }
        if let Some(run) = &self.run
            && let Some(why) = run.discontinuity(&h)
        {
            let same_stream = run.stream_id == h.stream_id;
            let missed = if same_stream {
                h.sequence.saturating_sub(run.next_sequence)
            } else {
                0
            };
            if same_stream {
                tracing::warn!(service = %self.cfg.service, stream = h.stream_id, %why, "gap in the IQ stream: restarting the receiver");
                self.stat(|s| {
                    s.gaps += 1;
                    s.missed_blocks += missed;
                });
            } else {
                tracing::info!(service = %self.cfg.service, %why, "new IQ stream: restarting the receiver");
            }
            self.run = None;
        }
        if self.run.is_none() {
            match Run::start(&self.cfg, &h, self.last_epoch_ns) {
                Ok(run) => {
                    tracing::info!(service = %self.cfg.service, stream = h.stream_id,
                        sample_rate_hz = h.sample_rate_hz, center_frequency_hz = h.center_frequency_hz,
                        format = %format_from_code(h.source_format).map_or_else(|| "?".into(), |f| f.to_string()),
                        "receiver started");
                    self.run = Some(run);
                    self.stat(|s| s.receiver_runs += 1);
                }
                Err(e) => {
                    self.refuse(
                        h.stream_id,
                        format!("front end {:?}: {e:#}", self.cfg.service),
                    );
                    return Vec::new();
                }
            }
        }
        self.last_block = Some(Instant::now());
        self.set_health(SourceHealth::Healthy);
        let period = self.cfg.period_ns();
        let Some(run) = self.run.as_mut() else {
            return Vec::new();
        };
        if let Err(e) = run.push(&h, samples) {
            let why = format!("{e:#}");
            tracing::error!(service = %self.cfg.service, error = %why, "receiver failed: restarting it");
            self.run = None;
            self.stat(|s| s.last_error = Some(why));
            return Vec::new();
        }
        let epochs = run.ready_epochs(period);
        let n = samples.len() as u64;
        let prs: u64 = epochs.iter().map(|e| e.pseudoranges.len() as u64).sum();
        if let Some(last) = epochs.last() {
            self.last_epoch_ns = Some(last.time_ns);
        }
        self.stat(|s| {
            s.blocks += 1;
            s.samples += n;
            s.epochs += epochs.len() as u64;
            s.pseudoranges += prs;
        });
        epochs
    }

    fn refuse(&mut self, stream: u64, why: String) {
        tracing::error!(stream, reason = %why, "IQ stream refused");
        self.stat(|s| {
            s.refused_blocks += 1;
            s.last_error = Some(why.clone());
        });
        if self.run.as_ref().is_some_and(|r| r.stream_id == stream) {
            self.run = None;
        }
        self.set_health(SourceHealth::Degraded(why.clone()));
        self.refused = Some((stream, why));
    }

    fn on_lost(&mut self) {
        if let Some(run) = self.run.take() {
            self.dead_streams.insert(run.stream_id);
        }
        self.stat(|s| s.front_end_losses += 1);
        self.set_health(SourceHealth::Degraded(format!(
            "front end {:?} lost (its process is gone)",
            self.cfg.service
        )));
    }

    /// One step: the epochs a block completed, a state change (no epochs), or `None` when
    /// nothing was waiting. `Err` when the subscriber failed.
    fn step(&mut self) -> anyhow::Result<Option<Vec<AgentEpoch>>> {
        match self.sub.poll()? {
            Some(SubscriberEvent::Block(b)) => return Ok(Some(self.on_block(&b))),
            Some(SubscriberEvent::State(FrontEndState::Lost)) => self.on_lost(),
            Some(SubscriberEvent::State(FrontEndState::Alive)) => {
                tracing::info!(service = %self.cfg.service, "front end alive");
            }
            None => {
                if self.healthy()
                    && self
                        .last_block
                        .is_some_and(|t| t.elapsed() >= self.cfg.stall_timeout)
                {
                    self.stat(|s| s.stalls += 1);
                    self.set_health(SourceHealth::Degraded(format!(
                        "no block from front end {:?} for {:?}",
                        self.cfg.service, self.cfg.stall_timeout
                    )));
                }
                return Ok(None);
            }
        }
        Ok(Some(Vec::new()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cellnav_frontend::block::format_code;

    fn header() -> IqBlockHeader {
        IqBlockHeader {
            stream_id: 1,
            sequence: 0,
            first_sample_index: 0,
            timestamp_gps_ns: 1_000_000_000,
            sent_unix_ns: 0,
            sample_rate_hz: 2.0 * CHIP_RATE_HZ,
            center_frequency_hz: 882.75e6,
            sample_count: 16,
            source_format: format_code(SampleFormat::Ci16Le),
        }
    }

    #[test]
    fn headers_are_checked_field_by_field() {
        let mut cfg = LiveConfig::new("t", LiveSystem::Cdma);
        let h = header();
        check_header(&h, 16, &cfg).expect("accepted");
        let e = check_header(&h, 15, &cfg).expect_err("length");
        assert!(e.contains("sample_count 16") && e.contains("15"), "{e}");
        cfg.sample_rate_hz = Some(1.92e6);
        let e = check_header(&h, 16, &cfg).expect_err("rate");
        assert!(
            e.contains("sample rate 2457600") && e.contains("1920000"),
            "{e}"
        );
        cfg.sample_rate_hz = None;
        cfg.center_frequency_hz = Some(739e6);
        let e = check_header(&h, 16, &cfg).expect_err("fc");
        assert!(e.contains("centre frequency"), "{e}");
        cfg.center_frequency_hz = Some(882.75e6);
        cfg.source_format = Some(SampleFormat::Cf32Le);
        let e = check_header(&h, 16, &cfg).expect_err("format");
        assert!(e.contains("ci16_le") && e.contains("cf32_le"), "{e}");
        cfg.source_format = None;
        let mut bad = h;
        bad.source_format = 99;
        assert!(
            check_header(&bad, 16, &cfg)
                .expect_err("code")
                .contains("99")
        );
        bad = h;
        bad.sample_rate_hz = f64::NAN;
        assert!(check_header(&bad, 16, &cfg).is_err());
        bad = h;
        bad.center_frequency_hz = 0.0;
        assert!(check_header(&bad, 16, &cfg).is_err());
    }

    #[test]
    fn discontinuities_are_named() {
        let cfg = LiveConfig::new("t", LiveSystem::Cdma);
        let h = header();
        let mut run = Run::start(&cfg, &h, None).expect("run");
        let x = vec![Complex32::new(0.0, 0.0); 16];
        run.push(&h, &x).expect("push");
        let mut next = h;
        next.sequence = 1;
        next.first_sample_index = 16;
        next.timestamp_gps_ns += (16.0 / h.sample_rate_hz * 1e9).round() as i64;
        assert_eq!(run.discontinuity(&next), None);
        let mut gap = next;
        gap.sequence = 4;
        assert!(
            run.discontinuity(&gap)
                .expect("gap")
                .contains("3 blocks missing")
        );
        let mut other = next;
        other.stream_id = 2;
        assert!(
            run.discontinuity(&other)
                .expect("new")
                .contains("new stream")
        );
        let mut late = next;
        late.timestamp_gps_ns += 5_000;
        assert!(
            run.discontinuity(&late)
                .expect("time")
                .contains("timestamp")
        );
        // A sample rate the cdma2000 receiver cannot take is refused with the reason.
        let mut odd = h;
        odd.sample_rate_hz = 1.92e6;
        let e = Run::start(&cfg, &odd, None).err().expect("refused");
        assert!(format!("{e:#}").contains("sample_rate_hz"), "{e:#}");
    }

    #[test]
    fn epoch_grid_is_on_gps_multiples_and_resumes_after_the_last() {
        let cfg = LiveConfig::new("t", LiveSystem::Cdma);
        let mut h = header();
        h.timestamp_gps_ns = 1_234_567_890;
        let run = Run::start(&cfg, &h, None).expect("run");
        assert_eq!(run.next_epoch_ns, 1_300_000_000);
        h.timestamp_gps_ns = 1_300_000_000;
        assert_eq!(
            Run::start(&cfg, &h, None).expect("run").next_epoch_ns,
            1_300_000_000
        );
        // After a restart, strictly after the last epoch sent.
        let run = Run::start(&cfg, &h, Some(1_300_000_000)).expect("run");
        assert_eq!(run.next_epoch_ns, 1_400_000_000);
        let run = Run::start(&cfg, &h, Some(5_000_000_000)).expect("run");
        assert_eq!(run.next_epoch_ns, 5_100_000_000);
    }

    #[test]
    fn interpolation_between_measurements_and_the_code_epoch() {
        let cfg = LiveConfig::new("t", LiveSystem::Cdma);
        let mut h = header();
        // t0 = 0.5 s past an even second: the code epoch adds c * 0.5 s, modulo the period.
        h.timestamp_gps_ns = 10_500_000_000;
        let mut run = Run::start(&cfg, &h, None).expect("run");
        let p = run.rx.period_m();
        let fix = |pr: f64, lock: f64| ChannelFix {
            code: 12,
            pseudorange_m: pr,
            sigma_m: 3.0,
            cn0_db_hz: 50.0,
            doppler_hz: 10.0,
            lock_time_s: lock,
        };
        let dt = run.rx.interval_s();
        // Straddling the period edge: p/2 - 10 then p/2 + 10 wrapped to -p/2 + 10.
        run.history.entry(12).or_default().extend([
            Meas {
                t_s: 0.0,
                fix: fix(p / 2.0 - 10.0, 1.0),
            },
            Meas {
                t_s: dt,
                fix: fix(-p / 2.0 + 10.0, 1.0 + dt),
            },
        ]);
        let prs = run.pseudoranges_at(0.25 * dt);
        assert_eq!(prs.len(), 1);
        let offset = crate::signal_source::unwrap::wrap_half_open(SPEED_OF_LIGHT_M_S * 0.5, p);
        let want = crate::signal_source::unwrap::wrap_half_open(p / 2.0 - 5.0 + offset, p);
        assert!(
            (prs[0].pseudorange_m - want).abs() < 1e-6,
            "{} vs {want}",
            prs[0].pseudorange_m
        );
        assert_eq!(prs[0].tx, TransmitterId::cdma(882_750_000, 12));
        assert!((prs[0].lock_time_s - (1.0 + 0.25 * dt)).abs() < 1e-9);
        // Outside the measurements: nothing.
        assert!(run.pseudoranges_at(2.0 * dt).is_empty());
    }
}
