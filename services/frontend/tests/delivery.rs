//! End-to-end delivery through iceoryx2 shared memory between separate processes: the built
//! `cellnav-frontend` binary publishes, `cellnav-frontend monitor` processes and this test
//! subscribe. Every wait is on a condition with a timeout.
//!
//! The tests run one at a time (a process-wide lock): the kill test inspects the host's list of
//! dead iceoryx2 nodes, which any node creation elsewhere in this binary would clean.

use std::io::{BufRead, BufReader, Write};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::Mutex;
use std::sync::mpsc::{Receiver, channel};
use std::time::{Duration, Instant};

use cellnav_dsp::iq::SampleFormat;
use cellnav_frontend::block::samples_hash;
use cellnav_frontend::{
    BlockMeta, FrontEndState, FrontendError, IqPublisher, IqSample, IqSubscriber,
    MAX_BLOCK_SAMPLES, ServiceConfig, SubscriberEvent,
};
use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;
use num_complex::Complex;

static SERIAL: Mutex<()> = Mutex::new(());
const TIMEOUT: Duration = Duration::from_secs(30);

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// A unique service name and scratch directory per test run.
fn unique(tag: &str) -> (String, PathBuf) {
    let id = format!(
        "{tag}-{}-{}",
        std::process::id(),
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap()
            .as_nanos()
    );
    let dir = std::env::temp_dir().join(format!("cellnav-frontend-{id}"));
    std::fs::create_dir_all(&dir).unwrap();
    (id, dir)
}

/// Deterministic test samples (a linear congruential sequence), full scale +-1.
fn test_samples(n: usize, seed: u32) -> Vec<Complex<f32>> {
    let mut x = seed;
    let mut next = move || {
        x = x.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
        (x >> 8) as f32 / (1u32 << 23) as f32 - 1.0
    };
    (0..n).map(|_| Complex::new(next(), next())).collect()
}

/// A child process whose stdout lines arrive on a channel; killed when dropped.
struct Proc {
    child: Child,
    lines: Receiver<String>,
}

impl Proc {
    fn spawn(args: &[&str]) -> Proc {
        let mut child = Command::new(env!("CARGO_BIN_EXE_cellnav-frontend"))
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap();
        let out = child.stdout.take().unwrap();
        let (tx, lines) = channel();
        std::thread::spawn(move || {
            for line in BufReader::new(out).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        Proc { child, lines }
    }

    /// The next line containing `needle`, within the timeout.
    fn line_with(&self, needle: &str) -> String {
        let deadline = Instant::now() + TIMEOUT;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(l) if l.contains(needle) => return l,
                Ok(_) => {}
                Err(e) => panic!("no line with {needle:?} within {TIMEOUT:?}: {e}"),
            }
        }
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The integer value of `"key":N` in a JSON line.
fn field(line: &str, key: &str) -> u64 {
    let pat = format!("\"{key}\":");
    let start = line.find(&pat).unwrap_or_else(|| panic!("{key} in {line}")) + pat.len();
    line[start..]
        .chars()
        .take_while(|c| c.is_ascii_digit())
        .collect::<String>()
        .parse()
        .unwrap()
}

#[test]
fn two_subscriber_processes_receive_every_block_in_order() {
    let _g = serial();
    let (service, dir) = unique("two");
    // A SigMF recording, ci16_le, 25 blocks of 4096 samples.
    let (blocks, block_len) = (25usize, 4096usize);
    let samples = test_samples(blocks * block_len, 7);
    let bytes = SampleFormat::Ci16Le.encode(&samples);
    std::fs::write(dir.join("rec.sigmf-data"), &bytes).unwrap();
    let mut meta = std::fs::File::create(dir.join("rec.sigmf-meta")).unwrap();
    write!(
        meta,
        r#"{{"global": {{"core:datatype": "ci16_le", "core:sample_rate": 1920000, "core:version": "1.0.0"}},
            "captures": [{{"core:sample_start": 0, "core:frequency": 739000000}}], "annotations": []}}"#
    )
    .unwrap();
    drop(meta);
    // What the receivers must see: the decoded ci16 values.
    let decoded = SampleFormat::Ci16Le.decode(&bytes).unwrap();
    let expected: Vec<u64> = decoded
        .chunks(block_len)
        .map(|c| samples_hash(&c.iter().map(|s| IqSample::from(*s)).collect::<Vec<_>>()))
        .collect();

    let monitors: Vec<Proc> = (0..2)
        .map(|_| Proc::spawn(&["monitor", "--service", &service]))
        .collect();
    for m in &monitors {
        m.line_with("\"ready\"");
    }
    let start_gps_ns: i64 = 1_400_000_000_123_456_789;
    let meta_path = dir.join("rec.sigmf-meta");
    let mut front = Proc::spawn(&[
        "--service",
        &service,
        "--file",
        meta_path.to_str().unwrap(),
        "--speed",
        "0",
        "--block-samples",
        "4096",
        "--wait-for-subscribers",
        "2",
        "--start-gps-ns",
        &start_gps_ns.to_string(),
    ]);
    let stream_id = field(&front.line_with("\"ready\""), "stream_id");
    assert_eq!(field(&front.line_with("\"done\""), "blocks"), blocks as u64);
    assert!(front.child.wait().unwrap().success());

    for m in &monitors {
        assert!(m.line_with("\"state\"").contains("alive"));
        for (k, hash) in expected.iter().enumerate() {
            let l = m.line_with("\"block\"");
            assert_eq!(field(&l, "stream_id"), stream_id, "{l}");
            assert_eq!(field(&l, "sequence"), k as u64, "{l}");
            assert_eq!(field(&l, "first_sample_index"), (k * block_len) as u64);
            assert_eq!(field(&l, "sample_count"), block_len as u64);
            assert_eq!(field(&l, "hash"), *hash, "block {k} content");
            // 4096 k samples at 1.92 Msps after the start: an exact number of ns only when
            // 4096 k / 1.92e6 s is; compare with the rounded value the front end documents.
            let t = start_gps_ns + ((k * block_len) as f64 / 1.92e6 * 1e9).round() as i64;
            assert_eq!(field(&l, "timestamp_gps_ns"), t as u64);
        }
        // The front end exited normally: the monitor reports it lost.
        assert!(m.line_with("\"state\"").contains("lost"));
    }
    let _ = std::fs::remove_dir_all(dir);
}

/// Live nodes and dead nodes (by process id) on this host.
fn node_pids() -> (Vec<u32>, Vec<u32>) {
    let (mut alive, mut dead) = (Vec::new(), Vec::new());
    Node::<ipc::Service>::list(Config::global_config(), |s| {
        match &s {
            NodeState::Alive(v) => {
                alive.extend(v.details().as_ref().map(|d| d.process_id().value() as u32))
            }
            NodeState::Dead(v) => {
                dead.extend(v.details().as_ref().map(|d| d.process_id().value() as u32))
            }
            _ => {}
        }
        CallbackProgression::Continue
    })
    .unwrap();
    (alive, dead)
}

/// Drains the subscriber until a block of a stream other than `not_stream` has arrived
/// `count` times in order; returns that stream's id.
fn blocks_from_new_stream(sub: &mut IqSubscriber, not_stream: Option<u64>, count: u64) -> u64 {
    let deadline = Instant::now() + TIMEOUT;
    let mut seen: Option<(u64, u64)> = None;
    while Instant::now() < deadline {
        match sub.poll().unwrap() {
            Some(SubscriberEvent::Block(b)) => {
                let h = *b.header();
                if Some(h.stream_id) == not_stream {
                    continue;
                }
                match seen {
                    Some((s, last)) if s == h.stream_id => {
                        assert_eq!(h.sequence, last + 1, "blocks in order");
                        seen = Some((s, h.sequence));
                    }
                    _ => seen = Some((h.stream_id, h.sequence)),
                }
                if let Some((s, last)) = seen
                    && last + 1 >= count
                {
                    return s;
                }
            }
            Some(SubscriberEvent::State(_)) => {}
            None => std::thread::sleep(Duration::from_millis(1)),
        }
    }
    panic!("no {count} blocks from a new stream within {TIMEOUT:?}");
}

#[test]
fn killed_front_end_is_detected_cleaned_up_and_a_restart_resumes() {
    let _g = serial();
    let (service, dir) = unique("kill");
    let path = dir.join("rec.cf32");
    std::fs::write(&path, SampleFormat::Cf32Le.encode(&test_samples(20_000, 3))).unwrap();
    let mut sub =
        IqSubscriber::new(&ServiceConfig::new(&service), Duration::from_millis(20)).unwrap();
    let args = [
        "--service",
        &service,
        "--file",
        path.to_str().unwrap(),
        "--format",
        "cf32_le",
        "--sample-rate",
        "200000",
        "--center-frequency",
        "1e9",
        "--block-samples",
        "2000",
        "--speed",
        "1",
        "--loop",
    ];

    let mut first = Proc::spawn(&args);
    first.line_with("\"ready\"");
    let first_pid = first.child.id();
    let first_stream = blocks_from_new_stream(&mut sub, None, 5);
    assert_eq!(sub.state(), FrontEndState::Alive);

    first.child.kill().unwrap(); // SIGKILL: no chance to clean up
    first.child.wait().unwrap();
    let killed_at = Instant::now();
    let lost = sub
        .wait_for(TIMEOUT, Duration::from_millis(1), |e| {
            matches!(e, SubscriberEvent::State(FrontEndState::Lost))
        })
        .unwrap();
    assert!(
        lost.is_some(),
        "the subscriber did not notice the dead front end"
    );
    eprintln!(
        "front end loss detected {:?} after kill -9",
        killed_at.elapsed()
    );
    let (_, dead) = node_pids();
    assert!(
        dead.contains(&first_pid),
        "killed node {first_pid} not listed dead: {dead:?}"
    );

    let second = Proc::spawn(&args);
    let ready = second.line_with("\"ready\"");
    assert!(field(&ready, "stale_nodes_removed") >= 1, "{ready}");
    let (alive, dead) = node_pids();
    assert!(
        !dead.contains(&first_pid) && !alive.contains(&first_pid),
        "stale node left"
    );
    assert!(alive.contains(&second.child.id()));

    let second_stream = blocks_from_new_stream(&mut sub, Some(first_stream), 5);
    assert_ne!(second_stream, first_stream);
    assert_eq!(sub.state(), FrontEndState::Alive);
    drop(second);
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn in_process_round_trip_and_block_size_limits() {
    let _g = serial();
    let (service, _dir) = unique("inproc");
    let config = ServiceConfig::new(&service);
    let mut sub = IqSubscriber::new(&config, Duration::from_millis(10)).unwrap();
    let mut publisher = IqPublisher::new(&config).unwrap();
    let meta = BlockMeta {
        first_sample_index: 0,
        timestamp_gps_ns: -5,
        sample_rate_hz: 30.72e6,
        center_frequency_hz: 2.1e9,
        source_format: 4,
    };
    let big = test_samples(MAX_BLOCK_SAMPLES, 11);
    assert_eq!(publisher.publish(&meta, &big).unwrap(), 1);
    assert!(matches!(
        publisher.publish(&meta, &test_samples(MAX_BLOCK_SAMPLES + 1, 1)),
        Err(FrontendError::BlockSize { len }) if len == MAX_BLOCK_SAMPLES + 1
    ));
    assert!(publisher.publish(&meta, &[]).is_err());
    let ev = sub
        .wait_for(TIMEOUT, Duration::from_millis(1), |e| {
            matches!(e, SubscriberEvent::Block(_))
        })
        .unwrap();
    let Some(SubscriberEvent::Block(b)) = ev else {
        panic!("no block")
    };
    assert_eq!(b.header().sequence, 0);
    assert_eq!(b.header().sample_count as usize, MAX_BLOCK_SAMPLES);
    assert_eq!(b.header().timestamp_gps_ns, -5);
    assert_eq!(b.header().center_frequency_hz, 2.1e9);
    let mut copy = Vec::new();
    b.copy_into(&mut copy);
    assert_eq!(copy, big);
    // The in-place view: the same values at the shared-memory address itself.
    assert_eq!(b.complex_samples(), &big[..]);
    assert_eq!(
        b.complex_samples().as_ptr() as usize,
        b.samples().as_ptr() as usize
    );
    assert!(ServiceConfig::new("").iceoryx_service_name().is_err());
}

#[test]
fn a_killed_receiver_does_not_stall_the_others() {
    let _g = serial();
    let (service, dir) = unique("stall");
    let path = dir.join("rec.cf32");
    std::fs::write(&path, SampleFormat::Cf32Le.encode(&test_samples(10_000, 5))).unwrap();
    let a = Proc::spawn(&["monitor", "--service", &service]);
    let mut b = Proc::spawn(&["monitor", "--service", &service]);
    a.line_with("\"ready\"");
    b.line_with("\"ready\"");
    let _front = Proc::spawn(&[
        "--service",
        &service,
        "--file",
        path.to_str().unwrap(),
        "--format",
        "cf32_le",
        "--sample-rate",
        "1e6",
        "--center-frequency",
        "1e9",
        "--block-samples",
        "1000",
        "--speed",
        "0",
        "--loop",
        "--wait-for-subscribers",
        "2",
    ]);
    a.line_with("\"block\"");
    // B dies with its buffer filling: a lossless front end would wait for it (2 s a block)
    // until it removes the dead node (every 100 ms).
    b.child.kill().unwrap();
    b.child.wait().unwrap();
    let last = |l: &str| field(l, "sequence");
    let start = last(&a.line_with("\"block\""));
    let mut seq = start;
    while seq < start + 2000 {
        let next = last(&a.line_with("\"block\""));
        assert_eq!(next, seq + 1, "A receives every block in order");
        seq = next;
    }
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn a_lossy_front_end_drops_for_a_full_subscriber_and_the_gap_is_counted() {
    let _g = serial();
    let (service, _dir) = unique("lossy");
    let config = ServiceConfig {
        lossless: false,
        subscriber_buffer_blocks: 2,
        ..ServiceConfig::new(&service)
    };
    // Publisher first this time: the subscriber opens the service it created.
    let mut publisher = IqPublisher::new(&config).unwrap();
    let mut sub = IqSubscriber::new(&config, Duration::from_millis(10)).unwrap();
    let meta = BlockMeta {
        first_sample_index: 0,
        timestamp_gps_ns: 0,
        sample_rate_hz: 1e6,
        center_frequency_hz: 0.0,
        source_format: 1,
    };
    let block = test_samples(16, 1);
    // Blocks 0 and 1 fill the buffer; 2..=4 find it full and are dropped for this subscriber.
    for _ in 0..5 {
        publisher.publish(&meta, &block).unwrap();
    }
    let mut seqs = Vec::new();
    let next_block = |sub: &mut IqSubscriber| match sub
        .wait_for(TIMEOUT, Duration::from_millis(1), |e| {
            matches!(e, SubscriberEvent::Block(_))
        })
        .unwrap()
    {
        Some(SubscriberEvent::Block(b)) => b.header().sequence,
        _ => panic!("no block"),
    };
    seqs.push(next_block(&mut sub));
    seqs.push(next_block(&mut sub));
    publisher.publish(&meta, &block).unwrap();
    seqs.push(next_block(&mut sub));
    assert_eq!(seqs, vec![0, 1, 5]);
    assert_eq!(sub.missed_blocks(), 3);
}

#[test]
fn bad_recordings_are_refused_with_the_reason() {
    let _g = serial();
    let (service, dir) = unique("bad");
    // A ci16_le SigMF dataset of 4 samples and 2 stray bytes.
    std::fs::write(dir.join("r.sigmf-data"), [0u8; 18]).unwrap();
    std::fs::write(
        dir.join("r.sigmf-meta"),
        r#"{"global": {"core:datatype": "ci16_le", "core:sample_rate": 1e6, "core:version": "1.0.0"}}"#,
    )
    .unwrap();
    // A raw file without its description.
    std::fs::write(dir.join("r.raw"), [0u8; 16]).unwrap();
    let run = |args: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_cellnav-frontend"))
            .args(args)
            .output()
            .unwrap();
        assert!(!out.status.success(), "{args:?} succeeded");
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    let meta = dir.join("r.sigmf-meta");
    let err = run(&["--service", &service, "--file", meta.to_str().unwrap()]);
    assert!(err.contains("18 bytes") && err.contains("ci16_le"), "{err}");
    let raw = dir.join("r.raw");
    let err = run(&["--service", &service, "--file", raw.to_str().unwrap()]);
    assert!(err.contains("--format"), "{err}");
    let err = run(&[
        "--service",
        &service,
        "--file",
        raw.to_str().unwrap(),
        "--format",
        "cf64_le",
        "--sample-rate",
        "1e6",
        "--center-frequency",
        "0",
    ]);
    assert!(err.contains("cf64_le"), "{err}");
    let _ = std::fs::remove_dir_all(dir);
}
