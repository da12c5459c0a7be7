//! `cellnav demo` over the network: one process starts a Zenoh router on loopback, the mapper
//! service (SQLite file), the navigator service and one receiver agent per vehicle of the
//! demo scenario, all over real Zenoh sessions, runs the scenario at accelerated time, then
//! reads the navigator's tracks back over its REST API and scores them against the truth.

use std::net::SocketAddr;
use std::path::Path;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use cellnav_agent::{AgentConfig, AgentProgress, SimulatorSource};
use cellnav_geo::{EnuFrame, Geodetic, geodetic_to_ecef};
use cellnav_service_common::http_client;
use cellnav_service_common::shutdown;
use cellnav_service_common::zenoh_cfg::ZenohSettings;
use cellnav_sim::measurement::to_vector3;
use cellnav_sim::offline::fleet_config;
use cellnav_sim::{Role, Scenario};
use nalgebra::Vector3;
use tokio::net::TcpListener;
use tokio::sync::watch;

/// Fleet name of the demo.
pub const FLEET: &str = "demo";

/// Options of the networked demo.
#[derive(Debug, Clone)]
pub struct NetOptions {
    /// Time acceleration of the agents.
    pub speed: f64,
    /// Mapper HTTP address (port 0 = any free port).
    pub mapper_http: String,
    /// Navigator HTTP address.
    pub navigator_http: String,
    /// SQLite file of the mapper.
    pub database: std::path::PathBuf,
    /// Keep serving after the run until Ctrl-C.
    pub serve: bool,
    /// Show progress on stderr.
    pub progress: bool,
}

/// Accuracy of one navigator method, read back over HTTP.
#[derive(Debug, Clone, serde::Serialize)]
pub struct NetAccuracy {
    /// Vehicle.
    pub vehicle: String,
    /// `wnls` or `ekf`.
    pub method: String,
    /// Solutions compared with the truth.
    pub solutions: usize,
    /// Horizontal RMSE (m).
    pub rmse_2d_m: f64,
    /// Largest horizontal error (m).
    pub max_2d_m: f64,
}

/// What the networked demo produced.
#[derive(Debug, Clone, serde::Serialize)]
pub struct NetReport {
    /// Accuracy per vehicle and method.
    pub accuracy: Vec<NetAccuracy>,
    /// BTS the mapper serves.
    pub bts: usize,
    /// Of them, by position source (`surveyed`, `mapped`, `prior_only`).
    pub bts_by_source: std::collections::BTreeMap<String, usize>,
    /// Mapper REST base URL.
    pub mapper_url: String,
    /// Navigator REST base URL.
    pub navigator_url: String,
}

async fn bind(addr: &str) -> Result<TcpListener> {
    match TcpListener::bind(addr).await {
        Ok(l) => Ok(l),
        // The default port is taken (another demo?): any free port will do.
        Err(_) => Ok(TcpListener::bind("127.0.0.1:0").await?),
    }
}

fn free_port() -> Result<u16> {
    Ok(std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port())
}

async fn wait_healthy(addr: SocketAddr, what: &str) -> Result<()> {
    let deadline = tokio::time::Instant::now() + Duration::from_secs(60);
    loop {
        if let Ok(r) = http_client::get(addr, "/healthz", Duration::from_secs(2)).await
            && r.status == 200
        {
            return Ok(());
        }
        if tokio::time::Instant::now() > deadline {
            bail!("{what} at http://{addr} did not become healthy within 60 s");
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

/// Runs the networked demo.
pub fn run(scenario: &Scenario, opts: &NetOptions) -> Result<NetReport> {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("starting the tokio runtime")?;
    rt.block_on(run_async(scenario, opts))
}

async fn run_async(scenario: &Scenario, opts: &NetOptions) -> Result<NetReport> {
    let origin = Geodetic::from_degrees(
        scenario.origin.lat_deg,
        scenario.origin.lon_deg,
        scenario.origin.height_m,
    )?;
    let frame = EnuFrame::new(origin);
    let hub_endpoint = format!("tcp/127.0.0.1:{}", free_port()?);
    let hub = cellnav_service_common::zenoh_cfg::open(&ZenohSettings {
        mode: Some("router".into()),
        listen: vec![hub_endpoint.clone()],
        ..ZenohSettings::default()
    })
    .await
    .context("starting the demo's Zenoh router")?;
    let client = ZenohSettings {
        mode: Some("client".into()),
        connect: vec![hub_endpoint.clone()],
        ..ZenohSettings::default()
    };
    let (trigger, stop) = shutdown::channel();
    let fleet = fleet_config(&scenario.estimators);

    if let Some(dir) = opts.database.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    // The demo replays its scenario from t = 0: a map restored from an earlier run would sit
    // at the end of that run and (rightly) refuse every older observation.
    for suffix in ["", "-wal", "-shm"] {
        let path = std::path::PathBuf::from(format!("{}{suffix}", opts.database.display()));
        match std::fs::remove_file(&path) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => {
                return Err(e)
                    .with_context(|| format!("removing the old demo database {}", path.display()));
            }
        }
    }
    let mapper_cfg = cellnav_mapper::Config {
        fleet: FLEET.into(),
        zenoh: client.clone(),
        database_url: sqlite_url(&opts.database),
        origin_lat_deg: scenario.origin.lat_deg,
        origin_lon_deg: scenario.origin.lon_deg,
        origin_height_m: scenario.origin.height_m,
        almanac: cellnav_agent::almanac(scenario)?,
        fleet_config: fleet,
        // At accelerated time the wall-clock rate limit of BTS updates must shrink with the
        // speed, or the navigator's copy of the map lags by seconds of scenario time.
        publish_min_interval_ms: ((100.0 / opts.speed).round() as u64).max(1),
        ..cellnav_mapper::Config::default()
    };
    let receiver_clock = scenario
        .vehicles
        .iter()
        .find(|v| v.role == Role::Navigator)
        .and_then(|v| v.clock.model().ok())
        .unwrap_or_else(|| cellnav_estimation::ClockPreset::Tcxo.model());
    let nav_cfg = cellnav_navigator::Config {
        fleet: FLEET.into(),
        zenoh: client.clone(),
        origin_lat_deg: scenario.origin.lat_deg,
        origin_lon_deg: scenario.origin.lon_deg,
        origin_height_m: scenario.origin.height_m,
        fleet_config: fleet,
        receiver_clock,
        ..cellnav_navigator::Config::default()
    };
    let mapper_listener = bind(&opts.mapper_http).await?;
    let navigator_listener = bind(&opts.navigator_http).await?;
    let mapper_addr = mapper_listener.local_addr()?;
    let navigator_addr = navigator_listener.local_addr()?;
    let mapper = tokio::spawn(cellnav_mapper::serve(
        mapper_cfg,
        Some(mapper_listener),
        stop.clone(),
    ));
    let navigator = tokio::spawn(cellnav_navigator::serve(
        nav_cfg,
        Some(navigator_listener),
        stop.clone(),
    ));
    wait_healthy(mapper_addr, "the mapper").await?;

    // One agent per vehicle, mappers first so the map exists when navigators start.
    let mut agents = Vec::new();
    let mut truths = Vec::new();
    let mut progress_rx = Vec::new();
    let mut total_epochs = 0u64;
    for v in &scenario.vehicles {
        let source = SimulatorSource::new(scenario, &v.id)?;
        total_epochs += source.epoch_count();
        truths.push((v.id.clone(), v.role, source.truth()));
        let mut cfg = AgentConfig::new(FLEET, &v.id);
        cfg.zenoh = client.clone();
        cfg.speed = opts.speed;
        if v.role == Role::Navigator {
            // The chapter's navigators solve in 2-D with their known, constant height.
            let start = cellnav_sim::Trajectory::new(&v.trajectory)?.position_m(0.0);
            cfg.known_height_m = Some(scenario.origin.height_m + start.z);
        }
        let (tx, rx) = watch::channel(AgentProgress::default());
        progress_rx.push(rx);
        agents.push(tokio::spawn(cellnav_agent::serve(
            cfg,
            Box::new(source),
            stop.clone(),
            Some(tx),
        )));
    }
    wait_healthy(navigator_addr, "the navigator").await.ok();
    let bar = crate::progress::EpochProgress::new(opts.progress, "agents publishing");
    loop {
        let done: u64 = progress_rx
            .iter()
            .map(|r| r.borrow().epochs_published)
            .sum();
        bar.update(done as usize, total_epochs as usize);
        if agents.iter().all(|a| a.is_finished()) {
            break;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    bar.finish();
    for a in agents {
        a.await.context("agent task")??;
    }
    let accuracy = score(navigator_addr, &frame, &truths).await?;
    let listed = http_client::get(mapper_addr, "/v1/bts?limit=1000", Duration::from_secs(10))
        .await?
        .json()?;
    let bts = listed["total"].as_u64().unwrap_or(0) as usize;
    let mut bts_by_source = std::collections::BTreeMap::new();
    for item in listed["items"].as_array().into_iter().flatten() {
        if let Some(source) = item["position_source"].as_str() {
            *bts_by_source.entry(source.to_string()).or_insert(0) += 1;
        }
    }
    let report = NetReport {
        accuracy,
        bts,
        bts_by_source,
        mapper_url: format!("http://{mapper_addr}"),
        navigator_url: format!("http://{navigator_addr}"),
    };
    if opts.serve {
        eprintln!(
            "serving: mapper {} navigator {} (Zenoh router {hub_endpoint}); Ctrl-C to stop",
            report.mapper_url, report.navigator_url
        );
        shutdown::on_ctrl_c().wait().await;
    }
    trigger.trigger();
    let _ = tokio::time::timeout(Duration::from_secs(10), mapper).await;
    let _ = tokio::time::timeout(Duration::from_secs(10), navigator).await;
    let _ = hub.close().await;
    Ok(report)
}

fn sqlite_url(path: &Path) -> String {
    format!("sqlite://{}?mode=rwc", path.display())
}

/// Waits until the navigator has solved the last epoch of every navigator, then compares
/// its tracks (over REST) with the truth.
async fn score(
    navigator: SocketAddr,
    frame: &EnuFrame,
    truths: &[(String, Role, cellnav_agent::TruthLog)],
) -> Result<Vec<NetAccuracy>> {
    let mut out = Vec::new();
    for (vehicle, role, truth) in truths {
        if *role != Role::Navigator {
            continue;
        }
        let snapshot = truth.snapshot();
        let Some(last) = snapshot.last().map(|(t, _)| *t) else {
            continue;
        };
        let deadline = tokio::time::Instant::now() + Duration::from_secs(30);
        loop {
            let v = http_client::get(navigator, "/v1/vehicles", Duration::from_secs(5))
                .await?
                .json()?;
            let caught_up = v["vehicles"].as_array().is_some_and(|vs| {
                vs.iter().any(|x| {
                    x["id"] == vehicle.as_str()
                        && x["last_solution_time_ns"]
                            .as_i64()
                            .is_some_and(|t| t >= last)
                })
            });
            if caught_up || tokio::time::Instant::now() > deadline {
                break;
            }
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
        let truth_at: std::collections::BTreeMap<i64, Vector3<f64>> = snapshot
            .iter()
            .map(|(t, v)| (*t, to_vector3(&v.position_m)))
            .collect();
        for method in ["wnls", "ekf"] {
            let path = format!("/v1/vehicles/{vehicle}/track?format=json&method={method}");
            let track = http_client::get(navigator, &path, Duration::from_secs(10))
                .await?
                .json()?;
            let (mut sq, mut max, mut n) = (0.0f64, 0.0f64, 0usize);
            for p in track["points"].as_array().into_iter().flatten() {
                let (Some(t), Some(lat), Some(lon), Some(h)) = (
                    p["time_ns"].as_i64(),
                    p["lat_deg"].as_f64(),
                    p["lon_deg"].as_f64(),
                    p["height_m"].as_f64(),
                ) else {
                    continue;
                };
                let (Some(truth), Ok(g)) = (truth_at.get(&t), Geodetic::from_degrees(lat, lon, h))
                else {
                    continue;
                };
                let est = frame.ecef_to_enu(&geodetic_to_ecef(&g));
                let e = ((est.x - truth.x).powi(2) + (est.y - truth.y).powi(2)).sqrt();
                sq += e * e;
                max = max.max(e);
                n += 1;
            }
            out.push(NetAccuracy {
                vehicle: vehicle.clone(),
                method: method.into(),
                solutions: n,
                rmse_2d_m: if n > 0 {
                    (sq / n as f64).sqrt()
                } else {
                    f64::NAN
                },
                max_2d_m: max,
            });
        }
    }
    Ok(out)
}
