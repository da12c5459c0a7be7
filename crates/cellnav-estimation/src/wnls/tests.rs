use super::*;
use crate::stats::average_nees_interval;
use crate::testutil::normal;
use proptest::prelude::*;
use rand_chacha::ChaCha8Rng;
use rand_core::SeedableRng;

fn towers() -> Vec<Vector3<f64>> {
    vec![
        Vector3::new(1500.0, 200.0, 35.0),
        Vector3::new(-900.0, 1300.0, 20.0),
        Vector3::new(-600.0, -1400.0, 45.0),
        Vector3::new(1100.0, -900.0, 60.0),
        Vector3::new(100.0, 2000.0, 320.0),
    ]
}

fn clean(truth: &Vector3<f64>, clk: f64, tx: &[Vector3<f64>]) -> Vec<RangeMeasurement> {
    tx.iter()
        .enumerate()
        .map(|(i, t)| {
            let bias = 10.0 * i as f64;
            RangeMeasurement::new(*t, bias, 0.5, (truth - t).norm() + clk - bias, 1.0)
        })
        .collect()
}

#[test]
fn noise_free_3d_recovers_truth_below_a_millimetre() {
    let truth = Vector3::new(230.0, -410.0, 15.0);
    let sol = solve_wnls(
        &clean(&truth, -77.0, &towers()),
        &WnlsConfig::three_d(),
        None,
    )
    .expect("solvable");
    assert!((sol.position_m - truth).norm() < 1e-3);
    assert!((sol.clock_bias_m + 77.0).abs() < 1e-3);
    assert_eq!(sol.states(), 4);
    assert!(sol.residuals_m.iter().all(|r| r.abs() < 1e-6));
    assert!(sol.dop.vdop.is_some());
}

#[test]
fn noise_free_planar_with_three_towers_recovers_truth() {
    let truth = Vector3::new(-350.0, 620.0, 1.5);
    let tx = &towers()[..3];
    let sol =
        solve_wnls(&clean(&truth, 1234.5, tx), &WnlsConfig::planar(1.5), None).expect("solvable");
    assert!((sol.position_m - truth).norm() < 1e-3, "{}", sol.position_m);
    assert_eq!(sol.states(), 3);
    assert!(sol.dop.vdop.is_none());
}

/// 500 noisy epochs at one position: the mean NEES (3-D position and clock) lies inside the
/// 95 % chi-square interval, which only holds if P = (H' Sigma^-1 H)^-1 is the right size.
#[test]
fn monte_carlo_nees_is_consistent_with_covariance() {
    let truth = Vector3::new(100.0, 300.0, 40.0);
    let clk = 55.0;
    let tx = towers();
    let runs = 500;
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let mut sum = 0.0;
    for _ in 0..runs {
        let meas: Vec<_> = tx
            .iter()
            .enumerate()
            .map(|(i, t)| {
                let (c, r) = (0.5 + i as f64, 2.0 + 0.5 * i as f64);
                // The map's clock error w and the measurement noise v (Section 4.1).
                let w = c.sqrt() * normal(&mut rng);
                let v = r.sqrt() * normal(&mut rng);
                RangeMeasurement::new(*t, w, c, (truth - t).norm() + clk + v, r)
            })
            .collect();
        let sol = solve_wnls(&meas, &WnlsConfig::three_d(), None).expect("solvable");
        let e = DVector::from_vec(vec![
            sol.position_m.x - truth.x,
            sol.position_m.y - truth.y,
            sol.position_m.z - truth.z,
            sol.clock_bias_m - clk,
        ]);
        let p_inv = sol.covariance.clone().try_inverse().expect("invertible");
        sum += (e.transpose() * p_inv * &e)[(0, 0)];
    }
    let mean = sum / runs as f64;
    let (lo, hi) = average_nees_interval(4, runs);
    assert!(
        mean > lo && mean < hi,
        "mean NEES {mean} outside [{lo}, {hi}]"
    );
}

#[test]
fn ignoring_map_uncertainty_would_be_inconsistent() {
    // The same check must fail when C is dropped from Sigma: the test above can fail.
    let truth = Vector3::new(100.0, 300.0, 40.0);
    let tx = towers();
    let runs = 300;
    let mut rng = ChaCha8Rng::seed_from_u64(22);
    let mut sum = 0.0;
    for _ in 0..runs {
        let meas: Vec<_> = tx
            .iter()
            .map(|t| {
                let w = 3.0 * normal(&mut rng);
                let v = normal(&mut rng);
                RangeMeasurement::new(*t, w, 0.0, (truth - t).norm() + v, 1.0)
            })
            .collect();
        let sol = solve_wnls(&meas, &WnlsConfig::three_d(), None).expect("solvable");
        let e = DVector::from_vec(vec![
            sol.position_m.x - truth.x,
            sol.position_m.y - truth.y,
            sol.position_m.z - truth.z,
            sol.clock_bias_m,
        ]);
        let p_inv = sol.covariance.clone().try_inverse().expect("invertible");
        sum += (e.transpose() * p_inv * &e)[(0, 0)];
    }
    let (_, hi) = average_nees_interval(4, runs);
    assert!(sum / runs as f64 > hi);
}

#[test]
fn collinear_towers_are_singular_geometry() {
    let tx: Vec<_> = (0..5)
        .map(|i| Vector3::new(500.0 * i as f64, 0.0, 0.0))
        .collect();
    let truth = Vector3::new(100.0, 0.0, 0.0);
    let r = solve_wnls(&clean(&truth, 0.0, &tx), &WnlsConfig::three_d(), None);
    assert!(
        matches!(r, Err(EstimationError::SingularGeometry { .. })),
        "{r:?}"
    );
}

#[test]
fn bad_inputs_are_named() {
    let truth = Vector3::new(1.0, 2.0, 3.0);
    let mut m = clean(&truth, 0.0, &towers());
    m[2].pseudorange_m = f64::NAN;
    assert!(matches!(
        solve_wnls(&m, &WnlsConfig::three_d(), None),
        Err(EstimationError::NonFinite {
            field: "pseudorange_m",
            ..
        })
    ));
    assert!(matches!(
        solve_wnls(&m[..2], &WnlsConfig::three_d(), None),
        Err(EstimationError::InsufficientMeasurements {
            needed: 4,
            got: 2,
            ..
        })
    ));
    let mut m = clean(&truth, 0.0, &towers());
    m[0].noise_variance_m2 = -1.0;
    assert!(solve_wnls(&m, &WnlsConfig::three_d(), None).is_err());
    assert!(solve_wnls(&[], &WnlsConfig::planar(f64::INFINITY), None).is_err());
}

#[test]
fn navigator_starts_at_origin_then_follows_previous_solution() {
    let mut nav = Navigator::new(WnlsConfig::planar(2.0));
    let tx = towers();
    let mut first_iters = 0;
    for k in 0..20 {
        let truth = Vector3::new(900.0 + 10.0 * k as f64, 700.0 + 5.0 * k as f64, 2.0);
        let sol = nav
            .solve(&clean(&truth, 40.0 + k as f64, &tx))
            .expect("solvable");
        assert!((sol.position_m - truth).norm() < 1e-3);
        if k == 0 {
            first_iters = sol.iterations;
        } else {
            // Warm starts from the previous epoch need fewer iterations than the cold start.
            assert!(
                sol.iterations < first_iters,
                "epoch {k}: {} iterations",
                sol.iterations
            );
        }
    }
}

#[test]
fn far_initial_guess_converges_or_reports_divergence() {
    let truth = Vector3::new(230.0, -410.0, 15.0);
    let meas = clean(&truth, 3.0, &towers());
    let far = InitialGuess {
        position_m: Vector3::new(5.0e7, -3.0e7, 1.0e7),
        clock_bias_m: 0.0,
    };
    match solve_wnls(&meas, &WnlsConfig::three_d(), Some(&far)) {
        Ok(sol) => assert!((sol.position_m - truth).norm() < 1e-3),
        Err(e) => assert!(matches!(
            e,
            EstimationError::Diverged { .. }
                | EstimationError::NotConverged { .. }
                | EstimationError::SingularGeometry { .. }
        )),
    }
    let tight = WnlsConfig {
        max_step_m: 10.0,
        ..WnlsConfig::three_d()
    };
    assert!(matches!(
        solve_wnls(&meas, &tight, None),
        Err(EstimationError::Diverged { .. })
    ));
}

fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        -1.0e4..1.0e4f64,
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(1.0e300),
        Just(0.0),
    ]
}

proptest! {
    #[test]
    fn random_inputs_never_panic(
        raw in proptest::collection::vec((any_f64(), any_f64(), any_f64(), any_f64(), any_f64()), 0..8),
        planar in any::<bool>(),
    ) {
        let meas: Vec<_> = raw
            .iter()
            .map(|(x, y, z, rho, var)| RangeMeasurement::new(Vector3::new(*x, *y, *z), 0.0, 0.0, *rho, var.abs()))
            .collect();
        let config = if planar { WnlsConfig::planar(1.0) } else { WnlsConfig::three_d() };
        if let Ok(sol) = solve_wnls(&meas, &config, None) {
            prop_assert!(sol.position_m.iter().all(|v| v.is_finite()));
            prop_assert!(sol.covariance.iter().all(|v| v.is_finite()));
        }
    }
}

/// `Sigma_ii = C + R + u' P_s u + 2 u' c_s` by hand: transmitter at the origin, receiver on
/// the east axis (u = east), P_s = diag(4, 9, 0), c_s = (1, 0, 0), C = 2, R = 1: 9.
#[test]
fn a_mapped_transmitter_adds_its_position_covariance_along_the_line_of_sight() {
    let m = RangeMeasurement::new(Vector3::zeros(), 0.0, 2.0, 100.0, 1.0).with_tx_uncertainty(
        nalgebra::Matrix3::from_diagonal(&Vector3::new(4.0, 9.0, 0.0)),
        Vector3::new(1.0, 0.0, 0.0),
    );
    assert!((m.variance_at(&Vector3::new(100.0, 0.0, 0.0)) - 9.0).abs() < 1e-12);
    // North of it the east variance does not count, the north one does.
    assert!((m.variance_at(&Vector3::new(0.0, 100.0, 0.0)) - 12.0).abs() < 1e-12);
    // A surveyed one is C + R.
    let s = RangeMeasurement::new(Vector3::zeros(), 0.0, 2.0, 100.0, 1.0);
    assert!((s.variance_at(&Vector3::new(100.0, 0.0, 0.0)) - 3.0).abs() < 1e-12);
}
