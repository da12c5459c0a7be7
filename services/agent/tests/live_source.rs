//! The live source with real processes: `cellnav-frontend` replays a synthesised cdma2000
//! recording (the chapter's Section 5.4.2 BTSs, received by the scenario's static mapper)
//! into iceoryx2; two `cellnav-agent --frontend` processes subscribe to the same service and
//! publish over Zenoh to this test's session.
//!
//! Checked:
//! - both agents publish epochs with the three BTSs identified by their decoded PILOT_PN
//!   (12, 156, 300), each pseudorange within `4 sigma + 2 m` of the simulator's noise-free
//!   pseudorange at the epoch's scenario time (the front end's `--start-gps-ns` puts the
//!   stream's sample 0 on the synthesis' code epoch, so the live source's pseudoranges are
//!   absolute modulo the 8000 km code period);
//! - after `kill -9` of the front end both agents withdraw their liveliness tokens (health
//!   degraded) and keep running;
//! - a restarted front end (new stream, 2000 s later in GPS time) is received again: tokens
//!   back, the three BTSs again, with the same accuracy.
//!
//! In-process: a lossy front end's sequence gap is counted and restarts the receiver; a block
//! header that disagrees with the configuration degrades the health with the reason; the LTE
//! receiver on live blocks (a synthesised 1.4 MHz carrier) finds its cells and its
//! pseudoranges match the simulator's.
//!
//! Every wait is on a condition with a deadline. Run:
//! `cargo build -p cellnav-frontend && cargo test -p cellnav-agent --test live_source -- --nocapture`
//! (`cargo test --workspace` builds the front end's binary first).

mod common;

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use cellnav_agent::signal_source::unwrap::wrap_half_open;
use cellnav_agent::{LiveConfig, LiveSource, LiveSystem, MeasurementSource, SourceHealth};
use cellnav_cdma::short_code::{CHIP_RATE_HZ, SHORT_CODE_LENGTH};
use cellnav_dsp::iq::SampleFormat;
use cellnav_frontend::{BlockMeta, IqPublisher, ServiceConfig};
use cellnav_geo::SPEED_OF_LIGHT_M_S;
use cellnav_proto::messages::PseudorangeEpoch;
use cellnav_proto::{decode, keys};
use cellnav_sim::signal::{CdmaSignalConfig, CdmaSignalSource, LteSignalConfig, LteSignalSource};
use cellnav_sim::{Scenario, Simulator};
use common::*;
use num_complex::Complex32;
use zenoh::sample::SampleKind;

const SCENARIO: &str = include_str!("../../../scenarios/cdma_ground_5_4_2_signal.toml");
/// The receiving vehicle of the recording (static).
const RX_VEHICLE: &str = "mapper";
/// Recording length (s): acquisition, a Sync Channel Message and the DLL warm-up (about
/// 3 s, `tests/signal_source.rs`) with margin.
const RECORDING_S: f64 = 6.0;
const FS: f64 = 2.0 * CHIP_RATE_HZ;
const CARRIER_HZ: f64 = 882.75e6;
/// The ci16 file holds the synthesis (unit-variance noise) times this, far from clipping.
const FILE_SCALE: f32 = 0.125;
const PNS: [u16; 3] = [12, 156, 300];

/// A binary of the workspace next to the test executable (`target/{profile}/NAME`).
fn sibling_binary(name: &str) -> Option<PathBuf> {
    let exe = std::env::current_exe().ok()?;
    let path = exe.parent()?.parent()?.join(name);
    path.exists().then_some(path)
}

/// A unique name and scratch directory.
fn unique(tag: &str) -> (String, PathBuf) {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    let id = format!("{tag}-{}-{nanos}", std::process::id());
    let dir = std::env::temp_dir().join(format!("cellnav-live-{id}"));
    std::fs::create_dir_all(&dir).expect("scratch dir");
    (id, dir)
}

/// Writes the mapper's baseband as ci16_le; returns the synthesis' code epoch `T0` (s).
fn write_recording(scenario: &Scenario, path: &Path) -> f64 {
    let mut cfg = CdmaSignalConfig::new(RX_VEHICLE);
    cfg.sample_rate_hz = FS;
    let mut synth = CdmaSignalSource::new(scenario, &cfg).expect("synthesis");
    assert_eq!(synth.carrier_hz(), CARRIER_HZ);
    let t0 = synth.code_epoch_offset_s();
    let mut buf = vec![Complex32::new(0.0, 0.0); synth.block_samples()];
    let mut bytes = Vec::new();
    let blocks = (RECORDING_S * FS / buf.len() as f64).round() as usize;
    for _ in 0..blocks {
        synth.fill_block(&mut buf).expect("within the scenario");
        for s in &mut buf {
            *s *= FILE_SCALE;
        }
        bytes.extend(SampleFormat::Ci16Le.encode(&buf));
    }
    std::fs::write(path, bytes).expect("recording");
    t0
}

/// Noise-free pseudoranges of the receiving vehicle over the first `seconds` at the
/// scenario's 10 Hz epochs: scenario time (ms) -> code (PN offset or PCI) -> rho (m).
fn truth(scenario: &Scenario, seconds: f64) -> BTreeMap<i64, BTreeMap<u16, f64>> {
    let sim = Simulator::noise_free(scenario).expect("simulator");
    let code_of: Vec<(cellnav_sim::TxId, u16)> = sim
        .transmitters()
        .iter()
        .filter_map(|t| Some((t.tx.clone(), t.pn_offset.or(t.pci)?)))
        .collect();
    sim.take((seconds * 10.0) as usize + 1)
        .map(|e| {
            let v = e
                .vehicles
                .iter()
                .find(|v| v.vehicle == RX_VEHICLE)
                .expect("vehicle");
            let prs = v
                .pseudoranges
                .iter()
                .filter_map(|p| {
                    let code = code_of.iter().find(|(tx, _)| *tx == p.tx)?.1;
                    Some((code, p.truth.noiseless_m()))
                })
                .collect();
            ((e.t_s * 1000.0).round() as i64, prs)
        })
        .collect()
}

/// A child process killed (SIGKILL) and reaped when dropped.
struct Proc(Child);

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn spawn(bin: &Path, args: &[String], log: &Path) -> Proc {
    let out = std::fs::File::create(log).expect("log file");
    let child = Command::new(bin)
        .args(args)
        .env("RUST_LOG", "info,zenoh=warn")
        .stdin(Stdio::null())
        .stdout(out.try_clone().expect("log"))
        .stderr(out)
        .spawn()
        .unwrap_or_else(|e| panic!("starting {}: {e}", bin.display()));
    Proc(child)
}

fn log_tail(path: &Path) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(15)..].join("\n")
}

/// What the test has seen of one agent.
#[derive(Debug, Default)]
struct Seen {
    /// Epochs with every expected PN, at or after the current run's start.
    full_epochs: usize,
    token: bool,
}

/// Decoded pseudorange epochs and token changes, checked as they come.
struct Watch {
    fleet: String,
    run_start_ns: i64,
    truth: BTreeMap<i64, BTreeMap<u16, f64>>,
    period_m: f64,
    seen: BTreeMap<String, Seen>,
    worst_ratio: f64,
    checked: usize,
}

impl Watch {
    fn on_pr(&mut self, payload: &[u8]) {
        let e: PseudorangeEpoch = decode(payload).expect("valid epoch");
        assert_eq!(e.fleet, self.fleet);
        if e.time_ns < self.run_start_ns {
            return; // the previous front end's
        }
        let t_ms = (e.time_ns - self.run_start_ns) / 1_000_000;
        let pns: BTreeSet<u16> = e
            .measurements
            .iter()
            .map(|m| {
                assert_eq!(m.tx.carrier_hz, CARRIER_HZ as u64);
                m.tx.pn_offset.expect("a cdma pilot")
            })
            .collect();
        assert!(
            pns.is_subset(&PNS.into_iter().collect()),
            "{} at {t_ms} ms: PN offsets {pns:?}",
            e.vehicle
        );
        // Checked against the truth within the recording (the replay loops after it).
        if t_ms as f64 > RECORDING_S * 1000.0 - 100.0 {
            return;
        }
        // The truth at the epoch's scenario time, linear between the simulator's 10 Hz epochs.
        let t_s = (e.time_ns - self.run_start_ns) as f64 * 1e-9;
        let a_ms = (e.time_ns - self.run_start_ns) / 100_000_000 * 100;
        let (ta, tb) = (&self.truth[&a_ms], &self.truth[&(a_ms + 100)]);
        let frac = t_s * 10.0 - (a_ms / 100) as f64;
        let truth: BTreeMap<u16, f64> = ta
            .iter()
            .map(|(pn, ra)| (*pn, ra + frac * (tb[pn] - ra)))
            .collect();
        for m in &e.measurements {
            let pn = m.tx.pn_offset.expect("cdma");
            let err = wrap_half_open(m.pseudorange_m - truth[&pn], self.period_m);
            let tol = 4.0 * m.sigma_m + 2.0;
            assert!(
                err.abs() <= tol,
                "{} at {t_ms} ms, PN {pn}: pseudorange {:.1} m, truth {:.1} m: error {err:.1} m > {tol:.1} m",
                e.vehicle,
                m.pseudorange_m,
                truth[&pn]
            );
            self.worst_ratio = self.worst_ratio.max(err.abs() / m.sigma_m);
            self.checked += 1;
        }
        if pns.len() == PNS.len() {
            self.seen.entry(e.vehicle).or_default().full_epochs += 1;
        }
    }

    fn on_token(&mut self, key: &str, kind: SampleKind) {
        let vehicle = key.rsplit('/').next().expect("vehicle chunk").to_owned();
        self.seen.entry(vehicle).or_default().token = kind == SampleKind::Put;
    }

    fn all(&self, vehicles: &[&str], f: impl Fn(&Seen) -> bool) -> bool {
        vehicles.iter().all(|v| self.seen.get(*v).is_some_and(&f))
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_agents_share_a_front_end_and_survive_its_kill() {
    // CELLNAV_TEST_{AGENT,FRONTEND}_BIN: binaries built elsewhere (a shared target directory).
    let Some(frontend_bin) = std::env::var_os("CELLNAV_TEST_FRONTEND_BIN")
        .map(PathBuf::from)
        .or_else(|| sibling_binary("cellnav-frontend"))
    else {
        eprintln!(
            "skipping: cellnav-frontend is not built (cargo build -p cellnav-frontend, or cargo test --workspace)"
        );
        return;
    };
    let agent_bin = std::env::var_os("CELLNAV_TEST_AGENT_BIN").map_or_else(
        || PathBuf::from(env!("CARGO_BIN_EXE_cellnav-agent")),
        PathBuf::from,
    );
    let scenario =
        Scenario::from_toml_str(SCENARIO, "cdma_ground_5_4_2_signal.toml").expect("scenario");
    let (id, dir) = unique("kill");
    let service = format!("live-{id}");
    let fleet = "live".to_owned();
    let recording = dir.join("mapper.ci16");
    let started = std::time::Instant::now();
    let t0_s = write_recording(&scenario, &recording);
    eprintln!("recording: {RECORDING_S} s in {:.1?}", started.elapsed());
    // Sample 0 on the synthesis' code epoch: GPS time = T0 modulo 2 s (see the module).
    let start_1: i64 = 1_400_000_000_000_000_000 + (t0_s * 1e9).round() as i64;
    let start_2 = start_1 + 2_000_000_000_000;

    let port = free_port();
    let session = listening_session(port).await;
    let mut prs = collect(
        &session,
        &keys::all_observations(&fleet, "pr").expect("key"),
        false,
    )
    .await;
    let mut tokens = collect(&session, &keys::all_alive(&fleet).expect("key"), true).await;

    let vehicles = ["live-a", "live-b"];
    let mut agents: Vec<Proc> = vehicles
        .iter()
        .map(|v| {
            let args: Vec<String> = [
                "--frontend",
                &service,
                "--system",
                "cdma",
                "--vehicle",
                v,
                "--fleet",
                &fleet,
                "--mode",
                "peer",
                "--connect",
                &format!("tcp/127.0.0.1:{port}"),
                "--frontend-sample-rate",
                &FS.to_string(),
                "--frontend-center-frequency",
                &CARRIER_HZ.to_string(),
                "--frontend-format",
                "ci16_le",
                "--wait-for-subscribers-s",
                "20",
            ]
            .iter()
            .map(|s| s.to_string())
            .collect();
            spawn(&agent_bin, &args, &dir.join(format!("{v}.log")))
        })
        .collect();
    let front_args = |start: i64| -> Vec<String> {
        [
            "--service",
            &service,
            "--file",
            recording.to_str().expect("utf-8"),
            "--format",
            "ci16_le",
            "--sample-rate",
            &FS.to_string(),
            "--center-frequency",
            &CARRIER_HZ.to_string(),
            "--speed",
            "0",
            "--loop",
            "--block-samples",
            "16384",
            "--wait-for-subscribers",
            "2",
            "--start-gps-ns",
            &start.to_string(),
        ]
        .iter()
        .map(|s| s.to_string())
        .collect()
    };

    let mut watch = Watch {
        fleet: fleet.clone(),
        run_start_ns: start_1,
        truth: truth(&scenario, RECORDING_S),
        period_m: SPEED_OF_LIGHT_M_S * SHORT_CODE_LENGTH as f64 / CHIP_RATE_HZ,
        seen: BTreeMap::new(),
        worst_ratio: 0.0,
        checked: 0,
    };
    let deadline = tokio::time::Instant::now() + TIMEOUT;
    // Receives until `done` holds, checking every epoch on the way.
    macro_rules! until {
        ($what:expr, $done:expr) => {
            loop {
                if $done(&watch) {
                    break;
                }
                let left = deadline.saturating_duration_since(tokio::time::Instant::now());
                tokio::select! {
                    r = prs.recv() => watch.on_pr(&r.expect("collector").payload),
                    r = tokens.recv() => { let r = r.expect("collector"); watch.on_token(&r.key, r.kind) }
                    _ = tokio::time::sleep(left) => panic!(
                        "{} not within {TIMEOUT:?}: {:?}\n{}",
                        $what,
                        watch.seen,
                        vehicles.iter().map(|v| log_tail(&dir.join(format!("{v}.log")))).collect::<Vec<_>>().join("\n---\n")
                    ),
                }
            }
        };
    }

    let mut front = spawn(
        &frontend_bin,
        &front_args(start_1),
        &dir.join("frontend-1.log"),
    );
    let t = std::time::Instant::now();
    until!(
        "both agents: tokens and 3 epochs with every BTS",
        |w: &Watch| w.all(&vehicles, |s| s.token && s.full_epochs >= 3)
    );
    eprintln!(
        "first front end: every BTS from both agents after {:.1?}",
        t.elapsed()
    );
    assert!(
        front.0.try_wait().expect("wait").is_none(),
        "the front end is still replaying"
    );

    front.0.kill().expect("kill -9 the front end");
    front.0.wait().expect("reaped");
    let t = std::time::Instant::now();
    until!("both tokens withdrawn", |w: &Watch| w
        .all(&vehicles, |s| !s.token));
    eprintln!(
        "front end loss seen by both agents {:.1?} after kill -9",
        t.elapsed()
    );
    for (a, v) in agents.iter_mut().zip(vehicles) {
        assert!(
            a.0.try_wait().expect("wait").is_none(),
            "agent {v} keeps running"
        );
    }

    watch.run_start_ns = start_2;
    for s in watch.seen.values_mut() {
        s.full_epochs = 0;
    }
    let _front_2 = spawn(
        &frontend_bin,
        &front_args(start_2),
        &dir.join("frontend-2.log"),
    );
    let t = std::time::Instant::now();
    until!("both agents again after the restart", |w: &Watch| w
        .all(&vehicles, |s| s.token && s.full_epochs >= 3));
    eprintln!(
        "restarted front end: every BTS again after {:.1?}; {} pseudoranges checked, worst |error| / sigma {:.2}",
        t.elapsed(),
        watch.checked,
        watch.worst_ratio
    );
    let log = std::fs::read_to_string(dir.join("frontend-2.log")).unwrap_or_default();
    assert!(log.contains("\"stale_nodes_removed\":"), "{log}");
    drop(agents);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A source on its own thread; returns its epochs' channel.
fn run_source(mut src: LiveSource) -> std::sync::mpsc::Receiver<cellnav_agent::AgentEpoch> {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        while let Some(e) = src.next_epoch() {
            if tx.send(e).is_err() {
                break;
            }
        }
    });
    rx
}

fn noise(n: usize, seed: u32) -> Vec<Complex32> {
    let mut x = seed;
    let mut next = move || {
        x = x.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
        (x >> 8) as f32 / (1u32 << 23) as f32 - 1.0
    };
    (0..n)
        .map(|_| Complex32::new(0.1 * next(), 0.1 * next()))
        .collect()
}

#[test]
fn a_gap_restarts_the_receiver_and_a_bad_header_degrades_the_health() {
    let (id, dir) = unique("gap");
    let service = format!("live-{id}");
    let service_config = ServiceConfig {
        lossless: false,
        subscriber_buffer_blocks: 2,
        ..ServiceConfig::new(&service)
    };
    let mut cfg = LiveConfig::new(&service, LiveSystem::Cdma);
    cfg.service_config = service_config.clone();
    cfg.sample_rate_hz = Some(FS);
    let mut publisher = IqPublisher::new(&service_config).expect("publisher");
    let mut src = LiveSource::new(cfg).expect("source");
    let stats = src.stats();
    let mut health = src.health();
    assert!(matches!(&*health.borrow(), SourceHealth::Degraded(w) if w.contains("waiting")));
    let block = noise(16_384, 3);
    let mut index = 0u64;
    let mut meta = |rate: f64| {
        let m = BlockMeta {
            first_sample_index: index,
            timestamp_gps_ns: 1_000_000_000_000 + (index as f64 / FS * 1e9).round() as i64,
            sample_rate_hz: rate,
            center_frequency_hz: CARRIER_HZ,
            source_format: 1,
        };
        index += 16_384;
        m
    };
    // Blocks 0 and 1 fill the 2-block buffer; of 2..=4, those published before the worker's
    // first poll are dropped.
    for _ in 0..5 {
        publisher.publish(&meta(FS), &block).expect("publish");
    }
    let epochs = run_source(src);
    let wait = |what: &str, cond: &dyn Fn() -> bool| {
        let deadline = std::time::Instant::now() + Duration::from_secs(30);
        while !cond() {
            assert!(
                std::time::Instant::now() < deadline,
                "{what}: not within 30 s"
            );
            std::thread::sleep(Duration::from_millis(5));
        }
    };
    let blocks = || stats.lock().expect("stats").blocks;
    wait("two blocks", &|| blocks() >= 2);
    // Then the rest of the stream, paced so the subscriber keeps up (lossy: it never waits).
    for _ in 0..40 {
        publisher.publish(&meta(FS), &block).expect("publish");
        let before = blocks();
        wait("the block", &|| blocks() > before);
    }
    // One gap (at most blocks 2..=4 dropped: how many depends on when the worker first
    // polls), the receiver restarted once, and every block published either received or
    // counted as missed.
    let s = stats.lock().expect("stats").clone();
    assert_eq!((s.gaps, s.receiver_runs), (1, 2), "{s:?}");
    assert!((1..=3).contains(&s.missed_blocks), "{s:?}");
    assert_eq!(s.blocks + s.missed_blocks, 45, "{s:?}");
    assert_eq!(*health.borrow_and_update(), SourceHealth::Healthy);
    // Epochs on the 100 ms grid, empty (noise), after the receiver's start.
    let e = epochs
        .recv_timeout(Duration::from_secs(30))
        .expect("an epoch");
    assert_eq!(e.time_ns % 100_000_000, 0);
    assert!(e.pseudoranges.is_empty() && e.gnss.is_none());

    // A block at another rate than configured: refused, health degraded with the reason.
    publisher.publish(&meta(1.92e6), &block).expect("publish");
    let deadline = std::time::Instant::now() + Duration::from_secs(30);
    loop {
        if let SourceHealth::Degraded(why) = &*health.borrow_and_update() {
            assert!(
                why.contains("sample rate 1920000") && why.contains("2457600"),
                "{why}"
            );
            break;
        }
        assert!(std::time::Instant::now() < deadline, "health not degraded");
        std::thread::sleep(Duration::from_millis(5));
    }
    assert_eq!(stats.lock().expect("stats").refused_blocks, 1);
    drop(health); // the source ends at its next poll
    let _ = std::fs::remove_dir_all(&dir);
}

const LTE_SCENARIO: &str = include_str!("../../../scenarios/lte_near_far_signal.toml");
/// The LTE carrier received (two eNodeBs, no system information needed to find them).
const LTE_CARRIER_HZ: f64 = 739e6;
/// LTE recording length (s): acquisition and `7 / B_n` s of lock (1.4 s at 5 Hz) with margin.
const LTE_RECORDING_S: f64 = 4.0;

/// The LTE receiver on live blocks, in process (the process-level plumbing is the CDMA test's
/// above): the near-far scenario's 739 MHz carrier as its mapper receives it, published into
/// iceoryx2 block by block at 1.92 Msps with sample 0 on the synthesis' frame epoch, the
/// receiver given the carrier's PCIs (as from the mapper's almanac: the synthesis here sends no
/// system information); the live source's epochs carry both cells by PCI, each pseudorange
/// within `4 sigma + 1 m` of the simulator's noise-free one (modulo the 10 ms frame). Before
/// the receiver cancelled the tracked cells' sync symbols the second cell was not found and
/// beat with the first: +-15 m errors with a 0.8 s period, up to 8 eq. (41) sigmas.
#[test]
fn lte_receiver_on_live_blocks_finds_the_cells() {
    let scenario =
        Scenario::from_toml_str(LTE_SCENARIO, "lte_near_far_signal.toml").expect("scenario");
    let mut synth_cfg = LteSignalConfig::new(RX_VEHICLE);
    synth_cfg.carrier_hz = Some(LTE_CARRIER_HZ);
    let mut synth = LteSignalSource::new(&scenario, &synth_cfg).expect("synthesis");
    let fs = synth.sample_rate_hz();
    let t0_s = synth.frame_epoch_offset_s();
    let carrier_pcis: BTreeSet<u16> = synth
        .transmitters()
        .into_iter()
        .map(|(_, pci)| pci)
        .collect();
    let truth = truth(&scenario, LTE_RECORDING_S);

    let (id, dir) = unique("lte");
    let service_config = ServiceConfig::new(&format!("live-{id}"));
    let mut cfg = LiveConfig::new(&service_config.service, LiveSystem::Lte);
    cfg.service_config = service_config.clone();
    cfg.sample_rate_hz = Some(fs);
    cfg.center_frequency_hz = Some(LTE_CARRIER_HZ);
    // The scenario's DLL bandwidth (the default's too).
    cfg.lte_dll_bandwidth_hz = scenario.receiver.lte.b_n_hz;
    cfg.lte_neighbour_pcis = carrier_pcis.iter().copied().collect();
    let mut publisher = IqPublisher::new(&service_config).expect("publisher");
    let src = LiveSource::new(cfg).expect("source");
    let stats = src.stats();
    let epochs = run_source(src);
    // GPS time of sample 0: a whole number of frames plus the synthesis' frame epoch.
    let start_ns: i64 = 1_400_000_000_000_000_000 + (t0_s * 1e9).round() as i64;
    let blocks = (LTE_RECORDING_S * fs / synth.block_samples() as f64).round() as usize;
    let mut buf = vec![Complex32::new(0.0, 0.0); synth.block_samples()];
    let mut index = 0u64;
    for k in 0..blocks {
        synth.fill_block(&mut buf).expect("within the scenario");
        let meta = BlockMeta {
            first_sample_index: index,
            timestamp_gps_ns: start_ns + (index as f64 / fs * 1e9).round() as i64,
            sample_rate_hz: fs,
            center_frequency_hz: LTE_CARRIER_HZ,
            source_format: 1,
        };
        publisher.publish(&meta, &buf).expect("publish");
        index += buf.len() as u64;
        // Paced on the subscriber (the receiver is slower than the synthesis here); the epochs
        // wait in the source's channel.
        let deadline = std::time::Instant::now() + Duration::from_secs(60);
        while stats.lock().expect("stats").blocks + 2 < k as u64 + 1 {
            assert!(std::time::Instant::now() < deadline, "block {k} not taken");
            std::thread::sleep(Duration::from_millis(2));
        }
    }
    let period_m = SPEED_OF_LIGHT_M_S * 0.01;
    let mut found: BTreeMap<u16, usize> = BTreeMap::new();
    let (mut checked, mut worst) = (0usize, 0.0f64);
    let mut bad: Vec<String> = Vec::new();
    let mut worst_m = 0.0f64;
    let end_ns = start_ns + ((LTE_RECORDING_S - 0.2) * 1e9) as i64;
    // Until the first epoch past the recording (or none for 30 s: the stream has ended).
    while let Ok(e) = epochs.recv_timeout(Duration::from_secs(30)) {
        if e.time_ns > end_ns {
            break;
        }
        let t_s = (e.time_ns - start_ns) as f64 * 1e-9;
        let a_ms = (e.time_ns - start_ns) / 100_000_000 * 100;
        let frac = t_s * 10.0 - (a_ms / 100) as f64;
        for m in &e.pseudoranges {
            assert_eq!(m.tx.carrier_hz, LTE_CARRIER_HZ as u64);
            let pci = m.tx.pci.expect("an LTE cell");
            assert!(
                carrier_pcis.contains(&pci),
                "PCI {pci} is not on the carrier"
            );
            let (ra, rb) = (truth[&a_ms][&pci], truth[&(a_ms + 100)][&pci]);
            let err = wrap_half_open(m.pseudorange_m - (ra + frac * (rb - ra)), period_m);
            let tol = 4.0 * m.sigma_m + 1.0;
            if err.abs() > tol {
                bad.push(format!(
                    "at {t_s:.2} s, PCI {pci}: error {err:.1} m > {tol:.1} m (sigma {:.1} m)",
                    m.sigma_m
                ));
            }
            worst_m = worst_m.max(err.abs());
            worst = worst.max(err.abs() / m.sigma_m);
            checked += 1;
            *found.entry(pci).or_default() += 1;
        }
    }
    eprintln!(
        "LTE on live blocks: epochs per PCI {found:?} (carrier {carrier_pcis:?}); {checked} \
         pseudoranges checked, worst |error| {worst_m:.1} m, worst |error| / sigma {worst:.2}"
    );
    assert!(bad.is_empty(), "{bad:?}");
    assert!(
        found.len() == carrier_pcis.len() && found.values().all(|&n| n >= 10),
        "not every cell in 10 epochs: {found:?}"
    );
    drop(epochs);
    drop(publisher);
    let _ = std::fs::remove_dir_all(&dir);
}
