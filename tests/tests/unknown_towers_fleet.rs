//! Collaborative mapping of unknown towers as separate processes (issue 17): the
//! `scenarios/unknown_towers_fleet.toml` fleet (eight unsurveyed sites, five with a coarse
//! database prior in the almanac, three not in it at all; three mapping cars, two
//! navigators) run by the built binaries on loopback at 20x: navigator (also the Zenoh
//! router), mapper (SQLite or PostgreSQL), one agent per vehicle. Asserted through the REST
//! APIs and against the simulator's truth:
//! - every tower ends mapped (`position_source = mapped`), within 10 m of the truth (twice
//!   the 5 m goal, which the offline Monte Carlo of `crates/cellnav-sim/tests/
//!   unknown_towers.rs` holds statistically), with a 95 % ellipse and a position history in
//!   the database that went from prior-only to mapped;
//! - with a mapper killed (SIGKILL) once some towers are mapped and restarted on the same
//!   database: the towers it had mapped 600 ms (three flush intervals) before the kill are
//!   mapped again at once, with at least the observations they had then, and mapping goes
//!   on;
//! - each navigator's WNLS RMSE from the time every tower is mapped (plus a minute for the
//!   networked map to settle) within 1.3x of the offline run of the same scenario with every
//!   tower surveyed.

mod common;

use std::collections::BTreeMap;
use std::process::Command;
use std::time::{Duration, Instant};

use cellnav_geo::{Geodetic, geodetic_to_ecef};
use cellnav_service_common::http_client;
use cellnav_sim::{Role, Scenario, Simulator, offline};
use common::{
    FleetBinaries, Procs, fleet_binaries, free_port, fresh_fleet, root, tx_keys, wait_http,
    write_almanac,
};

const SCENARIO: &str = "scenarios/unknown_towers_fleet.toml";
const SPEED: f64 = 20.0;
const MAX_FINAL_ERROR_M: f64 = 10.0;
const MAX_RMSE_RATIO: f64 = 1.3;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_fleet_maps_unknown_towers_through_a_killed_mapper() {
    run(None, true).await;
}

/// The same on PostgreSQL (`DATABASE_URL`, set by `.ci/run`), without the kill.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_fleet_maps_unknown_towers_on_postgresql() {
    match std::env::var("DATABASE_URL") {
        Ok(url) if url.starts_with("postgres") => run(Some(url), false).await,
        _ => eprintln!("skipping: DATABASE_URL does not name a PostgreSQL database"),
    }
}

/// One fleet at a time: each is seven processes on a 2-core machine.
static SERIAL: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());

async fn get_json(port: u16, path: &str) -> Option<serde_json::Value> {
    let addr = format!("127.0.0.1:{port}").parse().ok()?;
    http_client::get(addr, path, Duration::from_secs(10))
        .await
        .ok()
        .and_then(|r| r.json().ok())
}

/// The mapper's BTS states by key.
async fn states(port: u16) -> BTreeMap<String, serde_json::Value> {
    let mut out = BTreeMap::new();
    if let Some(v) = get_json(port, "/v1/bts?limit=1000").await {
        for item in v["items"].as_array().into_iter().flatten() {
            if let Ok(tx) =
                serde_json::from_value::<cellnav_proto::ids::TransmitterId>(item["tx"].clone())
            {
                out.insert(tx.key(), item.clone());
            }
        }
    }
    out
}

fn mapped(states: &BTreeMap<String, serde_json::Value>) -> BTreeMap<String, u64> {
    states
        .iter()
        .filter(|(_, s)| s["position_source"] == "mapped")
        .map(|(k, s)| (k.clone(), s["mapping_observations"].as_u64().unwrap_or(0)))
        .collect()
}

async fn run(database_url: Option<String>, kill_mapper: bool) {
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
    let (fleet_name, tmp) = fresh_fleet("e2e-ut");
    let scenario_path = root().join(SCENARIO);
    let text = std::fs::read_to_string(&scenario_path).expect("scenario");
    let scenario = Scenario::from_toml_str(&text, SCENARIO).expect("valid");
    let almanac = tmp.join("almanac.json");
    write_almanac(&cli, &scenario_path, &almanac);
    // The almanac holds the five database priors and nothing of the three unknown sites.
    let entries: Vec<serde_json::Value> =
        serde_json::from_str(&std::fs::read_to_string(&almanac).expect("almanac")).expect("json");
    assert_eq!(entries.len(), 5);
    assert!(entries.iter().all(|e| e["kind"] == "database"));
    let database: Vec<String> = entries
        .iter()
        .filter_map(|e| {
            serde_json::from_value::<cellnav_proto::ids::TransmitterId>(e["tx"].clone()).ok()
        })
        .map(|t| t.key())
        .collect();
    assert_eq!(database.len(), 5);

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
    // The scenario's estimator settings (its multipath floor) for both services, as the
    // offline pipeline uses them.
    let floor = scenario.estimators.pseudorange_sigma_floor_m;
    let settings = format!("[fleet_config]\npseudorange_sigma_floor_m = {floor:?}\n");
    let (mapper_toml, navigator_toml) = (tmp.join("mapper.toml"), tmp.join("navigator.toml"));
    std::fs::write(&mapper_toml, &settings).expect("mapper.toml");
    std::fs::write(&navigator_toml, &settings).expect("navigator.toml");
    let mut fleet = Procs::default();
    let mut args: Vec<String> = vec![
        format!("--config={}", navigator_toml.display()),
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
    let db_url = database_url
        .clone()
        .unwrap_or_else(|| format!("sqlite://{}?mode=rwc", tmp.join("mapper.sqlite").display()));
    let mut args: Vec<String> = vec![
        format!("--config={}", mapper_toml.display()),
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
            format!("--speed={SPEED}"),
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
    let run_s = scenario.duration_s / SPEED;
    if kill_mapper {
        // Kill once at least three towers are mapped and some are not.
        let end = Instant::now() + Duration::from_secs_f64(run_s + 60.0);
        let before = loop {
            let m = mapped(&states(mapper_http).await);
            if m.len() >= 3 && m.len() < 8 {
                break m;
            }
            assert!(
                m.len() < 8 && Instant::now() < end,
                "no moment with 3-7 towers mapped ({} mapped); logs in {}",
                m.len(),
                tmp.display()
            );
            tokio::time::sleep(Duration::from_millis(100)).await;
        };
        // What the mapper served then has been flushed to the database a few flush
        // intervals (200 ms) later; everything it gathers after is at risk.
        tokio::time::sleep(Duration::from_millis(600)).await;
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
        let after = mapped(&states(mapper_http).await);
        for (key, obs) in &before {
            let restored = after.get(key).copied();
            assert!(
                restored.is_some_and(|r| r >= *obs),
                "{key}: mapped with {obs} observations before the kill, {restored:?} after; \
                 logs in {}",
                tmp.display()
            );
        }
        eprintln!(
            "killed with {} towers mapped ({before:?}); restored {after:?}",
            before.len()
        );
    }
    let end = Instant::now() + Duration::from_secs_f64(run_s + 180.0);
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
                panic!("agents did not finish; logs in {}", tmp.display());
            }
            tokio::time::sleep(Duration::from_millis(200)).await;
        }
    }

    // Every tower mapped near its truth, with an ellipse and a position history.
    let sim = Simulator::new(&scenario).expect("simulator");
    let frame = *sim.frame();
    let keys = tx_keys(&sim);
    let truth: BTreeMap<String, [f64; 3]> = keys
        .iter()
        .zip(sim.transmitters())
        .map(|(k, t)| (k.clone(), t.position_m))
        .collect();
    let end = Instant::now() + Duration::from_secs(30);
    let last = loop {
        let s = states(mapper_http).await;
        if mapped(&s).len() == 8 || Instant::now() > end {
            break s;
        }
        tokio::time::sleep(Duration::from_millis(200)).await;
    };
    for (key, t) in &truth {
        let s = &last[key];
        assert_eq!(s["position_source"], "mapped", "{key}: {s}");
        let p: [f64; 3] = serde_json::from_value(s["position_ecef_m"].clone()).expect("position");
        let enu = frame.ecef_to_enu(&nalgebra::Vector3::from(p));
        let err = ((enu.x - t[0]).powi(2) + (enu.y - t[1]).powi(2)).sqrt();
        eprintln!(
            "{key}: mapped {err:.2} m off, 95 % semi-major {} m, {} observations",
            s["ellipse_95"]["semi_major_m"], s["mapping_observations"]
        );
        assert!(err <= MAX_FINAL_ERROR_M, "{key}: mapped {err:.2} m off");
        assert!(
            s["ellipse_95"]["semi_major_m"]
                .as_f64()
                .is_some_and(|v| v > 0.0)
        );
        let h = get_json(mapper_http, &format!("/v1/bts/{key}/position"))
            .await
            .expect("position history");
        let sources: Vec<&str> = h["items"]
            .as_array()
            .expect("items")
            .iter()
            .filter_map(|r| r["source"].as_str())
            .collect();
        assert_eq!(sources.last(), Some(&"mapped"), "{key}: {h}");
        // A tower with a database entry was listed with its prior before it was mapped.
        if database.contains(key) {
            assert_eq!(sources.first(), Some(&"prior_only"), "{key}: {h}");
        }
    }

    // Navigators once every tower is mapped, against the surveyed twin offline.
    let reference = offline::run_compared(&scenario, &mut |_, _| {}).expect("offline");
    let from_s = reference.map_complete_s.expect("offline map completes") + 60.0;
    let twin = offline::surveyed_twin(&scenario).expect("unsurveyed towers");
    let surveyed = offline::run(&twin, &mut |_, _| {}).expect("surveyed run");
    let frame = *sim.frame();
    let start_ns = Simulator::new(&scenario).expect("simulator").start_time().0;
    for nav in surveyed.navigators.iter() {
        let id = &nav.vehicle;
        let wnls = nav
            .methods
            .iter()
            .find(|m| m.method == "wnls")
            .expect("wnls");
        let pts: Vec<_> = wnls.track.iter().filter(|p| p.t_s >= from_s).collect();
        let want = (pts
            .iter()
            .map(|p| {
                (p.estimate_m[0] - p.truth_m[0]).powi(2) + (p.estimate_m[1] - p.truth_m[1]).powi(2)
            })
            .sum::<f64>()
            / pts.len() as f64)
            .sqrt();
        let truth_at: BTreeMap<i64, [f64; 3]> = wnls
            .track
            .iter()
            .map(|p| (start_ns + (p.t_s * 1e9).round() as i64, p.truth_m))
            .collect();
        let track = get_json(
            navigator_http,
            &format!("/v1/vehicles/{id}/track?format=json&method=wnls"),
        )
        .await
        .expect("track");
        let (mut sq, mut n) = (0.0, 0usize);
        for p in track["points"].as_array().expect("points") {
            let t = p["time_ns"].as_i64().expect("time");
            if ((t - start_ns) as f64) * 1e-9 < from_s {
                continue;
            }
            let Some(tr) = truth_at.get(&t) else { continue };
            let g = Geodetic::from_degrees(
                p["lat_deg"].as_f64().expect("lat"),
                p["lon_deg"].as_f64().expect("lon"),
                p["height_m"].as_f64().expect("h"),
            )
            .expect("geodetic");
            let est = frame.ecef_to_enu(&geodetic_to_ecef(&g));
            sq += (est.x - tr[0]).powi(2) + (est.y - tr[1]).powi(2);
            n += 1;
        }
        assert!(
            n as f64 >= 0.8 * pts.len() as f64,
            "{id}: {n} solutions for {} epochs",
            pts.len()
        );
        let rmse = (sq / n as f64).sqrt();
        eprintln!(
            "{id}: networked WNLS RMSE from {from_s:.0} s with mapped towers {rmse:.2} m; \
             offline with surveyed towers {want:.2} m ({:.2}x)",
            rmse / want
        );
        assert!(
            rmse <= MAX_RMSE_RATIO * want,
            "{id}: {rmse:.2} m vs {want:.2} m surveyed; logs in {}",
            tmp.display()
        );
    }
}
