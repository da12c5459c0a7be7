//! [`SignalSource`]: one vehicle of a scenario at the signal level. Its baseband IQ is
//! synthesised block by block ([`cellnav_sim::signal`]), run through the matching receiver
//! (the cdma2000 receiver of chapter Section 5.2, or the LTE receiver of Section 6.2 on every
//! LTE carrier), and the receiver's pseudoranges become [`AgentEpoch`]s at the scenario's
//! measurement rate. [`SignalSource::new`] takes CDMA when the scenario has a CDMA BTS, else
//! LTE when it has an LTE eNodeB.
//!
//! Mapping (receiver -> wire):
//! - transmitter: the channel's decoded PILOT_PN (CDMA) or physical cell identity (LTE) and
//!   the carrier give `TransmitterId::cdma(carrier_hz, pn_offset)` or
//!   `TransmitterId::lte(carrier_hz, pci)` with `site` = the scenario's site id, as
//!   [`crate::SimulatorSource`] names them;
//! - epoch times: those of the measurement-level simulator (`t_k = k / measurement_rate_hz`).
//!   The receiver measures at its own instants (CDMA: code-period boundaries, every 26.67 ms;
//!   LTE: 10 ms boundaries, [`lte`]); each epoch takes the measurement nearest `t_k` (at most
//!   half an interval away) and carries it to `t_k` with the channel's Doppler,
//!   `rho(t_k) = rho(t_p) - lambda f_D (t_k - t_p)` (the error is `rho'' dt^2 / 2`, below
//!   1 mm at 13 ms);
//! - pseudorange: unwrapped relative to the channel locked longest into `(-P/2, P/2]`
//!   ([`unwrap`]; `P` one code period, or one LTE frame); sigma: the receiver's chapter
//!   eq. (17) (CDMA) or eq. (41) (LTE) value at its C/N0 estimate; C/N0, Doppler and lock
//!   time: the receiver's; no carrier phase (the receiver's has an arbitrary start per
//!   channel);
//! - GNSS fix: GNSS is not signal-simulated. The fixes, the role, the systems' truth and the
//!   known height come from a [`SimulatorSource`] of the same scenario and vehicle, stepped
//!   alongside (same seed, same epoch times), whose pseudoranges are discarded.
//!
//! # The common offset
//! The receiver's pseudoranges are `rho_i - c T0 + m P` (`T0` the code epoch of the stream,
//! `m` one integer for every channel and epoch, [`unwrap`]): chapter eq. (3) plus a constant
//! `O` per vehicle. For a navigator `O` is part of its clock bias `c dt_r`, which the WNLS and
//! EKF estimate anyway. A mapper's clock comes from GNSS, so its BTS clock estimate
//! `c dt_s = ||r_r - r_s|| + c dt_r - rho` becomes `c dt_s - O_mapper` for every BTS alike;
//! the navigator's solution with those clocks sees
//! `rho_i + c dt_s,i - O_mapper = ||r - r_s,i|| + c dt_r + (O_nav - O_mapper)`, the same for
//! every BTS: its clock estimate absorbs it and the position is unchanged (checked in
//! `tests/signal_source.rs`). Absolute BTS clocks in the mapper's database are then offset by
//! `-O_mapper`; comparing them with the truth needs it removed (`tests/tests/signal_fleet.rs`
//! does).
//!
//! # Layout
//! - [`cdma`]: synthesis and receiver of the cdma2000 pilot, PN identification.
//! - [`lte`]: synthesis and receiver of every LTE carrier, SIB1/SIB4, fix groups.
//! - [`unwrap`]: the period ambiguity.

pub mod cdma;
pub mod lte;
pub mod unwrap;

use std::collections::VecDeque;

use cellnav_geo::SPEED_OF_LIGHT_M_S;
use cellnav_proto::ids::{Role, System, TransmitterId};
use cellnav_proto::messages::PseudorangeMeasurement;
use cellnav_sim::Scenario;

use crate::simulator_source::{SimulatorSource, TruthLog};
use crate::source::{AgentEpoch, MeasurementSource};

pub use cdma::CdmaFrontend;
pub use lte::{LteFrontend, LteOptions, NeighbourList};
pub use unwrap::Unwrapper;

/// One channel's pseudorange at a receiver measurement instant.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelFix {
    /// PN offset (CDMA) or physical cell identity (LTE) of the transmitter.
    pub code: u16,
    /// Pseudorange modulo the ambiguity period (m), code offset removed.
    pub pseudorange_m: f64,
    /// Its standard deviation (m).
    pub sigma_m: f64,
    /// C/N0 estimate (dB-Hz).
    pub cn0_db_hz: f64,
    /// Doppler estimate (Hz).
    pub doppler_hz: f64,
    /// Time the channel has tracked (s).
    pub lock_time_s: f64,
}

/// The fixes of every channel at one receiver instant.
#[derive(Debug, Clone, PartialEq)]
pub struct FixGroup {
    /// Scenario time of the instant (s), from the stream's sample 0 at scenario time 0.
    pub t_s: f64,
    /// One per identified channel.
    pub fixes: Vec<ChannelFix>,
}

/// A synthesis plus receiver: samples in, [`FixGroup`]s out.
pub trait Frontend: Send + std::fmt::Debug {
    /// Synthesises and processes the next block; `None` at the end of the run.
    fn advance(&mut self) -> anyhow::Result<Option<Vec<FixGroup>>>;
    /// Scenario time up to which samples were processed (s).
    fn processed_s(&self) -> f64;
    /// Ambiguity period of the pseudoranges (m).
    fn period_m(&self) -> f64;
    /// Interval between measurement instants (s).
    fn measurement_interval_s(&self) -> f64;
    /// Carrier (Hz); of the first carrier when there are several.
    fn carrier_hz(&self) -> f64;
    /// Carrier wavelength `c / f_c` of the transmitter with code `code` (m), for the Doppler
    /// carry. Default: that of [`Frontend::carrier_hz`].
    fn wavelength_m(&self, code: u16) -> f64 {
        let _ = code;
        SPEED_OF_LIGHT_M_S / self.carrier_hz()
    }
    /// System.
    fn system(&self) -> System;
    /// The wire identity of the transmitter with code `code`.
    fn transmitter(&self, code: u16) -> Option<&TransmitterId>;
    /// `c T0` (m): the raw pseudoranges are `rho - c T0` modulo [`Frontend::period_m`].
    fn code_epoch_offset_m(&self) -> f64;
}

/// One vehicle at the signal level as a [`MeasurementSource`] (see the module).
#[derive(Debug)]
pub struct SignalSource {
    frontend: Box<dyn Frontend>,
    sim: SimulatorSource,
    unwrapper: Unwrapper,
    groups: VecDeque<FixGroup>,
    start_ns: Option<i64>,
    ended: bool,
    failed: Option<String>,
}

impl SignalSource {
    /// The vehicle `vehicle` of `scenario` through the cdma2000 receiver.
    pub fn cdma(scenario: &Scenario, vehicle: &str) -> anyhow::Result<Self> {
        let frontend = CdmaFrontend::new(scenario, vehicle)?;
        Self::with_frontend(scenario, vehicle, Box::new(frontend))
    }

    /// The vehicle `vehicle` of `scenario` through the LTE receivers (one per LTE carrier,
    /// default [`LteOptions`]).
    pub fn lte(scenario: &Scenario, vehicle: &str) -> anyhow::Result<Self> {
        let frontend = LteFrontend::new(scenario, vehicle)?;
        Self::with_frontend(scenario, vehicle, Box::new(frontend))
    }

    /// The vehicle `vehicle` of `scenario` through the receiver of its system: CDMA when the
    /// scenario has a CDMA BTS, else LTE when it has an LTE eNodeB.
    pub fn new(scenario: &Scenario, vehicle: &str) -> anyhow::Result<Self> {
        let has = |s: cellnav_sim::System| scenario.bts.iter().any(|b| b.system == s);
        if has(cellnav_sim::System::Cdma) {
            Self::cdma(scenario, vehicle)
        } else if has(cellnav_sim::System::Lte) {
            Self::lte(scenario, vehicle)
        } else {
            anyhow::bail!(
                "scenario {:?}: the signal-level source needs a cdma or lte transmitter",
                scenario.name
            )
        }
    }

    /// The vehicle `vehicle` of `scenario` through `frontend`.
    pub fn with_frontend(
        scenario: &Scenario,
        vehicle: &str,
        frontend: Box<dyn Frontend>,
    ) -> anyhow::Result<Self> {
        let sim = SimulatorSource::new(scenario, vehicle)?;
        Ok(Self {
            unwrapper: Unwrapper::new(frontend.period_m()),
            frontend,
            sim,
            groups: VecDeque::new(),
            start_ns: None,
            ended: false,
            failed: None,
        })
    }

    /// The vehicle's truth log (shared: clone it before boxing the source).
    pub fn truth(&self) -> TruthLog {
        self.sim.truth()
    }

    /// `c T0` (m) of the stream: every pseudorange is `rho - c T0 + m P` (see the module).
    pub fn code_epoch_offset_m(&self) -> f64 {
        self.frontend.code_epoch_offset_m()
    }

    /// The ambiguity period `P` of the receiver's pseudoranges (m).
    pub fn ambiguity_period_m(&self) -> f64 {
        self.frontend.period_m()
    }

    /// The receiver error that ended the stream, if one did.
    pub fn failure(&self) -> Option<&str> {
        self.failed.as_deref()
    }

    /// Runs the front end until its measurements nearest `t_s` are in.
    fn fill_until(&mut self, t_s: f64) {
        let half = 0.5 * self.frontend.measurement_interval_s();
        // A measurement at t_p is out once the block after t_p is processed.
        while !self.ended && self.frontend.processed_s() < t_s + 3.0 * half + 1e-9 {
            match self.frontend.advance() {
                Ok(Some(g)) => self.groups.extend(g),
                Ok(None) => self.ended = true,
                Err(e) => {
                    tracing::error!(error = %e, "signal-level receiver failed");
                    self.failed = Some(format!("{e:#}"));
                    self.ended = true;
                }
            }
        }
        while self.groups.len() > 1 && self.groups.get(1).is_some_and(|g| g.t_s <= t_s) {
            self.groups.pop_front();
        }
    }

    /// The group nearest `t_s`, within half a measurement interval.
    fn nearest(&self, t_s: f64) -> Option<&FixGroup> {
        let half = 0.5 * self.frontend.measurement_interval_s();
        self.groups
            .iter()
            .filter(|g| (g.t_s - t_s).abs() <= half + 1e-9)
            .min_by(|a, b| (a.t_s - t_s).abs().total_cmp(&(b.t_s - t_s).abs()))
    }

    fn pseudoranges(&mut self, t_s: f64) -> Vec<PseudorangeMeasurement> {
        let Some(group) = self.nearest(t_s).cloned() else {
            return Vec::new();
        };
        let dt_s = t_s - group.t_s;
        let fixes: Vec<(&TransmitterId, &ChannelFix)> = group
            .fixes
            .iter()
            .filter_map(|f| Some((self.frontend.transmitter(f.code)?, f)))
            .collect();
        let mut raw: Vec<f64> = fixes
            .iter()
            .map(|(_, f)| {
                f.pseudorange_m - self.frontend.wavelength_m(f.code) * f.doppler_hz * dt_s
            })
            .collect();
        let reference = fixes
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.1.lock_time_s.total_cmp(&b.1.1.lock_time_s))
            .map_or(0, |(i, _)| i);
        self.unwrapper.unwrap(&mut raw, reference);
        fixes
            .iter()
            .zip(raw)
            .map(|((tx, f), pr)| PseudorangeMeasurement {
                tx: (*tx).clone(),
                pseudorange_m: pr,
                sigma_m: f.sigma_m,
                cn0_db_hz: f.cn0_db_hz,
                doppler_hz: f.doppler_hz,
                carrier_phase_cycles: None,
                lock_time_s: (f.lock_time_s + dt_s).max(0.0),
            })
            .collect()
    }
}

impl MeasurementSource for SignalSource {
    fn next_epoch(&mut self) -> Option<AgentEpoch> {
        if self.failed.is_some() {
            return None;
        }
        let sim_epoch = self.sim.next_epoch()?;
        let start_ns = *self.start_ns.get_or_insert(sim_epoch.time_ns);
        let t_s = (sim_epoch.time_ns - start_ns) as f64 * 1e-9;
        self.fill_until(t_s);
        if self.failed.is_some() {
            return None;
        }
        if self.ended && self.frontend.processed_s() < t_s {
            return None; // past the synthesised run
        }
        let pseudoranges = self.pseudoranges(t_s);
        Some(AgentEpoch {
            time_ns: sim_epoch.time_ns,
            pseudoranges,
            gnss: sim_epoch.gnss,
            imu: None,
        })
    }

    fn period_ns(&self) -> i64 {
        self.sim.period_ns()
    }

    fn role(&self) -> Option<Role> {
        self.sim.role()
    }

    fn systems(&self) -> Vec<System> {
        vec![self.frontend.system()]
    }

    fn known_height_m(&self) -> Option<f64> {
        self.sim.known_height_m()
    }
}
