//! The mapper's tables (`migrations/*/0001_bts_and_clock_history.sql`,
//! `0002_bts_mapping_and_position_history.sql`): loading the stored states and position
//! mappings at start, the batched writer, and the clock- and position-history queries.
//!
//! Writes are queued in an [`Outbox`] (the latest state per BTS, one history row per BTS and
//! epoch) and written every `flush_interval_ms` in one transaction: an upsert of `bts`, and
//! `clock_history` rows `ON CONFLICT DO NOTHING`. A failed transaction keeps its rows for the
//! next flush (the outbox is bounded: beyond [`MAX_QUEUED_HISTORY`] the oldest history rows
//! are dropped, the latest states are always kept).

use std::collections::BTreeMap;
use std::sync::Mutex;
use std::time::Instant;

use anyhow::Context;
use cellnav_proto::messages::BtsState;
use cellnav_service_common::db::{Db, Dialect};
use cellnav_service_common::metrics::Metrics;
use sqlx::Row;

use crate::names::{DB_ERRORS, DB_FLUSHES, DB_ROWS, FLUSH_SECONDS};
use crate::states::BtsRecord;

/// History rows kept queued while the database is unreachable (about 3 h of 8 BTS at 1 Hz).
pub const MAX_QUEUED_HISTORY: usize = 100_000;

/// One clock-history row.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct HistoryRow {
    /// BTS key.
    pub bts: String,
    /// Epoch (GPS ns).
    pub time_ns: i64,
    /// Clock bias `c dt_s` (m).
    pub clock_bias_m: f64,
    /// Clock drift (m/s).
    pub clock_drift_mps: f64,
    /// Variance of the bias (m^2).
    pub var_m2: f64,
}

/// One position-history row.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PositionRow {
    /// BTS key.
    pub bts: String,
    /// Epoch (GPS ns).
    pub time_ns: i64,
    /// `surveyed`, `mapped` or `prior_only`.
    pub source: String,
    /// Position (ECEF m).
    pub position_ecef_m: [f64; 3],
    /// Its covariance (ECEF m^2).
    pub position_cov_m2: [[f64; 3]; 3],
    /// 95 % horizontal ellipse: semi-major, semi-minor (m), orientation (deg from north).
    pub ellipse_95: Option<[f64; 3]>,
    /// Mapper observations behind it.
    pub observations: i64,
    /// Mappers behind it.
    pub mappers: i64,
}

/// What one BTS update queues: the state, its clock-history row, and for a BTS being
/// mapped the position-mapping state (JSON) and, now and then, a position-history row.
#[derive(Debug, Clone, PartialEq)]
pub struct QueuedRows {
    /// The state.
    pub record: BtsRecord,
    /// Its clock-history row (none for a prior-only state: it has no clock estimate).
    pub history: Option<HistoryRow>,
    /// The position mapping's whole state, JSON.
    pub mapping_json: Option<String>,
    /// A position-history row.
    pub position: Option<PositionRow>,
}

#[derive(Debug, Default)]
struct Pending {
    bts: BTreeMap<String, BtsRecord>,
    history: BTreeMap<(String, i64), HistoryRow>,
    mapping: BTreeMap<String, (i64, String)>,
    positions: BTreeMap<(String, i64), PositionRow>,
}

/// Rows waiting for the writer.
#[derive(Debug, Default)]
pub struct Outbox {
    pending: Mutex<Pending>,
}

impl Outbox {
    fn lock(&self) -> std::sync::MutexGuard<'_, Pending> {
        // A poisoned lock means a panic mid-insert of plain data; the rows are still valid.
        self.pending.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Queues a state and its history row (a later state of the same BTS replaces it).
    pub fn push(&self, record: BtsRecord, history: HistoryRow) {
        self.push_all([QueuedRows {
            record,
            history: Some(history),
            mapping_json: None,
            position: None,
        }]);
    }

    /// Queues rows in order, under one lock (a later state or mapping of the same BTS
    /// replaces the queued one).
    pub fn push_all(&self, rows: impl IntoIterator<Item = QueuedRows>) {
        let mut p = self.lock();
        for r in rows {
            let key = r.record.state.tx.key();
            if let Some(json) = r.mapping_json {
                p.mapping
                    .insert(key.clone(), (r.record.state.time_ns, json));
            }
            if let Some(pos) = r.position {
                p.positions.insert((key.clone(), pos.time_ns), pos);
            }
            if let Some(h) = r.history {
                p.history.insert((key.clone(), h.time_ns), h);
            }
            p.bts.insert(key, r.record);
        }
        while p.history.len() > MAX_QUEUED_HISTORY {
            p.history.pop_first();
        }
        while p.positions.len() > MAX_QUEUED_HISTORY {
            p.positions.pop_first();
        }
    }

    /// Whether nothing is queued.
    pub fn is_empty(&self) -> bool {
        let p = self.lock();
        p.bts.is_empty() && p.history.is_empty() && p.mapping.is_empty() && p.positions.is_empty()
    }

    fn take(&self) -> Pending {
        std::mem::take(&mut *self.lock())
    }

    /// Puts rows of a failed flush back, under anything queued since (which is newer).
    fn restore(&self, old: Pending) {
        let mut p = self.lock();
        for (k, v) in old.bts {
            p.bts.entry(k).or_insert(v);
        }
        for (k, v) in old.history {
            p.history.entry(k).or_insert(v);
        }
        for (k, v) in old.mapping {
            p.mapping.entry(k).or_insert(v);
        }
        for (k, v) in old.positions {
            p.positions.entry(k).or_insert(v);
        }
        while p.history.len() > MAX_QUEUED_HISTORY {
            p.history.pop_first();
        }
        while p.positions.len() > MAX_QUEUED_HISTORY {
            p.positions.pop_first();
        }
    }
}

const UPSERT_BTS: &str = "INSERT INTO bts (fleet, key, system, state_json, updated_ns, ecef_x, ecef_y, ecef_z, lat_deg, lon_deg) \
     VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10) \
     ON CONFLICT (fleet, key) DO UPDATE SET system = excluded.system, state_json = excluded.state_json, \
     updated_ns = excluded.updated_ns, ecef_x = excluded.ecef_x, ecef_y = excluded.ecef_y, ecef_z = excluded.ecef_z, \
     lat_deg = excluded.lat_deg, lon_deg = excluded.lon_deg";

/// Clock-history rows per `INSERT` statement: 6 parameters each, 1536 per statement, well
/// under SQLite's default limit of 32766 host parameters (since 3.32) and PostgreSQL's 65535.
/// One multi-row statement instead of one per row is what makes a flush of a busy fleet cheap.
const HISTORY_ROWS_PER_INSERT: usize = 256;

/// `INSERT INTO clock_history ... VALUES (...), (...), ...` for `rows` rows. Built only from
/// constants and placeholders: nothing of the data is in the text. SQLite gets anonymous `?`
/// placeholders: looking up a numbered parameter's name is a linear scan in SQLite
/// (`sqlite3_bind_parameter_name`), so binding `$1..$N` costs O(N^2) per statement;
/// PostgreSQL needs `$1..$N`.
fn insert_history_sql(rows: usize, dialect: Dialect) -> String {
    let mut sql = String::from(
        "INSERT INTO clock_history (fleet, bts, time_ns, clock_bias_m, clock_drift_mps, var_m2) VALUES ",
    );
    for r in 0..rows {
        if r > 0 {
            sql.push_str(", ");
        }
        match dialect {
            Dialect::Sqlite => sql.push_str("(?, ?, ?, ?, ?, ?)"),
            Dialect::Postgres => {
                let b = 6 * r;
                sql.push_str(&format!(
                    "(${}, ${}, ${}, ${}, ${}, ${})",
                    b + 1,
                    b + 2,
                    b + 3,
                    b + 4,
                    b + 5,
                    b + 6
                ));
            }
        }
    }
    sql.push_str(" ON CONFLICT (fleet, bts, time_ns) DO NOTHING");
    sql
}

async fn write(db: &Db, fleet: &str, p: &Pending) -> anyhow::Result<()> {
    let mut tx = db
        .pool()
        .begin()
        .await
        .context("beginning the transaction")?;
    for r in p.bts.values() {
        let s = &r.state;
        let json = serde_json::to_string(s).context("encoding a BTS state")?;
        sqlx::query(UPSERT_BTS)
            .bind(fleet)
            .bind(s.tx.key())
            .bind(r.system())
            .bind(json)
            .bind(s.time_ns)
            .bind(s.position_ecef_m[0])
            .bind(s.position_ecef_m[1])
            .bind(s.position_ecef_m[2])
            .bind(r.lat_deg)
            .bind(r.lon_deg)
            .execute(&mut *tx)
            .await
            .context("upserting bts")?;
    }
    let rows: Vec<&HistoryRow> = p.history.values().collect();
    let full_sql = insert_history_sql(HISTORY_ROWS_PER_INSERT, db.dialect());
    for chunk in rows.chunks(HISTORY_ROWS_PER_INSERT) {
        let sql = if chunk.len() == HISTORY_ROWS_PER_INSERT {
            full_sql.clone()
        } else {
            insert_history_sql(chunk.len(), db.dialect())
        };
        let mut q = sqlx::query(sqlx::AssertSqlSafe(sql));
        for h in chunk {
            q = q
                .bind(fleet)
                .bind(&h.bts)
                .bind(h.time_ns)
                .bind(h.clock_bias_m)
                .bind(h.clock_drift_mps)
                .bind(h.var_m2);
        }
        q.execute(&mut *tx)
            .await
            .context("inserting clock_history")?;
    }
    for (key, (time_ns, json)) in &p.mapping {
        sqlx::query(UPSERT_MAPPING)
            .bind(fleet)
            .bind(key)
            .bind(json)
            .bind(*time_ns)
            .execute(&mut *tx)
            .await
            .context("upserting bts_mapping")?;
    }
    for r in p.positions.values() {
        let cov = serde_json::to_string(&r.position_cov_m2).context("encoding a covariance")?;
        let e = r.ellipse_95;
        sqlx::query(INSERT_POSITION)
            .bind(fleet)
            .bind(&r.bts)
            .bind(r.time_ns)
            .bind(&r.source)
            .bind(r.position_ecef_m[0])
            .bind(r.position_ecef_m[1])
            .bind(r.position_ecef_m[2])
            .bind(cov)
            .bind(e.map(|e| e[0]))
            .bind(e.map(|e| e[1]))
            .bind(e.map(|e| e[2]))
            .bind(r.observations)
            .bind(r.mappers)
            .execute(&mut *tx)
            .await
            .context("inserting position_history")?;
    }
    tx.commit().await.context("committing")?;
    Ok(())
}

const UPSERT_MAPPING: &str = "INSERT INTO bts_mapping (fleet, key, state_json, updated_ns) VALUES ($1, $2, $3, $4) \
     ON CONFLICT (fleet, key) DO UPDATE SET state_json = excluded.state_json, updated_ns = excluded.updated_ns";

const INSERT_POSITION: &str = "INSERT INTO position_history (fleet, bts, time_ns, source, ecef_x, ecef_y, ecef_z, cov_json, \
     semi_major_m, semi_minor_m, orientation_deg, observations, mappers) \
     VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13) ON CONFLICT (fleet, bts, time_ns) DO NOTHING";

/// Every stored position-mapping state of `fleet` (JSON), by BTS key.
pub async fn load_mappings(db: &Db, fleet: &str) -> anyhow::Result<BTreeMap<String, String>> {
    let rows = sqlx::query("SELECT key, state_json FROM bts_mapping WHERE fleet = $1 ORDER BY key")
        .bind(fleet)
        .fetch_all(db.pool())
        .await
        .context("loading the stored position mappings")?;
    rows.iter()
        .map(|r| Ok((r.try_get::<String, _>(0)?, r.try_get::<String, _>(1)?)))
        .collect()
}

/// Position history of one BTS with `from_ns <= time_ns <= to_ns`, in time order, at most
/// `limit` rows.
pub async fn position_history(
    db: &Db,
    fleet: &str,
    bts: &str,
    from_ns: i64,
    to_ns: i64,
    limit: i64,
) -> anyhow::Result<Vec<PositionRow>> {
    let rows = sqlx::query(
        "SELECT time_ns, source, ecef_x, ecef_y, ecef_z, cov_json, semi_major_m, semi_minor_m, \
         orientation_deg, observations, mappers FROM position_history \
         WHERE fleet = $1 AND bts = $2 AND time_ns >= $3 AND time_ns <= $4 ORDER BY time_ns LIMIT $5",
    )
    .bind(fleet)
    .bind(bts)
    .bind(from_ns)
    .bind(to_ns)
    .bind(limit)
    .fetch_all(db.pool())
    .await
    .context("reading position_history")?;
    rows.iter()
        .map(|r| {
            let cov: String = r.try_get(5)?;
            let ellipse = match (
                r.try_get::<Option<f64>, _>(6)?,
                r.try_get::<Option<f64>, _>(7)?,
                r.try_get::<Option<f64>, _>(8)?,
            ) {
                (Some(a), Some(b), Some(c)) => Some([a, b, c]),
                _ => None,
            };
            Ok(PositionRow {
                bts: bts.to_string(),
                time_ns: r.try_get(0)?,
                source: r.try_get(1)?,
                position_ecef_m: [r.try_get(2)?, r.try_get(3)?, r.try_get(4)?],
                position_cov_m2: serde_json::from_str(&cov)
                    .context("a stored position covariance")?,
                ellipse_95: ellipse,
                observations: r.try_get(9)?,
                mappers: r.try_get(10)?,
            })
        })
        .collect()
}

/// Writes everything queued in one transaction; on failure the rows stay queued.
pub async fn flush(db: &Db, fleet: &str, outbox: &Outbox, m: &Metrics) -> anyhow::Result<()> {
    let pending = outbox.take();
    if pending.bts.is_empty()
        && pending.history.is_empty()
        && pending.mapping.is_empty()
        && pending.positions.is_empty()
    {
        return Ok(());
    }
    let start = Instant::now();
    match write(db, fleet, &pending).await {
        Ok(()) => {
            m.inc(DB_FLUSHES, &[]);
            m.add(DB_ROWS, &[("table", "bts")], pending.bts.len() as u64);
            m.add(
                DB_ROWS,
                &[("table", "clock_history")],
                pending.history.len() as u64,
            );
            m.add(
                DB_ROWS,
                &[("table", "bts_mapping")],
                pending.mapping.len() as u64,
            );
            m.add(
                DB_ROWS,
                &[("table", "position_history")],
                pending.positions.len() as u64,
            );
            m.observe(FLUSH_SECONDS, &[], start.elapsed().as_secs_f64());
            Ok(())
        }
        Err(e) => {
            m.inc(DB_ERRORS, &[]);
            outbox.restore(pending);
            Err(e)
        }
    }
}

/// Every stored state of `fleet`. Rows that do not decode are skipped with a warning (they
/// are overwritten by the next update of that BTS).
pub async fn load_states(db: &Db, fleet: &str) -> anyhow::Result<Vec<BtsState>> {
    let rows = sqlx::query("SELECT key, state_json FROM bts WHERE fleet = $1 ORDER BY key")
        .bind(fleet)
        .fetch_all(db.pool())
        .await
        .context("loading the stored BTS states")?;
    let mut states = Vec::with_capacity(rows.len());
    for row in rows {
        let key: String = row.try_get(0)?;
        let json: String = row.try_get(1)?;
        match cellnav_proto::decode::<BtsState>(json.as_bytes()) {
            Ok(s) if s.tx.key() == key => states.push(s),
            Ok(_) => tracing::warn!(%key, "stored state names another BTS: skipped"),
            Err(e) => tracing::warn!(%key, error = %e, "stored state does not decode: skipped"),
        }
    }
    Ok(states)
}

/// Clock history of one BTS with `from_ns <= time_ns <= to_ns`, in time order, at most
/// `limit` rows.
pub async fn clock_history(
    db: &Db,
    fleet: &str,
    bts: &str,
    from_ns: i64,
    to_ns: i64,
    limit: i64,
) -> anyhow::Result<Vec<HistoryRow>> {
    let rows = sqlx::query(
        "SELECT time_ns, clock_bias_m, clock_drift_mps, var_m2 FROM clock_history \
         WHERE fleet = $1 AND bts = $2 AND time_ns >= $3 AND time_ns <= $4 ORDER BY time_ns LIMIT $5",
    )
    .bind(fleet)
    .bind(bts)
    .bind(from_ns)
    .bind(to_ns)
    .bind(limit)
    .fetch_all(db.pool())
    .await
    .context("reading clock_history")?;
    rows.iter()
        .map(|r| {
            Ok(HistoryRow {
                bts: bts.to_string(),
                time_ns: r.try_get(0)?,
                clock_bias_m: r.try_get(1)?,
                clock_drift_mps: r.try_get(2)?,
                var_m2: r.try_get(3)?,
            })
        })
        .collect()
}
