//! The service configuration: a plain serde struct whose `Default` is the documented default
//! (the commented `mapper.toml` next to `Cargo.toml` lists the same values); `main.rs` layers
//! a TOML file, `CELLNAV_*` environment variables (and `DATABASE_URL`) and flags over it.

use anyhow::Context;
use cellnav_estimation::ClockModel;
use cellnav_estimation::clock::ClockPreset;
use cellnav_estimation::fleet::FleetConfig;
use cellnav_geo::{EnuFrame, Geodetic};
use cellnav_proto::messages::{BtsSurvey, Validate};
use cellnav_service_common::zenoh_cfg::ZenohSettings;
use serde::{Deserialize, Serialize};

/// Mapper service settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    /// Fleet whose keys the service subscribes to (default `default`).
    pub fleet: String,
    /// HTTP listen address `main.rs` binds (default `127.0.0.1:8080`); tests pass their own
    /// listener to [`crate::serve`] instead.
    pub http_listen: String,
    /// The Zenoh session.
    pub zenoh: ZenohSettings,
    /// The SQL store (default `sqlite://cellnav-mapper.sqlite?mode=rwc`, a file in the working
    /// directory); `postgres://user@host/db` for PostgreSQL.
    pub database_url: String,
    /// Latitude of the fleet's ENU frame origin (deg; default 33.9737, the chapter's
    /// Riverside experiments).
    pub origin_lat_deg: f64,
    /// Longitude of the origin (deg; default -117.3281).
    pub origin_lon_deg: f64,
    /// WGS-84 height of the origin (m; default 300).
    pub origin_height_m: f64,
    /// Surveyed BTS (default none). They are added to what the database holds; a BTS the
    /// database already has keeps its stored state.
    pub almanac: Vec<BtsSurvey>,
    /// Vehicles allowed to contribute (announcements, fixes, pseudoranges); `None` (the
    /// default) allows every vehicle of the fleet.
    pub allowed_agents: Option<Vec<String>>,
    /// Settings of the estimators shared with the offline pipeline.
    pub fleet_config: FleetConfig,
    /// Queued database rows are written every this many ms, in one transaction (default 200).
    pub flush_interval_ms: u64,
    /// A BTS whose position is being mapped has its mapping state (the buffered window)
    /// queued for the database at most every this many ms of GPS time while it is still
    /// unobservable, and at every update once its estimate is recursive (the state is then
    /// small). Default 2000: a killed mapper loses at most 2 s of the acquisition window of a BTS
    /// that has a state (surveyed, database prior, mapped). Known gap: a BTS with no prior is
    /// not stored before its first mapped position, so its window is lost on a restart.
    pub mapping_checkpoint_interval_ms: u64,
    /// One position-history row per mapped BTS at most every this many ms of GPS time, and at
    /// every change of its source (prior only to mapped). Default 10000.
    pub position_history_interval_ms: u64,
    /// A BTS state is published on Zenoh at most once per this many ms (default 100); the
    /// latest state of a faster-updating BTS goes out when the interval has elapsed.
    pub publish_min_interval_ms: u64,
    /// ENU height (m above the origin) given to a BTS heard but absent from the almanac and
    /// the database, whose horizontal position is then mapped (default 30: a typical mast).
    pub unknown_bts_height_m: f64,
    /// Oscillator model of such a BTS (default: the chapter's Table 2 row 2 OCXO,
    /// `h0 = 8e-20`, `h_-2 = 4e-23`, the noisiest of the table: the conservative choice).
    pub unknown_bts_clock: ClockModel,
    /// Epochs beyond this multiple of a vehicle's declared rate are dropped (default 10).
    pub rate_limit_factor: f64,
    /// Rate assumed for a vehicle whose announcement was not seen (Hz; default 10, the
    /// simulator's default measurement rate).
    pub undeclared_rate_hz: f64,
    /// Most vehicles tracked; messages of further vehicles are refused (default 10000).
    pub max_vehicles: usize,
    /// A GNSS fix belongs to the pseudorange epoch whose time is within this (ns; default
    /// 1 ms).
    pub gnss_match_tolerance_ns: i64,
    /// Timeout of the start-up query for the agents' announcements (ms; default 1000).
    pub announce_query_timeout_ms: u64,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            fleet: "default".into(),
            http_listen: "127.0.0.1:8080".into(),
            zenoh: ZenohSettings::default(),
            database_url: "sqlite://cellnav-mapper.sqlite?mode=rwc".into(),
            origin_lat_deg: 33.9737,
            origin_lon_deg: -117.3281,
            origin_height_m: 300.0,
            almanac: Vec::new(),
            allowed_agents: None,
            fleet_config: FleetConfig::default(),
            flush_interval_ms: 200,
            mapping_checkpoint_interval_ms: 2000,
            position_history_interval_ms: 10_000,
            publish_min_interval_ms: 100,
            unknown_bts_height_m: 30.0,
            unknown_bts_clock: ClockPreset::OcxoTable2Row2.model(),
            rate_limit_factor: 10.0,
            undeclared_rate_hz: 10.0,
            max_vehicles: 10_000,
            gnss_match_tolerance_ns: 1_000_000,
            announce_query_timeout_ms: 1000,
        }
    }
}

impl Config {
    /// Parses a TOML configuration; absent fields keep their defaults.
    pub fn from_toml_str(text: &str) -> anyhow::Result<Self> {
        Ok(toml::from_str(text)?)
    }

    /// Checks the values and builds the fleet frame.
    pub fn validate(&self) -> anyhow::Result<EnuFrame> {
        cellnav_proto::ids::check_id("fleet", &self.fleet)?;
        let origin = Geodetic::from_degrees(
            self.origin_lat_deg,
            self.origin_lon_deg,
            self.origin_height_m,
        )
        .map_err(|e| anyhow::anyhow!("origin: {e}"))?;
        ClockModel::new(self.unknown_bts_clock.h0, self.unknown_bts_clock.h_minus2)
            .map_err(|e| anyhow::anyhow!("unknown_bts_clock: {e}"))?;
        for (i, s) in self.almanac.iter().enumerate() {
            s.validate().with_context(|| format!("almanac[{i}]"))?;
        }
        if let Some(list) = &self.allowed_agents {
            for v in list {
                cellnav_proto::ids::check_id("allowed_agents", v)?;
            }
        }
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(anyhow::anyhow!("{name} = {v}: must be finite and > 0"))
            }
        };
        positive("rate_limit_factor", self.rate_limit_factor)?;
        positive("undeclared_rate_hz", self.undeclared_rate_hz)?;
        if !self.unknown_bts_height_m.is_finite() {
            anyhow::bail!(
                "unknown_bts_height_m = {}: must be finite",
                self.unknown_bts_height_m
            );
        }
        if self.position_history_interval_ms == 0 {
            anyhow::bail!("position_history_interval_ms must be > 0");
        }
        if self.flush_interval_ms == 0 {
            anyhow::bail!("flush_interval_ms must be > 0");
        }
        if self.publish_min_interval_ms == 0 {
            anyhow::bail!("publish_min_interval_ms must be > 0");
        }
        if self.max_vehicles == 0 {
            anyhow::bail!("max_vehicles must be > 0");
        }
        if self.gnss_match_tolerance_ns < 0 {
            anyhow::bail!(
                "gnss_match_tolerance_ns = {}: must be >= 0",
                self.gnss_match_tolerance_ns
            );
        }
        Ok(EnuFrame::new(origin))
    }
}

pub use cellnav_service_common::almanac::load_almanac;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_publish_interval_is_refused() {
        let c = Config {
            publish_min_interval_ms: 0,
            ..Config::default()
        };
        let err = c.validate().expect_err("must be refused").to_string();
        assert!(err.contains("publish_min_interval_ms"), "{err}");
    }

    #[test]
    fn defaults_validate_and_toml_overrides_fields() {
        assert!(Config::default().validate().is_ok());
        let c = Config::from_toml_str(
            "fleet = \"f1\"\nflush_interval_ms = 50\n[zenoh]\nlisten = [\"tcp/127.0.0.1:7447\"]\n",
        )
        .expect("parses");
        assert_eq!(c.fleet, "f1");
        assert_eq!(c.flush_interval_ms, 50);
        assert_eq!(c.publish_min_interval_ms, 100);
        assert_eq!(c.zenoh.listen, vec!["tcp/127.0.0.1:7447".to_string()]);
        assert!(Config::from_toml_str("no_such_field = 1").is_err());
        let bad = Config {
            fleet: "a/b".into(),
            ..Config::default()
        };
        assert!(bad.validate().is_err());
        let bad = Config {
            origin_lat_deg: 91.0,
            ..Config::default()
        };
        assert!(bad.validate().is_err());
    }

    #[test]
    fn the_checked_in_default_file_matches_the_defaults() {
        let text = include_str!("../mapper.toml");
        assert_eq!(
            Config::from_toml_str(text).expect("parses"),
            Config::default()
        );
    }
}
