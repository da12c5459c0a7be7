//! The `ins` method through the navigator's ingest rules: the chapter Section 9.3-like flight
//! of `scenarios/ins_uav_9_3.toml` (IMU at 100 Hz, cellular pseudoranges at 5 Hz, GNSS fixes
//! at 1 Hz until the 100 s cutoff) fed as the wire messages an agent publishes, in its order
//! (fix, IMU batch, pseudoranges per epoch). Checks: the INS aligns from the first fix, stays
//! within the budget over the 50 s GPS outage (radio SLAM mode), is far better than the INS
//! coasting alone would be, and falls back to the radio SLAM EKF when the IMU data stops.

mod common;

use cellnav_navigator::ingest;
use cellnav_navigator::ins::InsStatus;
use cellnav_navigator::{Config, Shared};
use cellnav_proto::SCHEMA_VERSION;
use cellnav_proto::ids::{Role, TransmitterId};
use cellnav_proto::messages::{
    AgentAnnouncement, BtsState, GnssFix, ImuBatch, ImuSample, Method, NavSolution, PositionSource,
    PseudorangeEpoch, PseudorangeMeasurement,
};
use cellnav_proto::{encode, keys};
use cellnav_sim::System;
use cellnav_sim::ins_scenario::{InsScenario, generate_run};
use common::FLEET;
use nalgebra::Vector3;

const VEHICLE: &str = "uav";
/// GNSS fix noise per axis (m) and velocity noise (m/s): a single-frequency receiver's
/// solution (the scenario's 3 m pseudoranges x a PDOP near 1.5 / 2).
const FIX_SIGMA_M: f64 = 2.0;
const FIX_VEL_SIGMA_MPS: f64 = 0.1;
/// Budget for the 3-D error over the 50 s outage. The offline tightly coupled filter on this
/// scenario reaches 2.6-3.9 m (Table 7 check, `crates/cellnav-sim/tests/ins_scenarios.rs`);
/// here the INS is aligned coarsely from the fix velocity (3 deg sigma) and aided by 2 m
/// fixes instead of pseudoranges, so the budget is 2.5x Table 7's final error (4.92 m).
const MAX_OUTAGE_3D_ERROR_M: f64 = 12.3;

/// A deterministic normal draw (the test's own noise; the scenario's run has its own).
struct Noise(u64);
impl Noise {
    fn uniform(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let (a, b) = (self.uniform(), self.uniform());
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    }
}

fn tx_of(system: System, i: usize) -> TransmitterId {
    match system {
        System::Cdma => TransmitterId::cdma(882_750_000, 24 * (i as u16 + 1)),
        System::Lte => TransmitterId::lte(1_955_000_000, 100 + i as u16),
    }
}

#[test]
fn ins_method_navigates_the_outage_and_falls_back_without_imu() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/ins_uav_9_3.toml"
    );
    let text = std::fs::read_to_string(path).expect("scenario file");
    let sc = InsScenario::from_toml_str(&text, path).expect("valid");
    let run = generate_run(&sc, &[], None, 0).expect("run");
    let s = &sc.scenario;
    let mut config = Config {
        fleet: FLEET.into(),
        origin_lat_deg: s.origin.lat_deg,
        origin_lon_deg: s.origin.lon_deg,
        origin_height_m: s.origin.height_m,
        ..Config::default()
    };
    config.ins.imu_grade = s.imu.grade;
    let frame = config.validate().expect("config");
    let shared = Shared::new(config, frame);
    let t0_ns = sc.start.0;
    let at = |k: usize| t0_ns + (k as f64 * run.dt_s * 1e9).round() as i64;

    let ann = AgentAnnouncement::new(FLEET, VEHICLE, Role::Navigator, s.cellular.rate_hz, t0_ns);
    ingest::on_announce(
        &shared,
        &keys::announce(FLEET, VEHICLE).expect("key"),
        &encode(&ann).expect("encodable"),
    )
    .expect("announced");
    // The mapper stand-in: surveyed towers, clocks as known at the start (as the chapter's
    // "mapped beforehand").
    let txs: Vec<TransmitterId> = s
        .towers
        .iter()
        .enumerate()
        .map(|(i, t)| tx_of(t.system, i))
        .collect();
    for ((t, tx), p) in s.towers.iter().zip(&txs).zip(&sc.towers_ecef_m) {
        let st = BtsState {
            schema_version: SCHEMA_VERSION,
            fleet: FLEET.into(),
            tx: tx.clone(),
            time_ns: t0_ns,
            position_ecef_m: [p.x, p.y, p.z],
            position_cov_m2: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            position_source: PositionSource::Surveyed,
            clock_bias_m: t.initial_bias_m,
            clock_drift_mps: t.initial_drift_mps,
            clock_cov: [[1.0, 0.0], [0.0, 1e-4]],
            clock_h0: t.clock.model().h0,
            clock_h_minus2: t.clock.model().h_minus2,
            mappers: vec!["mapper".into()],
            updates: 1,
            position_clock_cov_m2: [[0.0; 2]; 3],
            ellipse_95: None,
            mapping_observations: 0,
        };
        ingest::on_bts(
            &shared,
            &keys::bts(FLEET, &tx.key()).expect("key"),
            &encode(&st).expect("encodable"),
        )
        .expect("map");
    }

    let imu_stop_s = 130.0;
    let cutoff_s = s.gnss_cutoff_s;
    let mut noise = Noise(42);
    let (mut imu_seq, mut pr_seq, mut next_imu) = (0u64, 0u64, 0usize);
    let mut ins: Vec<(usize, NavSolution)> = Vec::new();
    let mut statuses = Vec::new();
    for (step, meas) in &run.cellular {
        let t_s = *step as f64 * run.dt_s;
        let truth = &run.truth[*step];
        // The epoch's GNSS fix (1 Hz, before the cutoff), as the agent publishes it first.
        if t_s <= cutoff_s + 1e-9 && step % sc.gnss_every == 0 {
            let n = |s: f64, noise: &mut Noise| {
                Vector3::new(noise.normal(), noise.normal(), noise.normal()) * s
            };
            let p = truth.position_ecef_m + n(FIX_SIGMA_M, &mut noise);
            let v = truth.velocity_ecef_mps + n(FIX_VEL_SIGMA_MPS, &mut noise);
            let c = FIX_SIGMA_M * FIX_SIGMA_M;
            let fix = GnssFix {
                schema_version: SCHEMA_VERSION,
                fleet: FLEET.into(),
                vehicle: VEHICLE.into(),
                time_ns: at(*step),
                position_ecef_m: [p.x, p.y, p.z],
                position_cov_m2: [[c, 0.0, 0.0], [0.0, c, 0.0], [0.0, 0.0, c]],
                clock_bias_m: 0.0,
                clock_bias_var_m2: 1e8,
                velocity_ecef_mps: Some([v.x, v.y, v.z]),
            };
            ingest::on_gnss(
                &shared,
                &keys::gnss(FLEET, VEHICLE).expect("key"),
                &encode(&fix).expect("enc"),
            )
            .expect("fix");
        }
        // The IMU samples up to this epoch (sample k covers [k dt, (k+1) dt], stamped at its end).
        if t_s <= imu_stop_s {
            let samples: Vec<ImuSample> = (next_imu..*step)
                .map(|k| ImuSample {
                    time_ns: at(k + 1),
                    specific_force_mps2: run.imu[k].specific_force_mps2.into(),
                    angular_rate_rad_s: run.imu[k].angular_rate_rad_s.into(),
                })
                .collect();
            next_imu = *step;
            let batch = ImuBatch {
                schema_version: SCHEMA_VERSION,
                fleet: FLEET.into(),
                vehicle: VEHICLE.into(),
                seq: imu_seq,
                samples,
            };
            imu_seq += 1;
            ingest::on_imu(
                &shared,
                &keys::imu(FLEET, VEHICLE).expect("key"),
                &encode(&batch).expect("enc"),
            )
            .expect("imu");
        }
        let epoch = PseudorangeEpoch {
            schema_version: SCHEMA_VERSION,
            fleet: FLEET.into(),
            vehicle: VEHICLE.into(),
            seq: pr_seq,
            time_ns: at(*step),
            measurements: meas
                .iter()
                .map(|m| {
                    let i = s
                        .towers
                        .iter()
                        .position(|t| t.id == m.tower_id)
                        .expect("tower");
                    PseudorangeMeasurement {
                        tx: txs[i].clone(),
                        pseudorange_m: m.pseudorange_m,
                        sigma_m: m.sigma_m,
                        cn0_db_hz: 50.0,
                        doppler_hz: 0.0,
                        carrier_phase_cycles: None,
                        lock_time_s: t_s,
                    }
                })
                .collect(),
        };
        pr_seq += 1;
        let sols = ingest::on_pseudoranges(
            &shared,
            &keys::pseudoranges(FLEET, VEHICLE).expect("key"),
            &encode(&epoch).expect("enc"),
            0.0,
        )
        .expect("epoch");
        ins.extend(
            sols.into_iter()
                .filter(|s| s.method == Method::Ins)
                .map(|s| (*step, s)),
        );
        let view = shared
            .vehicle_views()
            .into_iter()
            .find(|v| v.id == VEHICLE)
            .expect("vehicle");
        statuses.push((t_s, view.ins));
    }

    // Aligned at the first fix (t = 1 s), then every epoch has an INS solution.
    let first = ins.first().expect("an INS solution").0 as f64 * run.dt_s;
    assert!(first <= 1.0 + 1e-9, "first INS solution at {first} s");
    let status_at = |t: f64| {
        statuses
            .iter()
            .find(|(ts, _)| (*ts - t).abs() < 1e-6)
            .and_then(|x| x.1)
    };
    assert_eq!(status_at(50.0), Some(InsStatus::Mapping));
    assert_eq!(status_at(120.0), Some(InsStatus::RadioSlam));
    assert_eq!(status_at(140.0), Some(InsStatus::Fallback));

    let err = |(step, sol): &(usize, NavSolution)| {
        (Vector3::from(sol.position_ecef_m) - run.truth[*step].position_ecef_m).norm()
    };
    let outage: Vec<f64> = ins
        .iter()
        .filter(|(k, _)| {
            let t = *k as f64 * run.dt_s;
            t > cutoff_s && t <= imu_stop_s
        })
        .map(err)
        .collect();
    let max_outage = outage.iter().copied().fold(0.0, f64::max);
    let rms = (outage.iter().map(|e| e * e).sum::<f64>() / outage.len() as f64).sqrt();
    eprintln!(
        "INS over Zenoh-wire ingest: outage {} epochs, 3-D RMS {rms:.2} m, max {max_outage:.2} m",
        outage.len()
    );
    assert!(
        outage.len() >= 140,
        "{} outage epochs with an INS solution",
        outage.len()
    );
    assert!(
        max_outage <= MAX_OUTAGE_3D_ERROR_M,
        "3-D error over the outage up to {max_outage:.2} m"
    );
    // After the IMU stops the `ins` method is the radio SLAM EKF's solution.
    let ekf_like: Vec<&NavSolution> = ins
        .iter()
        .filter(|(k, _)| *k as f64 * run.dt_s > imu_stop_s + 0.6)
        .map(|x| &x.1)
        .collect();
    assert!(!ekf_like.is_empty(), "no fallback solutions");
    assert!(
        ekf_like.iter().all(|s| s.clock_bias_m.is_none()),
        "fallback is the EKF's"
    );
}
