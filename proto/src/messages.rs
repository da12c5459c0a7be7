//! The message types. Every message has `schema_version` ([`crate::SCHEMA_VERSION`]) and is
//! validated on decode ([`Validate`]): identifiers well formed, numbers finite, variances
//! non-negative.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::SCHEMA_VERSION;
use crate::codec::ProtoError;
use crate::ids::{Role, System, TransmitterId, check_id};

/// Checks applied after decoding.
pub trait Validate {
    /// `Ok` when the message is well formed.
    fn validate(&self) -> Result<(), ProtoError>;
    /// The message's schema version.
    fn schema_version(&self) -> u32;
}

fn finite(field: &str, v: f64) -> Result<(), ProtoError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(ProtoError::Invalid {
            field: field.into(),
            reason: format!("{v} is not finite"),
        })
    }
}

fn non_negative(field: &str, v: f64) -> Result<(), ProtoError> {
    finite(field, v)?;
    if v >= 0.0 {
        Ok(())
    } else {
        Err(ProtoError::Invalid {
            field: field.into(),
            reason: format!("{v} must be >= 0"),
        })
    }
}

fn all_finite(field: &str, vs: &[f64]) -> Result<(), ProtoError> {
    vs.iter().try_for_each(|v| finite(field, *v))
}

fn flat3(m: &[[f64; 3]; 3]) -> Vec<f64> {
    m.iter().flatten().copied().collect()
}

/// One pseudorange of a receiver epoch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct PseudorangeMeasurement {
    /// The transmitter.
    pub tx: TransmitterId,
    /// Pseudorange (m), chapter eq. (10) with the PN offset removed for CDMA.
    pub pseudorange_m: f64,
    /// Its standard deviation (m), from the DLL model (eq. 17 / eq. 41).
    pub sigma_m: f64,
    /// Carrier-to-noise density (dB-Hz).
    pub cn0_db_hz: f64,
    /// Doppler (Hz).
    pub doppler_hz: f64,
    /// Accumulated carrier phase (cycles), when tracked.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub carrier_phase_cycles: Option<f64>,
    /// Time since the tracking loops locked (s).
    pub lock_time_s: f64,
}

/// All of one receiver's pseudoranges at one epoch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct PseudorangeEpoch {
    /// Schema version.
    pub schema_version: u32,
    /// Fleet.
    pub fleet: String,
    /// Vehicle.
    pub vehicle: String,
    /// Epoch counter of this vehicle, increasing by one per epoch.
    pub seq: u64,
    /// Receive time (GPS ns).
    pub time_ns: i64,
    /// The pseudoranges.
    pub measurements: Vec<PseudorangeMeasurement>,
}

/// One IMU sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ImuSample {
    /// Sample time (GPS ns).
    pub time_ns: i64,
    /// Specific force in the body frame (m/s^2).
    pub specific_force_mps2: [f64; 3],
    /// Angular rate in the body frame (rad/s).
    pub angular_rate_rad_s: [f64; 3],
}

/// A batch of IMU samples.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ImuBatch {
    /// Schema version.
    pub schema_version: u32,
    /// Fleet.
    pub fleet: String,
    /// Vehicle.
    pub vehicle: String,
    /// Batch counter.
    pub seq: u64,
    /// Samples in time order.
    pub samples: Vec<ImuSample>,
}

/// A vehicle's own GNSS solution (a mapper's known state, chapter Section 4.1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct GnssFix {
    /// Schema version.
    pub schema_version: u32,
    /// Fleet.
    pub fleet: String,
    /// Vehicle.
    pub vehicle: String,
    /// Fix time (GPS ns).
    pub time_ns: i64,
    /// Position (ECEF m).
    pub position_ecef_m: [f64; 3],
    /// Position covariance (ECEF, m^2).
    pub position_cov_m2: [[f64; 3]; 3],
    /// Receiver clock bias `c dt_r` (m).
    pub clock_bias_m: f64,
    /// Its variance (m^2).
    pub clock_bias_var_m2: f64,
    /// Velocity (ECEF m/s), when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity_ecef_mps: Option<[f64; 3]>,
}

/// Where a BTS position comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum PositionSource {
    /// From a survey or a database (the chapter's assumption in Section 4.1).
    Surveyed,
    /// Estimated by the mapper from mapper pseudoranges.
    Mapped,
    /// Only a coarse prior (a cell database's centroid) is known: the position and its
    /// covariance are the prior's, and the clock fields carry no estimate. Not usable for
    /// navigation.
    PriorOnly,
}

/// A 95 % horizontal error ellipse (east-north plane of the BTS).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct HorizontalEllipse {
    /// Semi-major axis (m).
    pub semi_major_m: f64,
    /// Semi-minor axis (m).
    pub semi_minor_m: f64,
    /// Direction of the major axis (deg clockwise from north, in [0, 180)).
    pub orientation_deg: f64,
}

/// The mapper's estimate of one BTS.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct BtsState {
    /// Schema version.
    pub schema_version: u32,
    /// Fleet.
    pub fleet: String,
    /// The transmitter.
    pub tx: TransmitterId,
    /// Epoch of the clock estimate (GPS ns).
    pub time_ns: i64,
    /// Position (ECEF m).
    pub position_ecef_m: [f64; 3],
    /// Position covariance (ECEF m^2).
    pub position_cov_m2: [[f64; 3]; 3],
    /// Surveyed or mapped.
    pub position_source: PositionSource,
    /// Clock bias `c dt_s` (m).
    pub clock_bias_m: f64,
    /// Clock drift `c dt_s_dot` (m/s).
    pub clock_drift_mps: f64,
    /// Covariance of `[c dt_s, c dt_s_dot]`.
    pub clock_cov: [[f64; 2]; 2],
    /// Oscillator model `h0` (s) used to propagate the clock (chapter Section 3).
    pub clock_h0: f64,
    /// Oscillator model `h_-2` (1/s).
    pub clock_h_minus2: f64,
    /// Mappers that contributed.
    pub mappers: Vec<String>,
    /// Clock updates absorbed (for a mapped BTS: the observations of its position mapping).
    pub updates: u64,
    /// Covariance of the position with `[c dt_s, c dt_s_dot]` (ECEF, m^2 and m^2/s): a mapped
    /// position and its clock are estimated jointly and correlated; a navigator's predicted
    /// range needs the correlation. Zero for a surveyed BTS.
    #[serde(default)]
    pub position_clock_cov_m2: [[f64; 2]; 3],
    /// The 95 % horizontal ellipse of the position covariance (absent when it is zero).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ellipse_95: Option<HorizontalEllipse>,
    /// Mapper observations the position mapping absorbed (0 for a surveyed BTS).
    #[serde(default)]
    pub mapping_observations: u64,
}

/// DOP factors (chapter Section 8.1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct DopValues {
    /// Geometric DOP.
    pub gdop: f64,
    /// Horizontal DOP.
    pub hdop: f64,
    /// Vertical DOP (3-D solutions).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vdop: Option<f64>,
    /// Time DOP.
    pub tdop: f64,
}

/// A post-fit residual.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Residual {
    /// Transmitter key ([`TransmitterId::key`]).
    pub tx: String,
    /// `rho - h(x)` (m).
    pub residual_m: f64,
}

/// Solution method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Mapper/navigator WNLS (Section 4.1).
    Wnls,
    /// Radio SLAM EKF (Section 4.2).
    Ekf,
    /// Cellular-aided INS (Section 9).
    Ins,
}

impl Method {
    /// The text form (`wnls`, `ekf`, `ins`).
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Wnls => "wnls",
            Self::Ekf => "ekf",
            Self::Ins => "ins",
        }
    }
}

/// A navigator solution.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct NavSolution {
    /// Schema version.
    pub schema_version: u32,
    /// Fleet.
    pub fleet: String,
    /// Vehicle.
    pub vehicle: String,
    /// Method.
    pub method: Method,
    /// Epoch (GPS ns).
    pub time_ns: i64,
    /// Position (ECEF m).
    pub position_ecef_m: [f64; 3],
    /// Position covariance (ECEF m^2).
    pub position_cov_m2: [[f64; 3]; 3],
    /// Velocity (ECEF m/s), when estimated.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity_ecef_mps: Option<[f64; 3]>,
    /// Receiver clock bias `c dt_r` (m), when estimated.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clock_bias_m: Option<f64>,
    /// DOP of the geometry.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dop: Option<DopValues>,
    /// Post-fit residuals.
    pub residuals: Vec<Residual>,
    /// Measurements used.
    pub used: u32,
}

/// A receiver agent announcing itself.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct AgentAnnouncement {
    /// Schema version.
    pub schema_version: u32,
    /// Fleet.
    pub fleet: String,
    /// Vehicle.
    pub vehicle: String,
    /// Role.
    pub role: Role,
    /// Declared pseudorange epoch rate (Hz).
    pub declared_rate_hz: f64,
    /// Systems the receiver listens to.
    pub systems: Vec<System>,
    /// Agent software version.
    pub software_version: String,
    /// Start time (GPS ns).
    pub start_time_ns: i64,
    /// The vehicle's known, constant WGS-84 height (m), when the navigator should solve in
    /// 2-D with known height (chapter Sections 5.4.2, 5.4.3, 6.4.2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub known_height_m: Option<f64>,
}

impl AgentAnnouncement {
    /// An announcement with the current schema and software version.
    pub fn new(
        fleet: &str,
        vehicle: &str,
        role: Role,
        declared_rate_hz: f64,
        start_time_ns: i64,
    ) -> Self {
        Self {
            schema_version: SCHEMA_VERSION,
            fleet: fleet.into(),
            vehicle: vehicle.into(),
            role,
            declared_rate_hz,
            systems: vec![System::Cdma, System::Lte],
            software_version: env!("CARGO_PKG_VERSION").into(),
            start_time_ns,
            known_height_m: None,
        }
    }
}

/// A surveyed BTS position (an almanac entry the mapper starts from).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct BtsSurvey {
    /// Schema version.
    pub schema_version: u32,
    /// The transmitter.
    pub tx: TransmitterId,
    /// Position (ECEF m).
    pub position_ecef_m: [f64; 3],
    /// Position standard deviation per axis (m).
    pub position_sigma_m: f64,
    /// Oscillator `h0` (s).
    pub clock_h0: f64,
    /// Oscillator `h_-2` (1/s).
    pub clock_h_minus2: f64,
    /// A survey (default: the position is used as known, with its sigma) or a coarse
    /// database entry (an OpenCellID / MLS centroid with its `range` as sigma: only the prior
    /// of the BTS's position mapping).
    #[serde(default)]
    pub kind: SurveyKind,
}

/// What a [`BtsSurvey`] is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum SurveyKind {
    /// A surveyed position.
    #[default]
    Survey,
    /// A cell database's coarse position: a prior for mapping.
    Database,
}

impl Validate for PseudorangeEpoch {
    fn validate(&self) -> Result<(), ProtoError> {
        check_id("fleet", &self.fleet)?;
        check_id("vehicle", &self.vehicle)?;
        for (i, m) in self.measurements.iter().enumerate() {
            let f = |name: &str| format!("measurements[{i}].{name}");
            m.tx.validate()?;
            finite(&f("pseudorange_m"), m.pseudorange_m)?;
            non_negative(&f("sigma_m"), m.sigma_m)?;
            if m.sigma_m == 0.0 {
                return Err(ProtoError::Invalid {
                    field: f("sigma_m"),
                    reason: "must be > 0".into(),
                });
            }
            finite(&f("cn0_db_hz"), m.cn0_db_hz)?;
            finite(&f("doppler_hz"), m.doppler_hz)?;
            if let Some(p) = m.carrier_phase_cycles {
                finite(&f("carrier_phase_cycles"), p)?;
            }
            non_negative(&f("lock_time_s"), m.lock_time_s)?;
        }
        Ok(())
    }
    fn schema_version(&self) -> u32 {
        self.schema_version
    }
}

impl Validate for ImuBatch {
    fn validate(&self) -> Result<(), ProtoError> {
        check_id("fleet", &self.fleet)?;
        check_id("vehicle", &self.vehicle)?;
        for (i, s) in self.samples.iter().enumerate() {
            all_finite(
                &format!("samples[{i}].specific_force_mps2"),
                &s.specific_force_mps2,
            )?;
            all_finite(
                &format!("samples[{i}].angular_rate_rad_s"),
                &s.angular_rate_rad_s,
            )?;
        }
        if self.samples.windows(2).any(|w| w[1].time_ns < w[0].time_ns) {
            return Err(ProtoError::Invalid {
                field: "samples".into(),
                reason: "not in time order".into(),
            });
        }
        Ok(())
    }
    fn schema_version(&self) -> u32 {
        self.schema_version
    }
}

impl Validate for GnssFix {
    fn validate(&self) -> Result<(), ProtoError> {
        check_id("fleet", &self.fleet)?;
        check_id("vehicle", &self.vehicle)?;
        all_finite("position_ecef_m", &self.position_ecef_m)?;
        all_finite("position_cov_m2", &flat3(&self.position_cov_m2))?;
        for k in 0..3 {
            non_negative("position_cov_m2 diagonal", self.position_cov_m2[k][k])?;
        }
        finite("clock_bias_m", self.clock_bias_m)?;
        non_negative("clock_bias_var_m2", self.clock_bias_var_m2)?;
        if let Some(v) = &self.velocity_ecef_mps {
            all_finite("velocity_ecef_mps", v)?;
        }
        Ok(())
    }
    fn schema_version(&self) -> u32 {
        self.schema_version
    }
}

impl Validate for BtsState {
    fn validate(&self) -> Result<(), ProtoError> {
        check_id("fleet", &self.fleet)?;
        self.tx.validate()?;
        all_finite("position_ecef_m", &self.position_ecef_m)?;
        all_finite("position_cov_m2", &flat3(&self.position_cov_m2))?;
        finite("clock_bias_m", self.clock_bias_m)?;
        finite("clock_drift_mps", self.clock_drift_mps)?;
        all_finite(
            "clock_cov",
            &[
                self.clock_cov[0][0],
                self.clock_cov[0][1],
                self.clock_cov[1][0],
                self.clock_cov[1][1],
            ],
        )?;
        non_negative("clock_cov[0][0]", self.clock_cov[0][0])?;
        non_negative("clock_cov[1][1]", self.clock_cov[1][1])?;
        non_negative("clock_h0", self.clock_h0)?;
        non_negative("clock_h_minus2", self.clock_h_minus2)?;
        all_finite(
            "position_clock_cov_m2",
            &self.position_clock_cov_m2.concat(),
        )?;
        if let Some(e) = &self.ellipse_95 {
            all_finite(
                "ellipse_95",
                &[e.semi_major_m, e.semi_minor_m, e.orientation_deg],
            )?;
            non_negative("ellipse_95.semi_minor_m", e.semi_minor_m)?;
            if e.semi_major_m < e.semi_minor_m {
                return Err(ProtoError::Invalid {
                    field: "ellipse_95.semi_major_m".into(),
                    reason: "must be >= semi_minor_m".into(),
                });
            }
        }
        for m in &self.mappers {
            check_id("mappers", m)?;
        }
        Ok(())
    }
    fn schema_version(&self) -> u32 {
        self.schema_version
    }
}

impl Validate for NavSolution {
    fn validate(&self) -> Result<(), ProtoError> {
        check_id("fleet", &self.fleet)?;
        check_id("vehicle", &self.vehicle)?;
        all_finite("position_ecef_m", &self.position_ecef_m)?;
        all_finite("position_cov_m2", &flat3(&self.position_cov_m2))?;
        if let Some(v) = &self.velocity_ecef_mps {
            all_finite("velocity_ecef_mps", v)?;
        }
        if let Some(b) = self.clock_bias_m {
            finite("clock_bias_m", b)?;
        }
        for r in &self.residuals {
            finite("residuals.residual_m", r.residual_m)?;
        }
        Ok(())
    }
    fn schema_version(&self) -> u32 {
        self.schema_version
    }
}

impl Validate for AgentAnnouncement {
    fn validate(&self) -> Result<(), ProtoError> {
        check_id("fleet", &self.fleet)?;
        check_id("vehicle", &self.vehicle)?;
        finite("declared_rate_hz", self.declared_rate_hz)?;
        if let Some(h) = self.known_height_m {
            finite("known_height_m", h)?;
        }
        if !(self.declared_rate_hz > 0.0 && self.declared_rate_hz <= 1000.0) {
            return Err(ProtoError::Invalid {
                field: "declared_rate_hz".into(),
                reason: format!("{} must be in (0, 1000]", self.declared_rate_hz),
            });
        }
        Ok(())
    }
    fn schema_version(&self) -> u32 {
        self.schema_version
    }
}

impl Validate for BtsSurvey {
    fn validate(&self) -> Result<(), ProtoError> {
        self.tx.validate()?;
        all_finite("position_ecef_m", &self.position_ecef_m)?;
        non_negative("position_sigma_m", self.position_sigma_m)?;
        non_negative("clock_h0", self.clock_h0)?;
        non_negative("clock_h_minus2", self.clock_h_minus2)?;
        Ok(())
    }
    fn schema_version(&self) -> u32 {
        self.schema_version
    }
}
