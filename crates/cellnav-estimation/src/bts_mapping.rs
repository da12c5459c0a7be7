//! BTS position and clock mapping from mapper pseudoranges accumulated over time (chapter
//! Section 4: "deploying multiple mapping receivers with knowledge of their own states,
//! estimating the position states of the BTSs for a sufficiently long period of time").
//!
//! Model: a mapper at known `r_r` with known clock `c dt_r` measures
//! `rho = ||r_r - r_s|| + c dt_r - c dt_s + v`, so `y = rho - c dt_r = ||r_r - r_s|| - c dt_s + v`.
//! Unknowns: the BTS position `r_s` (2-D with known height, or 3-D) and its clock
//! `[c dt_s, c dt_s_dot]`, which evolves with the clock model of Section 3.
//!
//! Two phases:
//! 1. Batch ([`batch`]): observations are buffered (a sliding window of up to
//!    `max_window_s`) and, every so often, fitted by weighted Gauss-Newton on the position and
//!    a chain of clock bins tied by the clock model, from several starts (the prior among
//!    them). A fit is accepted only when it explains the data (chi-square), lies away from
//!    every mapper, sees the mappers over a spread of bearings, and the pseudoranges alone
//!    (without the prior) determine the position below `max_position_sigma_m`. One stationary
//!    mapper, for instance, never passes (its constant range is indistinguishable from a clock
//!    bias).
//! 2. EKF: seeded from the accepted batch (position, the last bin's clock and their joint
//!    covariance), it absorbs every later observation; the clock evolves with `F_clk`,
//!    `Q_clk`. The EKF carries the window's information forward, so nothing is refitted.
//!
//! The prior ([`PositionPrior`]) is a coarse position with a sigma (an OpenCellID or MLS
//! centroid with its `range`), or nothing. [`BtsPositionMapper::estimate`] refuses, with the
//! reason, to report a position the data cannot determine.

mod batch;

use cellnav_geo::GpsTime;
use nalgebra::{DMatrix, DVector, Vector3};
use serde::{Deserialize, Serialize};

use crate::clock::ClockModel;
use crate::error::{EstimationError, finite, positive};
use crate::linalg::symmetrize;
use crate::mapper::MapperObservation;
use crate::wnls::WnlsMode;

/// What is known of a BTS position before any mapper measured it.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum PositionPrior {
    /// Nothing: the first batch that passes the checks initialises the position.
    #[default]
    None,
    /// A coarse horizontal position (a cell database's centroid) with a per-axis standard
    /// deviation (the database's `range`, hundreds of metres).
    Coarse {
        /// Position (m); in 2-D the third coordinate is ignored.
        position_m: Vector3<f64>,
        /// Standard deviation per horizontal axis (m).
        sigma_m: f64,
    },
}

/// Mapping settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PositionMapperConfig {
    /// 2-D with the BTS height known (`Planar`) or 3-D.
    pub mode: WnlsMode,
    /// The BTS oscillator model.
    pub clock: ClockModel,
    /// Largest position standard deviation (m, largest axis) at which a position is reported.
    pub max_position_sigma_m: f64,
    /// Observations needed before the first batch fit is tried.
    pub min_observations: usize,
    /// Most observations kept while waiting for observability (oldest dropped beyond).
    pub max_buffer: usize,
    /// Longest span of buffered observations the batch fits (s); older ones are dropped while
    /// the BTS is still unobservable. Default 1200: moving mappers need minutes of driving
    /// before their geometry determines a BTS kilometres away.
    pub max_window_s: f64,
    /// Length of one clock bin of the batch (s). Default 60: an OCXO departs from a straight
    /// line by `c sqrt(S_ddt T^3 / 3)` = 0.07 m in 60 s (Table 2 row 1).
    pub clock_bin_s: f64,
    /// Smallest spread of the bearings from the fitted BTS to the mapper positions (deg) at
    /// which a batch is accepted. Default 15: over a narrower arc range and clock trade off,
    /// and a wrong minimum can look well determined.
    pub min_bearing_spread_deg: f64,
    /// The prior of the position.
    pub prior: PositionPrior,
    /// Interval (s) beyond which one mapper's errors on this BTS are taken as independent.
    /// Multipath, the DLL's tracking error and the mapper's GNSS error persist over seconds
    /// to tens of seconds, so observations of one mapper closer together than this carry
    /// less than independent information: each is weighted as `dt / interval` of one (its
    /// variance multiplied by `interval / dt`, `dt` the time since that mapper's previous
    /// observation). Without it the covariance shrinks as `1 / n` while the error does not,
    /// and the 95 % ellipses miss the truth. Default 20 s (assumed: a persistent multipath
    /// correlation time in urban driving); 0 treats every observation as independent.
    pub error_correlation_s: f64,
    /// Fewest independent observations (`sum dt / error_correlation_s` over the window) a
    /// batch needs. Default 10: 2.5 per unknown of a 2-D position and clock.
    pub min_effective_observations: f64,
    /// A fitted BTS closer than this to a mapper position is refused (m). Near a mapper the
    /// meter-level jitter of its GNSS positions looks like geometry and gives spurious,
    /// over-confident fits (seen with one stationary mapper); a BTS that close is also
    /// outside the far-field assumptions of the measurement model.
    pub min_mapper_distance_m: f64,
    /// Innovation gate of the EKF phase and residual gate of the batch (NIS / squared
    /// normalised residual): larger values are multipath or NLOS outliers and are not used.
    /// Default 10.83, the 99.9 % point of chi-square with 1 dof.
    pub outlier_gate: f64,
}

impl PositionMapperConfig {
    /// Defaults: report below 20 m, try after 20 observations, buffer up to 5000, no prior.
    pub fn new(mode: WnlsMode, clock: ClockModel) -> Self {
        Self {
            mode,
            clock,
            max_position_sigma_m: 20.0,
            min_observations: 20,
            max_buffer: 5000,
            max_window_s: 1200.0,
            clock_bin_s: 60.0,
            min_bearing_spread_deg: 15.0,
            prior: PositionPrior::None,
            error_correlation_s: 20.0,
            min_effective_observations: 10.0,
            min_mapper_distance_m: 100.0,
            outlier_gate: 10.83,
        }
    }

    /// The same with `prior`.
    pub fn with_prior(self, prior: PositionPrior) -> Self {
        Self { prior, ..self }
    }

    fn dims(&self) -> usize {
        match self.mode {
            WnlsMode::Planar { .. } => 2,
            WnlsMode::ThreeD => 3,
        }
    }

    fn position(&self, x: &DVector<f64>) -> Vector3<f64> {
        match self.mode {
            WnlsMode::Planar { height_m } => Vector3::new(x[0], x[1], height_m),
            WnlsMode::ThreeD => Vector3::new(x[0], x[1], x[2]),
        }
    }
}

/// A mapped BTS.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BtsPositionEstimate {
    /// Epoch of the estimate.
    pub time: GpsTime,
    /// Position (m); in 2-D the third coordinate is the known height.
    pub position_m: Vector3<f64>,
    /// Position covariance (`dims x dims`, m^2).
    pub position_covariance: DMatrix<f64>,
    /// `c dt_s` (m).
    pub clock_bias_m: f64,
    /// `c dt_s_dot` (m/s).
    pub clock_drift_mps: f64,
    /// Variance of `c dt_s` (m^2).
    pub clock_bias_variance_m2: f64,
    /// Joint covariance of `[r_s (dims), c dt_s, c dt_s_dot]`: the position's correlation with
    /// the clock, which a navigator's predicted range needs.
    pub covariance: DMatrix<f64>,
    /// Observations absorbed.
    pub observations: usize,
    /// Observations rejected as outliers.
    pub rejected: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[allow(non_snake_case)]
struct Ekf {
    time: GpsTime,
    x: DVector<f64>,
    P: DMatrix<f64>,
}

/// Maps one BTS from mapper observations.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BtsPositionMapper {
    config: PositionMapperConfig,
    buffer: Vec<batch::Sample>,
    ekf: Option<Ekf>,
    observations: usize,
    rejected: usize,
    reason: String,
    /// The last batch's position, the warm start of the next.
    #[serde(default)]
    last_fit: Option<Vector3<f64>>,
    /// Buffer length at which the next batch is tried.
    #[serde(default)]
    next_try: usize,
    /// Each mapper's latest observation time (for `error_correlation_s`).
    #[serde(default)]
    last_seen: std::collections::BTreeMap<String, GpsTime>,
}

/// `y = rho - c dt_r`, the range-minus-clock observation.
fn observable_y(obs: &MapperObservation) -> Result<f64, EstimationError> {
    for v in obs.mapper_position_m.iter() {
        finite("mapper_position_m", *v)?;
    }
    finite("mapper_clock_bias_m", obs.mapper_clock_bias_m)?;
    finite("pseudorange_m", obs.pseudorange_m)?;
    positive("noise_variance_m2", obs.noise_variance_m2)?;
    Ok(obs.pseudorange_m - obs.mapper_clock_bias_m)
}

impl BtsPositionMapper {
    /// A mapper with no data.
    pub fn new(config: PositionMapperConfig) -> Result<Self, EstimationError> {
        positive("max_position_sigma_m", config.max_position_sigma_m)?;
        positive("clock_bin_s", config.clock_bin_s)?;
        positive("max_window_s", config.max_window_s)?;
        if !(config.error_correlation_s >= 0.0 && config.error_correlation_s.is_finite()) {
            return Err(EstimationError::InvalidParameter {
                name: "error_correlation_s",
                value: config.error_correlation_s,
                reason: "must be finite and >= 0",
            });
        }
        if let WnlsMode::Planar { height_m } = config.mode {
            finite("height_m", height_m)?;
        }
        if let PositionPrior::Coarse {
            position_m,
            sigma_m,
        } = config.prior
        {
            for v in position_m.iter() {
                finite("prior position_m", *v)?;
            }
            positive("prior sigma_m", sigma_m)?;
        }
        Ok(Self {
            config,
            buffer: Vec::new(),
            ekf: None,
            observations: 0,
            rejected: 0,
            reason: "no observations yet".into(),
            last_fit: None,
            next_try: 0,
            last_seen: std::collections::BTreeMap::new(),
        })
    }

    /// Adds one observation made at `time` (not before the last one once mapping started)
    /// by an anonymous mapper (all observations added this way count as one mapper's).
    pub fn add(&mut self, time: GpsTime, obs: MapperObservation) -> Result<(), EstimationError> {
        self.add_from("", time, obs)
    }

    /// Adds one observation made at `time` by `mapper` (not before the last one once mapping
    /// started); its variance is inflated by `error_correlation_s` (see there).
    pub fn add_from(
        &mut self,
        mapper: &str,
        time: GpsTime,
        obs: MapperObservation,
    ) -> Result<(), EstimationError> {
        let y = observable_y(&obs)?;
        let tau = self.config.error_correlation_s;
        let inflation = if tau > 0.0 {
            let dt_s = self
                .last_seen
                .get(mapper)
                .map_or(tau, |t| (time.0 - t.0) as f64 * 1e-9)
                .max(1e-3);
            (tau / dt_s).max(1.0)
        } else {
            1.0
        };
        if self.last_seen.get(mapper).is_none_or(|t| time > *t) {
            self.last_seen.insert(mapper.to_string(), time);
        }
        match &mut self.ekf {
            Some(ekf) => {
                // Mappers' epochs of about the same instant arrive in any order: one up to
                // MAX_OUT_OF_SEQUENCE_S older than the estimate is absorbed at the estimate's
                // epoch (see `ekf_update`), an older one refused.
                let gap_s = (ekf.time.0 - time.0) as f64 * 1e-9;
                if gap_s > crate::fleet::MAX_OUT_OF_SEQUENCE_S {
                    return Err(EstimationError::OutOfOrder {
                        at_ns: time.0,
                        current_ns: ekf.time.0,
                    });
                }
                if ekf_update(&self.config, ekf, time, &obs, inflation, y)? {
                    self.observations += 1;
                } else {
                    self.rejected += 1;
                }
            }
            None => {
                // Kept in time order (epochs of several mappers interleave), so the window,
                // the clock bins and the seed's epoch follow the newest observation.
                let at = self.buffer.partition_point(|s| s.time <= time);
                self.buffer.insert(
                    at,
                    batch::Sample {
                        time,
                        obs,
                        inflation,
                    },
                );
                self.observations += 1;
                if self.buffer.len() > self.config.max_buffer {
                    self.buffer.remove(0);
                }
                let newest = self.buffer.last().map_or(time, |s| s.time);
                let window_ns = (self.config.max_window_s * 1e9) as i64;
                let oldest_kept = self
                    .buffer
                    .partition_point(|s| newest.0 - s.time.0 > window_ns);
                self.buffer.drain(..oldest_kept);
                let n = self.buffer.len();
                if n >= self.config.min_observations && n >= self.next_try {
                    self.try_initialise();
                    // Batches cost O(buffer): tried again once the buffer grew by a tenth
                    // (at least 10 observations), so the total stays O(n log n).
                    self.next_try = self.buffer.len() + (self.buffer.len() / 10).max(10);
                }
            }
        }
        Ok(())
    }

    /// Whether a state read back from storage is usable: the recursive estimate's state and
    /// covariance have the dimensions of the mode, and every number is finite.
    pub fn is_consistent(&self) -> bool {
        let n = self.config.dims() + 2;
        let ekf_ok = self.ekf.as_ref().is_none_or(|e| {
            e.x.len() == n
                && e.P.nrows() == n
                && e.P.ncols() == n
                && e.x.iter().chain(e.P.iter()).all(|v| v.is_finite())
        });
        let buffer_ok = self.buffer.iter().all(|s| {
            s.inflation >= 1.0 && observable_y(&s.obs).is_ok() && s.obs.noise_variance_m2 > 0.0
        });
        ekf_ok && buffer_ok && BtsPositionMapper::new(self.config).is_ok()
    }

    /// Whether the position mapping passed its batch and runs recursively.
    pub fn initialised(&self) -> bool {
        self.ekf.is_some()
    }

    /// The settings.
    pub fn config(&self) -> &PositionMapperConfig {
        &self.config
    }

    /// Observations buffered while waiting for a batch to pass.
    pub fn buffered(&self) -> usize {
        self.buffer.len()
    }

    /// Why no position is reported yet (the last batch's refusal).
    pub fn reason(&self) -> &str {
        &self.reason
    }

    fn try_initialise(&mut self) {
        match batch::batch_fit(&self.config, &self.buffer, self.last_fit) {
            Ok((ekf, rejected)) => {
                self.ekf = Some(ekf);
                self.rejected += rejected;
                // What shaped the estimate: the window's observations the batch kept.
                self.observations = self.buffer.len() - rejected;
                self.buffer.clear();
            }
            Err((e, fit)) => {
                self.reason = e.to_string();
                if fit.is_some() {
                    self.last_fit = fit;
                }
            }
        }
    }

    /// The mapped position and clock, or why they are not determined yet.
    pub fn estimate(&self) -> Result<BtsPositionEstimate, EstimationError> {
        let ekf = self
            .ekf
            .as_ref()
            .ok_or_else(|| EstimationError::Unobservable {
                what: format!(
                    "BTS position from {} observations: {}",
                    self.observations, self.reason
                ),
            })?;
        let d = self.config.dims();
        let pos_cov = ekf.P.view((0, 0), (d, d)).into_owned();
        let worst = pos_cov
            .clone()
            .symmetric_eigenvalues()
            .max()
            .max(0.0)
            .sqrt();
        if worst > self.config.max_position_sigma_m {
            return Err(EstimationError::Unobservable {
                what: format!(
                    "BTS position sigma {worst:.1} m exceeds {} m",
                    self.config.max_position_sigma_m
                ),
            });
        }
        Ok(BtsPositionEstimate {
            time: ekf.time,
            position_m: self.config.position(&ekf.x),
            position_covariance: pos_cov,
            clock_bias_m: ekf.x[d],
            clock_drift_mps: ekf.x[d + 1],
            clock_bias_variance_m2: ekf.P[(d, d)],
            covariance: ekf.P.clone(),
            observations: self.observations,
            rejected: self.rejected,
        })
    }
}

fn ekf_update(
    config: &PositionMapperConfig,
    ekf: &mut Ekf,
    time: GpsTime,
    obs: &MapperObservation,
    inflation: f64,
    y: f64,
) -> Result<bool, EstimationError> {
    let d = config.dims();
    let t_s = (time.0 - ekf.time.0) as f64 * 1e-9;
    // An observation older than the estimate (by at most MAX_OUT_OF_SEQUENCE_S): its clock is
    // `b(t) = b(T) - gap b_dot(T)` plus the clock noise of the gap, so it updates the state
    // at T with `h = [.., -1, gap]` and that noise added to its variance (an approximate
    // out-of-sequence update, cf. Bar-Shalom, Li, Kirubarajan 2002, Section 10.4).
    let gap_s = (-t_s).max(0.0);
    if t_s > 0.0 {
        let f = ClockModel::f(t_s);
        let q = config.clock.q_range(t_s);
        let n = d + 2;
        let mut F = DMatrix::identity(n, n);
        F[(d, d + 1)] = f[(0, 1)];
        let mut P = &F * &ekf.P * F.transpose();
        for a in 0..2 {
            for b in 0..2 {
                P[(d + a, d + b)] += q[(a, b)];
            }
        }
        ekf.x = &F * &ekf.x;
        ekf.P = P;
        ekf.time = time;
    }
    let r_s = config.position(&ekf.x);
    let los = obs.mapper_position_m - r_s;
    let range = los.norm();
    if range < 1e-3 {
        return Err(EstimationError::SingularGeometry {
            what: "mapper at the BTS position estimate",
        });
    }
    let mut h = DVector::zeros(d + 2);
    for k in 0..d {
        h[k] = -los[k] / range;
    }
    h[d] = -1.0;
    h[d + 1] = gap_s;
    let ph = &ekf.P * &h;
    let hph = h.dot(&ph);
    let nu = y - (range - ekf.x[d] + ekf.x[d + 1] * gap_s);
    let gap_var = if gap_s > 0.0 {
        config.clock.q_range(gap_s)[(0, 0)]
    } else {
        0.0
    };
    let obs_var = obs.noise_variance_m2 + gap_var;
    // Gate on the marginal variance (an outlier is judged by the error one observation can
    // have), update with the inflated one (the information it adds to its correlated
    // neighbours).
    if nu * nu / (hph + obs_var) > config.outlier_gate {
        return Ok(false);
    }
    let k = &ph / (hph + obs.noise_variance_m2 * inflation + gap_var);
    ekf.x += &k * nu;
    ekf.P -= &k * ph.transpose();
    symmetrize(&mut ekf.P);
    Ok(true)
}

#[cfg(test)]
mod tests;
