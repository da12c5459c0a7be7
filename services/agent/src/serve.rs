//! The agent's run: open the session, declare the liveliness token and the publishers,
//! announce, then publish the source's epochs in (accelerated) wall time until the source
//! ends, a limit is reached or shutdown is triggered.
//!
//! Order on the wire for an epoch: the GNSS fix (if any), the IMU batch (if any), then the
//! pseudorange epoch, all on the same session and priority with reliable delivery and
//! [`zenoh::qos::CongestionControl::Block`], so a subscriber has the mapper's state before the
//! pseudoranges of the same time. `seq` counts published pseudorange epochs from 0.
//!
//! Health: a source may report its [`SourceHealth`] on a `watch` channel
//! ([`serve_with_health`], [`serve_on_with_health`]; the live front-end source does). The
//! liveliness token stands for "this vehicle is producing measurements": it is declared while
//! the source is healthy and undeclared while it is degraded (a front end that died or
//! stalled), so the mapper and navigator see the vehicle leave and come back through the
//! liveliness they already watch. The agent itself keeps running (announcements and their
//! queryable continue), logs every change, and counts it in [`AgentProgress`]. A source
//! without a health channel is healthy for the whole run.
//!
//! Reliability: Zenoh's publisher default is `Reliability::Reliable`; the setter is behind
//! Zenoh's `unstable` feature, which the workspace does not enable, so the default is relied
//! on.

use std::time::Duration;

use anyhow::anyhow;
use cellnav_proto::ids::Role;
use cellnav_proto::keys;
use cellnav_proto::messages::{AgentAnnouncement, Validate};
use cellnav_service_common::shutdown::Shutdown;
use cellnav_service_common::zenoh_cfg;
use serde::Serialize;
use tokio::sync::{mpsc, watch};
use zenoh::Session;
use zenoh::liveliness::LivelinessToken;

use crate::announce::Announcer;
use crate::config::AgentConfig;
use crate::outputs::Outputs;
use crate::pacing::Pacer;
use crate::source::{AgentEpoch, MeasurementSource};

/// Epochs the source thread may run ahead of the publisher (bounded, so a fast source
/// waits for a slow network instead of filling memory).
const SOURCE_QUEUE_EPOCHS: usize = 64;

/// Counters of a run, updated after every epoch.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct AgentProgress {
    /// Pseudorange epochs published.
    pub epochs_published: u64,
    /// GNSS fixes published.
    pub gnss_published: u64,
    /// IMU batches published.
    pub imu_batches_published: u64,
    /// Pseudorange measurements the codec refused (non-finite, bad identifiers), dropped
    /// from their epoch.
    pub measurements_dropped: u64,
    /// GNSS fixes and IMU batches the codec refused, not published.
    pub messages_dropped: u64,
    /// Source time of the first published epoch (GPS ns).
    pub first_time_ns: Option<i64>,
    /// Source time of the last published epoch (GPS ns).
    pub last_time_ns: Option<i64>,
    /// Whether the run has ended.
    pub finished: bool,
    /// Why the source is degraded right now (`None`: healthy); see [`SourceHealth`].
    pub degraded: Option<String>,
    /// Changes between healthy and degraded since the source's initial state.
    pub health_changes: u64,
}

/// The health a source reports while it runs (the live front-end source: whether blocks
/// arrive from a live front end).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SourceHealth {
    /// Producing measurements.
    Healthy,
    /// Not producing them, and why (front end gone, stalled, refused header).
    Degraded(String),
}

/// Why a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// The source had no more epochs.
    EndOfSource,
    /// `max_epochs` or `duration_s` was reached.
    Limit,
    /// Shutdown was triggered.
    Shutdown,
}

/// The outcome of a run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AgentReport {
    /// The role the agent announced.
    pub role: Role,
    /// Why it stopped.
    pub stop: StopReason,
    /// The final counters.
    pub progress: AgentProgress,
}

/// Runs one agent: opens a Zenoh session from `config.zenoh`, runs [`serve_on`], closes
/// the session.
///
/// Deviation from the services' `serve(config, http, shutdown)`: the agent has no HTTP
/// server; it takes its source and an optional progress channel instead, and returns what it
/// published.
pub async fn serve(
    config: AgentConfig,
    source: Box<dyn MeasurementSource>,
    shutdown: Shutdown,
    progress: Option<watch::Sender<AgentProgress>>,
) -> anyhow::Result<AgentReport> {
    serve_with_health(config, source, None, shutdown, progress).await
}

/// [`serve()`] with the source's health channel (see the module: the liveliness token follows
/// it).
pub async fn serve_with_health(
    config: AgentConfig,
    source: Box<dyn MeasurementSource>,
    health: Option<watch::Receiver<SourceHealth>>,
    shutdown: Shutdown,
    progress: Option<watch::Sender<AgentProgress>>,
) -> anyhow::Result<AgentReport> {
    config.validate()?;
    let session = zenoh_cfg::open(&config.zenoh).await?;
    let result = serve_on_with_health(&session, config, source, health, shutdown, progress).await;
    if let Err(e) = session.close().await {
        tracing::warn!(error = %e, "closing the zenoh session");
    }
    result
}

/// Runs one agent on an open session (`config.zenoh` is not used): several agents may share
/// one session, each with its own liveliness token.
pub async fn serve_on(
    session: &Session,
    config: AgentConfig,
    source: Box<dyn MeasurementSource>,
    shutdown: Shutdown,
    progress: Option<watch::Sender<AgentProgress>>,
) -> anyhow::Result<AgentReport> {
    serve_on_with_health(session, config, source, None, shutdown, progress).await
}

/// [`serve_on`] with the source's health channel (see the module).
pub async fn serve_on_with_health(
    session: &Session,
    config: AgentConfig,
    source: Box<dyn MeasurementSource>,
    health: Option<watch::Receiver<SourceHealth>>,
    mut shutdown: Shutdown,
    progress: Option<watch::Sender<AgentProgress>>,
) -> anyhow::Result<AgentReport> {
    config.validate()?;
    let (fleet, vehicle) = (config.fleet.as_str(), config.vehicle.as_str());
    let role = config
        .role
        .or_else(|| source.role())
        .ok_or_else(|| anyhow!("role: not configured and the source does not know it"))?;
    let declared_rate_hz = match config.declared_rate_hz {
        Some(r) => r,
        None if source.period_ns() > 0 => 1e9 / source.period_ns() as f64,
        None => anyhow::bail!(
            "declared_rate_hz: not configured and the source period {} ns is not > 0",
            source.period_ns()
        ),
    };
    let mut announcement = AgentAnnouncement::new(fleet, vehicle, role, declared_rate_hz, 0);
    announcement.systems = source.systems();
    announcement.known_height_m = config.known_height_m.or_else(|| source.known_height_m());
    announcement.validate()?;

    let mut epochs = spawn_source(source)?;
    let mut liveliness = Liveliness {
        session: session.clone(),
        key: keys::alive(fleet, role, vehicle)?,
        token: None,
        health,
    };
    let mut progress_now = AgentProgress::default();
    liveliness.follow_health(&mut progress_now).await?;
    progress_now.health_changes = 0; // counted from the initial state
    let mut out = Outputs::declare(session, fleet, vehicle).await?;
    tracing::info!(
        fleet,
        vehicle,
        role = role.as_str(),
        declared_rate_hz,
        speed = config.speed,
        "agent started"
    );

    let mut run = Run {
        config: &config,
        progress: progress_now,
        watcher: progress,
        liveliness,
    };
    let result = run
        .publish_all(session, &mut out, &mut epochs, &mut shutdown, announcement)
        .await;
    run.progress.finished = true;
    run.notify();
    drop(epochs);
    run.liveliness.withdraw().await;
    out.undeclare().await;
    let stop = result?;
    tracing::info!(
        fleet,
        vehicle,
        ?stop,
        epochs = run.progress.epochs_published,
        "agent stopped"
    );
    Ok(AgentReport {
        role,
        stop,
        progress: run.progress,
    })
}

/// Runs the source on a thread of its own (its `next_epoch` may block).
fn spawn_source(
    mut source: Box<dyn MeasurementSource>,
) -> anyhow::Result<mpsc::Receiver<AgentEpoch>> {
    let (tx, rx) = mpsc::channel(SOURCE_QUEUE_EPOCHS);
    std::thread::Builder::new()
        .name("cellnav-agent-source".into())
        .spawn(move || {
            while let Some(epoch) = source.next_epoch() {
                if tx.blocking_send(epoch).is_err() {
                    break; // the agent stopped
                }
            }
        })
        .map_err(|e| anyhow!("starting the source thread: {e}"))?;
    Ok(rx)
}

/// The liveliness token, declared while the source is healthy.
struct Liveliness {
    session: Session,
    key: String,
    token: Option<LivelinessToken>,
    health: Option<watch::Receiver<SourceHealth>>,
}

impl Liveliness {
    /// Declares or withdraws the token after the source's current health, recording it.
    async fn follow_health(&mut self, progress: &mut AgentProgress) -> anyhow::Result<()> {
        let health = self
            .health
            .as_mut()
            .map_or(SourceHealth::Healthy, |h| h.borrow_and_update().clone());
        let degraded = match health {
            SourceHealth::Healthy => None,
            SourceHealth::Degraded(why) => Some(why),
        };
        if degraded.is_some() != progress.degraded.is_some() {
            progress.health_changes += 1;
        }
        match &degraded {
            None if self.token.is_none() => {
                let token = self
                    .session
                    .liveliness()
                    .declare_token(&self.key)
                    .await
                    .map_err(|e| anyhow!("declaring the liveliness token: {e}"))?;
                self.token = Some(token);
                tracing::info!(key = %self.key, "source healthy: liveliness token declared");
            }
            Some(why) if self.token.is_some() || progress.degraded.as_ref() != Some(why) => {
                tracing::warn!(key = %self.key, reason = %why, "source degraded: liveliness token withdrawn");
                self.withdraw().await;
            }
            _ => {}
        }
        progress.degraded = degraded;
        Ok(())
    }

    /// Waits for the next health change; never returns without a health channel (or once
    /// the source dropped it).
    async fn changed(&mut self) {
        match self.health.as_mut() {
            Some(h) => {
                if h.changed().await.is_err() {
                    self.health = None; // the source ended; keep the last state
                    std::future::pending::<()>().await;
                }
            }
            None => std::future::pending::<()>().await,
        }
    }

    async fn withdraw(&mut self) {
        if let Some(token) = self.token.take()
            && let Err(e) = token.undeclare().await
        {
            tracing::warn!(error = %e, "undeclaring the liveliness token");
        }
    }
}

struct Run<'a> {
    config: &'a AgentConfig,
    progress: AgentProgress,
    watcher: Option<watch::Sender<AgentProgress>>,
    liveliness: Liveliness,
}

impl Run<'_> {
    /// The next epoch, or why there is none; follows the source's health meanwhile.
    async fn next(
        &mut self,
        epochs: &mut mpsc::Receiver<AgentEpoch>,
        shutdown: &mut Shutdown,
    ) -> anyhow::Result<Result<AgentEpoch, StopReason>> {
        loop {
            if shutdown.is_triggered() {
                return Ok(Err(StopReason::Shutdown));
            }
            tokio::select! {
                e = epochs.recv() => return Ok(e.ok_or(StopReason::EndOfSource)),
                _ = shutdown.wait() => return Ok(Err(StopReason::Shutdown)),
                _ = self.liveliness.changed() => {
                    self.liveliness.follow_health(&mut self.progress).await?;
                    self.notify();
                }
            }
        }
    }

    fn notify(&self) {
        if let Some(w) = &self.watcher {
            w.send_replace(self.progress.clone());
        }
    }

    async fn publish_all(
        &mut self,
        session: &Session,
        out: &mut Outputs,
        epochs: &mut mpsc::Receiver<AgentEpoch>,
        shutdown: &mut Shutdown,
        mut announcement: AgentAnnouncement,
    ) -> anyhow::Result<StopReason> {
        out.wait_for_subscribers(self.config.wait_for_subscribers_s, shutdown)
            .await;
        let mut epoch = match self.next(epochs, shutdown).await? {
            Ok(e) => e,
            Err(stop) => return Ok(stop),
        };
        announcement.start_time_ns = epoch.time_ns;
        let key = keys::announce(&self.config.fleet, &self.config.vehicle)?;
        let interval = Duration::from_millis(self.config.announce_interval_ms);
        let announcer = Announcer::start(session, &announcement, key, interval).await?;
        let result = self.paced_loop(out, epochs, shutdown, &mut epoch).await;
        announcer.stop().await;
        result
    }

    async fn paced_loop(
        &mut self,
        out: &mut Outputs,
        epochs: &mut mpsc::Receiver<AgentEpoch>,
        shutdown: &mut Shutdown,
        epoch: &mut AgentEpoch,
    ) -> anyhow::Result<StopReason> {
        let first_ns = epoch.time_ns;
        let duration_ns = self.config.duration_s.map(|d| (d * 1e9).round() as i64);
        let mut pacer = Pacer::new(self.config.speed);
        loop {
            let over_count = self
                .config
                .max_epochs
                .is_some_and(|m| self.progress.epochs_published >= m);
            let over_time =
                duration_ns.is_some_and(|d| epoch.time_ns.saturating_sub(first_ns) >= d);
            if over_count || over_time {
                return Ok(StopReason::Limit);
            }
            if let Some(deadline) = pacer.deadline(epoch.time_ns, tokio::time::Instant::now()) {
                tokio::select! {
                    _ = tokio::time::sleep_until(deadline) => {}
                    _ = shutdown.wait() => return Ok(StopReason::Shutdown),
                }
            }
            let e = std::mem::replace(epoch, empty_epoch());
            out.publish(e, &mut self.progress).await?;
            self.notify();
            match self.next(epochs, shutdown).await? {
                Ok(e) => *epoch = e,
                Err(stop) => return Ok(stop),
            }
        }
    }
}

fn empty_epoch() -> AgentEpoch {
    AgentEpoch {
        time_ns: 0,
        pseudoranges: Vec::new(),
        gnss: None,
        imu: None,
    }
}
