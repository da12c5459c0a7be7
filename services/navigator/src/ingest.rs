//! What each Zenoh input does to the state: BTS states mirror into the map, announcements
//! and liveliness tokens create vehicles, GNSS fixes wait for their epoch, pseudorange epochs
//! run the estimators. Pure with respect to I/O (the caller receives and publishes), so every
//! rule here is testable without a network.
//!
//! Bad input never panics: each refusal is an [`Rejection`] whose reason becomes the
//! `reason` label of `cellnav_navigator_rejected_total`.

use std::sync::{Arc, Mutex};

use cellnav_estimation::ClockModel;
use cellnav_estimation::bts_mapping::BtsPositionEstimate;
use cellnav_estimation::clock_filter::ClockEstimate;
use cellnav_estimation::fleet::NavPseudorange;
use cellnav_geo::{Geodetic, GpsTime, NANOS_PER_SECOND};
use cellnav_proto::ProtoError;
use cellnav_proto::ids::Role;
use cellnav_proto::messages::{
    AgentAnnouncement, BtsState, GnssFix, ImuBatch, NavSolution, PositionSource, PseudorangeEpoch,
};
use cellnav_proto::{decode, keys};
use nalgebra::Matrix2;

use crate::config::RateClock;
use crate::convert::{self, EpochContext, ecef_cov_to_enu, mat3, vec3};
use crate::ins::Fix;
use crate::state::{
    BTS, BTS_UPDATES, EPOCHS, EnuFix, FAILURES, GNSS_FIXES, GNSS_USED, IGNORED, IMU_SAMPLES,
    SOLUTIONS, Shared, VEHICLES, Vehicle, lock,
};

/// Why an input was refused.
#[derive(Debug, Clone, PartialEq)]
pub struct Rejection {
    /// Metric label.
    pub reason: &'static str,
    /// What was wrong.
    pub detail: String,
}

impl Rejection {
    fn new(reason: &'static str, detail: impl Into<String>) -> Self {
        Self {
            reason,
            detail: detail.into(),
        }
    }
}

impl From<ProtoError> for Rejection {
    fn from(e: ProtoError) -> Self {
        let reason = match &e {
            ProtoError::TooLarge { .. } => "too_large",
            ProtoError::Malformed(_) => "malformed",
            ProtoError::UnknownSchemaVersion { .. } => "schema_version",
            _ => "invalid",
        };
        Self::new(reason, e.to_string())
    }
}

fn last_chunk(key: &str) -> &str {
    key.rsplit('/').next().unwrap_or(key)
}

fn check_fleet(shared: &Shared, fleet: &str) -> Result<(), Rejection> {
    if fleet == shared.config.fleet {
        Ok(())
    } else {
        Err(Rejection::new(
            "wrong_fleet",
            format!("fleet {fleet:?}, expected {:?}", shared.config.fleet),
        ))
    }
}

fn check_key(key: &str, chunk: Option<&str>, expected: &str) -> Result<(), Rejection> {
    if chunk == Some(expected) {
        Ok(())
    } else {
        Err(Rejection::new(
            "key_mismatch",
            format!("key {key} does not name {expected:?}"),
        ))
    }
}

/// Applies a BTS state received on `key` (an update or a query reply).
pub fn on_bts(shared: &Shared, key: &str, payload: &[u8]) -> Result<(), Rejection> {
    let s: BtsState = decode(payload)?;
    check_fleet(shared, &s.fleet)?;
    let tx_key = s.tx.key();
    check_key(key, Some(last_chunk(key)), &tx_key)?;
    let clock = ClockModel::new(s.clock_h0, s.clock_h_minus2)
        .map_err(|e| Rejection::new("invalid", e.to_string()))?;
    let frame = &shared.frame;
    let position_m = frame.ecef_to_enu(&vec3(&s.position_ecef_m));
    let cov_enu = ecef_cov_to_enu(frame, &mat3(&s.position_cov_m2));
    let estimate = ClockEstimate {
        time: GpsTime(s.time_ns),
        clock_bias_m: s.clock_bias_m,
        clock_drift_mps: s.clock_drift_mps,
        covariance: Matrix2::new(
            s.clock_cov[0][0],
            s.clock_cov[0][1],
            s.clock_cov[1][0],
            s.clock_cov[1][1],
        ),
    };
    let mut m = shared.map_write();
    if let Some(t) = m.times.get(&tx_key).filter(|t| **t > s.time_ns) {
        return Err(Rejection::new(
            "stale_bts",
            format!("{tx_key} state at {} ns is older than {t} ns", s.time_ns),
        ));
    }
    // The navigator does not map positions itself; every position comes with its
    // covariance, which the WNLS and the EKF carry into each range's variance (`Sigma = C + R
    // + J P_bts J'`). A prior-only BTS has no clock estimate: it is not usable and not kept.
    match s.position_source {
        PositionSource::Surveyed => {
            m.map.restore(
                tx_key.clone(),
                position_m,
                true,
                clock,
                Some(estimate),
                s.updates,
                s.mappers,
            );
            m.map.set_survey_covariance(&tx_key, cov_enu);
        }
        PositionSource::Mapped => {
            let r = frame.rotation();
            let cross_ecef = nalgebra::Matrix3x2::from_fn(|i, j| s.position_clock_cov_m2[i][j]);
            let cross = r * cross_ecef;
            // The mapping is 2-D at a known height: east and north with the clock.
            let mut joint = nalgebra::DMatrix::zeros(4, 4);
            for i in 0..2 {
                for j in 0..2 {
                    joint[(i, j)] = cov_enu[(i, j)];
                    joint[(2 + i, 2 + j)] = estimate.covariance[(i, j)];
                    joint[(i, 2 + j)] = cross[(i, j)];
                    joint[(2 + j, i)] = cross[(i, j)];
                }
            }
            let mapped = BtsPositionEstimate {
                time: estimate.time,
                position_m,
                position_covariance: joint.view((0, 0), (2, 2)).into_owned(),
                clock_bias_m: estimate.clock_bias_m,
                clock_drift_mps: estimate.clock_drift_mps,
                clock_bias_variance_m2: estimate.covariance[(0, 0)],
                covariance: joint,
                observations: usize::try_from(s.mapping_observations).unwrap_or(usize::MAX),
                rejected: 0,
            };
            m.map.insert_mapped(tx_key.clone(), mapped, clock);
        }
        PositionSource::PriorOnly => {
            m.map.remove(&tx_key);
        }
    }
    m.times.insert(tx_key, s.time_ns);
    let n = m.map.len();
    drop(m);
    shared.metrics.inc(BTS_UPDATES, &[]);
    shared.metrics.set(BTS, &[], n as f64);
    Ok(())
}

fn vehicle_entry(shared: &Shared, id: &str, role: Role) -> Result<Arc<Mutex<Vehicle>>, Rejection> {
    let mut all = lock(&shared.vehicles);
    if let Some(v) = all.get(id) {
        return Ok(v.clone());
    }
    if all.len() >= shared.config.max_vehicles {
        return Err(Rejection::new(
            "too_many_vehicles",
            format!("{id}: already tracking {} vehicles", all.len()),
        ));
    }
    let v = Arc::new(Mutex::new(Vehicle::new(id, role, &shared.config)));
    all.insert(id.to_string(), v.clone());
    shared.metrics.set(VEHICLES, &[], all.len() as f64);
    Ok(v)
}

/// Applies an agent announcement received on `key`.
pub fn on_announce(shared: &Shared, key: &str, payload: &[u8]) -> Result<(), Rejection> {
    let a: AgentAnnouncement = decode(payload)?;
    check_fleet(shared, &a.fleet)?;
    check_key(key, Some(last_chunk(key)), &a.vehicle)?;
    let v = vehicle_entry(shared, &a.vehicle, a.role)?;
    let mut v = lock(&v);
    if v.start_time_ns.is_some_and(|t| t != a.start_time_ns) {
        tracing::info!(vehicle = %a.vehicle, "agent restarted: estimators start over");
        v.restart(&shared.config);
    }
    v.role = a.role;
    v.announced = true;
    v.known_height_m = a.known_height_m;
    v.declared_rate_hz = Some(a.declared_rate_hz);
    v.start_time_ns = Some(a.start_time_ns);
    v.bucket
        .set_rate(a.declared_rate_hz * shared.config.rate_limit_factor);
    Ok(())
}

/// Applies a liveliness token change on `key` (`.../alive/{role}/{vehicle}`).
pub fn on_alive(shared: &Shared, key: &str, present: bool) -> Result<(), Rejection> {
    let mut chunks = key.rsplit('/');
    let (vehicle, role) = (chunks.next().unwrap_or(""), chunks.next().unwrap_or(""));
    let role = match role {
        "navigator" => Role::Navigator,
        "mapper" => Role::Mapper,
        other => {
            return Err(Rejection::new(
                "invalid",
                format!("liveliness role {other:?} in {key}"),
            ));
        }
    };
    cellnav_proto::ids::check_id("vehicle", vehicle).map_err(Rejection::from)?;
    if !present && shared.vehicle(vehicle).is_none() {
        return Ok(());
    }
    let v = vehicle_entry(shared, vehicle, role)?;
    let mut v = lock(&v);
    if !v.announced {
        v.role = role;
    }
    v.alive = Some(present);
    Ok(())
}

/// Keeps a vehicle's GNSS fix for the epoch at the same time.
pub fn on_gnss(shared: &Shared, key: &str, payload: &[u8]) -> Result<(), Rejection> {
    let f: GnssFix = decode(payload)?;
    check_fleet(shared, &f.fleet)?;
    check_key(key, keys::vehicle_of(key), &f.vehicle)?;
    let Some(v) = shared.vehicle(&f.vehicle) else {
        return Err(Rejection::new(
            "unannounced",
            format!("GNSS fix of unannounced vehicle {}", f.vehicle),
        ));
    };
    let mut v = lock(&v);
    if v.role != Role::Navigator {
        shared.metrics.inc(IGNORED, &[("reason", "mapper_gnss")]);
        return Ok(());
    }
    let cov_ecef = mat3(&f.position_cov_m2);
    let cov = ecef_cov_to_enu(&shared.frame, &cov_ecef);
    if let Err(e) = v.ins.on_fix(Fix {
        time_ns: f.time_ns,
        position_ecef_m: vec3(&f.position_ecef_m),
        cov_m2: cov_ecef,
        velocity_ecef_mps: f.velocity_ecef_mps.as_ref().map(vec3),
    }) {
        shared.metrics.inc(FAILURES, &[("method", "ins")]);
        tracing::debug!(vehicle = %f.vehicle, error = %e.0, "INS fix");
    }
    v.gnss = Some(EnuFix {
        time_ns: f.time_ns,
        position_m: shared.frame.ecef_to_enu(&vec3(&f.position_ecef_m)),
        sigma_m: ((cov[(0, 0)] + cov[(1, 1)]) / 2.0).max(0.0).sqrt(),
    });
    shared.metrics.inc(GNSS_FIXES, &[]);
    Ok(())
}

/// Runs a navigator's IMU batch through its cellular-aided INS.
pub fn on_imu(shared: &Shared, key: &str, payload: &[u8]) -> Result<(), Rejection> {
    let b: ImuBatch = decode(payload)?;
    check_fleet(shared, &b.fleet)?;
    check_key(key, keys::vehicle_of(key), &b.vehicle)?;
    let Some(v) = shared.vehicle(&b.vehicle) else {
        return Err(Rejection::new(
            "unannounced",
            format!("IMU batch of unannounced vehicle {}", b.vehicle),
        ));
    };
    let mut v = lock(&v);
    if v.role != Role::Navigator {
        shared.metrics.inc(IGNORED, &[("reason", "mapper_imu")]);
        return Ok(());
    }
    v.ins
        .on_imu(&b.samples)
        .map_err(|e| Rejection::new("bad_imu", format!("{}: {}", b.vehicle, e.0)))?;
    shared.metrics.add(IMU_SAMPLES, &[], b.samples.len() as u64);
    Ok(())
}

/// The ENU height of a vehicle at announced WGS-84 height `h_m`: the up coordinate of the
/// point at the origin's latitude and longitude, `h_m - origin_height_m`. Away from the
/// origin the true ENU up of that height falls by `d^2 / 2R` (8 cm at 1 km, 2 m at 5 km),
/// which the 2-D solution absorbs as a height error of that size.
pub fn enu_height(shared: &Shared, h_m: f64) -> f64 {
    let o = shared.frame.origin();
    match Geodetic::new(o.lat_rad, o.lon_rad, h_m) {
        Ok(g) => shared.frame.geodetic_to_enu(&g).z,
        Err(_) => shared.config.default_height_m,
    }
}

/// Runs one pseudorange epoch received on `key` through its vehicle's estimators.
/// `wall_s` is the service's wall clock (s), for the `wall` rate clock. Returns the new
/// solutions (already recorded in the vehicle's tracks) for publishing.
pub fn on_pseudoranges(
    shared: &Shared,
    key: &str,
    payload: &[u8],
    wall_s: f64,
) -> Result<Vec<NavSolution>, Rejection> {
    let e: PseudorangeEpoch = decode(payload)?;
    check_fleet(shared, &e.fleet)?;
    check_key(key, keys::vehicle_of(key), &e.vehicle)?;
    let Some(v) = shared.vehicle(&e.vehicle) else {
        return Err(Rejection::new(
            "unannounced",
            format!("epoch of unannounced vehicle {}", e.vehicle),
        ));
    };
    let mut v = lock(&v);
    if v.role != Role::Navigator {
        shared.metrics.inc(IGNORED, &[("reason", "mapper_epoch")]);
        return Ok(Vec::new());
    }
    if let Some(last) = v.last_seq {
        if e.seq == last {
            return Err(Rejection::new(
                "duplicate_seq",
                format!("{} seq {} again", e.vehicle, e.seq),
            ));
        }
        if e.seq < last {
            return Err(Rejection::new(
                "out_of_order",
                format!("{} seq {} after {last}", e.vehicle, e.seq),
            ));
        }
    }
    if v.last_time_ns.is_some_and(|t| e.time_ns < t) {
        return Err(Rejection::new(
            "out_of_order",
            format!("{} epoch time {} goes backwards", e.vehicle, e.time_ns),
        ));
    }
    let now_ns = match shared.config.rate_clock {
        RateClock::Data => e.time_ns,
        RateClock::Wall => (wall_s * NANOS_PER_SECOND as f64) as i64,
    };
    if !v.bucket.admit(now_ns) {
        return Err(Rejection::new(
            "rate_limit",
            format!("{} exceeds its declared rate", e.vehicle),
        ));
    }
    v.last_seq = Some(e.seq);
    v.last_time_ns = Some(e.time_ns);
    let height_m = v
        .known_height_m
        .map_or(shared.config.default_height_m, |h| enu_height(shared, h));
    let gnss = v
        .gnss
        .take_if(|f| (f.time_ns - e.time_ns).abs() <= shared.config.gnss_match_tolerance_ns)
        .map(|f| (f.position_m, f.sigma_m));
    if gnss.is_some() {
        shared.metrics.inc(GNSS_USED, &[]);
    }
    let time = GpsTime(e.time_ns);
    let map = shared.map_read();
    let mut prs = Vec::with_capacity(e.measurements.len());
    for m in &e.measurements {
        let key = m.tx.key();
        if map.map.contains(&key) {
            prs.push(NavPseudorange {
                key,
                pseudorange_m: m.pseudorange_m,
                sigma_m: m.sigma_m,
            });
        } else {
            shared.reject(
                "unknown_bts",
                &format!("{}: {key} is not in the map", e.vehicle),
            );
        }
    }
    let out = v.navigator.process(time, height_m, &prs, &map.map, gnss);
    v.epochs += 1;
    shared.metrics.inc(EPOCHS, &[]);
    let ctx = EpochContext {
        frame: &shared.frame,
        fleet: &shared.config.fleet,
        vehicle: &e.vehicle,
        time,
        pseudoranges: &prs,
        map: &map.map,
    };
    let mut solutions = Vec::new();
    let mut dop = None;
    match out.wnls {
        Some(Ok(sol)) => {
            dop = Some(convert::dop_values(&sol));
            solutions.extend(convert::wnls_solution(&ctx, &sol));
        }
        Some(Err(err)) => {
            shared.metrics.inc(FAILURES, &[("method", "wnls")]);
            tracing::debug!(vehicle = %e.vehicle, %err, "WNLS failed");
        }
        None => {}
    }
    let mut ekf_solution = None;
    match out.ekf {
        Some(Ok(sol)) => {
            ekf_solution = convert::ekf_solution(&ctx, &sol, v.navigator.ekf(), dop);
            solutions.extend(ekf_solution.clone());
        }
        Some(Err(err)) => {
            shared.metrics.inc(FAILURES, &[("method", "ekf")]);
            tracing::debug!(vehicle = %e.vehicle, %err, "EKF failed");
        }
        None => {}
    }
    // The `ins` method, for vehicles that publish IMU batches (chapter Section 9).
    if v.ins.status(e.time_ns).is_some() {
        match v.ins.on_epoch(e.time_ns, &prs, &map.map, &shared.frame) {
            Some(Ok(used)) => solutions.extend(
                v.ins
                    .ekf()
                    .and_then(|ins| convert::ins_solution(&ctx, ins, used)),
            ),
            Some(Err(err)) => {
                shared.metrics.inc(FAILURES, &[("method", "ins")]);
                tracing::debug!(vehicle = %e.vehicle, error = %err.0, "INS update failed");
            }
            // Stale IMU: the radio SLAM EKF stands in (Section 9.1's radio SLAM without the
            // INS). While aligning there is no INS solution yet.
            None if !v.ins.imu_fresh(e.time_ns) => {
                solutions.extend(ekf_solution.map(convert::as_ins_fallback))
            }
            None => {}
        }
    }
    drop(map);
    let capacity = shared.config.track_capacity;
    Ok(solutions
        .into_iter()
        .map(|(sol, point)| {
            v.record(&sol, point, capacity);
            shared
                .metrics
                .inc(SOLUTIONS, &[("method", sol.method.as_str())]);
            sol
        })
        .collect())
}
