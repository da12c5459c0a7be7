//! The offline pipeline: a scenario's simulated measurements through the fleet estimators of
//! [`cellnav_estimation::fleet`] (the same code the services run), scored against the truth.
//!
//! - Mappers (chapter Section 4.1): at each of their GNSS epochs, every pseudorange they make
//!   on a BTS (position known, as the chapter assumes) feeds that BTS's gated clock filter in
//!   the [`BtsMap`]. The same observations also feed a [`BtsPositionMapper`] per BTS (2-D with
//!   the BTS height known), scored at the end against the surveyed truth.
//! - Navigators: every epoch, one [`VehicleNavigator`]: the WNLS with the map's clocks
//!   predicted to the epoch (`Sigma = C + R`, 2-D with the height known, chapter 5.4.2 and
//!   5.4.3, fault detection and exclusion), and the radio SLAM EKF (Section 4.2) initialised
//!   from the vehicle's GNSS fix (else from the WNLS) and aided by its fixes while it has
//!   them ("mapping mode", Section 9.1).
//!
//! A BTS whose scenario `position_prior` is not `"surveyed"` enters the map unsurveyed, with
//! the database centroid as a coarse prior or with nothing, and is mapped by the map itself
//! (the services' code); its estimate is scored against time and against its 95 % ellipse.
//!
//! The mapper's own GNSS errors enter its observation variance:
//! `sigma^2 = sigma_rho^2 + sigma_gnss_pos^2 + sigma_gnss_clk^2` (the position error projects
//! onto the line of sight with at most its per-axis variance); the scenario's
//! `estimators.pseudorange_sigma_floor_m` is added by the fleet estimators.

use std::collections::BTreeMap;

use cellnav_estimation::ClockModel;
use cellnav_estimation::bts_mapping::{
    BtsPositionEstimate, BtsPositionMapper, PositionMapperConfig, PositionPrior,
};
use cellnav_estimation::fleet::{
    BtsMap, FleetConfig, NavPseudorange, ObserveOutcome, VehicleNavigator,
};
use cellnav_estimation::mapper::MapperObservation;
use cellnav_estimation::wnls::WnlsMode;
use nalgebra::{DMatrix, Vector3};

use crate::error::SimError;
use crate::measurement::{Epoch, SitePrior, TransmitterInfo, TxId, to_array3, to_vector3};
use crate::report::{
    BtsReport, MappingPoint, MethodReport, NavigatorReport, RunReport, TrackPoint,
};
use crate::scenario::{EstimatorConfig, Role, Scenario};
use crate::simulator::Simulator;

struct NavState {
    id: String,
    nav: Option<VehicleNavigator>,
    wnls_track: Vec<TrackPoint>,
    wnls_failed: usize,
    wnls_nees: (f64, usize),
    ekf_track: Vec<TrackPoint>,
    ekf_failed: usize,
    ekf_nees: (f64, usize),
}

/// Scoring of one BTS.
struct BtsScore {
    info: TransmitterInfo,
    clock_sq_err: f64,
    clock_epochs: usize,
    mapper: Option<BtsPositionMapper>,
    track: Vec<MappingPoint>,
    final_estimate: Option<BtsPositionEstimate>,
    unmapped_reason: Option<String>,
}

/// Interval of the mapping track (s).
pub const MAPPING_TRACK_INTERVAL_S: f64 = 10.0;

pub use cellnav_estimation::stats::CHI2_2DOF_95;

/// The fleet settings a scenario asks for.
pub fn fleet_config(e: &EstimatorConfig) -> FleetConfig {
    FleetConfig {
        clock_gate_nis: e.clock_gate_nis,
        pseudorange_sigma_floor_m: e.pseudorange_sigma_floor_m,
        ekf_accel_psd_m2_s3: e.ekf_accel_psd_m2_s3,
        ekf_initial_drift_sigma_mps: e.ekf_initial_drift_sigma_mps,
        wnls_fde_false_alarm: e.wnls_fde_false_alarm,
        ..FleetConfig::default()
    }
}

fn nees_2d(err: &[f64; 2], cov: &DMatrix<f64>) -> Option<f64> {
    let (a, b, c) = (cov[(0, 0)], cov[(0, 1)], cov[(1, 1)]);
    let det = a * c - b * b;
    (det > 0.0)
        .then(|| (c * err[0] * err[0] - 2.0 * b * err[0] * err[1] + a * err[1] * err[1]) / det)
}

fn point(t_s: f64, truth: &Vector3<f64>, est: &Vector3<f64>, cov: &DMatrix<f64>) -> TrackPoint {
    TrackPoint {
        t_s,
        truth_m: to_array3(truth),
        estimate_m: to_array3(est),
        sigma_2d_m: (cov[(0, 0)] + cov[(1, 1)]).max(0.0).sqrt(),
    }
}

/// The clock model the estimators use for a transmitter. A non-reference sector's clock is
/// the site clock plus the discrepancy `eps` of chapter Section 7.2, whose AR(1) driving
/// noise (`var(zeta) = 2 lambda^2` per `reference_period_s`) the two-state OCXO model does
/// not contain. Since `alpha T << 1` (`tau ~ 5000 s`), `eps` acts over seconds to minutes as
/// a random walk of the bias with PSD `2 lambda^2 / T_ref`, which is added to `S_dt`
/// (`h0 += 4 lambda^2 / T_ref`): the "inflate the noise" option of Section 7 (sector-specific
/// bias states are the alternative).
pub fn estimator_clock_model(
    info: &TransmitterInfo,
    scenario: &Scenario,
    site_sectors: usize,
) -> ClockModel {
    let b = &scenario.sector_bias;
    if b.enabled && site_sectors > 1 && info.tx.sector != 0 {
        ClockModel {
            h0: info.clock.h0 + 4.0 * b.lambda_s * b.lambda_s / b.reference_period_s,
            h_minus2: info.clock.h_minus2,
        }
    } else {
        info.clock
    }
}

/// Runs `scenario` and scores it. `progress(done, total)` is called after every epoch.
pub fn run(
    scenario: &Scenario,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<RunReport, SimError> {
    let sim = Simulator::new(scenario)?;
    let mut sectors_per_site: BTreeMap<&str, usize> = BTreeMap::new();
    for info in sim.transmitters() {
        *sectors_per_site.entry(info.tx.site.as_str()).or_default() += 1;
    }
    let total = (scenario.duration_s * scenario.measurement_rate_hz).floor() as usize + 1;
    let config = fleet_config(&scenario.estimators);
    let mut map: BtsMap<TxId> = BtsMap::new(config);
    let mut scores: BTreeMap<TxId, BtsScore> = BTreeMap::new();
    for info in sim.transmitters() {
        let mut info = info.clone();
        let sectors = sectors_per_site
            .get(info.tx.site.as_str())
            .copied()
            .unwrap_or(1);
        info.clock = estimator_clock_model(&info, scenario, sectors);
        let height_m = info.position_m[2];
        let side_mapper = match info.prior {
            SitePrior::Surveyed => {
                map.insert_surveyed(info.tx.clone(), to_vector3(&info.position_m), info.clock);
                let mapper = PositionMapperConfig::new(WnlsMode::Planar { height_m }, info.clock);
                BtsPositionMapper::new(mapper).ok()
            }
            SitePrior::None => {
                map.insert_with_prior(info.tx.clone(), height_m, info.clock, PositionPrior::None);
                None
            }
            SitePrior::Coarse {
                position_m,
                sigma_m,
            } => {
                let prior = PositionPrior::Coarse {
                    position_m: to_vector3(&position_m),
                    sigma_m,
                };
                map.insert_with_prior(info.tx.clone(), height_m, info.clock, prior);
                None
            }
        };
        scores.insert(
            info.tx.clone(),
            BtsScore {
                mapper: side_mapper,
                info,
                clock_sq_err: 0.0,
                clock_epochs: 0,
                track: Vec::new(),
                final_estimate: None,
                unmapped_reason: None,
            },
        );
    }
    let receiver_clocks: BTreeMap<String, ClockModel> = scenario
        .vehicles
        .iter()
        .filter_map(|v| v.clock.model().ok().map(|c| (v.id.clone(), c)))
        .collect();
    let mut navs: Vec<NavState> = scenario
        .vehicles
        .iter()
        .filter(|v| v.role == Role::Navigator)
        .map(|v| NavState {
            id: v.id.clone(),
            nav: receiver_clocks
                .get(&v.id)
                .map(|c| VehicleNavigator::new(*c, config)),
            wnls_track: Vec::new(),
            wnls_failed: 0,
            wnls_nees: (0.0, 0),
            ekf_track: Vec::new(),
            ekf_failed: 0,
            ekf_nees: (0.0, 0),
        })
        .collect();
    let mut epochs = 0usize;
    let mut next_track_s = 0.0;
    for epoch in sim {
        map_epoch(&epoch, &mut map, &mut scores);
        if epoch.t_s + 1e-9 >= next_track_s {
            track_mapping(epoch.t_s, &map, &mut scores);
            next_track_s += MAPPING_TRACK_INTERVAL_S;
        }
        for nav in &mut navs {
            navigate_epoch(&epoch, nav, &map);
        }
        epochs += 1;
        progress(epochs, total.max(epochs));
    }
    let [lat, lon, h] = [
        scenario.origin.lat_deg,
        scenario.origin.lon_deg,
        scenario.origin.height_m,
    ];
    Ok(RunReport {
        scenario: scenario.name.clone(),
        description: scenario.description.clone(),
        duration_s: scenario.duration_s,
        epochs,
        origin_lat_lon_h: [lat, lon, h],
        navigators: navs
            .into_iter()
            .map(|n| NavigatorReport {
                vehicle: n.id,
                methods: vec![
                    MethodReport::summarise("wnls", n.wnls_track, n.wnls_failed, mean(n.wnls_nees)),
                    MethodReport::summarise("ekf", n.ekf_track, n.ekf_failed, mean(n.ekf_nees)),
                ],
            })
            .collect(),
        bts: scores
            .into_iter()
            .map(|(tx, mut b)| {
                b.final_estimate = map.entry(&tx).and_then(|e| e.mapped.clone());
                if b.final_estimate.is_none() {
                    b.unmapped_reason = map.position_mapper(&tx).map(|m| m.reason().to_string());
                }
                bts_report(b)
            })
            .collect(),
        surveyed_wnls_rmse_2d_m: BTreeMap::new(),
        map_complete_s: None,
        wnls_rmse_after_map_complete_m: BTreeMap::new(),
    })
}

/// The first track time at which every unsurveyed BTS of `report` had a mapped position.
fn map_complete_s(report: &RunReport) -> Option<f64> {
    let tracks: Vec<_> = report
        .bts
        .iter()
        .filter(|b| !b.mapping_track.is_empty())
        .collect();
    let n = tracks.first()?.mapping_track.len();
    (0..n)
        .find(|&i| {
            tracks.iter().all(|b| {
                b.mapping_track
                    .get(i)
                    .is_some_and(|p| p.error_2d_m.is_some())
            })
        })
        .map(|i| tracks[0].mapping_track[i].t_s)
}

fn wnls_rmse_from(report: &RunReport, vehicle: &str, from_s: f64) -> Option<f64> {
    let nav = report.navigators.iter().find(|n| n.vehicle == vehicle)?;
    let m = nav.methods.iter().find(|m| m.method == "wnls")?;
    let errs: Vec<f64> = m
        .track
        .iter()
        .filter(|p| p.t_s >= from_s)
        .map(|p| {
            (p.estimate_m[0] - p.truth_m[0]).powi(2) + (p.estimate_m[1] - p.truth_m[1]).powi(2)
        })
        .collect();
    (!errs.is_empty()).then(|| (errs.iter().sum::<f64>() / errs.len() as f64).sqrt())
}

/// `scenario` with every BTS surveyed, when some are not.
pub fn surveyed_twin(scenario: &Scenario) -> Option<Scenario> {
    use crate::scenario::bts::{KnowledgeName, PositionKnowledge};
    let surveyed = PositionKnowledge::Named(KnowledgeName::Surveyed);
    if scenario.bts.iter().all(|b| b.position_prior == surveyed) {
        return None;
    }
    let mut twin = scenario.clone();
    for b in &mut twin.bts {
        b.position_prior = surveyed;
    }
    Some(twin)
}

/// [`run`], and when some BTS are unsurveyed the same scenario again with every BTS
/// surveyed, whose navigator WNLS RMSEs go into [`RunReport::surveyed_wnls_rmse_2d_m`].
pub fn run_compared(
    scenario: &Scenario,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<RunReport, SimError> {
    let mut report = run(scenario, progress)?;
    if let Some(twin) = surveyed_twin(scenario) {
        let reference = run(&twin, progress)?;
        report.map_complete_s = map_complete_s(&report);
        if let Some(from_s) = report.map_complete_s {
            for nav in &report.navigators {
                if let (Some(a), Some(b)) = (
                    wnls_rmse_from(&report, &nav.vehicle, from_s),
                    wnls_rmse_from(&reference, &nav.vehicle, from_s),
                ) {
                    report
                        .wnls_rmse_after_map_complete_m
                        .insert(nav.vehicle.clone(), [a, b]);
                }
            }
        }
        for nav in reference.navigators {
            if let Some(m) = nav.methods.iter().find(|m| m.method == "wnls") {
                report
                    .surveyed_wnls_rmse_2d_m
                    .insert(nav.vehicle.clone(), m.rmse_2d_m);
            }
        }
    }
    Ok(report)
}

/// Horizontal NEES of `estimate` against `truth`.
pub fn mapped_nees_2d(estimate: &BtsPositionEstimate, truth: &Vector3<f64>) -> Option<f64> {
    let e = estimate.position_m - truth;
    nees_2d(&[e.x, e.y], &estimate.position_covariance)
}

/// Semi-major axis of the 95 % horizontal ellipse of `cov` (m).
pub fn ellipse_95_major_m(cov: &DMatrix<f64>) -> f64 {
    let h = cov.view((0, 0), (2, 2)).into_owned();
    (CHI2_2DOF_95 * h.symmetric_eigenvalues().max().max(0.0)).sqrt()
}

fn track_mapping(t_s: f64, map: &BtsMap<TxId>, scores: &mut BTreeMap<TxId, BtsScore>) {
    for (tx, score) in scores.iter_mut() {
        let Some(entry) = map.entry(tx).filter(|e| !e.surveyed) else {
            continue;
        };
        let truth = to_vector3(&score.info.position_m);
        let m = entry.mapped.as_ref();
        score.track.push(MappingPoint {
            t_s,
            error_2d_m: m.map(|m| (m.position_m - truth).xy().norm()),
            ellipse_95_major_m: m.map(|m| ellipse_95_major_m(&m.position_covariance)),
        });
    }
}

fn mean((sum, n): (f64, usize)) -> Option<f64> {
    (n > 0).then(|| sum / n as f64)
}

fn bts_report(b: BtsScore) -> BtsReport {
    let truth = to_vector3(&b.info.position_m);
    let (mapped, prior) = match b.info.prior {
        SitePrior::Surveyed => (
            b.mapper.as_ref().and_then(|m| m.estimate().ok()),
            "surveyed",
        ),
        SitePrior::None => (b.final_estimate, "none"),
        SitePrior::Coarse { .. } => (b.final_estimate, "database"),
    };
    BtsReport {
        prior: prior.to_owned(),
        inside_95_ellipse: mapped
            .as_ref()
            .and_then(|e| mapped_nees_2d(e, &truth))
            .map(|n| n <= CHI2_2DOF_95),
        mapping_track: b.track,
        unmapped_reason: b.unmapped_reason,
        tx: b.info.tx.to_string(),
        system: b.info.system.to_string(),
        position_m: b.info.position_m,
        clock_bias_rmse_m: (b.clock_epochs > 0)
            .then(|| (b.clock_sq_err / b.clock_epochs as f64).sqrt()),
        clock_epochs: b.clock_epochs,
        mapped_position_m: mapped.as_ref().map(|e| to_array3(&e.position_m)),
        mapped_position_error_m: mapped.as_ref().map(|e| (e.position_m - truth).norm()),
        mapped_position_sigma_m: mapped.map(|e| e.position_covariance.trace().max(0.0).sqrt()),
    }
}

/// Mapper side of one epoch: observations into the map's clock filters and into the
/// position mappers; clock errors scored once per BTS and epoch.
fn map_epoch(epoch: &Epoch, map: &mut BtsMap<TxId>, scores: &mut BTreeMap<TxId, BtsScore>) {
    let mut updated: Vec<&TxId> = Vec::new();
    for v in epoch.vehicles.iter().filter(|v| v.role == Role::Mapper) {
        let Some(fix) = &v.gnss else { continue };
        for pr in &v.pseudoranges {
            let obs = MapperObservation {
                mapper_position_m: to_vector3(&fix.position_m),
                mapper_clock_bias_m: fix.clock_bias_m,
                pseudorange_m: pr.pseudorange_m,
                noise_variance_m2: pr.sigma_m.powi(2)
                    + fix.position_sigma_m.powi(2)
                    + fix.clock_sigma_m.powi(2),
            };
            if let Some(m) = scores.get_mut(&pr.tx).and_then(|s| s.mapper.as_mut()) {
                // The same variance the map uses (with its floor); a rejected observation
                // (non-finite) is simply not mapped.
                let mut floored = obs;
                floored.noise_variance_m2 += map.config().pseudorange_sigma_floor_m.powi(2);
                let _ = m.add_from(&v.vehicle, epoch.time, floored);
            }
            if matches!(
                map.observe(&pr.tx, epoch.time, &v.vehicle, obs),
                ObserveOutcome::Updated | ObserveOutcome::Started | ObserveOutcome::Restarted
            ) && !updated.contains(&&pr.tx)
            {
                updated.push(&pr.tx);
            }
        }
    }
    for tx in updated {
        if let (Some(est), Some(truth), Some(score)) = (
            map.clock_at(tx, epoch.time),
            epoch.transmitter(tx),
            scores.get_mut(tx),
        ) {
            score.clock_sq_err += (est.clock_bias_m - truth.clock_bias_m).powi(2);
            score.clock_epochs += 1;
        }
    }
}

fn navigate_epoch(epoch: &Epoch, nav: &mut NavState, map: &BtsMap<TxId>) {
    let Some(v) = epoch.vehicle(&nav.id) else {
        return;
    };
    let Some(estimators) = &mut nav.nav else {
        return;
    };
    let truth = v.truth.position_vec();
    let prs: Vec<NavPseudorange<TxId>> = v
        .pseudoranges
        .iter()
        .map(|pr| NavPseudorange {
            key: pr.tx.clone(),
            pseudorange_m: pr.pseudorange_m,
            sigma_m: pr.sigma_m,
        })
        .collect();
    let gnss = v
        .gnss
        .as_ref()
        .map(|f| (to_vector3(&f.position_m), f.position_sigma_m));
    let out = estimators.process(epoch.time, truth.z, &prs, map, gnss);
    match out.wnls {
        Some(Ok(sol)) => {
            let e = sol.position_m - truth;
            if let Some(n) = nees_2d(&[e.x, e.y], &sol.covariance) {
                nav.wnls_nees.0 += n;
                nav.wnls_nees.1 += 1;
            }
            nav.wnls_track
                .push(point(epoch.t_s, &truth, &sol.position_m, &sol.covariance));
        }
        _ => nav.wnls_failed += 1,
    }
    match out.ekf {
        Some(Ok(sol)) => {
            let e = sol.position_m - truth;
            if let Some(n) = nees_2d(&[e.x, e.y], &sol.position_covariance) {
                nav.ekf_nees.0 += n;
                nav.ekf_nees.1 += 1;
            }
            nav.ekf_track.push(point(
                epoch.t_s,
                &truth,
                &sol.position_m,
                &sol.position_covariance,
            ));
        }
        _ => nav.ekf_failed += 1,
    }
}
