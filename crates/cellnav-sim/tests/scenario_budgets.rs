//! Accuracy budgets of the shipped scenarios through the offline estimator pipeline.
//!
//! Two checks per navigator and method:
//! - an absolute budget (`MAX_..._RMSE_2D_M`), justified below from the scenario's geometry
//!   and noise;
//! - for the WNLS, whose model matches the simulated errors once the multipath floor is set,
//!   self-consistency: the RMSE may exceed the RMS of the solver's own predicted horizontal
//!   sigma (geometry times noise, `sqrt(tr P_xy)`) by at most 50 %, and the mean horizontal
//!   NEES lies in [0.5, 4] (2 when consistent).
//!
//! Every BTS clock that the mappers estimate must also stay within `MAX_CLOCK_RMSE_M`.

use std::path::PathBuf;

use cellnav_sim::report::{MethodReport, RunReport};
use cellnav_sim::{Scenario, offline};

fn run(file: &str) -> RunReport {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios")
        .join(file);
    let text = std::fs::read_to_string(&path).expect("shipped scenario");
    let scenario = Scenario::from_toml_str(&text, file).expect("valid scenario");
    offline::run(&scenario, &mut |_, _| {}).expect("runs")
}

fn method<'a>(report: &'a RunReport, vehicle: &str, name: &str) -> &'a MethodReport {
    report
        .navigators
        .iter()
        .find(|n| n.vehicle == vehicle)
        .and_then(|n| n.methods.iter().find(|m| m.method == name))
        .expect("navigator and method present")
}

fn check(report: &RunReport, vehicle: &str, name: &str, budget_m: f64, self_consistent: bool) {
    let m = method(report, vehicle, name);
    let label = format!("{} {vehicle} {name}", report.scenario);
    assert!(
        m.solved_epochs > 0 && m.failed_epochs * 20 <= m.solved_epochs,
        "{label}: {} failed",
        m.failed_epochs
    );
    assert!(
        m.rmse_2d_m <= budget_m,
        "{label}: 2-D RMSE {:.2} m over the {budget_m} m budget",
        m.rmse_2d_m
    );
    if self_consistent {
        let predicted = (m.track.iter().map(|p| p.sigma_2d_m.powi(2)).sum::<f64>()
            / m.track.len() as f64)
            .sqrt();
        assert!(
            m.rmse_2d_m <= 1.5 * predicted,
            "{label}: RMSE {:.2} m vs predicted {predicted:.2} m",
            m.rmse_2d_m
        );
        let nees = m.mean_nees_2d.expect("NEES computed");
        assert!((0.5..=4.0).contains(&nees), "{label}: mean NEES {nees:.2}");
    }
}

/// A BTS clock mapped by WLS from mappers with 1 m GNSS position and clock errors and
/// sub-metre ranging noise has a standard deviation of about sqrt(1 + 1 + sigma^2) / sqrt(M)
/// ~ 1-1.5 m; multipath floors add about as much again. 4 m leaves margin for sectors heard
/// only at low C/N0.
const MAX_CLOCK_RMSE_M: f64 = 4.0;

fn check_clocks(report: &RunReport) {
    // The budget is that of a clock estimated at a surveyed position; a mapped tower's clock
    // is estimated jointly with its position and errs with it (the unknown towers'
    // consistency is `tests/unknown_towers.rs`'s).
    for b in report.bts.iter().filter(|b| b.prior == "surveyed") {
        if let Some(rmse) = b.clock_bias_rmse_m {
            assert!(
                rmse <= MAX_CLOCK_RMSE_M,
                "{} {}: clock RMSE {rmse:.2} m",
                report.scenario,
                b.tx
            );
        }
    }
    assert!(report.bts.iter().any(|b| b.clock_bias_rmse_m.is_some()));
    // A position the mapping reports must be consistent with its own covariance (the
    // observability check refuses the others).
    for b in &report.bts {
        if let (Some(err), Some(sigma)) = (b.mapped_position_error_m, b.mapped_position_sigma_m) {
            assert!(
                err <= 3.0 * sigma,
                "{} {}: mapped {err:.1} m off, sigma {sigma:.1} m",
                report.scenario,
                b.tx
            );
        }
    }
}

/// 5.4.2: three CDMA BTS around a ~1.4 km loop (HDOP ~1.2), CDMA pilot ranging with
/// B = 0.5 Hz at 48-53 dB-Hz (eq. 17: ~0.5 m), mapper clock estimates of ~1.2 m sigma:
/// expected horizontal RMSE ~ 1.2 * 1.3 = 1.6 m at worst; budget 2 m. The EKF (mapping mode
/// for 30 s, then radio SLAM on three transmitters, each clock a free state) drifts with the
/// clock-drift uncertainty it learnt: ~0.01 m/s over 270 s is ~3 m; budget 5 m.
#[test]
fn cdma_ground_5_4_2() {
    const MAX_WNLS_RMSE_2D_M: f64 = 2.0;
    const MAX_EKF_RMSE_2D_M: f64 = 5.0;
    let r = run("cdma_ground_5_4_2.toml");
    check(&r, "navigator", "wnls", MAX_WNLS_RMSE_2D_M, true);
    check(&r, "navigator", "ekf", MAX_EKF_RMSE_2D_M, false);
    check_clocks(&r);
    // One stationary mapper cannot determine BTS positions (Section 4): never reported.
    assert!(r.bts.iter().all(|b| b.mapped_position_m.is_none()));
}

/// 5.4.3: four CDMA BTS, a mobile mapper UAV; same noise as 5.4.2 with one more tower
/// (HDOP ~1): budget 2 m for WNLS, 5 m for the EKF.
#[test]
fn cdma_uav_5_4_3() {
    let r = run("cdma_uav_5_4_3.toml");
    check(&r, "navigator-uav", "wnls", 2.0, true);
    check(&r, "navigator-uav", "ekf", 5.0, false);
    check_clocks(&r);
}

/// 6.4.2: six eNodeBs (HDOP ~0.8) but 2.5 m of persistent multipath (20 s correlation) and
/// 1 % NLOS outliers, which FDE and the 3.2 m floor absorb: expected RMSE ~0.8 * 3.2 = 2.6 m,
/// budget 6 m. The EKF's errors are correlated by the multipath: budget 15 m.
#[test]
fn lte_ground_6_4_2() {
    let r = run("lte_ground_6_4_2.toml");
    check(&r, "car", "wnls", 6.0, true);
    check(&r, "car", "ekf", 15.0, false);
    check_clocks(&r);
}

/// 6.4.3: three eNodeBs, SSS timing (W = 930 kHz, B = 0.001 Hz: eq. 41 gives decimetres),
/// no multipath at altitude; the mapper clocks dominate (~1 m) with HDOP ~1.3: budget 1.5 m
/// (WNLS) and 4 m (EKF, as 5.4.2).
#[test]
fn lte_uav_6_4_3() {
    let r = run("lte_uav_6_4_3.toml");
    check(&r, "uav", "wnls", 1.5, true);
    check(&r, "uav", "ekf", 4.0, false);
    check_clocks(&r);
}

/// The demo fleet: 18 surveyed sectors around both navigators and two unknown towers mapped
/// during the run, two mappers, multipath with a 2 m
/// floor and sector biases (handled by the sector clock inflation of
/// `offline::estimator_clock_model`): budget 4 m for WNLS, 10 m (car) and 4 m (UAV) for the
/// EKF.
#[test]
fn demo_fleet() {
    let r = run("demo.toml");
    check(&r, "car", "wnls", 4.0, true);
    check(&r, "uav", "wnls", 4.0, true);
    check(&r, "car", "ekf", 10.0, false);
    check(&r, "uav", "ekf", 4.0, false);
    check_clocks(&r);
}
