//! The agent's configuration: a plain serde struct with documented defaults (a TOML file,
//! then `CELLNAV_*` environment variables and flags override it in `main.rs`), and the
//! choice of the measurement source from the command line ([`choose_source`]).

use std::path::{Path, PathBuf};

use cellnav_proto::ids::{Role, check_id};
use cellnav_service_common::zenoh_cfg::ZenohSettings;
use serde::{Deserialize, Serialize};

/// Default fleet.
pub const DEFAULT_FLEET: &str = "default";

/// Default interval between announcements (ms): often enough that a service started late
/// learns every vehicle's role within a couple of seconds, rare enough to cost nothing.
pub const DEFAULT_ANNOUNCE_INTERVAL_MS: u64 = 2000;

/// Default wait for a subscriber before the first epoch (s); see
/// [`AgentConfig::wait_for_subscribers_s`].
pub const DEFAULT_WAIT_FOR_SUBSCRIBERS_S: f64 = 2.0;

/// Configuration of one agent (one vehicle).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AgentConfig {
    /// Fleet (a key-expression chunk, `[A-Za-z0-9_-]{1,64}`). Default [`DEFAULT_FLEET`].
    pub fleet: String,
    /// Vehicle identifier (same rules). No default: it must be set.
    pub vehicle: String,
    /// Role; default: what the source knows (a scenario's vehicle role).
    pub role: Option<Role>,
    /// How to open the Zenoh session.
    pub zenoh: ZenohSettings,
    /// Time acceleration: 1.0 = real time, 10.0 = ten times faster, 0 = as fast as the
    /// subscribers take it (live sources pace themselves: use 0). Default 1.0.
    pub speed: f64,
    /// The vehicle's known, constant WGS-84 height (m), announced; default: what the source
    /// knows (a scenario trajectory of constant height), else none.
    pub known_height_m: Option<f64>,
    /// Declared pseudorange epoch rate (Hz), announced; default `1e9 / source.period_ns()`.
    pub declared_rate_hz: Option<f64>,
    /// Stop after this many epochs. Default: no limit.
    pub max_epochs: Option<u64>,
    /// Stop after this much source time (s) from the first epoch: epochs with
    /// `time - first_time >= duration_s` are not published. Default: no limit.
    pub duration_s: Option<f64>,
    /// Interval between announcements (ms). Default [`DEFAULT_ANNOUNCE_INTERVAL_MS`].
    pub announce_interval_ms: u64,
    /// Before the first epoch, wait up to this long (s) for a subscriber of the vehicle's
    /// pseudoranges, so that a service started just before the agent gets the run from its
    /// first epoch (Zenoh drops what nobody subscribes to yet). After the wait the agent
    /// publishes anyway. 0 = do not wait. Default [`DEFAULT_WAIT_FOR_SUBSCRIBERS_S`].
    pub wait_for_subscribers_s: f64,
}

impl Default for AgentConfig {
    fn default() -> Self {
        Self {
            fleet: DEFAULT_FLEET.into(),
            vehicle: String::new(),
            role: None,
            zenoh: ZenohSettings::default(),
            speed: 1.0,
            known_height_m: None,
            declared_rate_hz: None,
            max_epochs: None,
            duration_s: None,
            announce_interval_ms: DEFAULT_ANNOUNCE_INTERVAL_MS,
            wait_for_subscribers_s: DEFAULT_WAIT_FOR_SUBSCRIBERS_S,
        }
    }
}

impl AgentConfig {
    /// A configuration for `vehicle` of `fleet`, everything else at its default.
    pub fn new(fleet: &str, vehicle: &str) -> Self {
        Self {
            fleet: fleet.into(),
            vehicle: vehicle.into(),
            ..Self::default()
        }
    }

    /// Checks every field; the error names the field and the value.
    pub fn validate(&self) -> anyhow::Result<()> {
        check_id("fleet", &self.fleet)?;
        check_id("vehicle", &self.vehicle)?;
        if !(self.speed.is_finite() && self.speed >= 0.0) {
            anyhow::bail!("speed {} must be a finite number >= 0", self.speed);
        }
        if let Some(h) = self.known_height_m
            && !h.is_finite()
        {
            anyhow::bail!("known_height_m {h} is not finite");
        }
        if let Some(r) = self.declared_rate_hz
            && !(r > 0.0 && r <= 1000.0)
        {
            anyhow::bail!("declared_rate_hz {r} must be in (0, 1000]");
        }
        if let Some(d) = self.duration_s
            && !(d.is_finite() && d > 0.0)
        {
            anyhow::bail!("duration_s {d} must be a finite number > 0");
        }
        if self.announce_interval_ms == 0 {
            anyhow::bail!("announce_interval_ms must be > 0");
        }
        if !(self.wait_for_subscribers_s.is_finite() && self.wait_for_subscribers_s >= 0.0) {
            anyhow::bail!(
                "wait_for_subscribers_s {} must be a finite number >= 0",
                self.wait_for_subscribers_s
            );
        }
        Ok(())
    }
}

/// Where the agent's epochs come from.
#[derive(Debug, Clone, PartialEq)]
pub enum SourceChoice {
    /// A scenario file: the measurement-level simulator, an INS scenario, or (with
    /// `signal_level`) synthesised baseband through the receiver.
    Scenario {
        /// The scenario file.
        path: PathBuf,
        /// Run the vehicle at the signal level.
        signal_level: bool,
    },
    /// Live IQ blocks from a front end on this host ([`crate::LiveSource`]).
    Frontend {
        /// The front end's service name.
        service: String,
        /// The receiver to run.
        system: crate::LiveSystem,
    },
}

/// The command line's source flags, as given.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SourceFlags<'a> {
    /// `--scenario FILE`.
    pub scenario: Option<&'a Path>,
    /// `--signal-level`.
    pub signal_level: bool,
    /// `--frontend SERVICE`.
    pub frontend: Option<&'a str>,
    /// `--system cdma|lte`.
    pub system: Option<&'a str>,
    /// Names of the front-end-only flags given (`--frontend-sample-rate`, ...).
    pub frontend_only: Vec<&'static str>,
    /// `--role`.
    pub role: Option<Role>,
}

/// Picks the source from the flags; every bad combination is an error that names the flags.
pub fn choose_source(f: &SourceFlags<'_>) -> anyhow::Result<SourceChoice> {
    match (f.scenario, f.frontend) {
        (None, None) => anyhow::bail!(
            "no source: give --scenario FILE (a simulated vehicle) or --frontend SERVICE \
             --system cdma|lte (the receiver on live IQ from cellnav-frontend)"
        ),
        (Some(p), Some(s)) => anyhow::bail!(
            "--scenario {} and --frontend {s:?} are two sources: give one",
            p.display()
        ),
        (Some(path), None) => {
            if let Some(system) = f.system {
                anyhow::bail!(
                    "--system {system} is for --frontend; a scenario's systems come from its file"
                );
            }
            if let Some(flag) = f.frontend_only.first() {
                anyhow::bail!("{flag} is for --frontend, not --scenario");
            }
            Ok(SourceChoice::Scenario {
                path: path.to_owned(),
                signal_level: f.signal_level,
            })
        }
        (None, Some(service)) => {
            if f.signal_level {
                anyhow::bail!(
                    "--signal-level is for --scenario; --frontend already runs the receiver on live IQ"
                );
            }
            let Some(system) = f.system else {
                anyhow::bail!("--frontend {service:?} needs --system cdma|lte");
            };
            let system = system
                .parse()
                .map_err(|e| anyhow::anyhow!("--system: {e}"))?;
            if f.role == Some(Role::Mapper) {
                anyhow::bail!(
                    "--role mapper with --frontend: a mapper needs its own GNSS fixes and the live \
                     source has no GNSS input; its vehicle is a navigator"
                );
            }
            Ok(SourceChoice::Frontend {
                service: service.to_owned(),
                system,
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn source_combinations_are_checked() {
        let scenario = Path::new("s.toml");
        let ok = |f: SourceFlags<'_>| choose_source(&f).expect("valid");
        let err = |f: SourceFlags<'_>| choose_source(&f).expect_err("invalid").to_string();
        assert_eq!(
            ok(SourceFlags {
                scenario: Some(scenario),
                signal_level: true,
                ..SourceFlags::default()
            }),
            SourceChoice::Scenario {
                path: scenario.into(),
                signal_level: true
            }
        );
        assert_eq!(
            ok(SourceFlags {
                frontend: Some("sdr0"),
                system: Some("lte"),
                frontend_only: vec!["--frontend-sample-rate"],
                ..SourceFlags::default()
            }),
            SourceChoice::Frontend {
                service: "sdr0".into(),
                system: crate::LiveSystem::Lte
            }
        );
        assert!(err(SourceFlags::default()).contains("no source"));
        let both = err(SourceFlags {
            scenario: Some(scenario),
            frontend: Some("sdr0"),
            ..SourceFlags::default()
        });
        assert!(both.contains("two sources"), "{both}");
        let e = err(SourceFlags {
            frontend: Some("sdr0"),
            ..SourceFlags::default()
        });
        assert!(e.contains("needs --system"), "{e}");
        let e = err(SourceFlags {
            frontend: Some("sdr0"),
            system: Some("gsm"),
            ..SourceFlags::default()
        });
        assert!(e.contains("gsm") && e.contains("cdma or lte"), "{e}");
        let e = err(SourceFlags {
            frontend: Some("sdr0"),
            system: Some("cdma"),
            signal_level: true,
            ..SourceFlags::default()
        });
        assert!(e.contains("--signal-level"), "{e}");
        let e = err(SourceFlags {
            frontend: Some("sdr0"),
            system: Some("cdma"),
            role: Some(Role::Mapper),
            ..SourceFlags::default()
        });
        assert!(e.contains("GNSS"), "{e}");
        let e = err(SourceFlags {
            scenario: Some(scenario),
            system: Some("cdma"),
            ..SourceFlags::default()
        });
        assert!(e.contains("--system"), "{e}");
        let e = err(SourceFlags {
            scenario: Some(scenario),
            frontend_only: vec!["--frontend-sample-rate"],
            ..SourceFlags::default()
        });
        assert!(e.contains("--frontend-sample-rate"), "{e}");
    }

    #[test]
    fn defaults_parse_and_bad_values_name_the_field() {
        let c: AgentConfig =
            toml::from_str("vehicle = \"car-1\"\nspeed = 10.0").expect("valid toml");
        assert_eq!(c.fleet, DEFAULT_FLEET);
        assert_eq!(c.speed, 10.0);
        assert_eq!(c.announce_interval_ms, DEFAULT_ANNOUNCE_INTERVAL_MS);
        c.validate().expect("valid");
        assert!(toml::from_str::<AgentConfig>("vehicel = \"x\"").is_err());
        let bad = |f: fn(&mut AgentConfig), field: &str| {
            let mut c = AgentConfig::new("f", "v");
            f(&mut c);
            let e = c.validate().expect_err("invalid").to_string();
            assert!(e.contains(field), "{e}");
        };
        bad(|c| c.vehicle = "a/b".into(), "vehicle");
        bad(|c| c.speed = f64::NAN, "speed");
        bad(|c| c.speed = -1.0, "speed");
        bad(|c| c.declared_rate_hz = Some(0.0), "declared_rate_hz");
        bad(|c| c.duration_s = Some(0.0), "duration_s");
        bad(|c| c.known_height_m = Some(f64::INFINITY), "known_height_m");
    }
}
