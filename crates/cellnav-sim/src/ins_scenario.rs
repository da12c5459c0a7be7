//! Cellular-aided INS scenarios (chapter Section 9.2-9.3, Table 7): a UAV with an IMU at
//! 100 Hz, GPS L1 C/A pseudoranges from a real broadcast ephemeris until a cutoff, and
//! cellular pseudoranges to surveyed towers; three navigation solutions compared over the GPS
//! outage (INS only, GPS-aided INS, cellular-aided INS).
//!
//! An INS scenario is a TOML file with `kind = "ins"` (the regular [`Scenario`](crate::Scenario)
//! files have no `kind`). Positions are NED metres from `origin`. The ephemeris is a RINEX
//! navigation file named relative to the scenario file; this crate does no I/O: the caller reads
//! it and hands the parsed ephemerides to [`run_ins_scenario`].
//!
//! # Layout
//! - this file: the scenario schema and its validation;
//! - `generate`: truth, IMU samples, GPS and cellular pseudoranges of one Monte Carlo run;
//! - `run`: the three filters, the Table 7 metrics, NEES and the tower ellipses.

use cellnav_estimation::clock::ClockPreset;
use cellnav_estimation::ins::imu_model::ImuGrade;
use cellnav_estimation::ins::imu_sim::{BankedTrajectory, Segment};
use cellnav_geo::{Geodetic, GpsTime};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::error::{ErrCtx, SimError};
use crate::scenario::{Origin, System};

mod generate;
mod run;

pub use generate::{InsRunData, generate_run};
pub use run::{InsMetrics, InsReport, InsSolution, TowerEstimate, TrackPoint, run_ins_scenario};

/// A cellular-aided INS scenario (see the module documentation).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InsScenario {
    /// Must be `"ins"`.
    pub kind: String,
    /// Short name.
    pub name: String,
    /// What the scenario reproduces.
    #[serde(default)]
    pub description: String,
    /// Start instant, `YYYY-MM-DDTHH:MM:SSZ` (must lie inside the ephemeris' validity).
    pub start_utc: String,
    /// Length of the run (s).
    pub duration_s: f64,
    /// GPS pseudoranges stop at this time (s from the start); the metrics cover
    /// `[gnss_cutoff_s, duration_s]`.
    pub gnss_cutoff_s: f64,
    /// Seed of every random stream.
    pub seed: u64,
    /// Monte Carlo runs (each with its own IMU, clock and noise realisations). Default 1.
    #[serde(default = "one")]
    pub monte_carlo_runs: usize,
    /// Local origin (the NED frame's).
    pub origin: Origin,
    /// The flight.
    pub trajectory: InsTrajectory,
    /// The IMU.
    pub imu: ImuConfig,
    /// The receiver clock.
    pub receiver: ReceiverConfig,
    /// GPS L1 C/A pseudoranges.
    pub gnss: GnssConfig,
    /// Cellular pseudorange rate.
    pub cellular: CellularConfig,
    /// The towers.
    pub towers: Vec<TowerConfig>,
    /// Filter initialisation.
    pub filter: FilterConfig,
}

fn one() -> usize {
    1
}

/// A level flight of straight, roll-transition and banked-orbit segments (Figure 65).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InsTrajectory {
    /// Start position, NED from the origin (m); `-height` in the third component.
    pub start_ned_m: [f64; 3],
    /// Initial heading, degrees clockwise from north.
    pub heading_deg: f64,
    /// Constant speed (m/s).
    pub speed_mps: f64,
    /// The segments in order.
    pub segments: Vec<SegmentConfig>,
}

/// One trajectory segment.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum SegmentConfig {
    /// Wings level.
    Straight {
        /// Duration (s).
        duration_s: f64,
    },
    /// Rolling into or out of a turn.
    Roll {
        /// Duration (s).
        duration_s: f64,
    },
    /// A coordinated turn.
    Orbit {
        /// Radius (m).
        radius_m: f64,
        /// Duration (s).
        duration_s: f64,
        /// Right-hand (clockwise from above) if true.
        right_turn: bool,
    },
}

/// The IMU.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImuConfig {
    /// Error model preset (`consumer_mems`, `tactical`; see `ImuGrade` for the sources).
    pub grade: ImuGrade,
    /// Sampling rate (Hz); the chapter's is 100 Hz.
    pub rate_hz: f64,
}

/// The receiver's oscillator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReceiverConfig {
    /// Oscillator preset.
    pub clock: ClockPreset,
    /// Initial `c dt_r` (m).
    #[serde(default)]
    pub initial_bias_m: f64,
    /// Initial `c dt_r_dot` (m/s).
    #[serde(default)]
    pub initial_drift_mps: f64,
}

/// GPS L1 C/A pseudoranges from a broadcast ephemeris.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GnssConfig {
    /// RINEX navigation file, relative to the scenario file.
    pub ephemeris: String,
    /// Pseudorange epochs per second (the chapter: 1 Hz).
    pub rate_hz: f64,
    /// Satellites below this elevation are not used (deg).
    pub elevation_mask_deg: f64,
    /// Pseudorange noise standard deviation (m).
    pub sigma_m: f64,
}

/// Cellular pseudoranges.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CellularConfig {
    /// Pseudorange epochs per second (the chapter: 5 Hz).
    pub rate_hz: f64,
}

/// One cellular tower.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TowerConfig {
    /// Identifier.
    pub id: String,
    /// CDMA or LTE (the pseudorange model is eq. (3) for both).
    pub system: System,
    /// Carrier frequency (Hz).
    pub carrier_hz: f64,
    /// PN offset of a CDMA tower (0..=511).
    #[serde(default)]
    pub pn_offset: Option<u16>,
    /// Physical cell identity of an LTE tower (0..=503).
    #[serde(default)]
    pub pci: Option<u16>,
    /// True position, NED from the origin (m).
    pub ned_m: [f64; 3],
    /// Oscillator preset.
    pub clock: ClockPreset,
    /// Initial `c dt_s` (m).
    #[serde(default)]
    pub initial_bias_m: f64,
    /// Initial `c dt_s_dot` (m/s).
    #[serde(default)]
    pub initial_drift_mps: f64,
    /// Pseudorange noise standard deviation (m).
    pub sigma_m: f64,
    /// Standard deviation of the surveyed position the filter starts from, per axis (m).
    pub prior_position_sigma_m: f64,
}

/// Filter initialisation (what "initialised from GPS" gives, chapter Section 6.4.2 / 9.1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FilterConfig {
    /// Initial position error standard deviation per axis (m).
    pub position_sigma_m: f64,
    /// Initial velocity error standard deviation per axis (m/s).
    pub velocity_sigma_mps: f64,
    /// Initial attitude error standard deviation per axis (deg).
    pub attitude_sigma_deg: f64,
    /// Prior standard deviation of the receiver and tower clock biases (m).
    pub clock_bias_sigma_m: f64,
    /// Prior standard deviation of the clock drifts (m/s).
    pub clock_drift_sigma_mps: f64,
    /// Radio SLAM mode after this long without GPS (s).
    pub gnss_timeout_s: f64,
}

/// A validated scenario with what the run needs precomputed.
#[derive(Debug, Clone)]
pub struct ResolvedIns {
    /// The scenario as written.
    pub scenario: InsScenario,
    /// The start instant.
    pub start: GpsTime,
    /// The origin.
    pub origin: Geodetic,
    /// The flight.
    pub trajectory: BankedTrajectory,
    /// IMU samples in the run.
    pub imu_steps: usize,
    /// IMU samples between cellular epochs.
    pub cellular_every: usize,
    /// IMU samples between GPS epochs.
    pub gnss_every: usize,
    /// Tower positions (m, ECEF).
    pub towers_ecef_m: Vec<Vector3<f64>>,
}

impl InsScenario {
    /// Parses and validates `text`; `source` names it in errors.
    pub fn from_toml_str(text: &str, source: &str) -> Result<ResolvedIns, SimError> {
        let scenario: InsScenario = toml::from_str(text).map_err(|e| SimError::Parse {
            file: source.to_owned(),
            message: e.to_string(),
        })?;
        scenario.resolve(source)
    }

    /// Whether a TOML text declares `kind = "ins"` (a cheap check before parsing either
    /// schema).
    pub fn is_ins_toml(text: &str) -> bool {
        toml::from_str::<toml::Table>(text)
            .ok()
            .and_then(|t| t.get("kind").and_then(|k| k.as_str().map(|s| s == "ins")))
            .unwrap_or(false)
    }

    /// Validates the scenario and builds the trajectory and the rates.
    pub fn resolve(self, source: &str) -> Result<ResolvedIns, SimError> {
        let ctx = ErrCtx::new(source);
        if self.kind != "ins" {
            return Err(ctx.value("kind", format!("\"{}\"", self.kind), "must be \"ins\""));
        }
        let start = GpsTime::parse_utc(&self.start_utc).map_err(|e| {
            ctx.value(
                "start_utc",
                format!("\"{}\"", self.start_utc),
                &e.to_string(),
            )
        })?;
        let origin = Geodetic::from_degrees(
            self.origin.lat_deg,
            self.origin.lon_deg,
            self.origin.height_m,
        )
        .map_err(|e| ctx.value("origin", self.origin.lat_deg, &e.to_string()))?;
        let pos = |field: &str, v: f64| -> Result<(), SimError> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(ctx.value(field, v, "must be finite and > 0"))
            }
        };
        pos("duration_s", self.duration_s)?;
        pos("gnss_cutoff_s", self.gnss_cutoff_s)?;
        if self.gnss_cutoff_s >= self.duration_s {
            return Err(ctx.value(
                "gnss_cutoff_s",
                self.gnss_cutoff_s,
                "must be before duration_s (the metrics cover the outage after it)",
            ));
        }
        if self.monte_carlo_runs == 0 || self.monte_carlo_runs > 10_000 {
            return Err(ctx.value(
                "monte_carlo_runs",
                self.monte_carlo_runs,
                "must be 1..=10000",
            ));
        }
        pos("imu.rate_hz", self.imu.rate_hz)?;
        pos("gnss.rate_hz", self.gnss.rate_hz)?;
        pos("gnss.sigma_m", self.gnss.sigma_m)?;
        pos("cellular.rate_hz", self.cellular.rate_hz)?;
        if !(0.0..90.0).contains(&self.gnss.elevation_mask_deg) {
            return Err(ctx.value(
                "gnss.elevation_mask_deg",
                self.gnss.elevation_mask_deg,
                "must be in [0, 90)",
            ));
        }
        let every = |field: &str, rate: f64| -> Result<usize, SimError> {
            let n = self.imu.rate_hz / rate;
            if (n - n.round()).abs() > 1e-9 || n.round() < 1.0 {
                Err(ctx.value(
                    field,
                    rate,
                    "must divide imu.rate_hz into whole IMU intervals",
                ))
            } else {
                Ok(n.round() as usize)
            }
        };
        let cellular_every = every("cellular.rate_hz", self.cellular.rate_hz)?;
        let gnss_every = every("gnss.rate_hz", self.gnss.rate_hz)?;
        let f = &self.filter;
        pos("filter.position_sigma_m", f.position_sigma_m)?;
        pos("filter.velocity_sigma_mps", f.velocity_sigma_mps)?;
        pos("filter.attitude_sigma_deg", f.attitude_sigma_deg)?;
        pos("filter.clock_bias_sigma_m", f.clock_bias_sigma_m)?;
        pos("filter.clock_drift_sigma_mps", f.clock_drift_sigma_mps)?;
        pos("filter.gnss_timeout_s", f.gnss_timeout_s)?;
        if self.towers.is_empty() {
            return Err(ctx.invalid("towers", "at least one tower is needed"));
        }
        let frame = cellnav_geo::EnuFrame::new(origin);
        let mut towers_ecef_m = Vec::new();
        for (i, t) in self.towers.iter().enumerate() {
            if self.towers[..i].iter().any(|o| o.id == t.id) {
                return Err(ctx.invalid(
                    &format!("towers[{i}].id"),
                    format!("duplicate \"{}\"", t.id),
                ));
            }
            pos(&format!("towers[{i}].sigma_m"), t.sigma_m)?;
            pos(&format!("towers[{i}].carrier_hz"), t.carrier_hz)?;
            match (t.system, t.pn_offset, t.pci) {
                (System::Cdma, Some(pn), None) if pn <= 511 => {}
                (System::Lte, None, Some(pci)) if pci <= 503 => {}
                (System::Cdma, ..) => {
                    return Err(ctx.invalid(
                        &format!("towers[{i}].pn_offset"),
                        "a CDMA tower needs pn_offset 0..=511 and no pci",
                    ));
                }
                (System::Lte, ..) => {
                    return Err(ctx.invalid(
                        &format!("towers[{i}].pci"),
                        "an LTE tower needs pci 0..=503 and no pn_offset",
                    ));
                }
            }
            pos(
                &format!("towers[{i}].prior_position_sigma_m"),
                t.prior_position_sigma_m,
            )?;
            if t.ned_m.iter().any(|v| !v.is_finite()) {
                return Err(ctx.value(
                    &format!("towers[{i}].ned_m"),
                    format!("{:?}", t.ned_m),
                    "must be finite",
                ));
            }
            let enu = Vector3::new(t.ned_m[1], t.ned_m[0], -t.ned_m[2]);
            towers_ecef_m.push(frame.enu_to_ecef(&enu));
        }
        let tr = &self.trajectory;
        let segments: Vec<Segment> = tr
            .segments
            .iter()
            .map(|s| match *s {
                SegmentConfig::Straight { duration_s } => Segment::Straight { duration_s },
                SegmentConfig::Roll { duration_s } => Segment::RollTransition { duration_s },
                SegmentConfig::Orbit {
                    radius_m,
                    duration_s,
                    right_turn,
                } => Segment::BankedOrbit {
                    radius_m,
                    duration_s,
                    right_turn,
                },
            })
            .collect();
        let trajectory = BankedTrajectory::new(
            origin,
            Vector3::from(tr.start_ned_m),
            tr.heading_deg.to_radians(),
            tr.speed_mps,
            &segments,
        )
        .map_err(|e| ctx.invalid("trajectory", e.to_string()))?;
        if trajectory.duration_s() + 1e-9 < self.duration_s {
            return Err(ctx.value(
                "duration_s",
                self.duration_s,
                &format!("longer than the trajectory's {} s", trajectory.duration_s()),
            ));
        }
        let imu_steps = (self.duration_s * self.imu.rate_hz).round() as usize;
        Ok(ResolvedIns {
            start,
            origin,
            trajectory,
            imu_steps,
            cellular_every,
            gnss_every,
            towers_ecef_m,
            scenario: self,
        })
    }
}
