//! The signal-level end to end (issue 4): the chapter's Section 5.4.2 experiment
//! (`scenarios/cdma_ground_5_4_2_signal.toml`, its first 40 s) with every vehicle's baseband
//! synthesised and run through the cdma2000 receiver inside its agent
//! (`cellnav-agent --signal-level`), as separate processes on loopback: the navigator (also
//! the Zenoh router), the mapper (SQLite, almanac from `cellnav almanac`) and one agent per
//! vehicle, as fast as the receivers go. Asserted over REST: the navigator's WNLS 2-D RMSE
//! against the simulator's truth within [`MAX_RMSE_RATIO`] of the measurement-level offline
//! pipeline's (`cellnav_sim::offline`) for the same scenario and seed, over the same epochs;
//! solutions for nearly every epoch once the receivers are warmed up; and the mapper's BTS
//! clock estimates offset from the truth by one common `c T0` (modulo the code period), within
//! the clock budget of `fleet.rs` once it is removed.
//!
//! Run: `cargo build -p cellnav -p cellnav-mapper -p cellnav-navigator -p cellnav-agent &&
//! cargo test -p cellnav-e2e --test signal_fleet -- --nocapture`.

use std::collections::BTreeMap;
mod common;

use std::path::PathBuf;
use std::process::Command;
use std::time::{Duration, Instant};

use cellnav_geo::{EnuFrame, Geodetic, geodetic_to_ecef};
use cellnav_service_common::http_client;
use cellnav_sim::{Role, Scenario, Simulator};
use common::{
    Procs, RunTruth, binary, free_port, navigator_id, offline_wnls, root, run_truth, spawn,
    tx_keys, wait_http,
};

const SCENARIO: &str = "scenarios/cdma_ground_5_4_2_signal.toml";
/// Issue 4: the signal-level RMSE within 1.5x of the measurement-level simulation's.
const MAX_RMSE_RATIO: f64 = 1.5;
/// From here on every BTS is tracked by both receivers and the mapper has published their
/// clocks (acquisition, Sync Channel Message, DLL warm-up `5 / (4 B_DLL)` = 2.5 s at the
/// scenario's 0.5 Hz, then the mapper's next 1 Hz GNSS epoch at 3 s), with a second of
/// margin for the navigator running ahead of the mapper.
const WARM_S: f64 = 4.0;
/// Share of the epochs after [`WARM_S`] that must have a WNLS solution.
const MIN_SOLVED_SHARE: f64 = 0.95;
/// Budget of the BTS clock estimates once the common offset is removed (m): the one
/// `fleet.rs` holds the measurement-level fleet to (`MAX_CLOCK_RMSE_M`).
const MAX_CLOCK_RMSE_M: f64 = 4.0;
/// Wall-clock limit for the agents (s): the receivers run at about real time each.
const AGENT_DEADLINE_S: u64 = 240;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn signal_level_5_4_2_through_the_services_matches_the_measurement_level() {
    let bins: Vec<Option<PathBuf>> = [
        "cellnav",
        "cellnav-mapper",
        "cellnav-navigator",
        "cellnav-agent",
    ]
    .iter()
    .map(|b| binary(b))
    .collect();
    let [
        Some(cli),
        Some(mapper_bin),
        Some(navigator_bin),
        Some(agent_bin),
    ] = <[Option<PathBuf>; 4]>::try_from(bins).expect("four")
    else {
        eprintln!("skipping: the service binaries are not built (run `cargo test --workspace`)");
        return;
    };
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    let fleet_name = format!("sig-{}-{nanos}", std::process::id());
    let tmp = std::env::temp_dir().join(format!("cellnav-{fleet_name}"));
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir_all(&tmp).expect("temp dir");
    let scenario_path = root().join(SCENARIO);
    let text = std::fs::read_to_string(&scenario_path).expect("scenario");
    let scenario = Scenario::from_toml_str(&text, SCENARIO).expect("valid");
    let almanac = tmp.join("almanac.json");
    let status = Command::new(&cli)
        .args([
            "almanac",
            scenario_path.to_str().expect("utf-8"),
            "--out",
            almanac.to_str().expect("utf-8"),
        ])
        .status()
        .expect("cellnav almanac");
    assert!(status.success());

    let (zenoh, mapper_http, navigator_http) = (free_port(), free_port(), free_port());
    let origin = [
        format!("--origin-lat-deg={}", scenario.origin.lat_deg),
        format!("--origin-lon-deg={}", scenario.origin.lon_deg),
        format!("--origin-height-m={}", scenario.origin.height_m),
    ];
    let nav_clock = scenario
        .vehicles
        .iter()
        .find(|v| v.role == Role::Navigator)
        .and_then(|v| v.clock.model().ok())
        .expect("navigator clock");
    let mut fleet = Procs::default();
    let mut args: Vec<String> = vec![
        format!("--fleet={fleet_name}"),
        format!("--http-listen=127.0.0.1:{navigator_http}"),
        "--zenoh-mode=router".into(),
        format!("--zenoh-listen=tcp/127.0.0.1:{zenoh}"),
        format!("--receiver-h0={}", nav_clock.h0),
        format!("--receiver-h-minus2={}", nav_clock.h_minus2),
    ];
    args.extend(origin.iter().cloned());
    fleet.start("navigator", &navigator_bin, &args, &tmp);
    wait_http(
        navigator_http,
        "/openapi.json",
        false,
        Duration::from_secs(60),
    )
    .await;
    let db = tmp.join("mapper.sqlite");
    let mut args: Vec<String> = vec![
        format!("--fleet={fleet_name}"),
        format!("--http-listen=127.0.0.1:{mapper_http}"),
        format!("--database-url=sqlite://{}?mode=rwc", db.display()),
        format!("--almanac={}", almanac.display()),
        "--zenoh-mode=client".into(),
        format!("--zenoh-connect=tcp/127.0.0.1:{zenoh}"),
        "--publish-min-interval-ms=5".into(),
    ];
    args.extend(origin.iter().cloned());
    fleet.start("mapper", &mapper_bin, &args, &tmp);
    wait_http(mapper_http, "/healthz", true, Duration::from_secs(60)).await;

    let started = Instant::now();
    let mut agents = Vec::new();
    for v in &scenario.vehicles {
        let args: Vec<String> = vec![
            format!("--scenario={}", scenario_path.display()),
            format!("--vehicle={}", v.id),
            format!("--fleet={fleet_name}"),
            "--mode=client".into(),
            format!("--connect=tcp/127.0.0.1:{zenoh}"),
            "--signal-level".into(),
            // Real time: both receivers run faster than that (about 1.1x while they decode
            // the Sync and Paging Channels, then about 2x), so the agents publish each epoch
            // at the same wall time and the navigator sees the mapper's clocks of the same
            // epoch, as with the paced simulator in `fleet.rs`. Free-running agents drift
            // seconds apart, and the navigator's predictions of the BTS clocks over that gap
            // add a run-to-run varying error.
            "--speed=1".into(),
        ];
        agents.push(spawn(&format!("agent-{}", v.id), &agent_bin, &args, &tmp));
    }
    let end = Instant::now() + Duration::from_secs(AGENT_DEADLINE_S);
    for a in &mut agents {
        loop {
            if let Some(status) = a.try_wait().expect("agent status") {
                assert!(
                    status.success(),
                    "an agent failed; logs in {}",
                    tmp.display()
                );
                break;
            }
            assert!(
                Instant::now() < end,
                "agents did not finish within {AGENT_DEADLINE_S} s; logs in {}",
                tmp.display()
            );
            tokio::time::sleep(Duration::from_millis(200)).await;
        }
    }
    eprintln!(
        "agents: {} s of signal per vehicle in {:.1} s wall",
        scenario.duration_s,
        started.elapsed().as_secs_f64()
    );

    // Truth of the navigator, and the measurement-level offline reference.
    let sim = Simulator::new(&scenario).expect("simulator");
    let frame: EnuFrame = *sim.frame();
    let start_ns = sim.start_time().0;
    let id = navigator_id(&scenario);
    let tx_keys = tx_keys(&sim);
    let RunTruth {
        positions: truth,
        clocks,
    } = run_truth(sim, &id, &tx_keys);
    let (offline, offline_sq) = offline_wnls(&scenario, &id, start_ns);

    let warm_ns = start_ns + (WARM_S * 1e9) as i64;
    let last = *truth.keys().last().expect("epochs");
    let nav = format!("127.0.0.1:{navigator_http}")
        .parse()
        .expect("address");
    // The last epoch with pseudoranges is the last truth epoch or the one before it (the
    // receiver's final code period may end past the run).
    let want_ns = last - 100_000_000;
    let end = Instant::now() + Duration::from_secs(60);
    loop {
        let v = http_client::get(nav, "/v1/vehicles", Duration::from_secs(5))
            .await
            .expect("vehicles")
            .json()
            .expect("json");
        let done = v["vehicles"].as_array().is_some_and(|vs| {
            vs.iter().any(|x| {
                x["id"] == id.as_str()
                    && x["last_solution_time_ns"]
                        .as_i64()
                        .is_some_and(|t| t >= want_ns)
            })
        });
        if done {
            break;
        }
        assert!(
            Instant::now() < end,
            "the navigator did not catch up with {id}: {v}; logs in {}",
            tmp.display()
        );
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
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
    // Per 5 s window: (signal-level sum sq, offline sum sq, count), for the printout.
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
        let Some(off) = offline_sq.get(&t) else {
            continue; // the offline pipeline had no solution here
        };
        let e2 = (est.x - tr[0]).powi(2) + (est.y - tr[1]).powi(2);
        sq += e2;
        sq_offline += off;
        let w = windows.entry((t - start_ns) / 5_000_000_000).or_default();
        (w.0, w.1, w.2) = (w.0 + e2, w.1 + off, w.2 + 1);
        n += 1;
        if t >= warm_ns {
            n_warm += 1;
        }
    }
    let epochs_warm = truth.keys().filter(|&&t| t >= warm_ns).count();
    assert!(
        n_warm as f64 >= MIN_SOLVED_SHARE * epochs_warm as f64,
        "{id}: {n_warm} WNLS solutions for the {epochs_warm} epochs after {WARM_S} s; logs in {}",
        tmp.display()
    );
    for (w, (a, b, k)) in &windows {
        eprintln!(
            "  {:>2}-{:>2} s: signal-level {:.3} m, offline {:.3} m over {k} epochs",
            w * 5,
            w * 5 + 5,
            (a / *k as f64).sqrt(),
            (b / *k as f64).sqrt()
        );
    }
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
    // (`cellnav_agent::signal_source`): the same for every BTS, so that after removing it
    // they are within the fleet test's clock budget of the truth.
    let probe = cellnav_agent::SignalSource::cdma(&scenario, "mapper").expect("source");
    let (t0_m, period_m) = (probe.code_epoch_offset_m(), probe.ambiguity_period_m());
    let mapper = format!("127.0.0.1:{mapper_http}").parse().expect("address");
    let mut per_bts = Vec::new();
    for key in &tx_keys {
        let h = http_client::get(
            mapper,
            &format!("/v1/bts/{key}/clock"),
            Duration::from_secs(5),
        )
        .await
        .expect("history")
        .json()
        .expect("json");
        let d: Vec<f64> = h["items"]
            .as_array()
            .expect("items")
            .iter()
            .filter_map(|r| {
                let t = r["time_ns"].as_i64()?;
                let tr = clocks[key].get(&t)?;
                (t >= warm_ns).then(|| r["clock_bias_m"].as_f64().map(|est| est - tr))?
            })
            .collect();
        assert!(d.len() >= 20, "{key}: {} stored clock estimates", d.len());
        per_bts.push((key.clone(), d));
    }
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
    drop(fleet);
    assert!(db.exists());
    let _ = std::fs::remove_dir_all(&tmp);
}
