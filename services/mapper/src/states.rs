//! Between the estimator's map (ENU metres, [`BtsEntry`]) and the wire's [`BtsState`]
//! (WGS-84 ECEF): building a state from an entry, restoring an entry from a stored state, and
//! the record the service keeps per BTS (state plus the latitude/longitude the bounding-box
//! filter uses).

use cellnav_estimation::ClockModel;
use cellnav_estimation::bts_mapping::PositionPrior;
use cellnav_estimation::clock_filter::ClockEstimate;
use cellnav_estimation::fleet::{BtsEntry, BtsMap, PositionStatus};
use cellnav_geo::{EnuFrame, GpsTime, ecef_to_geodetic};
use cellnav_proto::SCHEMA_VERSION;
use cellnav_proto::ids::{System, TransmitterId};
use cellnav_proto::messages::{BtsState, HorizontalEllipse, PositionSource};
use nalgebra::{Matrix2, Matrix3, Matrix3x2, Vector3};

/// A BTS as the service serves it.
#[derive(Debug, Clone, PartialEq)]
pub struct BtsRecord {
    /// The state.
    pub state: BtsState,
    /// Geodetic latitude of its position (deg).
    pub lat_deg: f64,
    /// Longitude (deg).
    pub lon_deg: f64,
}

impl BtsRecord {
    /// The record of `state` (latitude/longitude from its ECEF position; 0 if degenerate).
    pub fn new(state: BtsState) -> Self {
        let p = Vector3::from(state.position_ecef_m);
        let (lat_deg, lon_deg) = ecef_to_geodetic(&p)
            .map(|g| (g.lat_deg(), g.lon_deg()))
            .unwrap_or((0.0, 0.0));
        Self {
            state,
            lat_deg,
            lon_deg,
        }
    }

    /// The system's text form (`cdma`, `lte`), as stored and filtered.
    pub fn system(&self) -> &'static str {
        system_str(self.state.tx.system)
    }
}

/// `surveyed`, `mapped` or `prior_only`, as stored and served.
pub fn source_str(source: PositionSource) -> &'static str {
    match source {
        PositionSource::Surveyed => "surveyed",
        PositionSource::Mapped => "mapped",
        PositionSource::PriorOnly => "prior_only",
    }
}

/// `cdma` or `lte`.
pub fn system_str(system: System) -> &'static str {
    match system {
        System::Cdma => "cdma",
        System::Lte => "lte",
    }
}

fn to_rows3(m: &Matrix3<f64>) -> [[f64; 3]; 3] {
    [
        [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
        [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
        [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
    ]
}

/// An ENU covariance in ECEF: `C_ecef = R' C_enu R` with `R` the ECEF-to-ENU rotation.
pub fn enu_cov_to_ecef(frame: &EnuFrame, c_enu: &Matrix3<f64>) -> [[f64; 3]; 3] {
    let r = frame.rotation();
    to_rows3(&(r.transpose() * c_enu * r))
}

/// An ECEF covariance in ENU: `C_enu = R C_ecef R'`.
pub fn ecef_cov_to_enu(frame: &EnuFrame, c_ecef: &[[f64; 3]; 3]) -> Matrix3<f64> {
    let c = Matrix3::from_fn(|i, j| c_ecef[i][j]);
    let r = frame.rotation();
    r * c * r.transpose()
}

pub use cellnav_estimation::stats::CHI2_2DOF_95;

/// The 95 % horizontal ellipse of an ENU covariance, `None` when its horizontal block is
/// zero.
pub fn ellipse_95(c_enu: &Matrix3<f64>) -> Option<HorizontalEllipse> {
    let h = Matrix2::new(c_enu[(0, 0)], c_enu[(0, 1)], c_enu[(1, 0)], c_enu[(1, 1)]);
    if h.iter().all(|v| *v == 0.0) || h.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let eig = h.symmetric_eigen();
    let (major, minor) = if eig.eigenvalues[0] >= eig.eigenvalues[1] {
        (0, 1)
    } else {
        (1, 0)
    };
    let v = eig.eigenvectors.column(major);
    // Azimuth of the major axis: east component over north component, folded to [0, 180).
    let orientation_deg = v[0].atan2(v[1]).to_degrees().rem_euclid(180.0);
    Some(HorizontalEllipse {
        semi_major_m: (CHI2_2DOF_95 * eig.eigenvalues[major].max(0.0)).sqrt(),
        semi_minor_m: (CHI2_2DOF_95 * eig.eigenvalues[minor].max(0.0)).sqrt(),
        orientation_deg,
    })
}

/// The state of a map entry: a surveyed BTS once its clock filter runs, a mapped one with
/// the position mapping's joint position and clock, a prior-only one (its database centroid
/// and sigma, no clock) when it has a prior. `tx` carries the identity (with site and global
/// id when known); `survey_cov` is the surveyed position's ECEF covariance; `now_ns` the
/// epoch of a prior-only state.
pub fn state_of(
    fleet: &str,
    tx: &TransmitterId,
    entry: &BtsEntry,
    frame: &EnuFrame,
    survey_cov: Option<[[f64; 3]; 3]>,
    now_ns: i64,
) -> Option<BtsState> {
    let status = entry.status();
    let (est, c_enu, cross_enu, source) = match status {
        PositionStatus::Surveyed => {
            let est = *entry.clock.as_ref()?.estimate();
            let c = survey_cov.map_or_else(Matrix3::zeros, |c| ecef_cov_to_enu(frame, &c));
            (est, c, Matrix3x2::zeros(), PositionSource::Surveyed)
        }
        PositionStatus::Mapped => {
            let m = entry.mapped.as_ref()?;
            let est = entry.clock_estimate()?;
            let (c, _) = entry.position_uncertainty_at(m.time);
            let d = m.covariance.nrows().checked_sub(2)?;
            let mut cross = Matrix3x2::zeros();
            for i in 0..d.min(3) {
                cross[(i, 0)] = m.covariance[(i, d)];
                cross[(i, 1)] = m.covariance[(i, d + 1)];
            }
            (est, c, cross, PositionSource::Mapped)
        }
        PositionStatus::PriorOnly => {
            let PositionPrior::Coarse { sigma_m, .. } = entry.prior else {
                return None;
            };
            let v = sigma_m * sigma_m;
            let est = ClockEstimate {
                time: GpsTime(now_ns),
                clock_bias_m: 0.0,
                clock_drift_mps: 0.0,
                covariance: Matrix2::zeros(),
            };
            let c = Matrix3::from_diagonal(&Vector3::new(v, v, 0.0));
            (est, c, Matrix3x2::zeros(), PositionSource::PriorOnly)
        }
    };
    let p = frame.enu_to_ecef(&entry.position_m);
    let r = frame.rotation();
    let cross_ecef = r.transpose() * cross_enu;
    Some(BtsState {
        schema_version: SCHEMA_VERSION,
        fleet: fleet.to_string(),
        tx: tx.clone(),
        time_ns: est.time.0,
        position_ecef_m: [p.x, p.y, p.z],
        position_cov_m2: enu_cov_to_ecef(frame, &c_enu),
        position_source: source,
        clock_bias_m: est.clock_bias_m,
        clock_drift_mps: est.clock_drift_mps,
        clock_cov: [
            [est.covariance[(0, 0)], est.covariance[(0, 1)]],
            [est.covariance[(1, 0)], est.covariance[(1, 1)]],
        ],
        clock_h0: entry.clock_model.h0,
        clock_h_minus2: entry.clock_model.h_minus2,
        mappers: entry.mappers.iter().cloned().collect(),
        updates: entry.updates,
        position_clock_cov_m2: [
            [cross_ecef[(0, 0)], cross_ecef[(0, 1)]],
            [cross_ecef[(1, 0)], cross_ecef[(1, 1)]],
            [cross_ecef[(2, 0)], cross_ecef[(2, 1)]],
        ],
        ellipse_95: ellipse_95(&c_enu),
        mapping_observations: entry.mapped.as_ref().map_or(0, |m| m.observations as u64),
    })
}

/// Restores `state` into `map` under `key` (after a restart): position in the fleet frame,
/// clock filter at the stored epoch, update count and mappers.
pub fn restore_into(map: &mut BtsMap<String>, key: String, state: &BtsState, frame: &EnuFrame) {
    let position_m = frame.ecef_to_enu(&Vector3::from(state.position_ecef_m));
    let clock = ClockModel {
        h0: state.clock_h0,
        h_minus2: state.clock_h_minus2,
    };
    let c = state.clock_cov;
    let estimate = ClockEstimate {
        time: GpsTime(state.time_ns),
        clock_bias_m: state.clock_bias_m,
        clock_drift_mps: state.clock_drift_mps,
        covariance: Matrix2::new(c[0][0], c[0][1], c[1][0], c[1][1]),
    };
    map.restore(
        key,
        position_m,
        state.position_source == PositionSource::Surveyed,
        clock,
        Some(estimate),
        state.updates,
        state.mappers.clone(),
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use cellnav_estimation::fleet::FleetConfig;
    use cellnav_estimation::mapper::MapperObservation;
    use cellnav_geo::Geodetic;

    #[test]
    fn state_round_trips_through_restore() {
        let frame = EnuFrame::new(Geodetic::from_degrees(33.97, -117.33, 300.0).expect("valid"));
        let mut map = BtsMap::new(FleetConfig::default());
        let bts = Vector3::new(1000.0, -500.0, 30.0);
        let model = ClockModel {
            h0: 2.6e-22,
            h_minus2: 4.0e-26,
        };
        let key = "cdma-882750000-pn12".to_string();
        map.insert_surveyed(key.clone(), bts, model);
        let mapper = Vector3::new(0.0, 0.0, 2.0);
        let obs = MapperObservation {
            mapper_position_m: mapper,
            mapper_clock_bias_m: 3.0,
            pseudorange_m: (mapper - bts).norm() + 3.0 - 42.0,
            noise_variance_m2: 1.0,
        };
        map.observe(&key, GpsTime(5_000_000_000), "m1", obs);
        let tx = TransmitterId::cdma(882_750_000, 12);
        let sigma2 = [[4.0, 0.0, 0.0], [0.0, 4.0, 0.0], [0.0, 0.0, 4.0]];
        let entry = map.entry(&key).expect("present");
        let s = state_of("f", &tx, entry, &frame, Some(sigma2), 0).expect("has a clock");
        assert!((s.clock_bias_m - 42.0).abs() < 1e-6);
        // The survey's covariance, through ENU and back (rounding only).
        let flat = |c: &[[f64; 3]; 3]| c.concat();
        for (a, b) in flat(&s.position_cov_m2).iter().zip(flat(&sigma2)) {
            assert!((a - b).abs() < 1e-9);
        }
        assert_eq!(s.ellipse_95.map(|e| e.semi_major_m > 0.0), Some(true));
        assert_eq!(s.mappers, vec!["m1".to_string()]);
        let r = BtsRecord::new(s.clone());
        assert!((r.lat_deg - 33.97).abs() < 0.02 && (r.lon_deg + 117.33).abs() < 0.02);
        let mut restored = BtsMap::new(FleetConfig::default());
        restore_into(&mut restored, key.clone(), &s, &frame);
        let e = restored.entry(&key).expect("restored");
        assert!((e.position_m - bts).norm() < 1e-6);
        let again = state_of("f", &tx, e, &frame, Some(sigma2), 0).expect("clock restored");
        assert_eq!(again.updates, s.updates);
        assert!((again.clock_bias_m - s.clock_bias_m).abs() < 1e-9);
        // Covariance rotation is an orthogonal similarity: the trace is kept.
        let c = Matrix3::from_diagonal(&Vector3::new(1.0, 2.0, 3.0));
        let e = enu_cov_to_ecef(&frame, &c);
        assert!(((e[0][0] + e[1][1] + e[2][2]) - 6.0).abs() < 1e-9);
        assert!((ecef_cov_to_enu(&frame, &e) - c).norm() < 1e-9);
    }

    /// An ellipse by hand: sigma_e = 2 m, sigma_n = 1 m: semi-axes sqrt(5.991) * (2, 1),
    /// major axis east (90 deg); the same rotated to north-east (45 deg).
    #[test]
    fn the_95_ellipse_of_a_covariance() {
        let e = ellipse_95(&Matrix3::from_diagonal(&Vector3::new(4.0, 1.0, 0.0))).expect("some");
        assert!((e.semi_major_m - 2.0 * CHI2_2DOF_95.sqrt()).abs() < 1e-9);
        assert!((e.semi_minor_m - CHI2_2DOF_95.sqrt()).abs() < 1e-9);
        assert!(
            (e.orientation_deg - 90.0).abs() < 1e-6,
            "{}",
            e.orientation_deg
        );
        let c = Matrix3::new(2.5, 1.5, 0.0, 1.5, 2.5, 0.0, 0.0, 0.0, 0.0);
        let e = ellipse_95(&c).expect("some");
        assert!(
            (e.orientation_deg - 45.0).abs() < 1e-6,
            "{}",
            e.orientation_deg
        );
        assert!((e.semi_major_m - 2.0 * CHI2_2DOF_95.sqrt()).abs() < 1e-9);
        assert!(ellipse_95(&Matrix3::zeros()).is_none());
    }
}
