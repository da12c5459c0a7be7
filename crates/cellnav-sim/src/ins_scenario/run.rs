//! The three navigation solutions of chapter Table 7 over one INS scenario, their metrics over
//! the GPS outage, the filter's consistency (NEES) and the towers' final estimates against
//! their 95 % ellipses (Figure 65(d)).
//!
//! - **INS only**: the strapdown mechanization of the measured IMU, started from the true state
//!   at the GPS cutoff, never corrected: what an unaided INS does over the outage.
//! - **GPS-aided INS**: the tightly coupled EKF of Section 9.1 with GPS pseudoranges only;
//!   after the cutoff it coasts on its last bias estimates (the chapter's "INS only after GPS
//!   cutoff" curve of Figure 66).
//! - **Cellular-aided INS**: the same EKF with the towers in its state, GPS and cellular
//!   pseudoranges in mapping mode, then radio SLAM mode.

use cellnav_estimation::ins::ekf::{GnssPseudorange, InitialSigmas, InsEkf, InsEkfConfig};
use cellnav_estimation::ins::mechanization::{NavState, mechanize};
use cellnav_geo::{EnuFrame, ecef_to_geodetic};
use cellnav_gnss::{GpsEphemeris, KlobucharCoefficients, geometric_range, select_ephemeris};
use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};
use serde::Serialize;

use super::ResolvedIns;
use super::generate::{GpsObservation, InsRunData, at, generate_run};
use crate::error::SimError;

/// Speed of light (m/s), IS-GPS-200.
const SPEED_OF_LIGHT_M_S: f64 = 299_792_458.0;
use cellnav_estimation::stats::CHI2_2DOF_95;

/// Errors of one solution over the outage `[gnss_cutoff_s, duration_s]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct InsMetrics {
    /// North-east RMSE (m).
    pub rmse_2d_m: f64,
    /// 3-D RMSE (m).
    pub rmse_3d_m: f64,
    /// 3-D error at the end of the run (m).
    pub final_3d_m: f64,
    /// Largest 3-D error (m).
    pub max_3d_m: f64,
}

/// One point of a track (NED from the scenario origin, m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TrackPoint {
    /// Time from the start (s).
    pub t_s: f64,
    /// True position.
    pub truth_ned_m: [f64; 3],
    /// Estimated position.
    pub estimate_ned_m: [f64; 3],
    /// The filter's 1-sigma per NED axis (0 for the unaided INS).
    pub sigma_ned_m: [f64; 3],
}

/// One of the three solutions.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct InsSolution {
    /// "INS only", "GPS-aided INS" or "Cellular-aided INS".
    pub name: &'static str,
    /// Mean over the Monte Carlo runs of each metric.
    pub metrics: InsMetrics,
    /// Each run's metrics.
    pub per_run: Vec<InsMetrics>,
    /// The first run's track at the cellular rate (from the cutoff on for the INS only).
    pub track: Vec<TrackPoint>,
}

/// A tower's final estimate in the cellular-aided INS (first run), Figure 65(d).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TowerEstimate {
    /// Tower id.
    pub id: String,
    /// True position (NED, m).
    pub truth_ned_m: [f64; 3],
    /// Prior (survey) position (NED, m).
    pub prior_ned_m: [f64; 3],
    /// Final estimate (NED, m).
    pub estimate_ned_m: [f64; 3],
    /// Horizontal (north, east) covariance of the estimate (m^2), row-major.
    pub horizontal_cov_m2: [f64; 4],
    /// `e' P^-1 e` of the horizontal error.
    pub horizontal_chi2: f64,
    /// Whether the truth lies inside the 95 % ellipse.
    pub inside_95: bool,
    /// Final clock bias error `c dt_s` (m).
    pub clock_error_m: f64,
}

/// The result of [`run_ins_scenario`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct InsReport {
    /// Scenario name.
    pub name: String,
    /// Monte Carlo runs.
    pub runs: usize,
    /// GPS cutoff (s) and run length (s).
    pub gnss_cutoff_s: f64,
    /// Run length (s).
    pub duration_s: f64,
    /// INS only, GPS-aided INS, cellular-aided INS.
    pub solutions: Vec<InsSolution>,
    /// Towers of the first run.
    pub towers: Vec<TowerEstimate>,
    /// Fraction of all runs' final tower estimates inside their 95 % horizontal ellipse.
    pub towers_inside_95_fraction: f64,
    /// Mean position NEES of the cellular-aided INS over all epochs and runs (3 if consistent).
    pub nees_mean: f64,
    /// Fraction of epochs whose run-averaged position NEES lies in the two-sided 95 %
    /// chi-square interval for `3 runs` degrees of freedom divided by `runs`.
    pub nees_inside_95_fraction: f64,
}

/// Runs every Monte Carlo run of `scenario`; `progress(done, total)` is called after each run.
pub fn run_ins_scenario(
    scenario: &ResolvedIns,
    ephemerides: &[GpsEphemeris],
    klobuchar: Option<KlobucharCoefficients>,
    mut progress: impl FnMut(usize, usize),
) -> Result<InsReport, SimError> {
    let s = &scenario.scenario;
    let ned = Ned::new(EnuFrame::new(scenario.origin));
    let runs = s.monte_carlo_runs;
    let mut per_run: [Vec<InsMetrics>; 3] = Default::default();
    let mut tracks: [Vec<TrackPoint>; 3] = Default::default();
    let mut towers = Vec::new();
    let (mut inside, mut tower_count) = (0usize, 0usize);
    let mut nees_sum: Vec<f64> = Vec::new();
    for run in 0..runs {
        let data = generate_run(scenario, ephemerides, klobuchar, run)?;
        let ins_only = unaided(scenario, &data, &ned)?;
        let (gps_aided, _, _) = filter(scenario, &data, ephemerides, klobuchar, false, &ned)?;
        let (cell_aided, ekf, nees) = filter(scenario, &data, ephemerides, klobuchar, true, &ned)?;
        if nees_sum.is_empty() {
            nees_sum = vec![0.0; nees.len()];
        }
        for (a, b) in nees_sum.iter_mut().zip(&nees) {
            *a += b;
        }
        for (k, track) in [ins_only, gps_aided, cell_aided].into_iter().enumerate() {
            per_run[k].push(metrics(&track, s.gnss_cutoff_s));
            if run == 0 {
                tracks[k] = track;
            }
        }
        let to_ne = ned.north_east();
        for (i, t) in s.towers.iter().enumerate() {
            let (Some((p, clk)), Some(cov)) = (ekf.tower(&t.id), ekf.tower_position_cov_m2(&t.id))
            else {
                continue;
            };
            let truth = scenario.towers_ecef_m[i];
            let e = to_ne * (truth - p);
            let c: Matrix2<f64> = to_ne * cov * to_ne.transpose();
            let chi2 = c
                .try_inverse()
                .map_or(f64::INFINITY, |ci| (e.transpose() * ci * e)[0]);
            tower_count += 1;
            inside += usize::from(chi2 <= CHI2_2DOF_95);
            if run == 0 {
                towers.push(TowerEstimate {
                    id: t.id.clone(),
                    truth_ned_m: ned.position(&truth),
                    prior_ned_m: ned.position(&data.tower_priors[i].position_ecef_m),
                    estimate_ned_m: ned.position(&p),
                    horizontal_cov_m2: [c[(0, 0)], c[(0, 1)], c[(1, 0)], c[(1, 1)]],
                    horizontal_chi2: chi2,
                    inside_95: chi2 <= CHI2_2DOF_95,
                    clock_error_m: clk[0] - data.tower_clocks_end[i][0],
                });
            }
        }
        progress(run + 1, runs);
    }
    let names = ["INS only", "GPS-aided INS", "Cellular-aided INS"];
    let solutions = (0..3)
        .map(|k| InsSolution {
            name: names[k],
            metrics: mean_metrics(&per_run[k]),
            per_run: per_run[k].clone(),
            track: std::mem::take(&mut tracks[k]),
        })
        .collect();
    let avg: Vec<f64> = nees_sum.iter().map(|v| v / runs as f64).collect();
    let (lo, hi) = chi2_interval_95(3 * runs);
    let nees_inside = avg
        .iter()
        .filter(|&&v| v * runs as f64 >= lo && v * runs as f64 <= hi)
        .count();
    Ok(InsReport {
        name: s.name.clone(),
        runs,
        gnss_cutoff_s: s.gnss_cutoff_s,
        duration_s: s.duration_s,
        solutions,
        towers,
        towers_inside_95_fraction: inside as f64 / tower_count.max(1) as f64,
        nees_mean: avg.iter().sum::<f64>() / avg.len().max(1) as f64,
        nees_inside_95_fraction: nees_inside as f64 / avg.len().max(1) as f64,
    })
}

type Matrix2x3 = nalgebra::Matrix2x3<f64>;

/// The unaided mechanization from the true state at the cutoff.
fn unaided(
    scenario: &ResolvedIns,
    data: &InsRunData,
    ned: &Ned,
) -> Result<Vec<TrackPoint>, SimError> {
    let k0 = (scenario.scenario.gnss_cutoff_s / data.dt_s).round() as usize;
    let mut nav: NavState = data.truth[k0];
    let mut track = Vec::new();
    for k in k0..data.imu.len() {
        nav = mechanize(&nav, &data.imu[k], data.dt_s).map_err(|e| invalid("imu", &e))?;
        if (k + 1) % scenario.cellular_every == 0 {
            track.push(point(data, k + 1, &nav.position_ecef_m, None, ned));
        }
    }
    Ok(track)
}

/// The EKF with GPS (and, if `cellular`, the towers); returns the track, the final filter and
/// the position NEES at every track point.
fn filter(
    scenario: &ResolvedIns,
    data: &InsRunData,
    ephemerides: &[GpsEphemeris],
    klobuchar: Option<KlobucharCoefficients>,
    cellular: bool,
    ned: &Ned,
) -> Result<(Vec<TrackPoint>, InsEkf, Vec<f64>), SimError> {
    let s = &scenario.scenario;
    let f = &s.filter;
    let config = InsEkfConfig {
        imu: s.imu.grade.model(),
        receiver_clock: s.receiver.clock.model(),
        gnss_timeout_s: f.gnss_timeout_s,
    };
    let sigmas = InitialSigmas {
        position_m: f.position_sigma_m,
        velocity_mps: f.velocity_sigma_mps,
        attitude_rad: f.attitude_sigma_deg.to_radians(),
        clock: [f.clock_bias_sigma_m, f.clock_drift_sigma_mps],
    };
    let mut ekf = InsEkf::new(config, data.initial_nav, Vector2::zeros(), &sigmas)
        .map_err(|e| invalid("filter", &e))?;
    if cellular {
        for p in &data.tower_priors {
            ekf.add_tower(p.clone())
                .map_err(|e| invalid("towers", &e))?;
        }
    }
    let (mut gi, mut ci) = (0, 0);
    let (mut track, mut nees) = (Vec::new(), Vec::new());
    for k in 0..data.imu.len() {
        ekf.predict(&data.imu[k], data.dt_s)
            .map_err(|e| invalid("filter predict", &e))?;
        let step = k + 1;
        if data
            .gps
            .get(gi)
            .is_some_and(|(at_step, _)| *at_step == step)
        {
            let t_s = step as f64 * data.dt_s;
            let meas = gnss_measurements(
                scenario,
                &data.gps[gi].1,
                &ekf.nav_state().position_ecef_m,
                t_s,
                ephemerides,
                klobuchar,
            )?;
            ekf.update_gnss(&meas)
                .map_err(|e| invalid("filter GPS update", &e))?;
            gi += 1;
        }
        if data
            .cellular
            .get(ci)
            .is_some_and(|(at_step, _)| *at_step == step)
        {
            if cellular {
                ekf.update_cellular(&data.cellular[ci].1)
                    .map_err(|e| invalid("filter cellular update", &e))?;
            }
            ci += 1;
        }
        if step % scenario.cellular_every == 0 {
            let p = ekf.nav_state().position_ecef_m;
            let cov = ekf.position_cov_m2();
            let e = data.truth[step].position_ecef_m - p;
            nees.push(
                cov.try_inverse()
                    .map_or(f64::INFINITY, |ci| (e.transpose() * ci * e)[0]),
            );
            track.push(point(data, step, &p, Some(&cov), ned));
        }
    }
    Ok((track, ekf, nees))
}

/// The EKF's GPS measurements: the satellite at transmission seen from the current estimate,
/// its clock, and the pseudorange with the broadcast ionosphere and the troposphere removed.
fn gnss_measurements(
    scenario: &ResolvedIns,
    obs: &[GpsObservation],
    estimate_ecef_m: &Vector3<f64>,
    t_s: f64,
    ephemerides: &[GpsEphemeris],
    klobuchar: Option<KlobucharCoefficients>,
) -> Result<Vec<GnssPseudorange>, SimError> {
    let t_rx = at(scenario.start, t_s)?;
    let g = ecef_to_geodetic(estimate_ecef_m).map_err(|e| invalid("filter position", &e))?;
    let frame = EnuFrame::new(g);
    obs.iter()
        .map(|o| {
            let eph = select_ephemeris(ephemerides, o.prn, t_rx)
                .map_err(|e| invalid("gnss.ephemeris", &e))?;
            let geom = geometric_range(eph, estimate_ecef_m, t_rx)
                .map_err(|e| invalid("gnss.ephemeris", &e))?;
            let (az, el) = cellnav_gnss::range::azimuth_elevation(&frame, &geom.satellite_ecef_m);
            let iono = klobuchar.map_or(0.0, |k| {
                cellnav_gnss::atmosphere::klobuchar_delay_m(&k, &g, az, el, t_rx)
            });
            let tropo = cellnav_gnss::atmosphere::tropo_simple_delay_m(g.height_m, el);
            let clock = eph
                .clock_correction(geom.transmit_time)
                .map_err(|e| invalid("gnss.ephemeris", &e))?;
            Ok(GnssPseudorange {
                satellite_ecef_m: geom.satellite_ecef_m,
                satellite_clock_m: SPEED_OF_LIGHT_M_S * clock.l1_s(),
                pseudorange_m: o.pseudorange_m - iono - tropo,
                sigma_m: o.sigma_m,
            })
        })
        .collect()
}

fn point(
    data: &InsRunData,
    step: usize,
    p: &Vector3<f64>,
    cov: Option<&Matrix3<f64>>,
    ned: &Ned,
) -> TrackPoint {
    TrackPoint {
        t_s: step as f64 * data.dt_s,
        truth_ned_m: ned.position(&data.truth[step].position_ecef_m),
        estimate_ned_m: ned.position(p),
        sigma_ned_m: cov.map_or([0.0; 3], |c| ned.sigmas(c)),
    }
}

/// ECEF to the scenario's NED frame.
pub(crate) struct Ned {
    frame: EnuFrame,
    /// ECEF -> NED rotation.
    r: Matrix3<f64>,
}

impl Ned {
    fn new(frame: EnuFrame) -> Self {
        let enu_to_ned = Matrix3::new(0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0);
        let r = enu_to_ned * frame.rotation();
        Self { frame, r }
    }

    fn position(&self, p: &Vector3<f64>) -> [f64; 3] {
        let e = self.frame.ecef_to_enu(p);
        [e.y, e.x, -e.z]
    }

    /// Per-axis NED sigma of an ECEF covariance.
    fn sigmas(&self, c: &Matrix3<f64>) -> [f64; 3] {
        let p = self.r * c * self.r.transpose();
        [p[(0, 0)].sqrt(), p[(1, 1)].sqrt(), p[(2, 2)].sqrt()]
    }

    /// The north-east rows of the rotation.
    fn north_east(&self) -> Matrix2x3 {
        Matrix2x3::from_rows(&[self.r.row(0), self.r.row(1)])
    }
}

/// Table 7's metrics over the points at or after the cutoff.
fn metrics(track: &[TrackPoint], cutoff_s: f64) -> InsMetrics {
    let errs: Vec<(f64, f64)> = track
        .iter()
        .filter(|p| p.t_s >= cutoff_s - 1e-9)
        .map(|p| {
            let d: Vec<f64> = (0..3)
                .map(|i| p.estimate_ned_m[i] - p.truth_ned_m[i])
                .collect();
            (
                d[0] * d[0] + d[1] * d[1],
                d[0] * d[0] + d[1] * d[1] + d[2] * d[2],
            )
        })
        .collect();
    let n = errs.len().max(1) as f64;
    InsMetrics {
        rmse_2d_m: (errs.iter().map(|e| e.0).sum::<f64>() / n).sqrt(),
        rmse_3d_m: (errs.iter().map(|e| e.1).sum::<f64>() / n).sqrt(),
        final_3d_m: errs.last().map_or(f64::NAN, |e| e.1.sqrt()),
        max_3d_m: errs.iter().map(|e| e.1.sqrt()).fold(0.0, f64::max),
    }
}

fn mean_metrics(m: &[InsMetrics]) -> InsMetrics {
    let n = m.len().max(1) as f64;
    let avg = |f: fn(&InsMetrics) -> f64| m.iter().map(f).sum::<f64>() / n;
    InsMetrics {
        rmse_2d_m: avg(|x| x.rmse_2d_m),
        rmse_3d_m: avg(|x| x.rmse_3d_m),
        final_3d_m: avg(|x| x.final_3d_m),
        max_3d_m: avg(|x| x.max_3d_m),
    }
}

/// Two-sided 95 % interval of a chi-square variable with `dof` degrees of freedom
/// (Wilson-Hilferty approximation, accurate to ~1 % for dof >= 3).
fn chi2_interval_95(dof: usize) -> (f64, f64) {
    let k = dof as f64;
    let q = |z: f64| k * (1.0 - 2.0 / (9.0 * k) + z * (2.0 / (9.0 * k)).sqrt()).powi(3);
    (q(-1.959_964), q(1.959_964))
}

fn invalid(field: &str, e: &dyn std::fmt::Display) -> SimError {
    SimError::Invalid {
        file: String::new(),
        field: field.to_owned(),
        reason: e.to_string(),
    }
}
