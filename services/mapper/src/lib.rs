//! The cellnav mapper service (chapter Section 4.1): it subscribes to a fleet's mapper
//! pseudorange epochs and GNSS fixes over Zenoh, runs the per-BTS clock filter and the
//! position mapping of unsurveyed BTS ([`cellnav_estimation::fleet::BtsMap`]), keeps every BTS
//! state and the clock history in SQL (a SQLite file by default, PostgreSQL by URL; batched
//! writes), publishes BTS state updates and answers a queryable with the current states, and
//! serves them over HTTP. After a restart it reloads every state from the database.
//!
//! # Layout
//! - [`config`]: [`Config`] (documented defaults, `mapper.toml`) and the almanac file.
//! - [`ingest`]: the synchronous ingest state machine: decoding, refusals counted by reason,
//!   roles, fixes, epoch counters, rate limits, mapper observations into the map.
//! - [`vehicles`]: per-vehicle state (role, token bucket, fixes, epochs waiting for a fix).
//! - [`states`]: between map entries (ENU) and [`BtsState`] messages (ECEF).
//! - [`store`]: loading stored states, the batched writer, the clock-history query.
//! - [`http`]: `GET /v1/bts`, `/v1/bts/{id}`, `/v1/bts/{id}/clock`, `/healthz`, `/metrics`,
//!   `/openapi.json`.
//! - `zenoh_io`: subscriptions, the rate-limited publisher, the queryable.
//! - [`names`]: metric names.
//!
//! # Example
//! ```no_run
//! # async fn run() -> anyhow::Result<()> {
//! use cellnav_mapper::{Config, serve};
//! let (trigger, shutdown) = cellnav_service_common::shutdown::channel();
//! let config = Config { fleet: "demo".into(), ..Config::default() };
//! let http = tokio::net::TcpListener::bind("127.0.0.1:0").await?;
//! let task = tokio::spawn(serve(config, Some(http), shutdown));
//! // ... publish mapper observations on cellnav/v1/demo/obs/*/{gnss,pr} ...
//! trigger.trigger();
//! task.await??;
//! # Ok(()) }
//! ```
#![warn(missing_docs)]
#![cfg_attr(not(test), warn(clippy::unwrap_used, clippy::expect_used))]

pub mod config;
pub mod http;
pub mod ingest;
pub mod names;
pub mod states;
pub mod store;
pub mod vehicles;
mod zenoh_io;

use std::collections::{BTreeMap, BTreeSet};
use std::sync::{Arc, Mutex, RwLock};
use std::time::Duration;

use anyhow::anyhow;
use cellnav_proto::keys;
use cellnav_proto::messages::BtsState;
use cellnav_service_common::db::{Db, redact};
use cellnav_service_common::metrics::Metrics;
use cellnav_service_common::shutdown::Shutdown;
use tokio::net::TcpListener;
use tokio::sync::Notify;

pub use config::{Config, load_almanac};
pub use ingest::{Ingest, Update};
pub use states::BtsRecord;

/// What the tasks of one running service share.
#[derive(Debug)]
pub struct Shared {
    /// The fleet.
    pub fleet: String,
    states: RwLock<BTreeMap<String, BtsRecord>>,
    /// The metrics registry.
    pub metrics: Metrics,
    /// The store.
    pub db: Db,
    /// The Zenoh session.
    pub session: zenoh::Session,
    outbox: store::Outbox,
    dirty: Mutex<BTreeSet<String>>,
    dirty_notify: Notify,
}

impl Shared {
    fn read_states(&self) -> std::sync::RwLockReadGuard<'_, BTreeMap<String, BtsRecord>> {
        // A poisoned lock means a panic mid-insert of plain data; the map is still usable.
        self.states.read().unwrap_or_else(|e| e.into_inner())
    }

    fn lock_dirty(&self) -> std::sync::MutexGuard<'_, BTreeSet<String>> {
        self.dirty.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The current record of `key`.
    pub fn record(&self, key: &str) -> Option<BtsRecord> {
        self.read_states().get(key).cloned()
    }

    /// Every current record, by key.
    pub fn records(&self) -> Vec<BtsRecord> {
        self.read_states().values().cloned().collect()
    }

    /// Number of BTS with a state.
    pub fn records_len(&self) -> usize {
        self.read_states().len()
    }

    /// Applies updates: memory, the database queue, the publisher.
    fn apply(&self, updates: Vec<Update>) {
        let mut rows = Vec::with_capacity(updates.len());
        let n = {
            let mut states = self.states.write().unwrap_or_else(|e| e.into_inner());
            let mut dirty = self.lock_dirty();
            for u in updates {
                let key = u.record.state.tx.key();
                states.insert(key.clone(), u.record.clone());
                rows.push(u);
                dirty.insert(key);
            }
            states.len()
        };
        self.outbox.push_all(rows);
        self.metrics.set(names::BTS, &[], n as f64);
        self.dirty_notify.notify_one();
    }
}

/// Loads the stored states into `ingest` and returns them as the initial records.
async fn load(
    db: &Db,
    fleet: &str,
    ingest: &mut Ingest,
) -> anyhow::Result<BTreeMap<String, BtsRecord>> {
    let stored: Vec<BtsState> = store::load_states(db, fleet).await?;
    let mappings = store::load_mappings(db, fleet).await?;
    let mut records = BTreeMap::new();
    for s in stored {
        let key = s.tx.key();
        if ingest.restore(&s, mappings.get(&key).map(String::as_str)) {
            records.insert(key, BtsRecord::new(s));
        }
    }
    Ok(records)
}

/// Runs the service until `shutdown`: opens the database (migrating it) and restores the
/// stored states, adds the almanac's BTS the database lacks, opens the Zenoh session and its
/// subscriptions, publisher and queryable, then serves HTTP on `http` (no HTTP when `None`).
/// On shutdown the queued rows are written before it returns.
pub async fn serve(
    config: Config,
    http: Option<TcpListener>,
    shutdown: Shutdown,
) -> anyhow::Result<()> {
    let frame = config.validate()?;
    let db = Db::connect(&config.database_url).await?;
    let mut ingest = Ingest::new(&config, frame);
    let records = load(&db, &config.fleet, &mut ingest).await?;
    let surveyed = config
        .almanac
        .iter()
        .filter(|s| ingest.add_survey(s))
        .count();
    tracing::info!(
        database = %redact(&config.database_url),
        restored = records.len(),
        surveyed,
        "BTS map loaded"
    );
    let session = cellnav_service_common::zenoh_cfg::open(&config.zenoh).await?;
    let metrics = Metrics::new();
    names::describe(&metrics);
    metrics.set(names::BTS, &[], records.len() as f64);
    let shared = Arc::new(Shared {
        fleet: config.fleet.clone(),
        states: RwLock::new(records),
        metrics,
        db: db.clone(),
        session: session.clone(),
        outbox: store::Outbox::default(),
        dirty: Mutex::new(BTreeSet::new()),
        dirty_notify: Notify::new(),
    });
    let all_bts = keys::all_bts(&config.fleet)?;
    let queryable = session
        .declare_queryable(&all_bts)
        .await
        .map_err(|e| anyhow!("declaring the queryable {all_bts}: {e}"))?;
    let subs = zenoh_io::subscribe(
        &session,
        &config.fleet,
        Duration::from_millis(config.announce_query_timeout_ms),
    )
    .await?;

    let mut tasks = tokio::task::JoinSet::new();
    tasks.spawn(zenoh_io::ingest_loop(
        shared.clone(),
        subs,
        ingest,
        shutdown.clone(),
    ));
    tasks.spawn(zenoh_io::publisher_loop(
        shared.clone(),
        Duration::from_millis(config.publish_min_interval_ms),
        shutdown.clone(),
    ));
    tasks.spawn(zenoh_io::queryable_loop(
        shared.clone(),
        queryable,
        shutdown.clone(),
    ));
    tasks.spawn(writer_loop(
        shared.clone(),
        Duration::from_millis(config.flush_interval_ms),
        shutdown.clone(),
    ));
    let http_task = http.map(|listener| {
        let router = http::router(shared.clone());
        let mut sd = shutdown.clone();
        tokio::spawn(async move {
            axum::serve(listener, router)
                .with_graceful_shutdown(async move { sd.wait().await })
                .await
        })
    });
    tracing::info!(fleet = %config.fleet, "mapper running");

    let mut sd = shutdown.clone();
    sd.wait().await;
    while let Some(r) = tasks.join_next().await {
        if let Err(e) = r {
            tracing::error!(error = %e, "mapper task failed");
        }
    }
    let http_result = match http_task {
        Some(t) => t
            .await
            .map_err(|e| anyhow!("HTTP task: {e}"))
            .and_then(|r| r.map_err(|e| anyhow!("HTTP server: {e}"))),
        None => Ok(()),
    };
    // The writer made its final flush; retry once if rows came in meanwhile.
    if !shared.outbox.is_empty() {
        store::flush(&shared.db, &shared.fleet, &shared.outbox, &shared.metrics).await?;
    }
    if let Err(e) = session.close().await {
        tracing::warn!(error = %e, "closing the zenoh session");
    }
    db.close().await;
    tracing::info!("mapper stopped");
    http_result
}

/// Flushes the outbox every `interval`, and once more at shutdown.
async fn writer_loop(shared: Arc<Shared>, interval: Duration, mut shutdown: Shutdown) {
    let mut tick = tokio::time::interval(interval);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        let stop = tokio::select! {
            biased;
            _ = shutdown.wait() => true,
            _ = tick.tick() => false,
        };
        if let Err(e) =
            store::flush(&shared.db, &shared.fleet, &shared.outbox, &shared.metrics).await
        {
            tracing::warn!(error = %e, "database flush failed; rows kept for the next one");
        }
        if stop {
            break;
        }
    }
}
