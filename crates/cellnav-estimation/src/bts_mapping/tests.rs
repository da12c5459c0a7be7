use super::*;
use crate::clock::ClockPreset;
use crate::testutil::normal;
use rand_chacha::ChaCha8Rng;
use rand_core::SeedableRng;

const BTS: [f64; 3] = [420.0, -310.0, 30.0];

fn observe(mapper: Vector3<f64>, t_s: f64, sigma: f64, rng: &mut ChaCha8Rng) -> MapperObservation {
    let bts = Vector3::from(BTS);
    let clock_m = 150.0 + 0.3 * t_s; // c dt_s with a 1e-9 drift
    let rx_clock = 20.0;
    MapperObservation {
        mapper_position_m: mapper,
        mapper_clock_bias_m: rx_clock,
        pseudorange_m: (mapper - bts).norm() + rx_clock - clock_m + sigma * normal(rng),
        noise_variance_m2: sigma * sigma,
    }
}

fn config() -> PositionMapperConfig {
    PositionMapperConfig::new(
        WnlsMode::Planar { height_m: 30.0 },
        ClockPreset::OcxoTable2Row1.model(),
    )
}

#[test]
fn a_single_stationary_mapper_never_determines_the_position() {
    let mut m = BtsPositionMapper::new(config()).expect("valid");
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut jittered = BtsPositionMapper::new(config()).expect("valid");
    for k in 0..200 {
        let truth = Vector3::new(0.0, 0.0, 1.5);
        let o = observe(truth, k as f64, 1.0, &mut rng);
        m.add(GpsTime(k * 1_000_000_000), o).expect("valid");
        // The same mapper as its GNSS sees it: 1 m of position noise per axis, which must
        // not be mistaken for geometry.
        let mut seen = o;
        seen.mapper_position_m += Vector3::new(normal(&mut rng), normal(&mut rng), 0.0);
        seen.noise_variance_m2 += 1.0;
        jittered
            .add(GpsTime(k * 1_000_000_000), seen)
            .expect("valid");
    }
    assert!(
        matches!(
            jittered.estimate(),
            Err(EstimationError::Unobservable { .. })
        ),
        "{:?}",
        jittered.estimate()
    );
    match m.estimate() {
        Err(EstimationError::Unobservable { what }) => {
            assert!(what.contains("200 observations"))
        }
        other => panic!("expected Unobservable, got {other:?}"),
    }
}

/// A mapper circling at 600 m around the origin for 10 minutes maps the BTS to within
/// 3 sigma of its covariance and better than 2 m (1 m pseudorange noise, 600 epochs).
#[test]
fn a_circling_mapper_maps_position_and_clock() {
    let mut m = BtsPositionMapper::new(config()).expect("valid");
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for k in 0..600 {
        let a = k as f64 * 0.02;
        let p = Vector3::new(600.0 * a.cos(), 600.0 * a.sin(), 1.5);
        let o = observe(p, k as f64, 1.0, &mut rng);
        m.add(GpsTime(k * 1_000_000_000), o).expect("valid");
    }
    let est = m.estimate().expect("observable");
    let err = (est.position_m - Vector3::from(BTS)).norm();
    let sigma = est.position_covariance.trace().sqrt();
    assert!(
        err < 2.0 && err < 3.0 * sigma.max(0.1),
        "error {err} m, sigma {sigma} m"
    );
    let clock_truth = 150.0 + 0.3 * 599.0;
    assert!(
        (est.clock_bias_m - clock_truth).abs() < 3.0,
        "clock {}",
        est.clock_bias_m
    );
    // Every observation is either in the estimate or counted as an outlier.
    assert_eq!(est.observations + est.rejected, 600);
}

#[test]
fn bad_observations_are_refused() {
    let mut m = BtsPositionMapper::new(config()).expect("valid");
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut o = observe(Vector3::new(1.0, 2.0, 3.0), 0.0, 1.0, &mut rng);
    o.pseudorange_m = f64::NAN;
    assert!(m.add(GpsTime(0), o).is_err());
    o.pseudorange_m = 10.0;
    o.noise_variance_m2 = -1.0;
    assert!(m.add(GpsTime(0), o).is_err());
    assert!(m.estimate().is_err());
}

fn circling(k: i64) -> Vector3<f64> {
    let a = k as f64 * 0.02;
    Vector3::new(600.0 * a.cos(), 600.0 * a.sin(), 1.5)
}

/// A coarse prior 600 m off with an 800 m sigma (a database centroid) never becomes a
/// published position by itself: one stationary mapper leaves the data unable to determine
/// the BTS, whatever the prior says.
#[test]
fn a_coarse_prior_alone_is_never_published() {
    let prior = PositionPrior::Coarse {
        position_m: Vector3::from(BTS) + Vector3::new(600.0, 0.0, 0.0),
        sigma_m: 800.0,
    };
    let mut m = BtsPositionMapper::new(config().with_prior(prior)).expect("valid");
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    for k in 0..600 {
        let o = observe(Vector3::new(0.0, 0.0, 1.5), k as f64, 1.0, &mut rng);
        m.add(GpsTime(k * 1_000_000_000), o).expect("valid");
    }
    assert!(
        matches!(m.estimate(), Err(EstimationError::Unobservable { .. })),
        "{:?}",
        m.estimate()
    );
    assert!(!m.initialised());
}

/// With the same coarse prior a circling mapper maps the BTS, and the position is the data's
/// (the prior's 600 m offset is gone).
#[test]
fn a_coarse_prior_is_refined_by_moving_mappers() {
    let prior = PositionPrior::Coarse {
        position_m: Vector3::from(BTS) + Vector3::new(-450.0, 400.0, 0.0),
        sigma_m: 800.0,
    };
    let mut m = BtsPositionMapper::new(config().with_prior(prior)).expect("valid");
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for k in 0..600 {
        let o = observe(circling(k), k as f64, 1.0, &mut rng);
        m.add_from("car", GpsTime(k * 1_000_000_000), o)
            .expect("valid");
    }
    let est = m.estimate().expect("observable");
    let err = (est.position_m - Vector3::from(BTS)).norm();
    let sigma = est.position_covariance.trace().sqrt();
    assert!(
        err < 3.0 && err < 3.0 * sigma,
        "error {err} m, sigma {sigma} m"
    );
    // The joint covariance carries the position-clock correlation.
    assert_eq!(est.covariance.nrows(), 4);
    assert!(est.covariance[(0, 2)].abs() > 0.0);
}

/// Correlated observations count for less: the same 600 epochs give a larger covariance with
/// `error_correlation_s = 20` than treated as independent, by about sqrt(20).
#[test]
fn correlated_observations_are_weighted_as_fewer() {
    let run = |tau: f64| {
        let mut c = config();
        c.error_correlation_s = tau;
        let mut m = BtsPositionMapper::new(c).expect("valid");
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        for k in 0..600 {
            let o = observe(circling(k), k as f64, 1.0, &mut rng);
            m.add_from("car", GpsTime(k * 1_000_000_000), o)
                .expect("valid");
        }
        m.estimate()
            .expect("observable")
            .position_covariance
            .trace()
            .sqrt()
    };
    let (white, correlated) = (run(0.0), run(20.0));
    let ratio = correlated / white;
    assert!((3.0..6.5).contains(&ratio), "sigma ratio {ratio}");
}

/// The mapping's whole state serialises (the mapper service stores it): a copy restored
/// mid-acquisition and one restored after initialisation continue as the original (to the
/// last bits JSON's decimal floats may round).
#[test]
fn the_mapping_state_round_trips_through_json() {
    let mut m = BtsPositionMapper::new(config()).expect("valid");
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let obs: Vec<MapperObservation> = (0..600)
        .map(|k| observe(circling(k), k as f64, 1.0, &mut rng))
        .collect();
    let mut copies = Vec::new();
    for (k, o) in obs.iter().enumerate() {
        if k == 30 || k == 500 {
            let json = serde_json::to_string(&m).expect("serialises");
            copies.push((
                k,
                serde_json::from_str::<BtsPositionMapper>(&json).expect("parses"),
            ));
        }
        m.add_from("car", GpsTime(k as i64 * 1_000_000_000), *o)
            .expect("valid");
    }
    let want = m.estimate().expect("observable");
    for (start, mut c) in copies {
        for (k, o) in obs.iter().enumerate().skip(start) {
            c.add_from("car", GpsTime(k as i64 * 1_000_000_000), *o)
                .expect("valid");
        }
        let got = c.estimate().expect("observable");
        assert_eq!(got.observations, want.observations, "restored at {start}");
        assert!(
            (got.position_m - want.position_m).norm() < 1e-6,
            "restored at {start}"
        );
        assert!(
            (&got.covariance - &want.covariance).norm() < 1e-9,
            "restored at {start}"
        );
    }
}

/// Two mappers whose epochs arrive out of order (the second one's 2 s late, as over a
/// network): every observation is absorbed, before and after the batch, and the result
/// matches the in-order run; one 10 s late is refused once the mapping is recursive.
#[test]
fn late_observations_of_another_mapper_are_absorbed() {
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let far = |k: i64| {
        let a = -(k as f64) * 0.015;
        Vector3::new(300.0 + 900.0 * a.cos(), 900.0 * a.sin(), 1.5)
    };
    let data: Vec<(i64, &str, MapperObservation)> = (0..600)
        .flat_map(|k| {
            let a = observe(circling(k), k as f64, 1.0, &mut rng);
            let b = observe(far(k), k as f64, 1.0, &mut rng);
            [(k, "a", a), (k, "b", b)]
        })
        .collect();
    let run = |order: &[(i64, &str, MapperObservation)]| {
        let mut m = BtsPositionMapper::new(config()).expect("valid");
        for (k, who, o) in order {
            m.add_from(who, GpsTime(k * 1_000_000_000), *o)
                .expect("absorbed");
        }
        m
    };
    let in_order = run(&data);
    // Mapper b's epoch k arrives after mapper a's epoch k + 2.
    let mut late = data.clone();
    late.sort_by_key(|(k, who, _)| if *who == "b" { 2 * (k + 2) + 1 } else { 2 * k });
    let mut shuffled = run(&late);
    let (x, y) = (
        in_order.estimate().expect("observable"),
        shuffled.estimate().expect("observable"),
    );
    assert_eq!(x.observations + x.rejected, 1200);
    assert_eq!(y.observations + y.rejected, 1200);
    assert!(
        (x.position_m - y.position_m).norm() < 0.5,
        "{} vs {}",
        x.position_m,
        y.position_m
    );
    let o = observe(far(590), 590.0, 1.0, &mut rng);
    assert!(matches!(
        shuffled.add_from("b", GpsTime(589 * 1_000_000_000), o),
        Err(EstimationError::OutOfOrder { .. })
    ));
}
