//! `cellnav rx {cdma,lte} INPUT --publish`: the receiver's pseudoranges over Zenoh, as a
//! receiver agent publishes them, so a running mapper or navigator takes them in.
//!
//! The publishing is the agent's own: the epochs become a [`MeasurementSource`] handed to
//! [`cellnav_agent::serve`], which opens the session, declares the liveliness token
//! `cellnav/v1/{fleet}/alive/{role}/{vehicle}`, announces the vehicle
//! ([`cellnav_proto::messages::AgentAnnouncement`], at the first epoch, every 2 s and from a
//! queryable) and publishes each [`cellnav_proto::messages::PseudorangeEpoch`] on
//! `cellnav/v1/{fleet}/obs/{vehicle}/pr` with reliable delivery and blocking congestion
//! control, then undeclares everything and closes the session (which flushes) before the
//! command exits. The receiver runs on the main thread; complete epochs go to the agent's
//! source thread through a bounded channel, so a slow network slows the receiver down
//! instead of dropping epochs.
//!
//! Mapping (receiver -> wire), as the agent's signal-level source
//! (`cellnav_agent::signal_source`) maps its receiver:
//! - transmitter: `TransmitterId::cdma(carrier_hz, PN offset)` (TIA/EIA-95-B pilot PN offset,
//!   chapter Section 5.1.1) or `TransmitterId::lte(carrier_hz, PCI)` (TS 36.211 Section 6.11
//!   physical cell identity, chapter Section 6.1.2), `carrier_hz` the capture's centre
//!   frequency rounded to the hertz (no site: a recording does not know it);
//! - epochs: a grid `t_k = k I` of receiver time from the recording's first sample, `I` the
//!   receiver's actual output interval (whole code periods for CDMA, whole 10 ms frames for
//!   LTE). Each measurement joins the epoch nearest its own time (the next one if that epoch
//!   already holds the same transmitter, so none is dropped) and is carried to `t_k` with its
//!   Doppler, `rho(t_k) = rho(t_i) - lambda f_D (t_k - t_i)` (chapter eq. (10)'s rate). CDMA
//!   pseudoranges already sit on common code-period boundaries (`t_i = t_k`, nothing moves);
//!   LTE frame starts differ per cell by up to half an interval;
//! - pseudorange: the receiver's value modulo the ambiguity period (the 32768-chip short
//!   code, chapter Section 5.1.5; the 10 ms frame for LTE, whose receiver gives
//!   `c * frame start`, chapter Section 6.2), unwrapped relative to the channel locked longest
//!   with the agent's [`Unwrapper`]: every output is `rho_i - c T0 + m P` with one `m`, a
//!   constant the receiver clock bias absorbs. LTE uses the SSS-loop pseudorange with its
//!   eq. (41) sigma (not the CRS-corrected one, which has no sigma of its own);
//! - sigma, C/N0, Doppler, lock time: the receiver's (lock time carried to `t_k`); no carrier
//!   phase (its start is arbitrary per channel), as the agent.
//!
//! Epoch times (GPS ns): the time of the recording's first sample plus `t_k`. The first
//! sample's time is `--start-time` when given (ISO 8601 UTC, it overrides the metadata), else
//! the SigMF `core:datetime` of the first capture that has one (moved back by its
//! `core:sample_start`), else the wall-clock time at the start of the run (stated on stderr).

use std::collections::{BTreeMap, HashMap};
use std::path::Path;
use std::sync::mpsc::{Receiver as StdReceiver, SyncSender, sync_channel};
use std::thread::JoinHandle;

use anyhow::{Context, Result, anyhow, bail};
use cellnav_agent::signal_source::Unwrapper;
use cellnav_agent::{AgentConfig, AgentEpoch, AgentReport, MeasurementSource};
use cellnav_geo::GpsTime;
use cellnav_proto::ids::{Role, System, TransmitterId, check_id};
use cellnav_proto::messages::PseudorangeMeasurement;
use cellnav_service_common::zenoh_cfg;

use crate::cli::PublishArgs;
use crate::recording::Recording;

/// Speed of light (m/s).
const C_M_S: f64 = 299_792_458.0;

/// Epochs the receiver may run ahead of the publisher.
const QUEUE_EPOCHS: usize = 64;

/// How far back in receiver time a later measurement can still land, behind the samples
/// pushed so far (s): the LTE receiver's search looks back three frames and starts a new
/// cell's tracking there; a generous bound.
const LOOKBACK_S: f64 = 0.25;

/// One receiver measurement, in receiver time from the recording's first sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// PN offset (CDMA) or PCI (LTE).
    pub code: u16,
    /// Receiver time of the measurement (s from the first sample).
    pub time_s: f64,
    /// Pseudorange (m), modulo the ambiguity period.
    pub pseudorange_m: f64,
    /// Its standard deviation (m).
    pub sigma_m: f64,
    /// C/N0 (dB-Hz).
    pub cn0_db_hz: f64,
    /// Doppler (Hz).
    pub doppler_hz: f64,
    /// Time tracked (s).
    pub lock_time_s: f64,
}

/// What the receiver tells the publisher about itself.
#[derive(Debug, Clone, Copy)]
pub struct ReceiverInfo {
    /// CDMA or LTE.
    pub system: System,
    /// Carrier (Hz), for the identities and the Doppler carry.
    pub carrier_hz: f64,
    /// Actual interval between a channel's pseudoranges (s).
    pub interval_s: f64,
    /// Ambiguity period of the pseudoranges (m).
    pub period_m: f64,
}

/// Groups measurements into epochs on the grid `k * interval` (see the module).
#[derive(Debug)]
struct Grouper {
    interval_s: f64,
    slots: BTreeMap<i64, BTreeMap<u16, Measurement>>,
    last_slot: HashMap<u16, i64>,
}

impl Grouper {
    fn new(interval_s: f64) -> Self {
        Self {
            interval_s,
            slots: BTreeMap::new(),
            last_slot: HashMap::new(),
        }
    }

    fn push(&mut self, m: Measurement) {
        let mut k = (m.time_s / self.interval_s).round() as i64;
        if let Some(&last) = self.last_slot.get(&m.code) {
            k = k.max(last + 1);
        }
        self.last_slot.insert(m.code, k);
        self.slots.entry(k).or_default().insert(m.code, m);
    }

    /// Removes and returns the epochs no later measurement can join, given that every later
    /// measurement has `time_s >= safe_s` (all of them when `safe_s` is infinite).
    fn ready(&mut self, safe_s: f64) -> Vec<(i64, Vec<Measurement>)> {
        let mut out = Vec::new();
        while let Some((&k, _)) = self.slots.first_key_value() {
            // Slot k takes times below (k + 1/2) I.
            if (k as f64 + 0.5) * self.interval_s > safe_s {
                break;
            }
            if let Some((k, slot)) = self.slots.pop_first() {
                out.push((k, slot.into_values().collect()));
            }
        }
        out
    }
}

/// The agent's source: epochs from the receiver thread.
struct ChannelSource {
    epochs: StdReceiver<AgentEpoch>,
    period_ns: i64,
    system: System,
    role: Role,
    known_height_m: Option<f64>,
}

impl MeasurementSource for ChannelSource {
    fn next_epoch(&mut self) -> Option<AgentEpoch> {
        self.epochs.recv().ok()
    }

    fn period_ns(&self) -> i64 {
        self.period_ns
    }

    fn role(&self) -> Option<Role> {
        Some(self.role)
    }

    fn systems(&self) -> Vec<System> {
        vec![self.system]
    }

    fn known_height_m(&self) -> Option<f64> {
        self.known_height_m
    }
}

/// A running publisher: push measurements, then [`Publisher::finish`].
pub struct Publisher {
    info: ReceiverInfo,
    start_ns: i64,
    grouper: Grouper,
    unwrapper: Unwrapper,
    tx: Option<SyncSender<AgentEpoch>>,
    thread: Option<JoinHandle<Result<AgentReport>>>,
    fleet: String,
    vehicle: String,
    role: Role,
    measurements: u64,
    epochs: u64,
}

/// `s` made a key-expression chunk: characters outside `[A-Za-z0-9_-]` become `-`, at most
/// 64 of them.
fn sanitise_id(s: &str) -> String {
    let id: String = s
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '-'
            }
        })
        .take(64)
        .collect();
    if id.is_empty() { "rx".to_owned() } else { id }
}

/// The default vehicle: the recording's file name without `.sigmf-data` or its extension.
fn default_vehicle(data: &Path) -> String {
    let name = data
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let stem = match name.strip_suffix(".sigmf-data") {
        Some(s) => s.to_owned(),
        None => data
            .file_stem()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default(),
    };
    sanitise_id(&stem)
}

/// Parses an ISO 8601 UTC instant (`cellnav_geo::GpsTime::parse_utc`: fraction and offset
/// from UTC allowed) to GPS time.
pub fn parse_utc(text: &str) -> Result<GpsTime> {
    Ok(GpsTime::parse_utc(text)?)
}

/// The wall-clock time now, GPS.
fn now_gps() -> Result<GpsTime> {
    let unix = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .context("the system clock is before 1970")?;
    // 1970-01-01 to 1980-01-06: 3657 days.
    let ns = i64::try_from(unix.as_nanos()).context("the system clock is past 2262")?
        - 315_964_800 * 1_000_000_000;
    // Read the UTC calendar off the leap-free scale, then apply the leap seconds.
    GpsTime::from_utc(&GpsTime(ns).to_gps_civil()).map_err(|e| anyhow!("system clock: {e}"))
}

/// The SigMF `core:datetime` of the first capture that has one, moved back to sample 0.
fn sigmf_start(rec: &Recording) -> Result<Option<(GpsTime, String)>> {
    let name = rec.data.to_string_lossy();
    let Some(base) = name.strip_suffix(".sigmf-data") else {
        return Ok(None);
    };
    let meta = format!("{base}.sigmf-meta");
    let text = std::fs::read_to_string(&meta)
        .with_context(|| format!("cannot read SigMF metadata {meta}"))?;
    let root: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("SigMF metadata {meta}"))?;
    let Some(captures) = root.get("captures").and_then(|c| c.as_array()) else {
        return Ok(None);
    };
    for (i, c) in captures.iter().enumerate() {
        let Some(dt) = c.get("core:datetime") else {
            continue;
        };
        let field = format!("{meta}: captures[{i}].core:datetime");
        let s = dt
            .as_str()
            .with_context(|| format!("{field} is not a string"))?;
        let t = parse_utc(s).with_context(|| field.clone())?;
        let start = c
            .get("core:sample_start")
            .and_then(serde_json::Value::as_u64)
            .unwrap_or(0);
        let back_ns = (start as f64 / rec.description.sample_rate_hz * 1e9).round() as i64;
        let t0 = t
            .checked_sub_ns(back_ns)
            .with_context(|| format!("{field}: out of range"))?;
        return Ok(Some((t0, format!("{field} {s}"))));
    }
    Ok(None)
}

/// The GPS time of the recording's first sample and where it came from.
fn start_time(args: &PublishArgs, rec: &Recording) -> Result<(GpsTime, String)> {
    if let Some(s) = &args.start_time {
        let t = parse_utc(s).context("--start-time")?;
        return Ok((t, format!("--start-time {s}")));
    }
    if let Some(found) = sigmf_start(rec)? {
        return Ok(found);
    }
    Ok((
        now_gps()?,
        "the time of the run (no --start-time, no SigMF core:datetime)".to_owned(),
    ))
}

/// The agent configuration the flags describe.
fn agent_config(args: &PublishArgs, rec: &Recording) -> Result<AgentConfig> {
    let vehicle = match &args.vehicle {
        Some(v) => v.clone(),
        None => default_vehicle(&rec.data),
    };
    check_id("--vehicle", &vehicle)?;
    let fleet = args
        .fleet
        .clone()
        .unwrap_or_else(|| cellnav_agent::config::DEFAULT_FLEET.to_owned());
    check_id("--fleet", &fleet)?;
    let mut c = AgentConfig::new(&fleet, &vehicle);
    c.role = Some(args.role.unwrap_or(Role::Navigator));
    c.known_height_m = args.known_height_m;
    if let Some(h) = c.known_height_m
        && !h.is_finite()
    {
        bail!("--known-height-m {h} is not a finite height");
    }
    if let Some(list) = &args.connect {
        c.zenoh.connect = zenoh_cfg::endpoints(list);
    }
    if let Some(list) = &args.listen {
        c.zenoh.listen = zenoh_cfg::endpoints(list);
    }
    c.zenoh.config_file.clone_from(&args.zenoh_config);
    c.zenoh.mode.clone_from(&args.mode);
    // The receiver paces itself (it runs at its own speed); --speed replays in real time.
    c.speed = args.speed.unwrap_or(0.0);
    if !(c.speed.is_finite() && c.speed >= 0.0) {
        bail!("--speed {} must be a finite number >= 0", c.speed);
    }
    if let Some(w) = args.wait_for_subscribers {
        if !(w.is_finite() && w >= 0.0) {
            bail!("--wait-for-subscribers {w} must be a finite number of seconds >= 0");
        }
        c.wait_for_subscribers_s = w;
    }
    // Fail on a bad Zenoh configuration before the receiver runs.
    zenoh_cfg::config(&c.zenoh).context("zenoh settings")?;
    c.validate()?;
    Ok(c)
}

impl Publisher {
    /// Starts the agent for this recording when `--publish` is given (else `None`).
    pub fn start(args: &PublishArgs, rec: &Recording, info: ReceiverInfo) -> Result<Option<Self>> {
        if !args.publish {
            return Ok(None);
        }
        if !(info.carrier_hz.is_finite() && info.carrier_hz >= 1.0) {
            bail!(
                "--publish: the transmitter identities need the carrier frequency; the recording \
                 has none: give --center-frequency"
            );
        }
        if !(info.interval_s.is_finite() && info.interval_s > 0.0) {
            bail!("--publish: pseudorange interval {} s", info.interval_s);
        }
        let config = agent_config(args, rec)?;
        let (start, from) = start_time(args, rec)?;
        eprintln!(
            "cellnav: note: publishing as {} {} of fleet {}; epoch times from {from} (GPS {} s)",
            config.role.map_or("?", Role::as_str),
            config.vehicle,
            config.fleet,
            start.as_seconds_f64()
        );
        let (tx, epochs) = sync_channel(QUEUE_EPOCHS);
        let source = ChannelSource {
            epochs,
            period_ns: (info.interval_s * 1e9).round() as i64,
            system: info.system,
            role: config.role.unwrap_or(Role::Navigator),
            known_height_m: config.known_height_m,
        };
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .context("starting the tokio runtime")?;
        let (fleet, vehicle, role) = (config.fleet.clone(), config.vehicle.clone(), source.role);
        let thread = std::thread::Builder::new()
            .name("cellnav-publish".into())
            .spawn(move || {
                // The trigger lives as long as the run: dropping it would stop the agent.
                let (trigger, shutdown) = cellnav_service_common::shutdown::channel();
                let r = runtime.block_on(cellnav_agent::serve(
                    config,
                    Box::new(source),
                    shutdown,
                    None,
                ));
                drop(trigger);
                r
            })
            .context("starting the publisher thread")?;
        Ok(Some(Self {
            info,
            start_ns: start.0,
            grouper: Grouper::new(info.interval_s),
            unwrapper: Unwrapper::new(info.period_m),
            tx: Some(tx),
            thread: Some(thread),
            fleet,
            vehicle,
            role,
            measurements: 0,
            epochs: 0,
        }))
    }

    /// Adds one measurement.
    pub fn push(&mut self, m: Measurement) {
        self.grouper.push(m);
    }

    /// Publishes the epochs complete once the receiver has consumed the recording up to
    /// receiver time `processed_s`.
    pub fn flush(&mut self, processed_s: f64) -> Result<()> {
        for (k, ms) in self.grouper.ready(processed_s - LOOKBACK_S) {
            self.send(k, ms)?;
        }
        Ok(())
    }

    /// The wire epoch of grid slot `k`.
    fn epoch(&mut self, k: i64, ms: Vec<Measurement>) -> AgentEpoch {
        let t_k = k as f64 * self.info.interval_s;
        let lambda_m = C_M_S / self.info.carrier_hz;
        let mut raw: Vec<f64> = ms
            .iter()
            .map(|m| m.pseudorange_m - lambda_m * m.doppler_hz * (t_k - m.time_s))
            .collect();
        let reference = ms
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.lock_time_s.total_cmp(&b.1.lock_time_s))
            .map_or(0, |(i, _)| i);
        self.unwrapper.unwrap(&mut raw, reference);
        let carrier = self.info.carrier_hz.round() as u64;
        let pseudoranges = ms
            .iter()
            .zip(raw)
            .map(|(m, pr)| PseudorangeMeasurement {
                tx: match self.info.system {
                    System::Cdma => TransmitterId::cdma(carrier, m.code),
                    System::Lte => TransmitterId::lte(carrier, m.code),
                },
                pseudorange_m: pr,
                sigma_m: m.sigma_m,
                cn0_db_hz: m.cn0_db_hz,
                doppler_hz: m.doppler_hz,
                carrier_phase_cycles: None,
                lock_time_s: (m.lock_time_s + t_k - m.time_s).max(0.0),
            })
            .collect();
        AgentEpoch {
            time_ns: self.start_ns + (t_k * 1e9).round() as i64,
            pseudoranges,
            gnss: None,
            imu: None,
        }
    }

    fn send(&mut self, k: i64, ms: Vec<Measurement>) -> Result<()> {
        let n = ms.len() as u64;
        let epoch = self.epoch(k, ms);
        let sent = self.tx.as_ref().is_some_and(|tx| tx.send(epoch).is_ok());
        if !sent {
            // The agent stopped: its error says why.
            self.tx = None;
            return Err(match self.join() {
                Err(e) => e.context("publishing"),
                Ok(_) => anyhow!("publishing: the agent stopped before the end of the recording"),
            });
        }
        self.measurements += n;
        self.epochs += 1;
        Ok(())
    }

    fn join(&mut self) -> Result<AgentReport> {
        let thread = self
            .thread
            .take()
            .ok_or_else(|| anyhow!("publishing: the agent already stopped"))?;
        thread
            .join()
            .map_err(|_| anyhow!("publishing: the agent thread panicked"))?
    }

    /// Publishes what is left, waits for the agent to flush and close its session, and
    /// returns a one-line summary.
    pub fn finish(mut self) -> Result<String> {
        for (k, ms) in self.grouper.ready(f64::INFINITY) {
            self.send(k, ms)?;
        }
        self.tx = None; // the end of the source
        let report = self.join()?;
        let p = &report.progress;
        if p.measurements_dropped > 0 {
            eprintln!(
                "cellnav: warning: the codec refused {} pseudorange(s) (non-finite values)",
                p.measurements_dropped
            );
        }
        if p.epochs_published != self.epochs {
            bail!(
                "publishing: {} epochs queued but {} published",
                self.epochs,
                p.epochs_published
            );
        }
        Ok(format!(
            "published {} epoch(s), {} pseudorange(s) as {} {} of fleet {} on {}\n",
            p.epochs_published,
            self.measurements - p.measurements_dropped,
            self.role.as_str(),
            self.vehicle,
            self.fleet,
            cellnav_proto::keys::pseudoranges(&self.fleet, &self.vehicle)
                .unwrap_or_else(|_| "?".into())
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn m(code: u16, time_s: f64) -> Measurement {
        Measurement {
            code,
            time_s,
            pseudorange_m: 100.0,
            sigma_m: 1.0,
            cn0_db_hz: 45.0,
            doppler_hz: 0.0,
            lock_time_s: time_s,
        }
    }

    #[test]
    fn utc_times_parse_and_bad_ones_are_named() {
        // The parser is cellnav-geo's (tested there); here: errors keep the text.
        let e = format!(
            "{:#}",
            parse_utc("2024-13-01T12:00:00Z").expect_err("month 13")
        );
        assert!(e.contains("2024-13-01T12:00:00Z"), "{e}");
        let now = now_gps().expect("clock");
        assert!(now.0 > parse_utc("2020-01-01T00:00:00Z").unwrap().0);
    }

    #[test]
    fn default_vehicles_are_key_chunks() {
        assert_eq!(default_vehicle(Path::new("/d/rec.sigmf-data")), "rec");
        assert_eq!(
            default_vehicle(Path::new("/d/signal.1.92M.dat")),
            "signal-1-92M"
        );
        assert!(check_id("v", &default_vehicle(Path::new("/d/a b+c.iq"))).is_ok());
    }

    #[test]
    fn grouper_keeps_every_measurement_once_per_slot() {
        let mut g = Grouper::new(0.1);
        g.push(m(1, 0.0));
        g.push(m(2, 0.04));
        g.push(m(1, 0.1));
        // Cell 2 drifts onto the boundary: its next measurement goes to the next slot.
        g.push(m(2, 0.049_999));
        g.push(m(2, 0.149));
        assert!(g.ready(0.049).is_empty());
        let out = g.ready(f64::INFINITY);
        let slots: Vec<(i64, Vec<u16>)> = out
            .iter()
            .map(|(k, ms)| (*k, ms.iter().map(|m| m.code).collect()))
            .collect();
        assert_eq!(slots, [(0, vec![1, 2]), (1, vec![1, 2]), (2, vec![2])]);
    }
}
