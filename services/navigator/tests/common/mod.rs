//! Test helpers: free ports, the service started in-process, a Zenoh session connected to
//! it, a minimal HTTP/1.1 client (GET, and reading a server-sent-event stream), waiting on
//! conditions with a deadline, and the simulated fleet's messages.
#![allow(dead_code)]

use std::future::Future;
use std::net::SocketAddr;
use std::time::Duration;

use cellnav_geo::EnuFrame;
use cellnav_navigator::{Config, serve};
use cellnav_proto::SCHEMA_VERSION;
use cellnav_proto::ids::{Role, System as WireSystem, TransmitterId};
use cellnav_proto::messages::{
    AgentAnnouncement, BtsState, GnssFix, PositionSource, PseudorangeEpoch, PseudorangeMeasurement,
};
use cellnav_service_common::shutdown::{ShutdownTrigger, channel};
use cellnav_service_common::zenoh_cfg::{self, ZenohSettings};
use cellnav_sim::{Epoch, Scenario, Simulator, System, TransmitterInfo};
use nalgebra::Vector3;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;
use tokio::task::JoinHandle;
use zenoh::qos::CongestionControl;

/// Bound on every single await of the tests.
pub const STEP: Duration = Duration::from_secs(20);
pub const FLEET: &str = "test-fleet";

/// A free loopback TCP port (bound, then released).
pub fn free_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").expect("bind port 0");
    l.local_addr().expect("local addr").port()
}

/// The running service.
pub struct Service {
    pub http: SocketAddr,
    pub zenoh_endpoint: String,
    trigger: ShutdownTrigger,
    task: JoinHandle<anyhow::Result<()>>,
}

impl Service {
    /// Starts `serve` with an HTTP listener on port 0 and Zenoh listening on a free port.
    pub async fn start(mut config: Config) -> Service {
        let port = free_port();
        let zenoh_endpoint = format!("tcp/127.0.0.1:{port}");
        config.fleet = FLEET.into();
        config.zenoh = ZenohSettings {
            listen: vec![zenoh_endpoint.clone()],
            ..ZenohSettings::default()
        };
        config.bts_query_retry_ms = 100;
        config.bts_query_timeout_ms = 1000;
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
            .await
            .expect("bind http");
        let http = listener.local_addr().expect("addr");
        let (trigger, shutdown) = channel();
        let task = tokio::spawn(serve(config, Some(listener), shutdown));
        Service {
            http,
            zenoh_endpoint,
            trigger,
            task,
        }
    }

    /// Stops the service and checks it ended cleanly.
    pub async fn stop(self) {
        self.trigger.trigger();
        let r = tokio::time::timeout(STEP, self.task)
            .await
            .expect("service stops in time");
        r.expect("service task")
            .expect("service ended without error");
    }
}

/// A peer session connected to the service, with timestamping on (so the navigator can
/// measure its latency).
pub async fn session(endpoint: &str) -> zenoh::Session {
    let settings = ZenohSettings {
        connect: vec![endpoint.to_string()],
        ..ZenohSettings::default()
    };
    let mut c = zenoh_cfg::config(&settings).expect("zenoh config");
    c.insert_json5("timestamping/enabled", "true")
        .expect("timestamping");
    tokio::time::timeout(STEP, zenoh::open(c))
        .await
        .expect("open in time")
        .expect("open")
}

/// Publishes reliably with blocking congestion control, as agents do.
pub async fn put(s: &zenoh::Session, key: &str, bytes: Vec<u8>) {
    tokio::time::timeout(
        STEP,
        s.put(key, bytes)
            .congestion_control(CongestionControl::Block),
    )
    .await
    .expect("put in time")
    .expect("put");
}

/// An HTTP response.
#[derive(Debug)]
pub struct Response {
    pub status: u16,
    pub content_type: String,
    pub body: String,
}

impl Response {
    pub fn json(&self) -> serde_json::Value {
        serde_json::from_str(&self.body).unwrap_or_else(|e| panic!("not JSON ({e}): {}", self.body))
    }
}

fn dechunk(body: &str) -> String {
    let mut out = String::new();
    let mut rest = body;
    while let Some((size, tail)) = rest.split_once("\r\n") {
        let n = usize::from_str_radix(size.trim(), 16).unwrap_or(0);
        if n == 0 {
            break;
        }
        out.push_str(&tail[..n.min(tail.len())]);
        rest = tail.get(n + 2..).unwrap_or("");
    }
    out
}

/// `GET path` with `Connection: close`.
pub async fn get(addr: SocketAddr, path: &str) -> Response {
    let fetch = async {
        let mut s = TcpStream::connect(addr).await.expect("connect");
        let req = format!("GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n");
        s.write_all(req.as_bytes()).await.expect("write");
        let mut raw = Vec::new();
        s.read_to_end(&mut raw).await.expect("read");
        String::from_utf8(raw).expect("utf-8 response")
    };
    let raw = tokio::time::timeout(STEP, fetch)
        .await
        .expect("HTTP response in time");
    let (head, body) = raw.split_once("\r\n\r\n").expect("header/body separator");
    let status = head
        .split(' ')
        .nth(1)
        .and_then(|s| s.parse().ok())
        .expect("status code");
    let header = |name: &str| {
        head.lines().find_map(|l| {
            l.split_once(':')
                .filter(|(k, _)| k.eq_ignore_ascii_case(name))
                .map(|(_, v)| v.trim().to_string())
        })
    };
    let chunked = header("transfer-encoding").is_some_and(|v| v.contains("chunked"));
    Response {
        status,
        content_type: header("content-type").unwrap_or_default(),
        body: if chunked {
            dechunk(body)
        } else {
            body.to_string()
        },
    }
}

/// Opens `path` as an event stream and returns what arrived once it holds a complete
/// `event:`/`data:` pair (or panics at `timeout`).
pub async fn first_sse_event(addr: SocketAddr, path: &str, timeout: Duration) -> (String, String) {
    let mut s = TcpStream::connect(addr).await.expect("connect");
    let req = format!("GET {path} HTTP/1.1\r\nHost: {addr}\r\nAccept: text/event-stream\r\n\r\n");
    s.write_all(req.as_bytes()).await.expect("write");
    let read = async {
        let mut text = String::new();
        let mut buf = [0u8; 8192];
        loop {
            let n = s.read(&mut buf).await.expect("read");
            assert!(n > 0, "stream closed before an event: {text}");
            text.push_str(&String::from_utf8_lossy(&buf[..n]));
            let mut event = None;
            for line in text.lines() {
                match (
                    line.strip_prefix("event:"),
                    &event,
                    line.strip_prefix("data:"),
                ) {
                    (Some(e), _, _) => event = Some(e.trim().to_string()),
                    // A complete JSON object (the line may still be arriving).
                    (None, Some(e), Some(d)) if d.trim_end().ends_with('}') => {
                        return (e.clone(), d.trim().to_string());
                    }
                    _ => {}
                }
            }
        }
    };
    tokio::time::timeout(timeout, read)
        .await
        .expect("an SSE event in time")
}

/// Polls `check` every 50 ms until it returns `Some`, or panics after `timeout` with `what`.
pub async fn wait_for<T, F, Fut>(what: &str, timeout: Duration, mut check: F) -> T
where
    F: FnMut() -> Fut,
    Fut: Future<Output = Option<T>>,
{
    let deadline = tokio::time::Instant::now() + timeout;
    loop {
        if let Some(v) = check().await {
            return v;
        }
        assert!(
            tokio::time::Instant::now() < deadline,
            "timed out waiting for {what}"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

/// The value of the metric line that starts with `series` (`name{labels}`), 0 if absent.
pub fn metric(text: &str, series: &str) -> f64 {
    text.lines()
        .find_map(|l| {
            l.strip_prefix(series)
                .and_then(|rest| rest.strip_prefix(' '))
                .and_then(|v| v.trim().parse().ok())
        })
        .unwrap_or(0.0)
}

pub async fn rejected(addr: SocketAddr, reason: &str) -> f64 {
    metric(
        &get(addr, "/metrics").await.body,
        &format!("cellnav_navigator_rejected_total{{reason=\"{reason}\"}}"),
    )
}

/// The scenario of chapter Section 6.4.3 (LTE, UAV at 40 m), its simulator's fixed parts
/// and its first `epochs` epochs.
pub struct SimRun {
    pub scenario: Scenario,
    pub frame: EnuFrame,
    pub transmitters: Vec<TransmitterInfo>,
    pub period_ns: i64,
    pub epochs: Vec<Epoch>,
}

pub fn lte_uav(epochs: usize) -> SimRun {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/lte_uav_6_4_3.toml"
    );
    let text = std::fs::read_to_string(path).expect("scenario file");
    let scenario = Scenario::from_toml_str(&text, "lte_uav_6_4_3.toml").expect("valid scenario");
    let sim = Simulator::new(&scenario).expect("simulator");
    let frame = *sim.frame();
    let transmitters = sim.transmitters().to_vec();
    let period_ns = sim.period_ns();
    let epochs = sim.take(epochs).collect();
    SimRun {
        scenario,
        frame,
        transmitters,
        period_ns,
        epochs,
    }
}

pub fn wire_tx(info: &TransmitterInfo) -> TransmitterId {
    let carrier = info.carrier_hz.round() as u64;
    match info.system {
        System::Cdma => TransmitterId::cdma(carrier, info.pn_offset.expect("pn")),
        System::Lte => TransmitterId::lte(carrier, info.pci.expect("pci")),
    }
}

fn ecef(frame: &EnuFrame, enu: &[f64; 3]) -> [f64; 3] {
    let v = frame.enu_to_ecef(&Vector3::new(enu[0], enu[1], enu[2]));
    [v.x, v.y, v.z]
}

fn diag(v: f64) -> [[f64; 3]; 3] {
    [[v, 0.0, 0.0], [0.0, v, 0.0], [0.0, 0.0, v]]
}

impl SimRun {
    /// What a mapper would publish: the truth transmitters at epoch `k` (positions
    /// surveyed, clocks the truth with small covariances).
    pub fn bts_states(&self, k: usize) -> Vec<BtsState> {
        let e = &self.epochs[k];
        self.transmitters
            .iter()
            .map(|info| {
                let truth = e.transmitter(&info.tx).expect("truth of every transmitter");
                BtsState {
                    schema_version: SCHEMA_VERSION,
                    fleet: FLEET.into(),
                    tx: wire_tx(info),
                    time_ns: e.time.0,
                    position_ecef_m: ecef(&self.frame, &info.position_m),
                    position_cov_m2: diag(0.01),
                    position_source: PositionSource::Surveyed,
                    clock_bias_m: truth.clock_bias_m,
                    clock_drift_mps: truth.clock_drift_mps,
                    clock_cov: [[0.01, 0.0], [0.0, 1e-4]],
                    clock_h0: info.clock.h0,
                    clock_h_minus2: info.clock.h_minus2,
                    mappers: vec!["mapper".into()],
                    updates: k as u64 + 1,
                    position_clock_cov_m2: [[0.0; 2]; 3],
                    ellipse_95: None,
                    mapping_observations: 0,
                }
            })
            .collect()
    }

    pub fn announcement(&self, vehicle: &str) -> AgentAnnouncement {
        let mut a = AgentAnnouncement::new(
            FLEET,
            vehicle,
            Role::Navigator,
            1e9 / self.period_ns as f64,
            self.epochs[0].time.0,
        );
        a.systems = vec![WireSystem::Lte];
        a.known_height_m = Some(self.scenario.origin.height_m + 40.0);
        a
    }

    pub fn pseudoranges(&self, vehicle: &str, k: usize) -> PseudorangeEpoch {
        let e = &self.epochs[k];
        let v = e.vehicle(vehicle).expect("vehicle in the scenario");
        PseudorangeEpoch {
            schema_version: SCHEMA_VERSION,
            fleet: FLEET.into(),
            vehicle: vehicle.into(),
            seq: k as u64,
            time_ns: e.time.0,
            measurements: v
                .pseudoranges
                .iter()
                .map(|p| {
                    let info = self
                        .transmitters
                        .iter()
                        .find(|t| t.tx == p.tx)
                        .expect("known transmitter");
                    PseudorangeMeasurement {
                        tx: wire_tx(info),
                        pseudorange_m: p.pseudorange_m,
                        sigma_m: p.sigma_m,
                        cn0_db_hz: p.cn0_db_hz,
                        doppler_hz: p.doppler_hz,
                        carrier_phase_cycles: None,
                        lock_time_s: e.t_s,
                    }
                })
                .collect(),
        }
    }

    pub fn gnss(&self, vehicle: &str, k: usize) -> Option<GnssFix> {
        let e = &self.epochs[k];
        let g = e.vehicle(vehicle)?.gnss.as_ref()?;
        Some(GnssFix {
            schema_version: SCHEMA_VERSION,
            fleet: FLEET.into(),
            vehicle: vehicle.into(),
            time_ns: e.time.0,
            position_ecef_m: ecef(&self.frame, &g.position_m),
            position_cov_m2: diag(g.position_sigma_m * g.position_sigma_m),
            clock_bias_m: g.clock_bias_m,
            clock_bias_var_m2: g.clock_sigma_m * g.clock_sigma_m,
            velocity_ecef_mps: None,
        })
    }

    /// The truth position (ENU) of `vehicle` at epoch `k`.
    pub fn truth(&self, vehicle: &str, k: usize) -> Vector3<f64> {
        self.epochs[k]
            .vehicle(vehicle)
            .expect("vehicle")
            .truth
            .position_vec()
    }
}
