//! The LTE signal-level end to end (issues 5 and 6), with the navigator (also the Zenoh
//! router), the mapper (SQLite, almanac from `cellnav almanac`) and one
//! `cellnav-agent --signal-level` per vehicle as separate processes on loopback
//! ([`common::run_signal_fleet`]); every vehicle's baseband is synthesised and run through the
//! LTE receiver inside its agent.
//!
//! - `scenarios/lte_ground_6_4_2_signal.toml` (the chapter's Section 6.4.2, first 20 s, both
//!   carriers at 1.92 Msps): the navigator's WNLS 2-D RMSE against the simulator's truth
//!   within [`MAX_RMSE_RATIO`] of the measurement-level offline pipeline's
//!   (`cellnav_sim::offline`) for the same scenario and seed, over the same epochs; solutions
//!   for nearly every epoch once the receivers are warmed up; the mapper's eNodeB clock
//!   estimates offset from the truth by one common `c T0` (modulo a frame), within the clock
//!   budget of `fleet.rs` once it is removed.
//! - `scenarios/lte_near_far_signal.toml` (issue 6): the neighbour 6 dB below the serving cell,
//!   which the receivers find only through the serving cell's SIB4, is in the mapper's clock
//!   estimates and among the measurements of the navigator's WNLS solutions (their residuals
//!   name the transmitters used).
//!
//! Run: `cargo build -p cellnav -p cellnav-mapper -p cellnav-navigator -p cellnav-agent &&
//! cargo test -p cellnav-e2e --test signal_fleet_lte -- --nocapture`.

use std::collections::BTreeMap;
mod common;

use std::time::{Duration, Instant};

use cellnav_geo::{EnuFrame, Geodetic, geodetic_to_ecef};
use cellnav_service_common::http_client;
use cellnav_sim::Simulator;
use common::{RunTruth, navigator_id, offline_wnls, run_signal_fleet, run_truth, tx_keys};

const SCENARIO: &str = "scenarios/lte_ground_6_4_2_signal.toml";
const SCENARIO_NEAR_FAR: &str = "scenarios/lte_near_far_signal.toml";
/// Issue 5: the signal-level RMSE within 1.5x of the measurement-level simulation's.
const MAX_RMSE_RATIO: f64 = 1.5;
/// From here on the receivers publish every eNodeB they find and the mapper has their clocks:
/// acquisition of the strongest cell per carrier, the others by identity 1 s later, the 1.4 s
/// of DLL warm-up the front end holds them back, then the mapper's next 1 Hz GNSS epoch, with
/// a second of margin.
const WARM_S: f64 = 4.0;
/// Share of the epochs after [`WARM_S`] that must have a WNLS solution.
const MIN_SOLVED_SHARE: f64 = 0.95;
/// Budget of the eNodeB clock estimates once the common offset is removed (m): the one
/// `fleet.rs` holds the measurement-level fleet to (`MAX_CLOCK_RMSE_M`).
const MAX_CLOCK_RMSE_M: f64 = 4.0;
/// Wall-clock limit for the agents (s).
const AGENT_DEADLINE_S: u64 = 600;
/// The weak neighbour of the near-far scenario.
const WEAK_PCI: u16 = 19;

/// One fleet at a time in this binary: each picks free ports and releases them before its
/// processes bind them, and the other fleet's processes (their outgoing Zenoh connections
/// among them) could take one in between (seen in CI: the mapper's HTTP port "already in
/// use"). Two fleets would also share the two cores.
static ONE_FLEET: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());

/// Waits until the navigator has a solution for `id` at or after `want_ns`.
async fn wait_solution(port: u16, id: &str, want_ns: i64, logs: &std::path::Path) {
    let nav = format!("127.0.0.1:{port}").parse().expect("address");
    let end = Instant::now() + Duration::from_secs(60);
    loop {
        let v = http_client::get(nav, "/v1/vehicles", Duration::from_secs(5))
            .await
            .expect("vehicles")
            .json()
            .expect("json");
        let done = v["vehicles"].as_array().is_some_and(|vs| {
            vs.iter().any(|x| {
                x["id"] == id
                    && x["last_solution_time_ns"]
                        .as_i64()
                        .is_some_and(|t| t >= want_ns)
            })
        });
        if done {
            return;
        }
        assert!(
            Instant::now() < end,
            "the navigator did not catch up with {id}: {v}; logs in {}",
            logs.display()
        );
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
}

/// The mapper's stored clock estimates of `key` minus the truth, after `from_ns`.
async fn clock_errors(port: u16, key: &str, truth: &BTreeMap<i64, f64>, from_ns: i64) -> Vec<f64> {
    let mapper = format!("127.0.0.1:{port}").parse().expect("address");
    let h = http_client::get(
        mapper,
        &format!("/v1/bts/{key}/clock"),
        Duration::from_secs(5),
    )
    .await
    .expect("history")
    .json()
    .expect("json");
    h["items"]
        .as_array()
        .map(|items| {
            items
                .iter()
                .filter_map(|r| {
                    let t = r["time_ns"].as_i64()?;
                    let tr = truth.get(&t)?;
                    (t >= from_ns).then(|| r["clock_bias_m"].as_f64().map(|est| est - tr))?
                })
                .collect()
        })
        .unwrap_or_default()
}

// The synthesis fills every resource element of every eNodeB (a fully loaded network whose
// eNodeBs are synchronised to GPS), so each cell's SSS coincides with every other cell's; the
// receivers cancel the sync symbols of the cells they track (`cellnav_lte::sync_cancel`), which
// is what lets the measurement level's thermal-noise model describe them (without it: 33 m
// against 1.18 m, the static mapper's errors wandering with the SSS cross-interference).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn signal_level_6_4_2_lte_through_the_services_matches_the_measurement_level() {
    let _one = ONE_FLEET.lock().await;
    let Some(fleet) = run_signal_fleet(SCENARIO, AGENT_DEADLINE_S).await else {
        eprintln!("skipping: the service binaries are not built (run `cargo test --workspace`)");
        return;
    };
    let scenario = fleet.scenario.clone();
    eprintln!(
        "agents: {} s of signal per vehicle in {:.1} s wall",
        scenario.duration_s, fleet.agents_wall_s
    );
    let sim = Simulator::new(&scenario).expect("simulator");
    let frame: EnuFrame = *sim.frame();
    let start_ns = sim.start_time().0;
    let id = navigator_id(&scenario);
    let keys = tx_keys(&sim);
    let RunTruth {
        positions: truth,
        clocks,
    } = run_truth(sim, &id, &keys);
    let (offline, offline_sq) = offline_wnls(&scenario, &id, start_ns);

    let warm_ns = start_ns + (WARM_S * 1e9) as i64;
    let last = *truth.keys().last().expect("epochs");
    // The last epoch with pseudoranges is the last truth epoch or the one before it (the fix
    // group of the last 10 ms boundary may need samples past the run).
    wait_solution(fleet.navigator_http, &id, last - 100_000_000, &fleet.tmp).await;
    let nav = format!("127.0.0.1:{}", fleet.navigator_http)
        .parse()
        .expect("address");
    let track = http_client::get(
        nav,
        &format!("/v1/vehicles/{id}/track?format=json&method=wnls"),
        Duration::from_secs(10),
    )
    .await
    .expect("track")
    .json()
    .expect("json");
    let (mut sq, mut sq_offline, mut n, mut n_warm) = (0.0, 0.0, 0usize, 0usize);
    let mut windows: BTreeMap<i64, (f64, f64, usize)> = BTreeMap::new();
    for p in track["points"].as_array().expect("points") {
        let t = p["time_ns"].as_i64().expect("time");
        let g = Geodetic::from_degrees(
            p["lat_deg"].as_f64().expect("lat"),
            p["lon_deg"].as_f64().expect("lon"),
            p["height_m"].as_f64().expect("h"),
        )
        .expect("geodetic");
        let est = frame.ecef_to_enu(&geodetic_to_ecef(&g));
        let tr = truth[&t];
        if t >= warm_ns {
            n_warm += 1;
        }
        let Some(off) = offline_sq.get(&t) else {
            continue; // the offline pipeline had no solution here
        };
        let e2 = (est.x - tr[0]).powi(2) + (est.y - tr[1]).powi(2);
        sq += e2;
        sq_offline += off;
        let w = windows.entry((t - start_ns) / 5_000_000_000).or_default();
        (w.0, w.1, w.2) = (w.0 + e2, w.1 + off, w.2 + 1);
        n += 1;
    }
    let epochs_warm = truth.keys().filter(|&&t| t >= warm_ns).count();
    for (w, (a, b, k)) in &windows {
        eprintln!(
            "  {:>2}-{:>2} s: signal-level {:.3} m, offline {:.3} m over {k} epochs",
            w * 5,
            w * 5 + 5,
            (a / *k as f64).sqrt(),
            (b / *k as f64).sqrt()
        );
    }
    assert!(
        n_warm as f64 >= MIN_SOLVED_SHARE * epochs_warm as f64,
        "{id}: {n_warm} WNLS solutions for the {epochs_warm} epochs after {WARM_S} s; logs in {}",
        fleet.tmp.display()
    );
    assert!(n > 0, "no epoch solved by both");
    let rmse = (sq / n as f64).sqrt();
    let offline_same = (sq_offline / n as f64).sqrt();
    eprintln!(
        "{id}: signal-level networked WNLS 2-D RMSE {rmse:.3} m over {n} epochs; \
         measurement-level offline {offline_same:.3} m over the same epochs \
         ({:.3} m over all its {} epochs); ratio {:.2}",
        offline.rmse_2d_m,
        offline.solved_epochs,
        rmse / offline_same
    );

    // The mapper's clock estimates carry its receiver's common offset `-O_mapper = c T0 - m P`
    // (`cellnav_agent::signal_source`), the same for every eNodeB. Only the eNodeBs the mapper's
    // receivers track have estimates (enb489 may be missed: `cellnav-agent`'s
    // `signal_source_lte` test).
    let probe = cellnav_agent::SignalSource::new(&scenario, "mapper").expect("source");
    let (t0_m, period_m) = (probe.code_epoch_offset_m(), probe.ambiguity_period_m());
    let mut per_bts = Vec::new();
    for key in &keys {
        let d = clock_errors(fleet.mapper_http, key, &clocks[key], warm_ns).await;
        eprintln!("{key}: {} stored clock estimates after {WARM_S} s", d.len());
        if !d.is_empty() {
            per_bts.push((key.clone(), d));
        }
    }
    // The mapper's GNSS epochs after the warm-up: nearly every one has an estimate.
    let gnss_period_ns = (1e9 / scenario.gnss_rate_hz).round() as i64;
    let gnss_epochs = truth
        .keys()
        .filter(|&&t| t >= warm_ns && (t - start_ns) % gnss_period_ns == 0)
        .count();
    let want = (MIN_SOLVED_SHARE * gnss_epochs as f64).floor() as usize;
    assert!(
        per_bts.len() >= 5 && per_bts.iter().all(|(_, d)| d.len() >= want),
        "clock estimates per eNodeB: {:?}",
        per_bts
            .iter()
            .map(|(k, d)| (k, d.len()))
            .collect::<Vec<_>>()
    );
    let all: Vec<f64> = per_bts
        .iter()
        .flat_map(|(_, d)| d.iter().copied())
        .collect();
    let common = all.iter().sum::<f64>() / all.len() as f64;
    let off = (common - t0_m + period_m / 2.0).rem_euclid(period_m) - period_m / 2.0;
    eprintln!(
        "mapper clock estimates minus truth: common offset {common:.1} m, c T0 {t0_m:.1} m, \
         P {period_m:.1} m: {off:.2} m from c T0 modulo P"
    );
    assert!(off.abs() <= MAX_CLOCK_RMSE_M, "common offset {common} m");
    for (key, d) in &per_bts {
        let rmse = (d.iter().map(|x| (x - common).powi(2)).sum::<f64>() / d.len() as f64).sqrt();
        eprintln!(
            "{key}: clock RMSE {rmse:.2} m after the common offset, {} estimates",
            d.len()
        );
        assert!(
            rmse <= MAX_CLOCK_RMSE_M,
            "{key}: clock RMSE {rmse:.2} m (budget {MAX_CLOCK_RMSE_M} m)"
        );
    }
    assert!(
        rmse <= MAX_RMSE_RATIO * offline_same,
        "{id}: signal-level RMSE {rmse:.2} m vs measurement-level {offline_same:.2} m"
    );
    let _ = std::fs::remove_dir_all(&fleet.tmp);
}

/// Issue 6 through the services: the SIB4-found weak neighbour's pseudoranges reach the
/// mapper (its clock is estimated) and the navigator (its WNLS uses them).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn near_far_neighbour_from_sib4_reaches_the_navigator() {
    let _one = ONE_FLEET.lock().await;
    let Some(fleet) = run_signal_fleet(SCENARIO_NEAR_FAR, AGENT_DEADLINE_S).await else {
        eprintln!("skipping: the service binaries are not built (run `cargo test --workspace`)");
        return;
    };
    let scenario = fleet.scenario.clone();
    eprintln!(
        "agents: {} s of signal per vehicle in {:.1} s wall",
        scenario.duration_s, fleet.agents_wall_s
    );
    let sim = Simulator::new(&scenario).expect("simulator");
    let frame: EnuFrame = *sim.frame();
    let start_ns = sim.start_time().0;
    let id = navigator_id(&scenario);
    let keys = tx_keys(&sim);
    let weak = keys
        .iter()
        .find(|k| k.ends_with(&format!("-pci{WEAK_PCI}")))
        .expect("weak neighbour")
        .clone();
    let RunTruth {
        positions: truth,
        mut clocks,
    } = run_truth(sim, &id, &keys);
    let clocks = clocks.remove(&weak).expect("the weak neighbour's clock");
    let last = *truth.keys().last().expect("epochs");
    wait_solution(fleet.navigator_http, &id, last - 100_000_000, &fleet.tmp).await;

    // The mapper estimated the weak neighbour's clock.
    let d = clock_errors(fleet.mapper_http, &weak, &clocks, start_ns).await;
    eprintln!("{weak}: {} clock estimates in the mapper", d.len());
    assert!(d.len() >= 5, "{weak}: {} clock estimates", d.len());

    // The global identity a mapper's receiver decoded (its serving cell's SIB1: PLMN 001-01,
    // cellIdentity = PCI in the synthesis) is in the mapper's REST state of that cell, and
    // no other cell has one.
    let mapper = format!("127.0.0.1:{}", fleet.mapper_http)
        .parse()
        .expect("address");
    let list = http_client::get(mapper, "/v1/bts?system=lte", Duration::from_secs(5))
        .await
        .expect("bts list")
        .json()
        .expect("json");
    let ids: Vec<(u64, String)> = list["items"]
        .as_array()
        .expect("items")
        .iter()
        .filter_map(|b| {
            Some((
                b["tx"]["pci"].as_u64()?,
                b["tx"]["global_id"].as_str()?.to_owned(),
            ))
        })
        .collect();
    eprintln!("global identities in the mapper: {ids:?}");
    assert!(!ids.is_empty(), "no global identity in {list}");
    for (pci, id) in &ids {
        assert_eq!(*id, format!("ecgi:001-01-{pci}"));
    }

    // The navigator's latest WNLS solution used it (its residuals name every measurement).
    let nav = format!("127.0.0.1:{}", fleet.navigator_http)
        .parse()
        .expect("address");
    let sol = http_client::get(
        nav,
        &format!("/v1/vehicles/{id}/solution?method=wnls"),
        Duration::from_secs(5),
    )
    .await
    .expect("solution")
    .json()
    .expect("json");
    let used: Vec<String> = sol["residuals"]
        .as_array()
        .map(|r| {
            r.iter()
                .filter_map(|x| x["tx"].as_str().map(str::to_owned))
                .collect()
        })
        .unwrap_or_default();
    let t = sol["time_ns"].as_i64().expect("time");
    let g = Geodetic::from_degrees(
        sol["lat_deg"].as_f64().expect("lat"),
        sol["lon_deg"].as_f64().expect("lon"),
        sol["height_m"].as_f64().expect("h"),
    )
    .expect("geodetic");
    let est = frame.ecef_to_enu(&geodetic_to_ecef(&g));
    let tr = truth[&t];
    let err = (est.x - tr[0]).hypot(est.y - tr[1]);
    eprintln!(
        "latest WNLS solution at {:.1} s: {} measurements {used:?}, 2-D error {err:.2} m \
         (sigma_h {:.2} m)",
        (t - start_ns) as f64 * 1e-9,
        sol["used"],
        sol["sigma_h_m"].as_f64().unwrap_or(f64::NAN)
    );
    assert!(
        used.contains(&weak),
        "{weak} not among the navigator's measurements {used:?}; logs in {}",
        fleet.tmp.display()
    );
    // With PCI 19 the navigator has the three eNodeBs a 2-D WNLS needs (PCI 152 on 739 MHz
    // was missed by the identity search in the runs measured).
    assert!(used.len() >= 3, "{used:?}");
    let sigma_h = sol["sigma_h_m"].as_f64().expect("sigma");
    assert!(
        err <= 4.0 * sigma_h + 2.0,
        "2-D error {err:.2} m, sigma_h {sigma_h:.2} m"
    );
    let _ = std::fs::remove_dir_all(&fleet.tmp);
}
