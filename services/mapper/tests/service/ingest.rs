//! A simulated mapper (chapter scenario 5.4.2, 20 s) through Zenoh into the service: the BTS
//! clocks over HTTP and Zenoh, the filters and errors of the REST API, the OpenAPI document.

use std::collections::BTreeMap;

use cellnav_proto::ids::Role;
use cellnav_proto::keys;
use cellnav_proto::messages::BtsState;
use tokio::sync::mpsc;

use crate::common::{Fleet, Running, TempDb, mapper_config, scenario, sim_data, unique, within};

/// Largest accepted difference between a BTS clock estimate and the simulator's truth at the
/// estimate's epoch (m): the brief's budget; with 1 m pseudorange sigma, 1 m GNSS position and
/// clock sigma and ~20 updates the filter's own sigma is well under 1 m.
const MAX_CLOCK_ERROR_M: f64 = 5.0;

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn simulated_mapper_gives_every_bts_clock_within_budget() {
    let fleet = unique("ingest");
    let data = sim_data(&scenario(20.0), &fleet);
    let db = TempDb::new();
    let svc = Running::start(mapper_config(&fleet, &db.url(), &data)).await;
    let mut vehicles = Fleet::connect(&fleet, &svc.zenoh_endpoint).await;

    // Published states are received by a subscriber of the fleet's BTS keys.
    let (tx, mut published) = mpsc::unbounded_channel();
    let sub = vehicles
        .session
        .declare_subscriber(keys::all_bts(&fleet).expect("key"))
        .callback(move |s| {
            let _ = tx.send((
                s.key_expr().as_str().to_string(),
                s.payload().to_bytes().into_owned(),
            ));
        })
        .background();
    within(sub).await.expect("subscriber");

    vehicles.announce("mapper", Role::Mapper, 10.0).await;
    vehicles.announce("navigator", Role::Navigator, 10.0).await;
    svc.wait_metric("cellnav_mapper_messages_total{kind=\"announce\"}", 2.0)
        .await;
    let mut truth: BTreeMap<(String, i64), f64> = BTreeMap::new();
    for e in &data.epochs {
        vehicles.publish_epoch(e).await;
        for (k, v) in &e.truth {
            truth.insert((k.clone(), e.time_ns), *v);
        }
    }
    let mapper_epochs = data.fixes_of("mapper") as f64;
    assert!(mapper_epochs >= 20.0, "20 s at 1 Hz GNSS: {mapper_epochs}");
    svc.wait_metric(
        "cellnav_mapper_epochs_total{kind=\"mapper\"}",
        mapper_epochs,
    )
    .await;
    // The navigator's epochs are recognised as such.
    svc.wait_metric(
        "cellnav_mapper_epochs_total{kind=\"navigator\"}",
        data.epochs.len() as f64,
    )
    .await;

    let states = svc.states().await;
    assert_eq!(states.keys().cloned().collect::<Vec<_>>(), {
        let mut k = data.bts_keys();
        k.sort();
        k
    });
    for (key, s) in &states {
        let t = truth
            .get(&(key.clone(), s.time_ns))
            .expect("a truth at the state's epoch");
        let err = (s.clock_bias_m - t).abs();
        assert!(err < MAX_CLOCK_ERROR_M, "{key}: clock error {err:.2} m");
        assert!(
            s.updates as f64 >= mapper_epochs - 1.0,
            "{key}: {} updates",
            s.updates
        );
        assert_eq!(s.mappers, vec!["mapper".to_string()]);
        assert_eq!(s.fleet, fleet);
    }

    // Filters and pagination.
    let v = svc.json("/v1/bts?system=lte", 200).await;
    assert_eq!(v["total"], 0);
    assert_eq!(v["items"].as_array().map(Vec::len), Some(0));
    let v = svc.json("/v1/bts?system=cdma&limit=2&offset=1", 200).await;
    assert_eq!(
        (
            v["total"].as_u64(),
            v["limit"].as_u64(),
            v["offset"].as_u64()
        ),
        (Some(3), Some(2), Some(1))
    );
    assert_eq!(v["items"].as_array().map(Vec::len), Some(2));
    let [lat, lon] = [data.origin[0], data.origin[1]];
    let around = format!(
        "/v1/bts?bbox={},{},{},{}",
        lat - 0.1,
        lon - 0.1,
        lat + 0.1,
        lon + 0.1
    );
    assert_eq!(svc.json(&around, 200).await["total"], 3);
    let away = format!(
        "/v1/bts?bbox={},{},{},{}",
        lat + 1.0,
        lon,
        lat + 2.0,
        lon + 0.1
    );
    assert_eq!(svc.json(&away, 200).await["total"], 0);
    let last = states.values().map(|s| s.time_ns).max().expect("states");
    assert_eq!(
        svc.json(&format!("/v1/bts?updated_since={}", last + 1), 200)
            .await["total"],
        0
    );
    assert!(
        svc.json(&format!("/v1/bts?updated_since={last}"), 200)
            .await["total"]
            .as_u64()
            >= Some(1)
    );

    // One BTS, its clock history.
    let key = data.bts_keys()[0].clone();
    let one: BtsState =
        serde_json::from_value(svc.json(&format!("/v1/bts/{key}"), 200).await).expect("state");
    assert_eq!(one, states[&key]);
    let path = format!("/v1/bts/{key}/clock");
    let n = one.updates as usize;
    crate::common::eventually("clock history flushed", || async {
        svc.json(&path, 200).await["items"].as_array().map(Vec::len) == Some(n)
    })
    .await;
    let h = svc.json(&path, 200).await;
    let times: Vec<i64> = h["items"]
        .as_array()
        .expect("items")
        .iter()
        .filter_map(|r| r["time_ns"].as_i64())
        .collect();
    assert!(times.windows(2).all(|w| w[0] < w[1]), "in time order");
    let (from, to) = (times[2], times[5]);
    let part = svc.json(&format!("{path}?from={from}&to={to}"), 200).await;
    assert_eq!(part["items"].as_array().map(Vec::len), Some(4));

    // Errors name the parameter.
    svc.bad_parameter("/v1/bts?system=gsm", "system").await;
    svc.bad_parameter("/v1/bts?limit=0", "limit").await;
    svc.bad_parameter("/v1/bts?limit=1001", "limit").await;
    svc.bad_parameter("/v1/bts?offset=-1", "offset").await;
    svc.bad_parameter("/v1/bts?bbox=1,2,3", "bbox").await;
    svc.bad_parameter("/v1/bts?updated_since=soon", "updated_since")
        .await;
    svc.bad_parameter("/v1/bts?colour=red", "colour").await;
    svc.bad_parameter("/v1/bts/not-a-bts", "id").await;
    svc.bad_parameter(&format!("{path}?from=yesterday"), "from")
        .await;
    svc.bad_parameter(&format!("{path}?to=1.5"), "to").await;
    svc.bad_parameter(&format!("{path}?from=10&to=5"), "from")
        .await;
    let v = svc.json("/v1/bts/cdma-882750000-pn500", 404).await;
    assert_eq!(v["error"]["code"], "not_found");
    assert_eq!(
        svc.json("/v1/nothing/here", 404).await["error"]["code"],
        "not_found"
    );

    // The OpenAPI document lists every route.
    let doc = svc.json("/openapi.json", 200).await;
    for p in [
        "/v1/bts",
        "/v1/bts/{id}",
        "/v1/bts/{id}/clock",
        "/v1/bts/{id}/position",
        "/healthz",
        "/metrics",
        "/openapi.json",
        "/v1/version",
    ] {
        assert!(
            doc["paths"][p]["get"].is_object(),
            "{p} missing from /openapi.json"
        );
    }
    assert_eq!(
        svc.json("/v1/version", 200).await["service"],
        "cellnav mapper"
    );
    for r in cellnav_mapper::http::api().docs() {
        assert!(
            doc["paths"][r.path][r.method].is_object(),
            "{} missing",
            r.path
        );
    }
    let health = svc.json("/healthz", 200).await;
    assert_eq!(
        (health["database"].as_bool(), health["zenoh"].as_bool()),
        (Some(true), Some(true))
    );
    let metrics = svc.get("/metrics").await;
    assert!(
        metrics
            .content_type
            .starts_with("text/plain; version=0.0.4"),
        "{}",
        metrics.content_type
    );
    assert!(metrics.body.contains("cellnav_mapper_bts 3"));

    // Zenoh: the queryable answers every state, and updates were published.
    let queried = vehicles.query_states().await;
    assert_eq!(queried.len(), 3);
    for (k, s) in &queried {
        assert_eq!(k, &keys::bts(&fleet, &s.tx.key()).expect("key"));
        assert_eq!(s, &states[&s.tx.key()]);
    }
    let mut seen = BTreeMap::new();
    while seen.len() < 3 {
        let (k, payload) = within(published.recv()).await.expect("a published state");
        let s: BtsState = cellnav_proto::decode(&payload).expect("valid state");
        assert_eq!(k, keys::bts(&fleet, &s.tx.key()).expect("key"));
        seen.insert(k, s);
    }
    vehicles.close().await;
    svc.stop().await;
}
