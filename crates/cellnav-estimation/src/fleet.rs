//! Fleet-level estimation, the logic the offline pipeline and the services share:
//! - [`BtsMap`]: every BTS of a fleet with its clock filter (fed by mapper observations,
//!   chapter Section 4.1, with innovation gating) and, for BTS without a surveyed position,
//!   the position mapping of [`crate::bts_mapping`];
//! - [`VehicleNavigator`]: one navigator's WNLS (Section 4.1, `Sigma = C + R`, the map's
//!   clocks predicted to the epoch, fault detection and exclusion) and radio SLAM EKF
//!   (Section 4.2; GNSS fixes aid it while the vehicle has them, Section 9.1).
//!
//! Positions are metres in the fleet's local ENU frame; keys identify transmitters (the
//! services use [`String`] keys, the simulator its own ids).
//!
//! Mapper observations are absorbed one at a time: for independent noises, sequential scalar
//! Kalman updates at one epoch equal the chapter's WLS over the `M` mappers followed by one
//! update, so observations need not be grouped by epoch.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::{Debug, Display};

use cellnav_geo::GpsTime;
use nalgebra::{DMatrix, Matrix2, Matrix3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::bts_mapping::{
    BtsPositionEstimate, BtsPositionMapper, PositionMapperConfig, PositionPrior,
};
use crate::clock::ClockModel;
use crate::clock_filter::{BtsClockFilter, ClockEstimate};
use crate::error::EstimationError;
use crate::mapper::MapperObservation;
use crate::slam::{GnssInit, RadioSlamEkf, SlamConfig, SlamMeasurement};
use crate::wnls::{Navigator, RangeMeasurement, WnlsConfig, WnlsMode, WnlsSolution};

/// Settings of the fleet estimators.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FleetConfig {
    /// Clock filters reject observations with a larger NIS (default 10.83, chi-square 1 dof
    /// at 99.9 %).
    pub clock_gate_nis: f64,
    /// Initial clock-drift standard deviation of a new BTS clock filter (m/s); default 3
    /// (`c * 1e-8`, an OCXO within 10 ppb).
    pub bts_drift_sigma_mps: f64,
    /// Added in quadrature to every pseudorange sigma (m): the empirical multipath allowance
    /// (the chapter's 6.4.2 used 10 m^2). Default 0.
    pub pseudorange_sigma_floor_m: f64,
    /// EKF acceleration PSD (m^2/s^3); default 0.2 (chapter 6.4.2).
    pub ekf_accel_psd_m2_s3: f64,
    /// EKF initial standard deviation of a new clock-drift difference (m/s); default 10.
    pub ekf_initial_drift_sigma_mps: f64,
    /// EKF initial velocity standard deviation when no velocity is known (m/s); default 5.
    pub ekf_initial_velocity_sigma_mps: f64,
    /// WNLS fault detection and exclusion false-alarm probability; 0 disables. Default 1e-3.
    pub wnls_fde_false_alarm: f64,
}

impl Default for FleetConfig {
    fn default() -> Self {
        Self {
            clock_gate_nis: 10.83,
            bts_drift_sigma_mps: 3.0,
            pseudorange_sigma_floor_m: 0.0,
            ekf_accel_psd_m2_s3: 0.2,
            ekf_initial_drift_sigma_mps: 10.0,
            ekf_initial_velocity_sigma_mps: 5.0,
            wnls_fde_false_alarm: 1e-3,
        }
    }
}

/// After this many consecutive gated-out observations a clock filter restarts: the filter,
/// not the data, is then the likelier outlier.
pub const CLOCK_RESTART_AFTER_REJECTIONS: u64 = 5;

/// Oldest an observation may be, relative to its BTS clock filter's epoch, and still be
/// absorbed (s): mappers' epochs of the same instant arrive in any order over the network.
pub const MAX_OUT_OF_SEQUENCE_S: f64 = 5.0;

/// One BTS in the map.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BtsEntry {
    /// Position (ENU m): surveyed, or the mapped estimate once there is one.
    pub position_m: Vector3<f64>,
    /// Whether the position is surveyed (else mapped, or not yet known).
    pub surveyed: bool,
    /// The oscillator model.
    pub clock_model: ClockModel,
    /// The clock filter, once started.
    pub clock: Option<BtsClockFilter>,
    /// Position mapping of an unsurveyed BTS.
    pub mapper: Option<BtsPositionMapper>,
    /// The latest mapped position, when observable.
    pub mapped: Option<BtsPositionEstimate>,
    /// Vehicles that contributed.
    pub mappers: BTreeSet<String>,
    /// Clock updates absorbed.
    pub updates: u64,
    /// Observations rejected (gate, invalid).
    pub rejected: u64,
    consecutive_rejections: u64,
    /// Covariance of a surveyed position (ENU m^2); zero when taken as exact.
    #[serde(default)]
    pub survey_covariance: Matrix3<f64>,
    /// What was known of an unsurveyed position before mapping.
    #[serde(default)]
    pub prior: PositionPrior,
}

/// How well a BTS position is known.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PositionStatus {
    /// Surveyed (or from a database trusted as a survey).
    Surveyed,
    /// Mapped from mapper pseudoranges.
    Mapped,
    /// Only a coarse prior (or nothing): not usable for navigation yet.
    PriorOnly,
}

impl BtsEntry {
    /// Whether the BTS position can be used (surveyed or mapped).
    pub fn position_known(&self) -> bool {
        self.surveyed || self.mapped.is_some()
    }

    /// Surveyed, mapped or prior only.
    pub fn status(&self) -> PositionStatus {
        if self.surveyed {
            PositionStatus::Surveyed
        } else if self.mapped.is_some() {
            PositionStatus::Mapped
        } else {
            PositionStatus::PriorOnly
        }
    }

    /// The latest clock estimate: the clock filter's for a surveyed BTS, the position
    /// mapping's (joint with the position) for a mapped one.
    pub fn clock_estimate(&self) -> Option<ClockEstimate> {
        if let Some(m) = self.mapped.as_ref().filter(|_| !self.surveyed) {
            let d = m.covariance.nrows().checked_sub(2)?;
            return Some(ClockEstimate {
                time: m.time,
                clock_bias_m: m.clock_bias_m,
                clock_drift_mps: m.clock_drift_mps,
                covariance: Matrix2::new(
                    m.covariance[(d, d)],
                    m.covariance[(d, d + 1)],
                    m.covariance[(d + 1, d)],
                    m.covariance[(d + 1, d + 1)],
                ),
            });
        }
        self.clock.as_ref().map(|f| *f.estimate())
    }

    /// The clock predicted to `time` with the clock model (chapter Section 3).
    pub fn clock_at(&self, time: GpsTime) -> Option<ClockEstimate> {
        let e = self.clock_estimate()?;
        let dt_s = (time.0 - e.time.0) as f64 * 1e-9;
        let x = Vector2::new(e.clock_bias_m, e.clock_drift_mps);
        let (x, p) = self.clock_model.propagate(&x, &e.covariance, dt_s);
        Some(ClockEstimate {
            time,
            clock_bias_m: x[0],
            clock_drift_mps: x[1],
            covariance: p,
        })
    }

    /// The position covariance (ENU m^2, 3x3; a 2-D mapping has no height variance) and the
    /// covariance of the position with the clock bias predicted to `time`: zero cross term
    /// for a survey, `C[r, b] + dt C[r, b_dot]` for a mapped BTS (the bias at `time` is
    /// `b + dt b_dot`).
    pub fn position_uncertainty_at(&self, time: GpsTime) -> (Matrix3<f64>, Vector3<f64>) {
        match self.mapped.as_ref().filter(|_| !self.surveyed) {
            Some(m)
                if m.covariance.nrows() >= 2 && m.covariance.ncols() == m.covariance.nrows() =>
            {
                let d = m.covariance.nrows() - 2;
                let dt_s = (time.0 - m.time.0) as f64 * 1e-9;
                let mut p = Matrix3::zeros();
                let mut c = Vector3::zeros();
                for i in 0..d.min(3) {
                    for j in 0..d.min(3) {
                        p[(i, j)] = m.covariance[(i, j)];
                    }
                    c[i] = m.covariance[(i, d)] + dt_s * m.covariance[(i, d + 1)];
                }
                (p, c)
            }
            _ => (self.survey_covariance, Vector3::zeros()),
        }
    }
}

/// What one observation did.
#[derive(Debug, Clone, PartialEq)]
pub enum ObserveOutcome {
    /// The clock filter absorbed it.
    Updated,
    /// It started the clock filter.
    Started,
    /// The innovation gate rejected it.
    Gated,
    /// The gate had rejected too many in a row: the filter restarted from it.
    Restarted,
    /// It went to position mapping only (the BTS position is not known yet).
    MappingOnly,
    /// The key is not in the map.
    UnknownBts,
    /// The observation was invalid.
    Rejected(EstimationError),
}

/// The BTS map of a fleet.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BtsMap<K: Ord> {
    config: FleetConfig,
    entries: BTreeMap<K, BtsEntry>,
}

impl<K: Ord + Clone + Debug> BtsMap<K> {
    /// An empty map.
    pub fn new(config: FleetConfig) -> Self {
        Self {
            config,
            entries: BTreeMap::new(),
        }
    }

    /// The settings.
    pub fn config(&self) -> &FleetConfig {
        &self.config
    }

    fn blank(position_m: Vector3<f64>, surveyed: bool, clock: ClockModel) -> BtsEntry {
        BtsEntry {
            position_m,
            surveyed,
            clock_model: clock,
            clock: None,
            mapper: None,
            mapped: None,
            mappers: BTreeSet::new(),
            updates: 0,
            rejected: 0,
            consecutive_rejections: 0,
            survey_covariance: Matrix3::zeros(),
            prior: PositionPrior::None,
        }
    }

    /// Adds a BTS with a surveyed position.
    pub fn insert_surveyed(&mut self, key: K, position_m: Vector3<f64>, clock: ClockModel) {
        self.entries
            .insert(key, Self::blank(position_m, true, clock));
    }

    /// Adds a BTS with a surveyed position of covariance `covariance_m2` (ENU): the
    /// navigators weigh its ranges with it.
    pub fn insert_surveyed_with_covariance(
        &mut self,
        key: K,
        position_m: Vector3<f64>,
        covariance_m2: Matrix3<f64>,
        clock: ClockModel,
    ) {
        let mut e = Self::blank(position_m, true, clock);
        e.survey_covariance = covariance_m2;
        self.entries.insert(key, e);
    }

    /// Adds a BTS whose position is to be mapped (2-D, at the known `height_m`).
    pub fn insert_unsurveyed(&mut self, key: K, height_m: f64, clock: ClockModel) {
        self.insert_with_prior(key, height_m, clock, PositionPrior::None);
    }

    /// Adds a BTS whose position is to be mapped (2-D, at the known `height_m`) from a
    /// coarse `prior` (a cell database's entry) or none.
    pub fn insert_with_prior(
        &mut self,
        key: K,
        height_m: f64,
        clock: ClockModel,
        prior: PositionPrior,
    ) {
        let start = match prior {
            PositionPrior::Coarse { position_m, .. } => {
                Vector3::new(position_m.x, position_m.y, height_m)
            }
            PositionPrior::None => Vector3::new(0.0, 0.0, height_m),
        };
        let mut e = Self::blank(start, false, clock);
        e.prior = prior;
        e.mapper = BtsPositionMapper::new(
            PositionMapperConfig::new(WnlsMode::Planar { height_m }, clock).with_prior(prior),
        )
        .ok();
        self.entries.insert(key, e);
    }

    /// Restores an unsurveyed BTS with its position mapping as it was stored (after a
    /// restart): buffered window, or the recursive estimate with its covariance, so nothing
    /// gathered is lost.
    pub fn restore_mapping(
        &mut self,
        key: K,
        clock: ClockModel,
        mapper: BtsPositionMapper,
        updates: u64,
        mappers: Vec<String>,
    ) {
        let height_m = match mapper.config().mode {
            WnlsMode::Planar { height_m } => height_m,
            WnlsMode::ThreeD => 0.0,
        };
        let prior = mapper.config().prior;
        let mut e = Self::blank(Vector3::new(0.0, 0.0, height_m), false, clock);
        if let PositionPrior::Coarse { position_m, .. } = prior {
            e.position_m = Vector3::new(position_m.x, position_m.y, height_m);
        }
        e.prior = prior;
        e.mapped = mapper.estimate().ok();
        if let Some(m) = &e.mapped {
            e.position_m = m.position_m;
        }
        e.mapper = Some(mapper);
        e.updates = updates;
        e.mappers = mappers.into_iter().collect();
        self.entries.insert(key, e);
    }

    /// Adds a BTS mapped elsewhere (a navigator's copy of the mapper's estimate): its
    /// position, clock and their joint covariance are used as they are.
    pub fn insert_mapped(&mut self, key: K, estimate: BtsPositionEstimate, clock: ClockModel) {
        let mut e = Self::blank(estimate.position_m, false, clock);
        e.updates = estimate.observations as u64;
        e.mapped = Some(estimate);
        self.entries.insert(key, e);
    }

    /// Sets the covariance of a surveyed position (ENU m^2); nothing for other entries.
    pub fn set_survey_covariance(&mut self, key: &K, covariance_m2: Matrix3<f64>) {
        if let Some(e) = self.entries.get_mut(key).filter(|e| e.surveyed) {
            e.survey_covariance = covariance_m2;
        }
    }

    /// Removes `key`; whether it was there.
    pub fn remove(&mut self, key: &K) -> bool {
        self.entries.remove(key).is_some()
    }

    /// The position mapping of `key`, if it is mapped here.
    pub fn position_mapper(&self, key: &K) -> Option<&BtsPositionMapper> {
        self.entries.get(key)?.mapper.as_ref()
    }

    /// Restores a BTS from a stored state (after a restart).
    #[allow(clippy::too_many_arguments)]
    pub fn restore(
        &mut self,
        key: K,
        position_m: Vector3<f64>,
        surveyed: bool,
        clock: ClockModel,
        estimate: Option<ClockEstimate>,
        updates: u64,
        mappers: Vec<String>,
    ) {
        let mut e = Self::blank(position_m, surveyed, clock);
        e.clock = estimate.map(|est| BtsClockFilter::from_estimate(clock, est, updates));
        e.updates = updates;
        e.mappers = mappers.into_iter().collect();
        if !surveyed {
            e.mapper = BtsPositionMapper::new(PositionMapperConfig::new(
                WnlsMode::Planar {
                    height_m: position_m.z,
                },
                clock,
            ))
            .ok();
            // The stored position is the last mapped one.
            e.mapped = None;
            e.surveyed = false;
        }
        self.entries.insert(key, e);
    }

    /// Whether `key` is in the map.
    pub fn contains(&self, key: &K) -> bool {
        self.entries.contains_key(key)
    }

    /// The keys, in order.
    pub fn keys(&self) -> impl Iterator<Item = &K> {
        self.entries.keys()
    }

    /// One entry.
    pub fn entry(&self, key: &K) -> Option<&BtsEntry> {
        self.entries.get(key)
    }

    /// Number of BTS.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether the map is empty.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// A BTS clock predicted to `time`, when it has a filter.
    pub fn clock_at(&self, key: &K, time: GpsTime) -> Option<ClockEstimate> {
        self.entries.get(key)?.clock_at(time)
    }

    /// Absorbs one observation by `mapper` (whose own state is known) at `time`; an
    /// observation up to [`MAX_OUT_OF_SEQUENCE_S`] older than the BTS clock filter is
    /// absorbed approximately (see the body), an older one refused.
    pub fn observe(
        &mut self,
        key: &K,
        time: GpsTime,
        mapper: &str,
        obs: MapperObservation,
    ) -> ObserveOutcome {
        let config = self.config;
        let Some(e) = self.entries.get_mut(key) else {
            return ObserveOutcome::UnknownBts;
        };
        let mut obs = obs;
        obs.noise_variance_m2 += config.pseudorange_sigma_floor_m.powi(2);
        if !e.surveyed {
            // An unsurveyed BTS: position and clock are estimated jointly by its position
            // mapping, whose clock is the BTS clock once the position is determined.
            let Some(m) = &mut e.mapper else {
                return ObserveOutcome::MappingOnly;
            };
            if let Err(err) = m.add_from(mapper, time, obs) {
                e.rejected += 1;
                return ObserveOutcome::Rejected(err);
            }
            let was_mapped = e.mapped.is_some();
            e.mapped = m.estimate().ok();
            let Some(est) = &e.mapped else {
                return ObserveOutcome::MappingOnly;
            };
            e.position_m = est.position_m;
            e.updates = est.observations as u64;
            e.rejected = est.rejected as u64;
            e.mappers.insert(mapper.to_string());
            return if was_mapped {
                ObserveOutcome::Updated
            } else {
                ObserveOutcome::Started
            };
        }
        let z = match obs.clock_bias_observation_m(&e.position_m) {
            Ok(z) => z,
            Err(err) => {
                e.rejected += 1;
                return ObserveOutcome::Rejected(err);
            }
        };
        let mut var = obs.noise_variance_m2;
        let mut time = time;
        let mut z = z;
        // Out-of-sequence observation (another mapper's epoch that arrived after a newer
        // one): moved to the filter's epoch with the clock's own drift, its variance grown by
        // the process noise and drift uncertainty of the gap (an approximate OOSM update,
        // cf. Bar-Shalom, Li, Kirubarajan 2002, Section 10.4). Gaps beyond
        // MAX_OUT_OF_SEQUENCE_S are refused.
        if let Some(f) = &e.clock {
            let current = f.estimate().time;
            if time < current {
                let gap_s = (current.0 - time.0) as f64 * 1e-9;
                if gap_s > MAX_OUT_OF_SEQUENCE_S {
                    e.rejected += 1;
                    return ObserveOutcome::Rejected(EstimationError::OutOfOrder {
                        at_ns: time.0,
                        current_ns: current.0,
                    });
                }
                let est = f.estimate();
                z += est.clock_drift_mps * gap_s;
                var +=
                    e.clock_model.q_range(gap_s)[(0, 0)] + est.covariance[(1, 1)] * gap_s * gap_s;
                time = current;
            }
        }
        let mut restarted = false;
        if let Some(f) = &e.clock
            && f.nis(time, z, var) > config.clock_gate_nis
        {
            e.rejected += 1;
            e.consecutive_rejections += 1;
            if e.consecutive_rejections < CLOCK_RESTART_AFTER_REJECTIONS {
                return ObserveOutcome::Gated;
            }
            e.clock = None;
            restarted = true;
        }
        let outcome = match &mut e.clock {
            Some(f) => match f.update(time, z, var) {
                Ok(_) => ObserveOutcome::Updated,
                Err(err) => {
                    e.rejected += 1;
                    return ObserveOutcome::Rejected(err);
                }
            },
            None => {
                match BtsClockFilter::new(e.clock_model, time, z, var, config.bts_drift_sigma_mps) {
                    Ok(f) => {
                        e.clock = Some(f);
                        if restarted {
                            ObserveOutcome::Restarted
                        } else {
                            ObserveOutcome::Started
                        }
                    }
                    Err(err) => {
                        e.rejected += 1;
                        return ObserveOutcome::Rejected(err);
                    }
                }
            }
        };
        e.consecutive_rejections = 0;
        e.updates += 1;
        e.mappers.insert(mapper.to_string());
        outcome
    }
}

/// One navigator pseudorange.
#[derive(Debug, Clone, PartialEq)]
pub struct NavPseudorange<K> {
    /// Transmitter.
    pub key: K,
    /// Pseudorange (m).
    pub pseudorange_m: f64,
    /// Its sigma (m), before the floor.
    pub sigma_m: f64,
}

/// The EKF's estimate at an epoch.
#[derive(Debug, Clone, PartialEq)]
pub struct EkfSolution {
    /// Position (ENU m).
    pub position_m: Vector3<f64>,
    /// Velocity (ENU m/s).
    pub velocity_mps: Vector3<f64>,
    /// Position covariance (`dims x dims`).
    pub position_covariance: DMatrix<f64>,
    /// Pseudoranges used.
    pub used: usize,
    /// Pseudoranges the innovation gate rejected.
    pub rejected: Vec<String>,
}

/// One epoch's results.
#[derive(Debug, Clone, PartialEq)]
pub struct NavEpoch {
    /// WNLS, when the map has clocks for enough transmitters.
    pub wnls: Option<Result<WnlsSolution, EstimationError>>,
    /// EKF, once initialised.
    pub ekf: Option<Result<EkfSolution, EstimationError>>,
}

/// One navigator's estimators.
#[derive(Debug, Clone)]
pub struct VehicleNavigator {
    config: FleetConfig,
    receiver_clock: ClockModel,
    wnls: Navigator,
    ekf: Option<RadioSlamEkf>,
}

impl VehicleNavigator {
    /// Estimators for a receiver with oscillator `receiver_clock`.
    pub fn new(receiver_clock: ClockModel, config: FleetConfig) -> Self {
        Self {
            config,
            receiver_clock,
            wnls: Navigator::new(WnlsConfig::planar(0.0)),
            ekf: None,
        }
    }

    /// The EKF, once initialised.
    pub fn ekf(&self) -> Option<&RadioSlamEkf> {
        self.ekf.as_ref()
    }

    /// Processes one epoch: `height_m` is the known height (ENU up) of the 2-D solutions,
    /// `gnss` the vehicle's own fix at this epoch (ENU position, per-axis sigma), if any.
    pub fn process<K: Ord + Clone + Debug + Display>(
        &mut self,
        time: GpsTime,
        height_m: f64,
        pseudoranges: &[NavPseudorange<K>],
        map: &BtsMap<K>,
        gnss: Option<(Vector3<f64>, f64)>,
    ) -> NavEpoch {
        let floor2 = self.config.pseudorange_sigma_floor_m.powi(2);
        let known: Vec<(&NavPseudorange<K>, &BtsEntry)> = pseudoranges
            .iter()
            .filter_map(|p| {
                map.entry(&p.key)
                    .filter(|e| e.position_known())
                    .map(|e| (p, e))
            })
            .collect();
        let meas: Vec<RangeMeasurement> = known
            .iter()
            .filter_map(|(p, e)| {
                let clock = e.clock_at(time)?;
                let (pos_cov, cross) = e.position_uncertainty_at(time);
                Some(
                    RangeMeasurement::new(
                        e.position_m,
                        clock.clock_bias_m,
                        clock.bias_variance_m2(),
                        p.pseudorange_m,
                        p.sigma_m.powi(2) + floor2,
                    )
                    .with_tx_uncertainty(pos_cov, cross),
                )
            })
            .collect();
        let wnls = (!meas.is_empty()).then(|| {
            let mut config = *self.wnls.config();
            config.mode = WnlsMode::Planar { height_m };
            self.wnls.set_config(config);
            if self.config.wnls_fde_false_alarm > 0.0 {
                // Integrity as in receiver autonomous integrity monitoring: a solution whose
                // residuals fail the test after every exclusion the redundancy allows is
                // not a fix (with 4 towers in 2-D one fault is detectable, not isolable).
                self.wnls
                    .solve_fde(&meas, self.config.wnls_fde_false_alarm)
                    .and_then(|f| {
                        if f.consistent {
                            Ok(f.solution)
                        } else {
                            Err(EstimationError::FaultNotExcluded {
                                what: format!(
                                    "weighted residuals {:.1} with {} measurements, {} excluded",
                                    f.solution.weighted_ssr,
                                    f.solution.residuals_m.len(),
                                    f.excluded.len()
                                ),
                            })
                        }
                    })
            } else {
                self.wnls.solve(&meas)
            }
        });
        if self.ekf.is_none() {
            // Initialise from the vehicle's GNSS fix, else from a WNLS solution.
            let start = match (&gnss, &wnls) {
                (Some((p, sigma)), _) => Some((*p, sigma.max(0.01))),
                (None, Some(Ok(sol))) => Some((
                    sol.position_m,
                    (sol.covariance[(0, 0)] + sol.covariance[(1, 1)])
                        .sqrt()
                        .max(0.01),
                )),
                _ => None,
            };
            if let Some((position_m, position_sigma_m)) = start {
                let init = GnssInit {
                    time,
                    position_m: Vector3::new(position_m.x, position_m.y, height_m),
                    velocity_mps: Vector3::zeros(),
                    position_sigma_m,
                    velocity_sigma_mps: self.config.ekf_initial_velocity_sigma_mps,
                };
                let config = SlamConfig {
                    accel_psd_m2_s3: [self.config.ekf_accel_psd_m2_s3; 3],
                    initial_drift_sigma_mps: self.config.ekf_initial_drift_sigma_mps,
                    ..SlamConfig::planar(height_m, self.receiver_clock)
                };
                self.ekf = RadioSlamEkf::new(config, &init).ok();
            }
        }
        let ekf = self.ekf.as_mut().map(|ekf| {
            let here = ekf.position_m();
            let slam: Vec<SlamMeasurement> = known
                .iter()
                .map(|(p, e)| {
                    // The EKF estimates the clocks itself; a mapped position's covariance
                    // projected on the line of sight adds to the measurement variance.
                    let (pos_cov, _) = e.position_uncertainty_at(time);
                    let los = here - e.position_m;
                    let u = los / los.norm().max(1e-3);
                    SlamMeasurement {
                        id: p.key.to_string(),
                        tx_position_m: e.position_m,
                        tx_clock: e.clock_model,
                        pseudorange_m: p.pseudorange_m,
                        variance_m2: p.sigma_m.powi(2)
                            + floor2
                            + (u.transpose() * pos_cov * u)[(0, 0)].max(0.0),
                    }
                })
                .collect();
            let report = ekf.update(time, &slam)?;
            // While the vehicle has GNSS, its fixes aid the filter (mapping mode, Section 9.1).
            if let Some((p, sigma)) = &gnss {
                ekf.update_position_fix(time, p, sigma.max(0.01))?;
            }
            Ok(EkfSolution {
                position_m: ekf.position_m(),
                velocity_mps: ekf.velocity_mps(),
                position_covariance: ekf.position_covariance(),
                used: report.used,
                rejected: report.rejected,
            })
        });
        NavEpoch { wnls, ekf }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clock::ClockPreset;

    fn obs(mapper: Vector3<f64>, bts: Vector3<f64>, clk_m: f64, var: f64) -> MapperObservation {
        MapperObservation {
            mapper_position_m: mapper,
            mapper_clock_bias_m: 0.0,
            pseudorange_m: (mapper - bts).norm() - clk_m,
            noise_variance_m2: var,
        }
    }

    #[test]
    fn map_gates_outliers_and_restarts_after_a_run_of_them() {
        let bts = Vector3::new(500.0, 0.0, 30.0);
        let mut map = BtsMap::new(FleetConfig::default());
        map.insert_surveyed("a", bts, ClockPreset::OcxoTable2Row1.model());
        let m = Vector3::new(0.0, 0.0, 2.0);
        let t = |s: i64| GpsTime(s * 1_000_000_000);
        assert_eq!(
            map.observe(&"a", t(0), "m1", obs(m, bts, 100.0, 1.0)),
            ObserveOutcome::Started
        );
        assert_eq!(
            map.observe(&"a", t(1), "m1", obs(m, bts, 100.1, 1.0)),
            ObserveOutcome::Updated
        );
        assert_eq!(
            map.observe(&"a", t(2), "m2", obs(m, bts, 600.0, 1.0)),
            ObserveOutcome::Gated
        );
        assert_eq!(
            map.observe(&"x", t(2), "m2", obs(m, bts, 0.0, 1.0)),
            ObserveOutcome::UnknownBts
        );
        for k in 3..6 {
            assert_eq!(
                map.observe(&"a", t(k), "m2", obs(m, bts, 600.0, 1.0)),
                ObserveOutcome::Gated
            );
        }
        assert_eq!(
            map.observe(&"a", t(6), "m2", obs(m, bts, 600.0, 1.0)),
            ObserveOutcome::Restarted
        );
        let e = map.entry(&"a").expect("present");
        assert_eq!(e.rejected, 5);
        assert_eq!(e.mappers.len(), 2);
        assert!((map.clock_at(&"a", t(6)).expect("clock").clock_bias_m - 600.0).abs() < 1e-6);
    }

    #[test]
    fn late_observations_are_absorbed_and_too_late_ones_refused() {
        let bts = Vector3::new(500.0, 0.0, 30.0);
        let mut map = BtsMap::new(FleetConfig::default());
        map.insert_surveyed("a", bts, ClockPreset::OcxoTable2Row1.model());
        let m = Vector3::new(0.0, 0.0, 2.0);
        let t = |s: i64| GpsTime(s * 1_000_000_000);
        assert_eq!(
            map.observe(&"a", t(10), "m1", obs(m, bts, 100.0, 1.0)),
            ObserveOutcome::Started
        );
        assert_eq!(
            map.observe(&"a", t(9), "m2", obs(m, bts, 100.0, 1.0)),
            ObserveOutcome::Updated
        );
        assert!(matches!(
            map.observe(&"a", t(1), "m2", obs(m, bts, 100.0, 1.0)),
            ObserveOutcome::Rejected(EstimationError::OutOfOrder { .. })
        ));
        let e = map.entry(&"a").expect("present");
        assert_eq!(e.updates, 2);
        assert_eq!(e.clock.as_ref().expect("clock").estimate().time, t(10));
    }

    #[test]
    fn navigator_solves_with_the_map_clocks() {
        let towers = [
            Vector3::new(1500.0, 200.0, 35.0),
            Vector3::new(-900.0, 1300.0, 20.0),
            Vector3::new(-600.0, -1400.0, 45.0),
            Vector3::new(1100.0, -900.0, 60.0),
        ];
        let mut map = BtsMap::new(FleetConfig::default());
        let model = ClockPreset::OcxoTable2Row1.model();
        let mapper = Vector3::new(10.0, 10.0, 2.0);
        for (i, p) in towers.iter().enumerate() {
            map.insert_surveyed(i, *p, model);
            map.observe(&i, GpsTime(0), "m", obs(mapper, *p, 10.0 * i as f64, 0.25));
        }
        let truth = Vector3::new(200.0, -100.0, 1.5);
        let clk = 40.0;
        let prs: Vec<_> = towers
            .iter()
            .enumerate()
            .map(|(i, p)| NavPseudorange {
                key: i,
                pseudorange_m: (truth - p).norm() + clk - 10.0 * i as f64,
                sigma_m: 0.5,
            })
            .collect();
        let mut nav = VehicleNavigator::new(ClockPreset::Tcxo.model(), FleetConfig::default());
        let out = nav.process(GpsTime(100_000_000), 1.5, &prs, &map, None);
        let sol = out.wnls.expect("ran").expect("solved");
        assert!((sol.position_m - truth).norm() < 1e-3);
        // The EKF was initialised from the WNLS solution and updated.
        assert!(out.ekf.expect("initialised").is_ok());
    }
}
