//! The service configuration: a plain serde struct whose `Default` is the documented
//! default (the commented `navigator.toml` next to `Cargo.toml` lists the same values);
//! `main.rs` layers a TOML file, `CELLNAV_*` environment variables and flags over it.

use cellnav_estimation::ClockModel;
use cellnav_estimation::clock::ClockPreset;
use cellnav_estimation::fleet::FleetConfig;
use cellnav_geo::{EnuFrame, Geodetic};
use cellnav_service_common::zenoh_cfg::ZenohSettings;
use serde::{Deserialize, Serialize};

use crate::ins::InsConfig;
use cellnav_proto::messages::{BtsSurvey, Validate};

/// Which clock the rate limiter measures a vehicle's epoch rate against.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RateClock {
    /// The epochs' own GPS time stamps: a replay at accelerated wall-clock time is accepted,
    /// a vehicle stamping epochs closer together than it declared is not (the default).
    Data,
    /// The service's wall clock: for deployments that run strictly in real time.
    Wall,
}

/// Navigator service settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    /// Fleet whose keys the service subscribes to (default `default`).
    pub fleet: String,
    /// HTTP listen address `main.rs` binds (default `127.0.0.1:8081`); tests pass their own
    /// listener to [`crate::serve`] instead.
    pub http_listen: String,
    /// The Zenoh session.
    pub zenoh: ZenohSettings,
    /// Latitude of the fleet's ENU frame origin (deg; default 33.9737, the chapter's
    /// Riverside experiments).
    pub origin_lat_deg: f64,
    /// Longitude of the origin (deg; default -117.3281).
    pub origin_lon_deg: f64,
    /// WGS-84 height of the origin (m; default 300).
    pub origin_height_m: f64,
    /// Settings of the estimators shared with the offline pipeline.
    pub fleet_config: FleetConfig,
    /// ENU height (m) of the 2-D solutions of vehicles that announce no known height
    /// (default 1.5: a ground vehicle's antenna).
    pub default_height_m: f64,
    /// The navigators' receiver oscillator (default: the TCXO preset,
    /// `h0 = 9.4e-20`, `h_-2 = 3.8e-21`).
    pub receiver_clock: ClockModel,
    /// Track points kept per vehicle and method; the oldest are dropped (default 100000:
    /// almost 3 h at 10 Hz).
    pub track_capacity: usize,
    /// Epochs beyond this multiple of the declared rate are dropped (default 10).
    pub rate_limit_factor: f64,
    /// Which clock the rate limit uses (default `data`).
    pub rate_clock: RateClock,
    /// Rate assumed for a navigator known only from its liveliness token, which declares no
    /// rate (Hz; default 10, the simulator's default measurement rate).
    pub undeclared_rate_hz: f64,
    /// Most vehicles tracked; announcements of more are refused (default 10000).
    pub max_vehicles: usize,
    /// A GNSS fix aids the epoch whose time is within this of the fix's (ns; default 1 ms).
    pub gnss_match_tolerance_ns: i64,
    /// Timeout of one query for the current BTS states (ms; default 3000); it is repeated
    /// every `bts_query_retry_ms` (default 1000) until a state arrives.
    pub bts_query_timeout_ms: u64,
    /// Pause between BTS state queries (ms; default 1000).
    pub bts_query_retry_ms: u64,
    /// The `ins` method (cellular-aided INS of vehicles that publish IMU batches).
    pub ins: InsConfig,
    /// Surveyed BTS put in the map at start (a JSON almanac, `--almanac`): positions without
    /// clocks, for the `ins` method's radio SLAM when no mapper publishes their states; a
    /// mapper's state of the same BTS replaces the entry (default: none).
    pub almanac: Vec<BtsSurvey>,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            fleet: "default".into(),
            http_listen: "127.0.0.1:8081".into(),
            zenoh: ZenohSettings::default(),
            origin_lat_deg: 33.9737,
            origin_lon_deg: -117.3281,
            origin_height_m: 300.0,
            fleet_config: FleetConfig::default(),
            default_height_m: 1.5,
            receiver_clock: ClockPreset::Tcxo.model(),
            track_capacity: 100_000,
            rate_limit_factor: 10.0,
            rate_clock: RateClock::Data,
            undeclared_rate_hz: 10.0,
            max_vehicles: 10_000,
            gnss_match_tolerance_ns: 1_000_000,
            bts_query_timeout_ms: 3000,
            bts_query_retry_ms: 1000,
            ins: InsConfig::default(),
            almanac: Vec::new(),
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
        ClockModel::new(self.receiver_clock.h0, self.receiver_clock.h_minus2)
            .map_err(|e| anyhow::anyhow!("receiver_clock: {e}"))?;
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(anyhow::anyhow!("{name} = {v}: must be finite and > 0"))
            }
        };
        positive("rate_limit_factor", self.rate_limit_factor)?;
        positive("undeclared_rate_hz", self.undeclared_rate_hz)?;
        if !self.default_height_m.is_finite() {
            anyhow::bail!(
                "default_height_m = {}: must be finite",
                self.default_height_m
            );
        }
        let ins = &self.ins;
        positive("ins.imu_timeout_s", ins.imu_timeout_s)?;
        positive("ins.gnss_timeout_s", ins.gnss_timeout_s)?;
        positive("ins.attitude_sigma_deg", ins.attitude_sigma_deg)?;
        positive("ins.velocity_sigma_mps", ins.velocity_sigma_mps)?;
        positive("ins.surveyed_bts_sigma_m", ins.surveyed_bts_sigma_m)?;
        positive("ins.unknown_clock_sigma_m", ins.unknown_clock_sigma_m)?;
        positive("ins.clock_drift_sigma_mps", ins.clock_drift_sigma_mps)?;
        for (i, s) in self.almanac.iter().enumerate() {
            s.validate()
                .map_err(|e| anyhow::anyhow!("almanac[{i}]: {e}"))?;
        }
        if self.track_capacity == 0 {
            anyhow::bail!("track_capacity must be > 0");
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checked_in_file_is_the_default() {
        let text = include_str!("../navigator.toml");
        let parsed = Config::from_toml_str(text).expect("navigator.toml parses");
        assert_eq!(parsed, Config::default());
        assert!(Config::default().validate().is_ok());
    }

    #[test]
    fn bad_values_are_named() {
        let c = Config {
            rate_limit_factor: 0.0,
            ..Config::default()
        };
        assert!(
            c.validate()
                .expect_err("refused")
                .to_string()
                .contains("rate_limit_factor")
        );
        let c = Config {
            origin_lat_deg: 91.0,
            ..Config::default()
        };
        assert!(
            c.validate()
                .expect_err("refused")
                .to_string()
                .contains("lat")
        );
        assert!(Config::from_toml_str("flet = \"x\"").is_err());
    }
}
