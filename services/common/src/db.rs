//! The SQL store: one code path for SQLite (the embedded default, a file) and PostgreSQL (the
//! shared deployment store) through sqlx's `Any` driver, with the migrations of
//! `migrations/{sqlite,postgres}/` embedded in the binary.
//!
//! - [`Db::connect`] opens a pool from a URL (`sqlite://FILE?mode=rwc`, `postgres://...`),
//!   switches SQLite to WAL mode with a busy timeout, and runs the pending migrations.
//! - Queries use `$1`-style placeholders, which both dialects accept.
//!
//! Migrations are immutable once landed: a schema change is a new numbered file in each
//! dialect folder, added to [`SQLITE_MIGRATIONS`] and [`POSTGRES_MIGRATIONS`].

use std::time::Duration;

use anyhow::Context;
use sqlx::any::{AnyPoolOptions, install_default_drivers};
use sqlx::migrate::{Migration, MigrationType, Migrator};
use sqlx::{AnyPool, SqlSafeStr};

/// How long a SQLite connection waits on a lock held by another connection or process before
/// `SQLITE_BUSY` (ms). Writes are batched into short transactions, so 5 s covers a reader
/// process (for example a test inspecting the file) and a checkpoint.
pub const SQLITE_BUSY_TIMEOUT_MS: u64 = 5000;

/// How long [`Db::ping`] waits for the database (the `/healthz` budget).
pub const PING_TIMEOUT: Duration = Duration::from_secs(2);

/// One embedded migration: version, description, SQL.
pub type EmbeddedMigration = (i64, &'static str, &'static str);

/// The SQLite migrations (`migrations/sqlite/`).
pub const SQLITE_MIGRATIONS: &[EmbeddedMigration] = &[
    (
        1,
        "bts and clock_history",
        include_str!("../../../migrations/sqlite/0001_bts_and_clock_history.sql"),
    ),
    (
        2,
        "bts_mapping and position_history",
        include_str!("../../../migrations/sqlite/0002_bts_mapping_and_position_history.sql"),
    ),
];

/// The PostgreSQL migrations (`migrations/postgres/`).
pub const POSTGRES_MIGRATIONS: &[EmbeddedMigration] = &[
    (
        1,
        "bts and clock_history",
        include_str!("../../../migrations/postgres/0001_bts_and_clock_history.sql"),
    ),
    (
        2,
        "bts_mapping and position_history",
        include_str!("../../../migrations/postgres/0002_bts_mapping_and_position_history.sql"),
    ),
];

/// The SQL dialect behind a URL.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dialect {
    /// `sqlite:` URLs.
    Sqlite,
    /// `postgres:` / `postgresql:` URLs.
    Postgres,
}

impl Dialect {
    /// The dialect of `url`, from its scheme.
    pub fn of_url(url: &str) -> anyhow::Result<Self> {
        let scheme = url
            .split(':')
            .next()
            .unwrap_or_default()
            .to_ascii_lowercase();
        match scheme.as_str() {
            "sqlite" => Ok(Self::Sqlite),
            "postgres" | "postgresql" => Ok(Self::Postgres),
            _ => anyhow::bail!("database URL {url:?}: expected a sqlite: or postgres: URL"),
        }
    }

    /// The embedded migrations of this dialect.
    pub fn migrations(self) -> &'static [EmbeddedMigration] {
        match self {
            Self::Sqlite => SQLITE_MIGRATIONS,
            Self::Postgres => POSTGRES_MIGRATIONS,
        }
    }

    /// The migrator for this dialect (built without sqlx's `migrate!` macro).
    pub fn migrator(self) -> Migrator {
        let migrations = self
            .migrations()
            .iter()
            .map(|(version, description, sql)| {
                Migration::new(
                    *version,
                    (*description).into(),
                    MigrationType::Simple,
                    sql.into_sql_str(),
                    false,
                )
            })
            .collect();
        Migrator::with_migrations(migrations)
    }
}

/// An open, migrated store.
#[derive(Debug, Clone)]
pub struct Db {
    pool: AnyPool,
    dialect: Dialect,
}

/// The URL without its password, for logs.
pub fn redact(url: &str) -> String {
    match (url.find("://"), url.rfind('@')) {
        (Some(s), Some(at)) if at > s => {
            let userinfo = &url[s + 3..at];
            match userinfo.find(':') {
                Some(c) => format!("{}{}:***{}", &url[..s + 3], &userinfo[..c], &url[at..]),
                None => url.to_string(),
            }
        }
        _ => url.to_string(),
    }
}

impl Db {
    /// Opens `url` and runs the pending migrations. SQLite connections use WAL mode (readers
    /// do not block the writer) and a busy timeout of [`SQLITE_BUSY_TIMEOUT_MS`]; a SQLite URL
    /// needs `?mode=rwc` to create the file.
    pub async fn connect(url: &str) -> anyhow::Result<Self> {
        install_default_drivers();
        let dialect = Dialect::of_url(url)?;
        let options = match dialect {
            // Writes go through one batched writer; a few connections serve the readers.
            Dialect::Sqlite => {
                AnyPoolOptions::new()
                    .max_connections(4)
                    .after_connect(|conn, _meta| {
                        Box::pin(async move {
                            sqlx::query("PRAGMA journal_mode = WAL")
                                .execute(&mut *conn)
                                .await?;
                            sqlx::query(sqlx::AssertSqlSafe(format!(
                                "PRAGMA busy_timeout = {SQLITE_BUSY_TIMEOUT_MS}"
                            )))
                            .execute(&mut *conn)
                            .await?;
                            // Durable at every checkpoint and safe against corruption in WAL mode.
                            sqlx::query("PRAGMA synchronous = NORMAL")
                                .execute(&mut *conn)
                                .await?;
                            Ok(())
                        })
                    })
            }
            Dialect::Postgres => AnyPoolOptions::new().max_connections(8),
        };
        let pool = options
            .acquire_timeout(Duration::from_secs(10))
            .connect(url)
            .await
            .with_context(|| format!("opening the database {}", redact(url)))?;
        dialect
            .migrator()
            .run(&pool)
            .await
            .with_context(|| format!("migrating the database {}", redact(url)))?;
        Ok(Self { pool, dialect })
    }

    /// The connection pool.
    pub fn pool(&self) -> &AnyPool {
        &self.pool
    }

    /// The dialect.
    pub fn dialect(&self) -> Dialect {
        self.dialect
    }

    /// Whether the database answers `SELECT 1` within [`PING_TIMEOUT`].
    pub async fn ping(&self) -> bool {
        let q = sqlx::query("SELECT 1").execute(&self.pool);
        matches!(tokio::time::timeout(PING_TIMEOUT, q).await, Ok(Ok(_)))
    }

    /// Closes the pool (waits for the connections to return).
    pub async fn close(&self) {
        self.pool.close().await;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dialects_from_urls_and_redaction() {
        assert_eq!(
            Dialect::of_url("sqlite://x.sqlite?mode=rwc").expect("ok"),
            Dialect::Sqlite
        );
        assert_eq!(
            Dialect::of_url("postgres://u@h/db").expect("ok"),
            Dialect::Postgres
        );
        assert_eq!(
            Dialect::of_url("postgresql://u@h/db").expect("ok"),
            Dialect::Postgres
        );
        assert!(Dialect::of_url("mysql://h/db").is_err());
        assert_eq!(
            redact("postgres://u:secret@h:5432/db"),
            "postgres://u:***@h:5432/db"
        );
        assert_eq!(redact("postgres://u@h/db"), "postgres://u@h/db");
        assert_eq!(redact("sqlite://a.sqlite"), "sqlite://a.sqlite");
    }

    #[test]
    fn both_dialects_have_the_same_migration_versions() {
        let v = |m: &[EmbeddedMigration]| m.iter().map(|(v, d, _)| (*v, *d)).collect::<Vec<_>>();
        assert_eq!(v(SQLITE_MIGRATIONS), v(POSTGRES_MIGRATIONS));
        assert_eq!(
            Dialect::Sqlite.migrator().iter().count(),
            SQLITE_MIGRATIONS.len()
        );
    }

    #[tokio::test]
    async fn sqlite_file_is_migrated_in_wal_mode() {
        let path =
            std::env::temp_dir().join(format!("cellnav-db-test-{}.sqlite", std::process::id()));
        let url = format!("sqlite://{}?mode=rwc", path.display());
        let db = Db::connect(&url).await.expect("opens");
        let mode: String = sqlx::query_scalar("PRAGMA journal_mode")
            .fetch_one(db.pool())
            .await
            .expect("pragma");
        assert_eq!(mode.to_ascii_lowercase(), "wal");
        assert!(db.ping().await);
        // Reopening finds the migration applied (and its checksum unchanged).
        db.close().await;
        let db = Db::connect(&url).await.expect("reopens");
        let n: i64 = sqlx::query_scalar("SELECT COUNT(*) FROM bts")
            .fetch_one(db.pool())
            .await
            .expect("table");
        assert_eq!(n, 0);
        db.close().await;
        for suffix in ["", "-wal", "-shm"] {
            let _ = std::fs::remove_file(format!("{}{suffix}", path.display()));
        }
    }
}
