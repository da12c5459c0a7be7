//! Helpers of the end-to-end tests that start the real binaries: where the workspace and the
//! built binaries are, free ports, processes killed when a test ends however it ends, and
//! waiting on an HTTP condition (never a fixed sleep as synchronisation).
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use std::collections::BTreeMap;

use cellnav_proto::ids::TransmitterId;
use cellnav_service_common::http_client;
use cellnav_sim::{Role, Scenario, Simulator};

/// The workspace root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A binary of the workspace next to the test executable, when it is built.
pub fn binary(name: &str) -> Option<PathBuf> {
    let exe = std::env::current_exe().ok()?;
    let path = exe.parent()?.parent()?.join(name);
    path.exists().then_some(path)
}

/// A TCP port free on loopback right now.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

/// Starts `bin` with `args`, its output in `log_dir/{name}.log`.
pub fn spawn(name: &str, bin: &Path, args: &[String], log_dir: &Path) -> Child {
    let out = std::fs::File::create(log_dir.join(format!("{name}.log"))).expect("log file");
    Command::new(bin)
        .args(args)
        .env("RUST_LOG", "warn")
        .stdout(out.try_clone().expect("log"))
        .stderr(out)
        .stdin(Stdio::null())
        .spawn()
        .unwrap_or_else(|e| panic!("starting {name}: {e}"))
}

/// Named processes, killed when the test ends, however it ends.
#[derive(Default)]
pub struct Procs(pub Vec<(String, Child)>);

impl Procs {
    /// Starts a process (see [`spawn`]) and keeps it.
    pub fn start(&mut self, name: &str, bin: &Path, args: &[String], log_dir: &Path) {
        self.0
            .push((name.to_string(), spawn(name, bin, args, log_dir)));
    }
}

impl Drop for Procs {
    fn drop(&mut self) {
        for (_, child) in &mut self.0 {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// Waits until `http://127.0.0.1:{port}{path}` answers (with 200 when `healthy`).
pub async fn wait_http(port: u16, path: &str, healthy: bool, deadline: Duration) {
    let addr = format!("127.0.0.1:{port}").parse().expect("address");
    let end = Instant::now() + deadline;
    loop {
        if let Ok(r) = http_client::get(addr, path, Duration::from_secs(2)).await
            && (!healthy || r.status == 200)
        {
            return;
        }
        assert!(
            Instant::now() < end,
            "http://127.0.0.1:{port}{path} not up within {deadline:?}"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

/// A signal-level fleet run to its end (see [`run_signal_fleet`]).
pub struct SignalFleet {
    /// The navigator and the mapper, still running (killed on drop).
    pub procs: Procs,
    /// Logs, almanac and database.
    pub tmp: PathBuf,
    /// The scenario run.
    pub scenario: cellnav_sim::Scenario,
    /// Navigator HTTP port on loopback.
    pub navigator_http: u16,
    /// Mapper HTTP port on loopback.
    pub mapper_http: u16,
    /// Wall time of the agents (s).
    pub agents_wall_s: f64,
}

/// The four service binaries of a fleet test, when all are built.
pub struct FleetBinaries {
    /// `cellnav`.
    pub cli: PathBuf,
    /// `cellnav-mapper`.
    pub mapper: PathBuf,
    /// `cellnav-navigator`.
    pub navigator: PathBuf,
    /// `cellnav-agent`.
    pub agent: PathBuf,
}

/// [`FleetBinaries`], or `None` when one is not built.
pub fn fleet_binaries() -> Option<FleetBinaries> {
    Some(FleetBinaries {
        cli: binary("cellnav")?,
        mapper: binary("cellnav-mapper")?,
        navigator: binary("cellnav-navigator")?,
        agent: binary("cellnav-agent")?,
    })
}

/// A fleet name of its own (`{prefix}-{pid}-{nanos}`, so concurrent tests and reruns on a
/// shared database never mix) and a fresh temporary directory for its logs and files.
pub fn fresh_fleet(prefix: &str) -> (String, PathBuf) {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    let fleet_name = format!("{prefix}-{}-{nanos}", std::process::id());
    let tmp = std::env::temp_dir().join(format!("cellnav-{fleet_name}"));
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir_all(&tmp).expect("temp dir");
    (fleet_name, tmp)
}

/// Writes the mapper almanac of the scenario at `scenario_path` to `out` with `cellnav almanac`.
pub fn write_almanac(cli: &Path, scenario_path: &Path, out: &Path) {
    let status = Command::new(cli)
        .args([
            "almanac",
            scenario_path.to_str().expect("utf-8"),
            "--out",
            out.to_str().expect("utf-8"),
        ])
        .status()
        .expect("cellnav almanac");
    assert!(
        status.success(),
        "cellnav almanac {}",
        scenario_path.display()
    );
}

/// Starts the navigator (Zenoh router), the mapper (SQLite, almanac from `cellnav almanac`)
/// and one `cellnav-agent --signal-level --speed=1` per vehicle of the scenario at `rel`
/// (relative to the workspace root), as processes on loopback, and waits until every agent has
/// ended successfully (within `deadline_s`). `None` when the binaries are not built.
pub async fn run_signal_fleet(rel: &str, deadline_s: u64) -> Option<SignalFleet> {
    let FleetBinaries {
        cli,
        mapper: mapper_bin,
        navigator: navigator_bin,
        agent: agent_bin,
    } = fleet_binaries()?;
    let (fleet_name, tmp) = fresh_fleet("sig");
    let scenario_path = root().join(rel);
    let text = std::fs::read_to_string(&scenario_path).expect("scenario");
    let scenario = cellnav_sim::Scenario::from_toml_str(&text, rel).expect("valid");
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
        .find(|v| v.role == cellnav_sim::Role::Navigator)
        .and_then(|v| v.clock.model().ok())
        .expect("navigator clock");
    let mut procs = Procs::default();
    let mut args: Vec<String> = vec![
        format!("--fleet={fleet_name}"),
        format!("--http-listen=127.0.0.1:{navigator_http}"),
        "--zenoh-mode=router".into(),
        format!("--zenoh-listen=tcp/127.0.0.1:{zenoh}"),
        format!("--receiver-h0={}", nav_clock.h0),
        format!("--receiver-h-minus2={}", nav_clock.h_minus2),
    ];
    args.extend(origin.iter().cloned());
    procs.start("navigator", &navigator_bin, &args, &tmp);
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
    procs.start("mapper", &mapper_bin, &args, &tmp);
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
            // Real time, so that the agents publish each epoch at the same wall time and the
            // navigator sees the mapper's clocks of the same epoch (`signal_fleet.rs`).
            "--speed=1".into(),
        ];
        agents.push(spawn(&format!("agent-{}", v.id), &agent_bin, &args, &tmp));
    }
    let end = Instant::now() + Duration::from_secs(deadline_s);
    let kill = |agents: &mut Vec<Child>| {
        for a in agents.iter_mut() {
            let _ = a.kill();
            let _ = a.wait();
        }
    };
    while !agents.is_empty() {
        let mut i = 0;
        while i < agents.len() {
            match agents[i].try_wait().expect("agent status") {
                Some(status) if status.success() => {
                    // Reaped by try_wait; wait returns its status at once.
                    let _ = agents.remove(i).wait();
                }
                Some(_) => {
                    kill(&mut agents);
                    panic!("an agent failed; logs in {}", tmp.display());
                }
                None => i += 1,
            }
        }
        if agents.is_empty() {
            break;
        }
        if Instant::now() >= end {
            kill(&mut agents);
            panic!(
                "agents did not finish within {deadline_s} s; logs in {}",
                tmp.display()
            );
        }
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    Some(SignalFleet {
        procs,
        tmp,
        scenario,
        navigator_http,
        mapper_http,
        agents_wall_s: started.elapsed().as_secs_f64(),
    })
}

/// The scenario's navigator (the vehicle the signal-level checks read back).
pub fn navigator_id(s: &Scenario) -> String {
    s.vehicles
        .iter()
        .find(|v| v.role == Role::Navigator)
        .map(|v| v.id.clone())
        .expect("a navigator")
}

/// Wire keys of the scenario's transmitters (PN offset or PCI), in simulator order.
pub fn tx_keys(sim: &Simulator) -> Vec<String> {
    sim.transmitters()
        .iter()
        .map(|t| {
            let carrier = t.carrier_hz.round() as u64;
            match (t.pn_offset, t.pci) {
                (Some(pn), _) => TransmitterId::cdma(carrier, pn),
                (None, pci) => TransmitterId::lte(carrier, pci.expect("a PN offset or a PCI")),
            }
            .key()
        })
        .collect()
}

/// The simulator's truth along a run, by epoch (GPS ns): `vehicle`'s position and each
/// transmitter's clock bias (m) under its key of `keys` (simulator order).
pub struct RunTruth {
    pub positions: BTreeMap<i64, [f64; 3]>,
    pub clocks: BTreeMap<String, BTreeMap<i64, f64>>,
}

/// Runs `sim` through and keeps [`RunTruth`].
pub fn run_truth(sim: Simulator, vehicle: &str, keys: &[String]) -> RunTruth {
    let mut truth = RunTruth {
        positions: BTreeMap::new(),
        clocks: BTreeMap::new(),
    };
    for e in sim {
        if let Some(v) = e.vehicle(vehicle) {
            truth.positions.insert(e.time.0, v.truth.position_m);
        }
        for (t, key) in e.transmitters.iter().zip(keys) {
            truth
                .clocks
                .entry(key.clone())
                .or_default()
                .insert(e.time.0, t.clock_bias_m);
        }
    }
    truth
}

/// The measurement-level offline WNLS of `vehicle` (the reference of the signal-level
/// checks): its report, and its squared 2-D error by epoch (GPS ns; the track's times are
/// seconds from `start_ns`).
pub fn offline_wnls(
    scenario: &Scenario,
    vehicle: &str,
    start_ns: i64,
) -> (cellnav_sim::report::MethodReport, BTreeMap<i64, f64>) {
    let reference = cellnav_sim::offline::run(scenario, &mut |_, _| {}).expect("offline run");
    let wnls = reference
        .navigators
        .into_iter()
        .find(|n| n.vehicle == vehicle)
        .expect("offline navigator")
        .methods
        .into_iter()
        .find(|m| m.method == "wnls")
        .expect("wnls");
    let sq = wnls
        .track
        .iter()
        .map(|p| {
            let t = start_ns + (p.t_s * 1e9).round() as i64;
            let e2 =
                (p.estimate_m[0] - p.truth_m[0]).powi(2) + (p.estimate_m[1] - p.truth_m[1]).powi(2);
            (t, e2)
        })
        .collect();
    (wnls, sq)
}
