//! Unit tests of the ingest state machine (no Zenoh, no database).

use super::*;
use crate::names::{OBSERVATIONS, UNKNOWN_BTS};
use cellnav_geo::Geodetic;
use cellnav_proto::messages::PseudorangeMeasurement;

const FLEET: &str = "f";
const BTS_ENU: [f64; 3] = [1500.0, 800.0, 30.0];
const CLOCK_M: f64 = 123.0;

fn setup(allowed: Option<Vec<String>>) -> (Ingest, EnuFrame, Metrics) {
    let config = Config {
        fleet: FLEET.into(),
        allowed_agents: allowed,
        ..Config::default()
    };
    let frame = EnuFrame::new(Geodetic::from_degrees(33.97, -117.33, 300.0).expect("valid"));
    let mut ingest = Ingest::new(&config, frame);
    let p = frame.enu_to_ecef(&Vector3::from(BTS_ENU));
    let survey = BtsSurvey {
        schema_version: SCHEMA_VERSION,
        tx: TransmitterId::cdma(882_750_000, 12),
        position_ecef_m: [p.x, p.y, p.z],
        position_sigma_m: 1.0,
        clock_h0: 2.6e-22,
        clock_h_minus2: 4.0e-26,
        kind: cellnav_proto::messages::SurveyKind::Survey,
    };
    assert!(ingest.add_survey(&survey));
    assert!(!ingest.add_survey(&survey), "already present");
    (ingest, frame, Metrics::new())
}

fn announce(vehicle: &str, role: Role, rate_hz: f64, start: i64) -> (String, Vec<u8>) {
    let a = AgentAnnouncement::new(FLEET, vehicle, role, rate_hz, start);
    (
        keys::announce(FLEET, vehicle).expect("key"),
        cellnav_proto::encode(&a).expect("encodes"),
    )
}

fn fix(frame: &EnuFrame, vehicle: &str, time_ns: i64, enu: [f64; 3]) -> (String, Vec<u8>) {
    let p = frame.enu_to_ecef(&Vector3::from(enu));
    let f = GnssFix {
        schema_version: SCHEMA_VERSION,
        fleet: FLEET.into(),
        vehicle: vehicle.into(),
        time_ns,
        position_ecef_m: [p.x, p.y, p.z],
        position_cov_m2: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        clock_bias_m: 7.0,
        clock_bias_var_m2: 1.0,
        velocity_ecef_mps: None,
    };
    (
        keys::gnss(FLEET, vehicle).expect("key"),
        cellnav_proto::encode(&f).expect("encodes"),
    )
}

fn epoch(
    vehicle: &str,
    seq: u64,
    time_ns: i64,
    enu: [f64; 3],
    tx: TransmitterId,
) -> PseudorangeEpoch {
    let range = (Vector3::from(enu) - Vector3::from(BTS_ENU)).norm();
    PseudorangeEpoch {
        schema_version: SCHEMA_VERSION,
        fleet: FLEET.into(),
        vehicle: vehicle.into(),
        seq,
        time_ns,
        measurements: vec![PseudorangeMeasurement {
            tx,
            pseudorange_m: range + 7.0 - CLOCK_M,
            sigma_m: 1.0,
            cn0_db_hz: 50.0,
            doppler_hz: 0.0,
            carrier_phase_cycles: None,
            lock_time_s: 1.0,
        }],
    }
}

fn pr(e: &PseudorangeEpoch) -> (String, Vec<u8>) {
    (
        keys::pseudoranges(FLEET, &e.vehicle).expect("key"),
        serde_json::to_vec(e).expect("json"),
    )
}

fn rejected(m: &Metrics, reason: &str) -> u64 {
    m.counter(REJECTED, &[("reason", reason)])
}

const MAPPER: [f64; 3] = [0.0, 0.0, 2.0];
const SECOND: i64 = 1_000_000_000;

#[test]
fn a_mapper_epoch_with_its_fix_updates_the_clock_whichever_arrives_first() {
    let (mut ing, frame, m) = setup(None);
    let (k, a) = announce("m1", Role::Mapper, 10.0, 0);
    assert!(ing.on_announcement(&m, &k, &a).is_empty());
    let tx = TransmitterId::cdma(882_750_000, 12);
    // Fix first.
    let (k, f) = fix(&frame, "m1", SECOND, MAPPER);
    assert!(ing.on_gnss(&m, &k, &f).is_empty());
    let (k, p) = pr(&epoch("m1", 1, SECOND, MAPPER, tx.clone()));
    let u = ing.on_pseudoranges(&m, &k, &p);
    assert_eq!(u.len(), 1);
    assert!((u[0].record.state.clock_bias_m - CLOCK_M).abs() < 1e-6);
    assert_eq!(u[0].history.as_ref().map(|h| h.time_ns), Some(SECOND));
    // Epoch first: it waits for the fix.
    let (k, p) = pr(&epoch("m1", 2, 2 * SECOND, MAPPER, tx.clone()));
    assert!(ing.on_pseudoranges(&m, &k, &p).is_empty());
    let (k, f) = fix(&frame, "m1", 2 * SECOND, MAPPER);
    let u = ing.on_gnss(&m, &k, &f);
    assert_eq!(u.len(), 1);
    assert_eq!(u[0].record.state.updates, 2);
    assert_eq!(u[0].record.state.mappers, vec!["m1".to_string()]);
    assert_eq!(m.counter(EPOCHS, &[("kind", "mapper")]), 2);
}

#[test]
fn navigators_are_ignored_and_unknown_bts_are_added_unsurveyed() {
    let (mut ing, frame, m) = setup(None);
    let (k, a) = announce("n1", Role::Navigator, 10.0, 0);
    ing.on_announcement(&m, &k, &a);
    let (k, f) = fix(&frame, "n1", SECOND, MAPPER);
    ing.on_gnss(&m, &k, &f);
    let (k, p) = pr(&epoch(
        "n1",
        1,
        SECOND,
        MAPPER,
        TransmitterId::cdma(882_750_000, 12),
    ));
    assert!(ing.on_pseudoranges(&m, &k, &p).is_empty());
    assert_eq!(m.counter(EPOCHS, &[("kind", "navigator")]), 1);
    // A mapper token makes the same vehicle a mapper.
    ing.on_alive(
        &m,
        &keys::alive(FLEET, Role::Mapper, "n1").expect("key"),
        true,
    );
    let (k, p) = pr(&epoch(
        "n1",
        2,
        SECOND,
        MAPPER,
        TransmitterId::lte(1_955_000_000, 7),
    ));
    assert!(
        ing.on_pseudoranges(&m, &k, &p).is_empty(),
        "unsurveyed: mapping only"
    );
    assert_eq!(m.counter(UNKNOWN_BTS, &[]), 1);
    assert_eq!(ing.bts_count(), 2);
    assert_eq!(m.counter(OBSERVATIONS, &[("outcome", "mapping_only")]), 1);
}

#[test]
fn bad_input_is_counted_by_reason_and_changes_nothing() {
    let (mut ing, frame, m) = setup(Some(vec!["m1".into()]));
    let (k, a) = announce("m1", Role::Mapper, 1.0, 0);
    ing.on_announcement(&m, &k, &a);
    let tx = TransmitterId::cdma(882_750_000, 12);
    let (k, f) = fix(&frame, "m1", SECOND, MAPPER);
    ing.on_gnss(&m, &k, &f);
    assert!(ing.on_gnss(&m, &k, &f).is_empty());
    assert_eq!(rejected(&m, "duplicate"), 1, "same fix twice");
    let good = epoch("m1", 5, SECOND, MAPPER, tx.clone());
    let (k, p) = pr(&good);
    assert_eq!(ing.on_pseudoranges(&m, &k, &p).len(), 1);
    // Duplicate and older counters.
    assert!(ing.on_pseudoranges(&m, &k, &p).is_empty());
    assert_eq!(rejected(&m, "duplicate"), 2);
    let (k, p) = pr(&epoch("m1", 4, SECOND, MAPPER, tx.clone()));
    assert!(ing.on_pseudoranges(&m, &k, &p).is_empty());
    assert_eq!(rejected(&m, "out_of_order"), 1);
    // Malformed JSON, another schema version, an invalid value.
    assert!(ing.on_pseudoranges(&m, &k, b"{not json").is_empty());
    assert_eq!(rejected(&m, "malformed"), 1);
    let mut v2 = serde_json::to_value(epoch("m1", 6, SECOND, MAPPER, tx.clone())).expect("json");
    v2["schema_version"] = 2.into();
    assert!(
        ing.on_pseudoranges(&m, &k, v2.to_string().as_bytes())
            .is_empty()
    );
    assert_eq!(rejected(&m, "schema_version"), 1);
    let mut bad = epoch("m1", 7, SECOND, MAPPER, tx.clone());
    bad.measurements[0].sigma_m = -1.0;
    assert!(ing.on_pseudoranges(&m, &k, &pr(&bad).1).is_empty());
    assert_eq!(rejected(&m, "invalid"), 1);
    // Another fleet in the body, another vehicle than the key's, a disallowed vehicle.
    let mut other = epoch("m1", 8, SECOND, MAPPER, tx.clone());
    other.fleet = "g".into();
    assert!(ing.on_pseudoranges(&m, &k, &pr(&other).1).is_empty());
    assert_eq!(rejected(&m, "fleet_mismatch"), 1);
    let (_, p) = pr(&epoch("m2", 9, SECOND, MAPPER, tx.clone()));
    assert!(ing.on_pseudoranges(&m, &k, &p).is_empty());
    assert_eq!(rejected(&m, "vehicle_mismatch"), 1);
    let (k2, p) = pr(&epoch("m2", 9, SECOND, MAPPER, tx.clone()));
    assert!(ing.on_pseudoranges(&m, &k2, &p).is_empty());
    assert_eq!(rejected(&m, "not_allowed"), 1);
    let e = ing.map().entry(&tx.key()).expect("present");
    assert_eq!(e.updates, 1, "no bad message touched the map");
}

#[test]
fn a_flood_is_rate_limited_and_a_restart_resets_the_counter() {
    let (mut ing, frame, m) = setup(None);
    let (k, a) = announce("m1", Role::Mapper, 1.0, 0);
    ing.on_announcement(&m, &k, &a);
    let tx = TransmitterId::cdma(882_750_000, 12);
    let (k, f) = fix(&frame, "m1", 0, MAPPER);
    ing.on_gnss(&m, &k, &f);
    // 100x the declared 1 Hz for 2 s of data time: a burst of 10 plus 10/s pass.
    for n in 0..200u64 {
        let (k, p) = pr(&epoch(
            "m1",
            n + 1,
            n as i64 * 10_000_000,
            MAPPER,
            tx.clone(),
        ));
        ing.on_pseudoranges(&m, &k, &p);
    }
    let limited = rejected(&m, "rate_limited");
    assert!((165..=175).contains(&limited), "rate limited {limited}");
    // A new announcement start time: the agent restarted, its counter starts again.
    let (k, a) = announce("m1", Role::Mapper, 1.0, 99);
    ing.on_announcement(&m, &k, &a);
    let (k, f) = fix(&frame, "m1", 100 * SECOND, MAPPER);
    ing.on_gnss(&m, &k, &f);
    let (k, p) = pr(&epoch("m1", 1, 100 * SECOND, MAPPER, tx.clone()));
    assert_eq!(ing.on_pseudoranges(&m, &k, &p).len(), 1);
}

/// An unknown BTS heard by a circling mapper is mapped (position and clock jointly), its
/// mapping state and position history are queued for the database, and an `Ingest`
/// restored from the last state and mapping state goes on from the same estimate.
#[test]
fn an_unknown_bts_is_mapped_and_its_mapping_survives_a_restart() {
    let (mut ing, frame, m) = setup(None);
    let (k, a) = announce("m1", Role::Mapper, 10.0, 0);
    ing.on_announcement(&m, &k, &a);
    let tx = TransmitterId::cdma(882_750_000, 300);
    let key = tx.key();
    // A 1 km circle around a point 580 m from the BTS, at 12 m/s.
    let circle = |t: i64| {
        let a = t as f64 * 0.012;
        [1000.0 + 1000.0 * a.cos(), 500.0 + 1000.0 * a.sin(), 2.0]
    };
    let mut updates = Vec::new();
    for t in 1..=600 {
        let (k, f) = fix(&frame, "m1", t * SECOND, circle(t));
        ing.on_gnss(&m, &k, &f);
        let (k, p) = pr(&epoch("m1", t as u64, t * SECOND, circle(t), tx.clone()));
        updates.extend(ing.on_pseudoranges(&m, &k, &p));
    }
    let reason = ing
        .map()
        .position_mapper(&key)
        .map(|m| m.reason().to_string());
    let last = updates
        .last()
        .unwrap_or_else(|| panic!("no updates: {reason:?}"))
        .clone();
    let s = &last.record.state;
    assert_eq!(s.position_source, PositionSource::Mapped);
    let p = frame.ecef_to_enu(&Vector3::from(s.position_ecef_m));
    assert!((p - Vector3::from(BTS_ENU)).xy().norm() < 5.0, "{p}");
    assert!((s.clock_bias_m - CLOCK_M).abs() < 5.0, "{}", s.clock_bias_m);
    assert!(s.ellipse_95.is_some() && s.mapping_observations > 100);
    assert!(s.position_clock_cov_m2.concat().iter().any(|v| *v != 0.0));
    // Position history every 10 s of GPS time at most, and at the switch to mapped.
    let rows: Vec<_> = updates.iter().filter_map(|u| u.position.as_ref()).collect();
    assert!(rows.len() >= 10 && rows.len() <= 62, "{} rows", rows.len());
    assert!(rows.iter().any(|r| r.source == "mapped"));
    let json = updates
        .iter()
        .rev()
        .find_map(|u| u.mapping_json.clone())
        .expect("a stored mapping state");
    // Restart: a fresh ingest from the stored rows.
    let (mut again, _, m2) = setup(None);
    assert!(again.restore(s, Some(&json)));
    let before = again
        .map()
        .entry(&key)
        .and_then(|e| e.mapped.clone())
        .expect("restored mapped");
    assert!((before.position_m - p).norm() < 1e-6);
    let (k, a) = announce("m1", Role::Mapper, 10.0, 0);
    again.on_announcement(&m2, &k, &a);
    let t = 601;
    let (k, f) = fix(&frame, "m1", t * SECOND, circle(t));
    again.on_gnss(&m2, &k, &f);
    let (k, pe) = pr(&epoch("m1", 1, t * SECOND, circle(t), tx.clone()));
    let u = again.on_pseudoranges(&m2, &k, &pe);
    assert_eq!(u.len(), 1);
    assert_eq!(
        u[0].record.state.mapping_observations,
        s.mapping_observations + 1
    );
}
