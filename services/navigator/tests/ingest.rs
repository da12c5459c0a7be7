//! The ingest rules without a network: mapped BTS positions, liveliness-only vehicles, agent
//! restarts, the known-height conversion and the wall-clock rate limit.

mod common;

use cellnav_geo::GpsTime;
use cellnav_navigator::ingest::{self, enu_height};
use cellnav_navigator::{Config, RateClock, Shared};
use cellnav_proto::ids::Role;
use cellnav_proto::messages::{AgentAnnouncement, PositionSource};
use cellnav_proto::{encode, keys};
use common::*;

fn shared(run: &SimRun, tweak: impl FnOnce(&mut Config)) -> Shared {
    let mut config = Config {
        fleet: FLEET.into(),
        origin_lat_deg: run.scenario.origin.lat_deg,
        origin_lon_deg: run.scenario.origin.lon_deg,
        origin_height_m: run.scenario.origin.height_m,
        ..Config::default()
    };
    tweak(&mut config);
    let frame = config.validate().expect("valid config");
    Shared::new(config, frame)
}

fn load_map(s: &Shared, run: &SimRun, k: usize) {
    for st in run.bts_states(k) {
        ingest::on_bts(
            s,
            &keys::bts(FLEET, &st.tx.key()).expect("key"),
            &encode(&st).expect("encodable"),
        )
        .expect("applied");
    }
}

fn epoch(
    s: &Shared,
    run: &SimRun,
    vehicle: &str,
    k: usize,
    seq: u64,
    wall_s: f64,
) -> Result<usize, &'static str> {
    let mut e = run.pseudoranges("uav", k);
    e.vehicle = vehicle.into();
    e.seq = seq;
    let key = keys::pseudoranges(FLEET, vehicle).expect("key");
    ingest::on_pseudoranges(s, &key, &encode(&e).expect("encodable"), wall_s)
        .map(|sols| sols.len())
        .map_err(|r| r.reason)
}

/// A mapped position is used with its covariance whatever its size (no "precise enough"
/// rule): its ranges are weighted by `u' P u`; a prior-only BTS (no clock estimate) is not.
#[test]
fn mapped_positions_carry_their_covariance_and_prior_only_ones_are_not_used() {
    let run = lte_uav(2);
    let s = shared(&run, |_| {});
    let mut st = run.bts_states(0).remove(0);
    let key = st.tx.key();
    st.position_source = PositionSource::Mapped;
    st.position_cov_m2 = [[1e4, 0.0, 0.0], [0.0, 1e4, 0.0], [0.0, 0.0, 1e4]];
    let zkey = keys::bts(FLEET, &key).expect("key");
    ingest::on_bts(&s, &zkey, &encode(&st).expect("encodable")).expect("applied");
    let entry = |s: &Shared| s.map_read().map.entry(&key).cloned();
    let e = entry(&s).expect("in the map");
    assert!(e.position_known());
    // The covariance reaches the navigator's error model: 1e4 m^2 per horizontal axis
    // (rotated from ECEF, so the trace of the horizontal block is about 2e4 m^2 whatever the
    // frame's orientation, as ECEF x, y and z carry 1e4 each).
    let (p, _) = e.position_uncertainty_at(GpsTime(st.time_ns));
    assert!((p[(0, 0)] + p[(1, 1)] - 2e4).abs() < 1.0, "{p}");
    // The ENU position is the truth the ECEF position came from.
    let truth = run.transmitters[0].position_m;
    assert!((e.position_m - nalgebra::Vector3::from(truth)).norm() < 1e-6);
    // Prior only: dropped from the map.
    st.time_ns += 1;
    st.position_source = PositionSource::PriorOnly;
    ingest::on_bts(&s, &zkey, &encode(&st).expect("encodable")).expect("applied");
    assert!(entry(&s).is_none());
}

#[test]
fn liveliness_restarts_and_heights() {
    let run = lte_uav(10);
    let s = shared(&run, |_| {});
    load_map(&s, &run, 0);
    // A navigator known only from its liveliness token is navigated at the default height.
    let alive = format!("cellnav/v1/{FLEET}/alive/navigator/car");
    ingest::on_alive(&s, &alive, true).expect("token");
    let views = s.vehicle_views();
    assert_eq!(
        (
            views[0].id.as_str(),
            views[0].role,
            views[0].announced,
            views[0].alive
        ),
        ("car", Role::Navigator, false, Some(true))
    );
    assert_eq!(epoch(&s, &run, "car", 0, 0, 0.0), Ok(2));
    ingest::on_alive(&s, &alive, false).expect("token gone");
    assert_eq!(s.vehicle_views()[0].alive, Some(false));
    assert!(ingest::on_alive(&s, &format!("cellnav/v1/{FLEET}/alive/pilot/car"), true).is_err());

    // An agent restart (new start time) resets the epoch counter.
    let a = run.announcement("uav");
    let akey = keys::announce(FLEET, "uav").expect("key");
    ingest::on_announce(&s, &akey, &encode(&a).expect("encodable")).expect("announced");
    assert_eq!(epoch(&s, &run, "uav", 0, 0, 0.0), Ok(2));
    assert_eq!(epoch(&s, &run, "uav", 1, 1, 0.0), Ok(2));
    assert_eq!(epoch(&s, &run, "uav", 1, 1, 0.0), Err("duplicate_seq"));
    let restarted = AgentAnnouncement {
        start_time_ns: a.start_time_ns + 1,
        ..a.clone()
    };
    ingest::on_announce(&s, &akey, &encode(&restarted).expect("encodable")).expect("announced");
    assert_eq!(epoch(&s, &run, "uav", 0, 0, 0.0), Ok(2));

    // Known WGS-84 height 340 m over a 300 m origin: 40 m up.
    assert!((enu_height(&s, 340.0) - 40.0).abs() < 1e-9);
}

#[test]
fn wall_clock_rate_limit() {
    let run = lte_uav(40);
    let s = shared(&run, |c| c.rate_clock = RateClock::Wall);
    load_map(&s, &run, 0);
    let mut a = AgentAnnouncement::new(FLEET, "fast", Role::Navigator, 1.0, 0);
    a.known_height_m = Some(run.scenario.origin.height_m + 40.0);
    ingest::on_announce(
        &s,
        &keys::announce(FLEET, "fast").expect("key"),
        &encode(&a).expect("encodable"),
    )
    .expect("announced");
    // 1 Hz declared, 10x: a burst of 10 at one wall-clock instant, then nothing until the
    // clock moves; data time stamps 100 ms apart do not help.
    let outcomes: Vec<_> = (0..30)
        .map(|k| epoch(&s, &run, "fast", k, k as u64, 1000.0))
        .collect();
    assert_eq!(outcomes.iter().filter(|o| o.is_ok()).count(), 10);
    assert!(outcomes[10..].iter().all(|o| *o == Err("rate_limit")));
    assert!(epoch(&s, &run, "fast", 30, 30, 1000.1).is_ok());
    assert_eq!(
        s.metrics.counter(
            "cellnav_navigator_rejected_total",
            &[("reason", "unknown_bts")]
        ),
        0
    );
}
