//! The summary of an offline scenario run: per-navigator accuracy for each solution method and
//! per-BTS mapping accuracy, with the tracks (plain data, serialisable to JSON).

use serde::{Deserialize, Serialize};

/// One scenario run through the mapper and navigator estimators.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunReport {
    /// Scenario name.
    pub scenario: String,
    /// Scenario description.
    pub description: String,
    /// Simulated duration (s).
    pub duration_s: f64,
    /// Measurement epochs processed.
    pub epochs: usize,
    /// Geodetic origin of the ENU frame all positions are given in: latitude, longitude
    /// (degrees) and height (m).
    pub origin_lat_lon_h: [f64; 3],
    /// One entry per navigator vehicle.
    pub navigators: Vec<NavigatorReport>,
    /// One entry per transmitter (BTS sector).
    pub bts: Vec<BtsReport>,
    /// When some BTS were unsurveyed: each navigator's WNLS horizontal RMSE (m) in the same
    /// run with every BTS surveyed instead, by vehicle (the reference of mapped towers).
    #[serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub surveyed_wnls_rmse_2d_m: std::collections::BTreeMap<String, f64>,
    /// When some BTS were unsurveyed: the first time (s) every one of them had a mapped
    /// position, if that happened.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub map_complete_s: Option<f64>,
    /// Each navigator's WNLS horizontal RMSE (m) from `map_complete_s` on: `[this run, the
    /// run with surveyed BTS]` over the same epochs.
    #[serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub wnls_rmse_after_map_complete_m: std::collections::BTreeMap<String, [f64; 2]>,
}

/// A navigator's results.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NavigatorReport {
    /// Vehicle id.
    pub vehicle: String,
    /// One entry per method that ran (`"wnls"`, `"ekf"`).
    pub methods: Vec<MethodReport>,
}

/// Accuracy of one solution method over a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MethodReport {
    /// `"wnls"` (mapper/navigator, Section 4.1) or `"ekf"` (radio SLAM, Section 4.2).
    pub method: String,
    /// Epochs with a solution.
    pub solved_epochs: usize,
    /// Epochs without one (too few transmitters, unobservable, solver failure).
    pub failed_epochs: usize,
    /// Horizontal RMSE (m) over solved epochs.
    pub rmse_2d_m: f64,
    /// 3-D RMSE (m).
    pub rmse_3d_m: f64,
    /// Largest horizontal error (m).
    pub max_2d_m: f64,
    /// Largest 3-D error (m).
    pub max_3d_m: f64,
    /// Mean NEES of the horizontal position (2 dof when consistent), if computed.
    pub mean_nees_2d: Option<f64>,
    /// The track: one point per solved epoch.
    pub track: Vec<TrackPoint>,
}

/// One solved epoch.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrackPoint {
    /// Time since the scenario start (s).
    pub t_s: f64,
    /// True position (ENU m).
    pub truth_m: [f64; 3],
    /// Estimated position (ENU m).
    pub estimate_m: [f64; 3],
    /// Horizontal standard deviation from the estimator's covariance (m).
    pub sigma_2d_m: f64,
}

/// A transmitter's mapping results.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BtsReport {
    /// Transmitter id (`site/sector`).
    pub tx: String,
    /// `"cdma"` or `"lte"`.
    pub system: String,
    /// True position (ENU m).
    pub position_m: [f64; 3],
    /// RMSE of the mapper's clock-bias estimate `c dt_s` against truth (m), when mapped.
    pub clock_bias_rmse_m: Option<f64>,
    /// Clock-bias estimates compared.
    pub clock_epochs: usize,
    /// Position mapped from mapper pseudoranges, when the geometry allowed it (ENU m).
    pub mapped_position_m: Option<[f64; 3]>,
    /// Error of the mapped position (m).
    pub mapped_position_error_m: Option<f64>,
    /// The mapper's own horizontal standard deviation of that position, `sqrt(tr P)` (m).
    pub mapped_position_sigma_m: Option<f64>,
    /// What the fleet knew of the position: `"surveyed"`, `"database"` or `"none"`. For a
    /// surveyed BTS the mapped fields above are a side experiment (the same observations fed
    /// to a position mapping nobody uses); otherwise they are the map's own estimate.
    #[serde(default)]
    pub prior: String,
    /// Whether the truth lies inside the final mapped position's 95 % horizontal ellipse.
    #[serde(default)]
    pub inside_95_ellipse: Option<bool>,
    /// The map's position estimate of an unsurveyed BTS against time.
    #[serde(default)]
    pub mapping_track: Vec<MappingPoint>,
    /// Why an unsurveyed BTS has no mapped position at the end (the last batch's refusal).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unmapped_reason: Option<String>,
}

/// The mapped position of an unsurveyed BTS at one time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MappingPoint {
    /// Time since the scenario start (s).
    pub t_s: f64,
    /// Horizontal error of the estimate (m); `None` while only the prior is known.
    pub error_2d_m: Option<f64>,
    /// Semi-major axis of its 95 % horizontal ellipse (m).
    pub ellipse_95_major_m: Option<f64>,
}

impl MethodReport {
    /// Accumulates errors into the summary fields from the track.
    pub fn summarise(
        method: &str,
        track: Vec<TrackPoint>,
        failed_epochs: usize,
        mean_nees_2d: Option<f64>,
    ) -> Self {
        let n = track.len().max(1) as f64;
        let (mut s2, mut s3, mut m2, mut m3) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        for p in &track {
            let e: Vec<f64> = (0..3).map(|k| p.estimate_m[k] - p.truth_m[k]).collect();
            let h2 = e[0] * e[0] + e[1] * e[1];
            let d2 = h2 + e[2] * e[2];
            s2 += h2;
            s3 += d2;
            m2 = m2.max(h2.sqrt());
            m3 = m3.max(d2.sqrt());
        }
        Self {
            method: method.to_string(),
            solved_epochs: track.len(),
            failed_epochs,
            rmse_2d_m: (s2 / n).sqrt(),
            rmse_3d_m: (s3 / n).sqrt(),
            max_2d_m: m2,
            max_3d_m: m3,
            mean_nees_2d,
            track,
        }
    }
}
