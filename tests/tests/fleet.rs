//! A simulated fleet as separate processes: the mapper (SQLite or PostgreSQL), the navigator
//! (also the Zenoh router) and one receiver agent per vehicle of the chapter's 5.4.2
//! experiment grown into a fleet (2 mappers, 2 navigators: four agents), started from the
//! built binaries on loopback, at 20x. Asserted through the REST APIs: every navigator's WNLS
//! accuracy within 1.2x of the offline pipeline for the same scenario and seed, every BTS
//! mapped by the mapper with its clock history in the database, and that history within the
//! clock budget of the scenario tests against the simulator's true BTS clocks.

mod common;

use std::process::Command;
use std::time::{Duration, Instant};

use cellnav_geo::{EnuFrame, Geodetic, geodetic_to_ecef};
use cellnav_service_common::http_client;
use std::collections::BTreeMap;

use cellnav_sim::{Role, Scenario, Simulator};
use common::{
    FleetBinaries, Procs, fleet_binaries, free_port, fresh_fleet, root, wait_http, write_almanac,
};

const SCENARIO: &str = "scenarios/cdma_ground_5_4_2_fleet.toml";

/// Budget of the BTS clock estimates (RMSE against the truth over the stored history), the
/// one the scenario tests hold the offline pipeline to (`crates/cellnav-sim/tests/
/// scenario_budgets.rs`, `MAX_CLOCK_RMSE_M`: WLS from mappers with 1 m GNSS errors, with
/// margin for multipath).
const MAX_CLOCK_RMSE_M: f64 = 4.0;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_fleet_of_processes_matches_the_offline_pipeline() {
    run_fleet(None, false).await;
}

/// The same on PostgreSQL (`DATABASE_URL`, set by `.ci/run`).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_fleet_on_postgresql() {
    match std::env::var("DATABASE_URL") {
        Ok(url) if url.starts_with("postgres") => run_fleet(Some(url), false).await,
        _ => eprintln!("skipping: DATABASE_URL does not name a PostgreSQL database"),
    }
}

/// kill -9 the mapper mid-run and restart it on the same database: afterwards the
/// navigator recovers and no BTS is missing from the REST API or the database.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_fleet_survives_a_killed_mapper() {
    run_fleet(None, true).await;
}

/// One fleet at a time: each is four processes on a 2-core machine, and accelerated time
/// needs the cores.
static SERIAL: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());

async fn run_fleet(database_url: Option<String>, kill_mapper: bool) {
    let _one_at_a_time = SERIAL.lock().await;
    let Some(FleetBinaries {
        cli,
        mapper: mapper_bin,
        navigator: navigator_bin,
        agent: agent_bin,
    }) = fleet_binaries()
    else {
        eprintln!("skipping: the service binaries are not built (run `cargo test --workspace`)");
        return;
    };
    let (fleet_name, tmp) = fresh_fleet("e2e");
    let scenario_path = root().join(SCENARIO);
    let text = std::fs::read_to_string(&scenario_path).expect("scenario");
    let scenario = Scenario::from_toml_str(&text, SCENARIO).expect("valid");
    let almanac = tmp.join("almanac.json");
    write_almanac(&cli, &scenario_path, &almanac);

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
    let db_url = database_url
        .clone()
        .unwrap_or_else(|| format!("sqlite://{}?mode=rwc", db.display()));
    let mut args: Vec<String> = vec![
        format!("--fleet={fleet_name}"),
        format!("--http-listen=127.0.0.1:{mapper_http}"),
        format!("--database-url={db_url}"),
        format!("--almanac={}", almanac.display()),
        "--zenoh-mode=client".into(),
        format!("--zenoh-connect=tcp/127.0.0.1:{zenoh}"),
        "--publish-min-interval-ms=5".into(),
    ];
    args.extend(origin.iter().cloned());
    let mapper_args = args.clone();
    fleet.start("mapper", &mapper_bin, &args, &tmp);
    wait_http(mapper_http, "/healthz", true, Duration::from_secs(60)).await;

    let mut agents = Vec::new();
    for v in &scenario.vehicles {
        let args: Vec<String> = vec![
            format!("--scenario={}", scenario_path.display()),
            format!("--vehicle={}", v.id),
            format!("--fleet={fleet_name}"),
            "--mode=client".into(),
            format!("--connect=tcp/127.0.0.1:{zenoh}"),
            "--speed=20".into(),
        ];
        let out = std::fs::File::create(tmp.join(format!("agent-{}.log", v.id))).expect("log");
        agents.push(
            Command::new(&agent_bin)
                .args(&args)
                .stdout(out.try_clone().expect("log"))
                .stderr(out)
                .spawn()
                .expect("agent"),
        );
    }
    if kill_mapper {
        // Kill once the mapper has absorbed about a third of the run (its BTS states count
        // their clock updates: one per mapper fix), then restart it on the same database at
        // once.
        let mappers = scenario
            .vehicles
            .iter()
            .filter(|v| v.role == Role::Mapper)
            .count() as f64;
        let kill_after_updates =
            (scenario.duration_s * scenario.gnss_rate_hz * mappers / 3.0) as u64;
        let mapper_addr = format!("127.0.0.1:{mapper_http}").parse().expect("address");
        let end = Instant::now() + Duration::from_secs(60);
        loop {
            let updates = http_client::get(mapper_addr, "/v1/bts", Duration::from_secs(5))
                .await
                .ok()
                .and_then(|r| r.json().ok())
                .and_then(|v| {
                    v["items"].as_array().map(|a| {
                        a.iter()
                            .filter_map(|i| i["updates"].as_u64())
                            .min()
                            .unwrap_or(0)
                    })
                })
                .unwrap_or(0);
            if updates >= kill_after_updates {
                break;
            }
            assert!(
                Instant::now() < end,
                "the mapper made no progress; logs in {}",
                tmp.display()
            );
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
        let (_, mapper) = fleet
            .0
            .iter_mut()
            .find(|(n, _)| n == "mapper")
            .expect("mapper");
        mapper.kill().expect("SIGKILL");
        let _ = mapper.wait();
        fleet.0.retain(|(n, _)| n != "mapper");
        fleet.start("mapper-restarted", &mapper_bin, &mapper_args, &tmp);
        wait_http(mapper_http, "/healthz", true, Duration::from_secs(60)).await;
    }
    let end = Instant::now() + Duration::from_secs(180);
    for mut a in agents {
        loop {
            if let Some(status) = a.try_wait().expect("agent status") {
                assert!(
                    status.success(),
                    "an agent failed; logs in {}",
                    tmp.display()
                );
                break;
            }
            if Instant::now() > end {
                let _ = a.kill();
                panic!(
                    "agents did not finish within 180 s; logs in {}",
                    tmp.display()
                );
            }
            tokio::time::sleep(Duration::from_millis(200)).await;
        }
    }

    // Truth of every navigator and BTS clock at every epoch, and the offline reference.
    let sim = Simulator::new(&scenario).expect("simulator");
    let frame: EnuFrame = *sim.frame();
    let tx_keys: Vec<String> = sim
        .transmitters()
        .iter()
        .map(|t| {
            format!(
                "cdma-{}-pn{}",
                t.carrier_hz.round() as u64,
                t.pn_offset.expect("cdma")
            )
        })
        .collect();
    let navigators: Vec<String> = scenario
        .vehicles
        .iter()
        .filter(|v| v.role == Role::Navigator)
        .map(|v| v.id.clone())
        .collect();
    assert!(scenario.vehicles.len() >= 3, "at least 3 agents");
    let mut truth: BTreeMap<String, BTreeMap<i64, [f64; 3]>> = BTreeMap::new();
    let mut clocks: BTreeMap<String, BTreeMap<i64, f64>> = BTreeMap::new();
    for e in sim {
        for id in &navigators {
            if let Some(v) = e.vehicle(id) {
                truth
                    .entry(id.clone())
                    .or_default()
                    .insert(e.time.0, v.truth.position_m);
            }
        }
        for (t, key) in e.transmitters.iter().zip(&tx_keys) {
            clocks
                .entry(key.clone())
                .or_default()
                .insert(e.time.0, t.clock_bias_m);
        }
    }
    let reference = cellnav_sim::offline::run(&scenario, &mut |_, _| {}).expect("offline run");

    let nav = format!("127.0.0.1:{navigator_http}")
        .parse()
        .expect("address");
    for id in &navigators {
        let truth = &truth[id];
        let last = *truth.keys().last().expect("epochs");
        let offline_rmse = reference
            .navigators
            .iter()
            .find(|n| &n.vehicle == id)
            .expect("offline navigator")
            .methods
            .iter()
            .find(|m| m.method == "wnls")
            .expect("wnls")
            .rmse_2d_m;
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
                            .is_some_and(|t| t >= last)
                })
            });
            if done {
                break;
            }
            assert!(
                Instant::now() < end,
                "the navigator did not catch up with {id}; logs in {}",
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
        let (mut sq, mut n) = (0.0, 0usize);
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
            sq += (est.x - tr[0]).powi(2) + (est.y - tr[1]).powi(2);
            n += 1;
        }
        assert!(
            n as f64 >= 0.95 * truth.len() as f64,
            "{id}: {n} WNLS solutions for {} epochs",
            truth.len()
        );
        let rmse = (sq / n as f64).sqrt();
        eprintln!(
            "{id}: networked WNLS 2-D RMSE {rmse:.3} m over {n} epochs; offline {offline_rmse:.3} m"
        );
        assert!(
            rmse <= 1.2 * offline_rmse,
            "{id}: networked WNLS RMSE {rmse:.2} m vs offline {offline_rmse:.2} m"
        );
    }

    let mapper = format!("127.0.0.1:{mapper_http}").parse().expect("address");
    let bts = http_client::get(mapper, "/v1/bts", Duration::from_secs(5))
        .await
        .expect("bts")
        .json()
        .expect("json");
    assert_eq!(bts["total"], 3, "{bts}");
    // The clock history is served from the database: every BTS has rows there.
    for item in bts["items"].as_array().expect("items") {
        let tx = &item["tx"];
        let key = format!("cdma-{}-pn{}", tx["carrier_hz"], tx["pn_offset"]);
        let h = http_client::get(
            mapper,
            &format!("/v1/bts/{key}/clock"),
            Duration::from_secs(5),
        )
        .await
        .expect("history")
        .json()
        .expect("json");
        let rows: Vec<&serde_json::Value> = h
            .as_object()
            .and_then(|o| o.values().find_map(|v| v.as_array()))
            .map(|a| a.iter().collect())
            .unwrap_or_default();
        assert!(
            !rows.is_empty(),
            "{key}: no clock history in the database: {h}"
        );
        // The stored clock estimates against the simulator's true clock at their epochs.
        let truth = &clocks[&key];
        let (mut sq, mut n) = (0.0, 0usize);
        for r in &rows {
            let t = r["time_ns"].as_i64().expect("time_ns");
            let est = r["clock_bias_m"].as_f64().expect("clock_bias_m");
            if let Some(tr) = truth.get(&t) {
                sq += (est - tr).powi(2);
                n += 1;
            }
        }
        assert!(
            n * 10 >= rows.len() * 9,
            "{key}: {n} of {} rows at simulated epochs",
            rows.len()
        );
        let rmse = (sq / n as f64).sqrt();
        eprintln!("{key}: clock RMSE {rmse:.2} m over {n} stored estimates");
        assert!(
            rmse <= MAX_CLOCK_RMSE_M,
            "{key}: clock RMSE {rmse:.2} m over {n} stored estimates (budget {MAX_CLOCK_RMSE_M} m)"
        );
    }
    // Stop the mapper cleanly (SIGKILL is the fault test's job) and check the database.
    drop(fleet);
    if database_url.is_none() {
        assert!(db.exists());
    }
    let _ = std::fs::remove_dir_all(&tmp);
}
