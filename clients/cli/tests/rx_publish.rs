//! `cellnav rx {cdma,lte} INPUT --publish` over real Zenoh sessions on loopback: the test
//! listens, the command connects and publishes as a receiver agent, and everything the same
//! run wrote to its CSV arrives (announcement, liveliness token, one `PseudorangeEpoch` per
//! epoch, every pseudorange with its identity and value) before the command has exited.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

use cellnav_cdma::broadcast::{BtsBroadcast, ReceivedBts, synthesize_bts};
use cellnav_cdma::paging_message::SystemParametersMessage;
use cellnav_cdma::short_code::{CHIP_RATE_HZ, SHORT_CODE_LENGTH, ShortCode};
use cellnav_cdma::sync_message::{PagingRate, SyncChannelMessage};
use cellnav_cdma::transmit::add_awgn;
use cellnav_dsp::iq::SampleFormat;
use cellnav_geo::{GpsTime, UtcDateTime};
use cellnav_proto::ids::{Role, System, TransmitterId};
use cellnav_proto::messages::{AgentAnnouncement, PseudorangeEpoch};
use cellnav_proto::{decode, keys};
use cellnav_service_common::zenoh_cfg::{self, ZenohSettings};
use cellnav_sim::Scenario;
use cellnav_sim::signal::{BlockTruth, LteSignalConfig, LteSignalSource};
use common::{TempDir, cellnav, stderr, stdout};
use num_complex::{Complex, Complex32};
use tokio::sync::mpsc;
use zenoh::Session;
use zenoh::sample::SampleKind;

const C: f64 = 299_792_458.0;
/// Every wait of the tests is bounded by this.
const TIMEOUT: Duration = Duration::from_secs(60);

// ---------------------------------------------------------------- Zenoh side of the test

fn free_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").expect("bind port 0");
    l.local_addr().expect("local addr").port()
}

async fn listening_session(port: u16) -> Session {
    let s = ZenohSettings {
        mode: Some("peer".into()),
        listen: vec![format!("tcp/127.0.0.1:{port}")],
        ..ZenohSettings::default()
    };
    tokio::time::timeout(TIMEOUT, zenoh_cfg::open(&s))
        .await
        .expect("in time")
        .expect("open the listening session")
}

type Samples = mpsc::UnboundedReceiver<(String, SampleKind, Vec<u8>)>;

/// Subscribes to `key` (a liveliness subscriber with history when `liveliness`).
async fn collect(session: &Session, key: &str, liveliness: bool) -> Samples {
    let (tx, rx) = mpsc::unbounded_channel();
    let cb = move |s: zenoh::sample::Sample| {
        let _ = tx.send((
            s.key_expr().as_str().to_owned(),
            s.kind(),
            s.payload().to_bytes().into_owned(),
        ));
    };
    if liveliness {
        session
            .liveliness()
            .declare_subscriber(key)
            .history(true)
            .callback(cb)
            .background()
            .await
            .expect("liveliness subscriber");
    } else {
        session
            .declare_subscriber(key)
            .callback(cb)
            .background()
            .await
            .expect("subscriber");
    }
    rx
}

/// The next `n` samples, failing after [`TIMEOUT`].
async fn take(rx: &mut Samples, n: usize) -> Vec<(String, SampleKind, Vec<u8>)> {
    let mut got = Vec::new();
    while got.len() < n {
        match tokio::time::timeout(TIMEOUT, rx.recv()).await {
            Ok(Some(s)) => got.push(s),
            Ok(None) => panic!("collector closed after {}", got.len()),
            Err(_) => panic!("only {} of {n} samples within {TIMEOUT:?}", got.len()),
        }
    }
    got
}

/// Runs the command on a blocking thread (the test's session keeps serving meanwhile).
async fn run(args: Vec<String>) -> std::process::Output {
    tokio::task::spawn_blocking(move || {
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        cellnav(&a)
    })
    .await
    .expect("the command ran")
}

/// The published epochs (all of them: nothing more arrives afterwards).
async fn epochs(rx: &mut Samples, n: usize) -> Vec<PseudorangeEpoch> {
    let got: Vec<PseudorangeEpoch> = take(rx, n)
        .await
        .iter()
        .map(|(_, _, p)| decode(p).expect("a valid PseudorangeEpoch"))
        .collect();
    tokio::time::sleep(Duration::from_millis(300)).await;
    assert!(rx.try_recv().is_err(), "more than {n} epochs");
    got
}

/// The announcement, and the liveliness token's put then delete (the command has ended).
async fn announcement_and_token(
    ann: &mut Samples,
    alive: &mut Samples,
    token: &str,
) -> AgentAnnouncement {
    let a = take(ann, 1).await;
    let events = take(alive, 2).await;
    assert_eq!(
        events
            .iter()
            .map(|(k, kind, _)| (k.as_str(), *kind))
            .collect::<Vec<_>>(),
        [(token, SampleKind::Put), (token, SampleKind::Delete)]
    );
    decode(&a[0].2).expect("a valid AgentAnnouncement")
}

/// `x` wrapped into `[-p/2, p/2)`.
fn wrap(x: f64, p: f64) -> f64 {
    (x + p / 2.0).rem_euclid(p) - p / 2.0
}

/// The CSV rows (header checked) as numbers; empty fields as NaN.
fn csv_rows(path: &Path, header: &str) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(path).expect("csv written");
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some(header));
    lines
        .map(|l| {
            l.split(',')
                .map(|v| {
                    if v.is_empty() {
                        f64::NAN
                    } else {
                        v.parse().expect("number")
                    }
                })
                .collect()
        })
        .collect()
}

fn s(v: &[&str]) -> Vec<String> {
    v.iter().map(|x| (*x).to_owned()).collect()
}

// ---------------------------------------------------------------- CDMA: a synthetic recording

const FS: f64 = 2.0 * CHIP_RATE_HZ;
const FC: f64 = 882.75e6;
/// 36 code periods: the DLL warm-up (24 periods at B = 2 Hz) and 12 periods of pseudoranges.
const BLOCKS: usize = 36;
const DATETIME: &str = "2024-05-01T12:00:00.5Z";

/// SplitMix64 with Box-Muller: enough for test noise.
struct Noise(u64);

impl Noise {
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        ((z >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    fn normal(&mut self) -> f64 {
        let (u1, u2) = (self.uniform(), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

/// A BTS with PN `pn`, its code delay (chips, PN offset removed) and Doppler.
fn bts(pn: u16, start_frame: usize, delay: f64, doppler: f64) -> ReceivedBts {
    let sync = SyncChannelMessage {
        p_rev: 3,
        min_p_rev: 1,
        sid: 4139,
        nid: 7,
        pilot_pn: pn,
        lc_state: 1,
        sys_time_80ms: 0,
        lp_sec: 18,
        ltm_off_30min: -16,
        daylt: false,
        prat: PagingRate::Bps9600,
        cdma_freq: 283,
        ext_cdma_freq: None,
    };
    let lat = (33.9737f64 * 14400.0).round() as i32;
    let lon = (-117.3281f64 * 14400.0).round() as i32;
    let spm = SystemParametersMessage::new(pn, 4139, 7, 100 + pn, 1, lat, lon).expect("SPM");
    ReceivedBts {
        broadcast: BtsBroadcast {
            sync,
            spm,
            lc_state_at_start: 0x1F0_5A5A_C3C3 + u64::from(pn),
            sys_time_at_start_80ms: 16_000_000_000,
        },
        start_frame,
        delay_chips: delay,
        doppler_hz: doppler,
        carrier_phase_rad: 0.7,
        power: if pn == 40 { 1.0 } else { 0.6 },
        fractions: [0.2, 0.1, 0.3],
    }
}

/// Two BTSs 14.4 chips (3.5 km) apart in code delay beyond their PN offsets.
fn scene() -> [ReceivedBts; 2] {
    [bts(40, 9, 5.3, 90.0), bts(300, 8, -9.1, -140.0)]
}

/// `dir/rec.sigmf-{meta,data}`, ci16, with a `core:datetime`.
fn write_cdma_recording(dir: &Path) -> PathBuf {
    let n = BLOCKS * SHORT_CODE_LENGTH * 2;
    let code = ShortCode::new();
    let mut x = vec![Complex::new(0.0f32, 0.0); n];
    for b in &scene() {
        let (s, _) = synthesize_bts(&code, b, FS, FC, n).expect("synthesis");
        x.iter_mut().zip(&s).for_each(|(a, v)| *a += v);
    }
    let mut g = Noise(11);
    add_awgn(&mut x, 1.0, 60.0, FS, || g.normal()).expect("noise");
    x.iter_mut().for_each(|v| *v *= 0.125);
    let base = dir.join("rec");
    std::fs::write(
        base.with_extension("sigmf-data"),
        SampleFormat::Ci16Le.encode(&x),
    )
    .expect("write data");
    let meta = format!(
        r#"{{"global": {{"core:datatype": "ci16_le", "core:sample_rate": {FS}, "core:version": "1.0.0"}},
  "captures": [{{"core:sample_start": 0, "core:frequency": {FC}, "core:datetime": "{DATETIME}"}}],
  "annotations": []}}"#
    );
    std::fs::write(base.with_extension("sigmf-meta"), meta).expect("write meta");
    base.with_extension("sigmf-meta")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cdma_recording_pseudoranges_arrive_as_a_navigator_agent_publishes_them() {
    const FLEET: &str = "rx-publish-cdma";
    let tmp = TempDir::new("publish-cdma");
    let meta = write_cdma_recording(tmp.path());
    let csv = tmp.path().join("pr.csv");
    let port = free_port();
    let sub = listening_session(port).await;
    let mut alive = collect(&sub, &keys::all_alive(FLEET).expect("key"), true).await;
    let mut ann = collect(&sub, &keys::announce(FLEET, "rec").expect("key"), false).await;
    let mut pr = collect(&sub, &keys::pseudoranges(FLEET, "rec").expect("key"), false).await;

    let out = run(s(&[
        "rx",
        "cdma",
        meta.to_str().expect("utf-8"),
        "--out",
        csv.to_str().expect("utf-8"),
        "--rate",
        "37.5",
        "--dll-bandwidth",
        "2",
        "--quiet",
        "--publish",
        "--connect",
        &format!("tcp/127.0.0.1:{port}"),
        "--fleet",
        FLEET,
        "--wait-for-subscribers",
        "20",
    ]))
    .await;
    assert!(out.status.success(), "{}", stderr(&out));
    let text = stdout(&out);
    eprintln!("{text}{}", stderr(&out));

    let rows = csv_rows(
        &csv,
        "pn_offset,sample_index,receive_time_ns,pseudorange_m,sigma_m,cn0_db_hz,doppler_hz,\
         carrier_phase_cycles,lock_time_s",
    );
    // One epoch per code period with pseudoranges.
    let mut by_time: BTreeMap<i64, Vec<&Vec<f64>>> = BTreeMap::new();
    for r in &rows {
        by_time.entry(r[2] as i64).or_default().push(r);
    }
    assert!(by_time.len() >= 10, "{} epochs in the CSV", by_time.len());
    assert!(
        text.contains(&format!(
            "published {} epoch(s), {} pseudorange(s) as navigator rec of fleet {FLEET}",
            by_time.len(),
            rows.len()
        )),
        "{text}"
    );
    let got = epochs(&mut pr, by_time.len()).await;

    let start_ns = GpsTime::from_utc(&UtcDateTime::new(2024, 5, 1, 12, 0, 0, 500_000_000).unwrap())
        .unwrap()
        .0;
    let p = SHORT_CODE_LENGTH as f64 * C / CHIP_RATE_HZ;
    let chip_m = C / CHIP_RATE_HZ;
    for (k, (e, (&t_ns, want))) in got.iter().zip(&by_time).enumerate() {
        assert_eq!((e.fleet.as_str(), e.vehicle.as_str()), (FLEET, "rec"));
        assert_eq!(e.seq, k as u64, "seq counts the epochs");
        assert!(
            (e.time_ns - (start_ns + t_ns)).abs() <= 1,
            "epoch {k}: {} vs core:datetime + {t_ns} ns",
            e.time_ns
        );
        assert_eq!(e.measurements.len(), want.len(), "epoch {k}");
        for r in want {
            let tx = TransmitterId::cdma(882_750_000, r[0] as u16);
            let m = e
                .measurements
                .iter()
                .find(|m| m.tx == tx)
                .unwrap_or_else(|| panic!("epoch {k}: no {}", tx.key()));
            // The CSV's value up to a whole number of code periods (the unwrapping), to its
            // four decimals.
            assert!(
                wrap(m.pseudorange_m - r[3], p).abs() < 1e-3,
                "epoch {k} {}: {} vs {}",
                tx.key(),
                m.pseudorange_m,
                r[3]
            );
            assert!((m.sigma_m - r[4]).abs() < 1e-4, "{m:?} {r:?}");
            assert!((m.cn0_db_hz - r[5]).abs() < 1e-2, "{m:?} {r:?}");
            assert!((m.doppler_hz - r[6]).abs() < 1e-3, "{m:?} {r:?}");
            assert!((m.lock_time_s - r[8]).abs() < 1e-4, "{m:?} {r:?}");
            assert_eq!(m.carrier_phase_cycles, None);
        }
        // On one branch: the difference of the two BTSs is the true one (5 sigmas).
        if let [a, b] = e.measurements.as_slice() {
            assert_eq!((a.tx.pn_offset, b.tx.pn_offset), (Some(40), Some(300)));
            let t = (t_ns as f64) * 1e-9;
            let truth =
                chip_m * (scene()[0].delay_chips_at(t, FC) - scene()[1].delay_chips_at(t, FC));
            let sigma = a.sigma_m.hypot(b.sigma_m);
            assert!(
                (a.pseudorange_m - b.pseudorange_m - truth).abs() < 5.0 * sigma,
                "epoch {k}: {} - {} vs {truth}",
                a.pseudorange_m,
                b.pseudorange_m
            );
        }
    }
    // One branch for the whole run: no jump of a period between epochs.
    for w in got.windows(2) {
        for m in &w[1].measurements {
            if let Some(prev) = w[0].measurements.iter().find(|x| x.tx == m.tx) {
                assert!(
                    (m.pseudorange_m - prev.pseudorange_m).abs() < 100.0,
                    "{m:?} {prev:?}"
                );
            }
        }
    }
    let both = got.iter().filter(|e| e.measurements.len() == 2).count();
    assert!(both >= 10, "{both} epochs with both BTSs");

    let token = keys::alive(FLEET, Role::Navigator, "rec").expect("key");
    let a = announcement_and_token(&mut ann, &mut alive, &token).await;
    assert_eq!((a.fleet.as_str(), a.vehicle.as_str()), (FLEET, "rec"));
    assert_eq!(a.role, Role::Navigator);
    assert_eq!(a.systems, [System::Cdma]);
    assert_eq!(a.start_time_ns, got[0].time_ns);
    assert_eq!(a.known_height_m, None);
    // 37.5 Hz: every code period.
    assert!(
        (a.declared_rate_hz - 37.5).abs() < 1e-6,
        "{}",
        a.declared_rate_hz
    );
}

// ---------------------------------------------------------------- LTE: a real recording

fn srsran(name: &str) -> Option<PathBuf> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/lte/srsran")
        .join(name);
    if p.exists() {
        Some(p)
    } else {
        eprintln!(
            "skipping: {} not found (the srsRAN LTE recordings are not available here)",
            p.display()
        );
        None
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn lte_recording_pseudoranges_arrive_as_a_mapper_agent_publishes_them() {
    const FLEET: &str = "rx-publish-lte";
    const VEHICLE: &str = "h3g-rx";
    const CARRIER: f64 = 1_842.5e6;
    let Some(input) = srsran("h3g.mib.dat") else {
        return;
    };
    let tmp = TempDir::new("publish-lte");
    let csv = tmp.path().join("pr.csv");
    let port = free_port();
    let sub = listening_session(port).await;
    let mut alive = collect(&sub, &keys::all_alive(FLEET).expect("key"), true).await;
    let mut ann = collect(&sub, &keys::announce(FLEET, VEHICLE).expect("key"), false).await;
    let mut pr = collect(
        &sub,
        &keys::pseudoranges(FLEET, VEHICLE).expect("key"),
        false,
    )
    .await;

    let out = run(s(&[
        "rx",
        "lte",
        input.to_str().expect("utf-8"),
        "--format",
        "cf32",
        "--sample-rate",
        "1.92e6",
        "--center-frequency",
        &CARRIER.to_string(),
        "--rate",
        "100",
        "--out",
        csv.to_str().expect("utf-8"),
        "-q",
        "--publish",
        "--connect",
        &format!("tcp/127.0.0.1:{port}"),
        "--mode",
        "peer",
        "--fleet",
        FLEET,
        "--vehicle",
        VEHICLE,
        "--role",
        "mapper",
        "--known-height-m",
        "12.5",
        "--start-time",
        "2024-05-01T14:00:00+02:00",
        "--wait-for-subscribers",
        "20",
    ]))
    .await;
    assert!(out.status.success(), "{}", stderr(&out));
    let text = stdout(&out);
    eprintln!("{text}{}", stderr(&out));
    let rows = csv_rows(
        &csv,
        "pci,code_start_s,pseudorange_m,sigma_m,crs_pseudorange_m,crs_sigma_m,cn0_db_hz,doppler_hz,lock_time_s",
    );
    assert!(!rows.is_empty(), "no pseudorange in the CSV");
    // Every frame (100 Hz): epoch k at k * 10 ms takes the frame start nearest it.
    let interval = 0.01;
    let mut by_slot: BTreeMap<i64, Vec<&Vec<f64>>> = BTreeMap::new();
    for r in &rows {
        by_slot
            .entry((r[1] / interval).round() as i64)
            .or_default()
            .push(r);
    }
    let n: usize = by_slot.values().map(Vec::len).sum();
    assert_eq!(n, rows.len(), "one pseudorange per cell and epoch");
    assert!(
        text.contains(&format!(
            "published {} epoch(s), {} pseudorange(s) as mapper {VEHICLE} of fleet {FLEET}",
            by_slot.len(),
            rows.len()
        )),
        "{text}"
    );
    let got = epochs(&mut pr, by_slot.len()).await;
    let start_ns = GpsTime::from_utc(&UtcDateTime::new(2024, 5, 1, 12, 0, 0, 0).unwrap())
        .unwrap()
        .0;
    let p = C * 0.01;
    let lambda = C / CARRIER;
    for (i, (e, (&k, want))) in got.iter().zip(&by_slot).enumerate() {
        assert_eq!(e.seq, i as u64);
        let t_k = k as f64 * interval;
        assert_eq!(e.time_ns, start_ns + (t_k * 1e9).round() as i64);
        assert_eq!(e.measurements.len(), want.len());
        for r in want {
            let tx = TransmitterId::lte(1_842_500_000, r[0] as u16);
            let m = e
                .measurements
                .iter()
                .find(|m| m.tx == tx)
                .unwrap_or_else(|| panic!("epoch {i}: no {}", tx.key()));
            // The SSS pseudorange carried from its frame start to t_k with the Doppler, up
            // to whole frames.
            let carried = r[2] - lambda * r[7] * (t_k - r[1]);
            assert!(
                wrap(m.pseudorange_m - carried, p).abs() < 1e-3,
                "{}: {} vs {carried}",
                tx.key(),
                m.pseudorange_m
            );
            assert!(m.pseudorange_m.abs() <= p / 2.0, "{m:?}");
            assert!((m.sigma_m - r[3]).abs() < 1e-4, "{m:?} {r:?}");
            assert!((m.cn0_db_hz - r[6]).abs() < 1e-2, "{m:?} {r:?}");
            assert!((m.doppler_hz - r[7]).abs() < 1e-3, "{m:?} {r:?}");
            assert!(
                (m.lock_time_s - (r[8] + t_k - r[1]).max(0.0)).abs() < 1e-2,
                "{m:?} {r:?}"
            );
        }
    }
    let token = keys::alive(FLEET, Role::Mapper, VEHICLE).expect("key");
    let a = announcement_and_token(&mut ann, &mut alive, &token).await;
    assert_eq!(a.role, Role::Mapper);
    assert_eq!(a.systems, [System::Lte]);
    assert_eq!(a.known_height_m, Some(12.5));
    assert_eq!(a.start_time_ns, got[0].time_ns);
    assert!((a.declared_rate_hz - 100.0).abs() < 1e-6);
}

// ---------------------------------------------------------------- LTE: two synthetic cells

/// 80 frames (0.8 s) of PCIs 216 and 457 of the Section 6.4.2 scenario at 1.92 Msps, cf32
/// SigMF with the carrier and a `core:datetime`; returns the meta path, the per-frame truth and
/// `c T0`.
fn write_lte_recording(dir: &Path) -> (PathBuf, Vec<BlockTruth>, f64, f64) {
    let text = include_str!("../../../scenarios/lte_ground_6_4_2.toml");
    let mut sc = Scenario::from_toml_str(text, "lte_ground_6_4_2.toml").expect("valid");
    sc.bts.retain(|b| b.id != "enb489");
    sc.validate().expect("still valid");
    let mut cfg = LteSignalConfig::new("car");
    cfg.sample_rate_hz = Some(1.92e6);
    let mut src = LteSignalSource::new(&sc, &cfg).expect("source");
    let mut buf = vec![Complex32::new(0.0, 0.0); src.block_samples()];
    let (mut x, mut truths): (Vec<Complex32>, _) = (Vec::new(), Vec::new());
    for _ in 0..80 {
        truths.push(src.fill_block(&mut buf).expect("inside the run"));
        x.extend_from_slice(&buf);
    }
    let base = dir.join("lte2");
    std::fs::write(
        base.with_extension("sigmf-data"),
        SampleFormat::Cf32Le.encode(&x),
    )
    .expect("write data");
    let meta = format!(
        r#"{{"global": {{"core:datatype": "cf32_le", "core:sample_rate": 1920000, "core:version": "1.0.0"}},
  "captures": [{{"core:sample_start": 0, "core:frequency": {}, "core:datetime": "2025-02-03T04:05:06Z"}}]}}"#,
        src.carrier_hz()
    );
    std::fs::write(base.with_extension("sigmf-meta"), meta).expect("write meta");
    (
        base.with_extension("sigmf-meta"),
        truths,
        C * src.frame_epoch_offset_s(),
        src.carrier_hz(),
    )
}

/// Truth pseudorange of `pci` at `t_s` minus `c T0` (frame truth and its rate).
fn lte_truth_m(truths: &[BlockTruth], pci: u16, t_s: f64, t0_m: f64) -> f64 {
    let k = ((t_s / 10e-3).floor().max(0.0) as usize).min(truths.len() - 1);
    let b = &truths[k];
    let l = b.links.iter().find(|l| l.code == pci).expect("cell truth");
    l.pseudorange_m + l.pseudorange_rate_mps * (t_s - b.t_s) - t0_m
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_lte_cells_share_epochs_on_one_branch() {
    const FLEET: &str = "rx-publish-lte2";
    let tmp = TempDir::new("publish-lte2");
    let (meta, truths, t0_m, carrier) = write_lte_recording(tmp.path());
    let csv = tmp.path().join("pr.csv");
    let port = free_port();
    let sub = listening_session(port).await;
    let mut pr = collect(
        &sub,
        &keys::pseudoranges(FLEET, "lte2").expect("key"),
        false,
    )
    .await;
    let out = run(s(&[
        "rx",
        "lte",
        meta.to_str().expect("utf-8"),
        "--neighbours",
        "216,457",
        "--rate",
        "100",
        "--dll-bandwidth",
        "5",
        "--out",
        csv.to_str().expect("utf-8"),
        "-q",
        "--publish",
        "--connect",
        &format!("tcp/127.0.0.1:{port}"),
        "--fleet",
        FLEET,
        "--wait-for-subscribers",
        "20",
    ]))
    .await;
    assert!(out.status.success(), "{}", stderr(&out));
    eprintln!("{}{}", stdout(&out), stderr(&out));
    let rows = csv_rows(
        &csv,
        "pci,code_start_s,pseudorange_m,sigma_m,crs_pseudorange_m,crs_sigma_m,cn0_db_hz,doppler_hz,lock_time_s",
    );
    let mut slots: BTreeMap<i64, usize> = BTreeMap::new();
    for r in &rows {
        *slots.entry((r[1] / 0.01).round() as i64).or_default() += 1;
    }
    let got = epochs(&mut pr, slots.len()).await;
    let n: usize = got.iter().map(|e| e.measurements.len()).sum();
    assert_eq!(n, rows.len(), "every CSV pseudorange published");
    let start_ns = GpsTime::from_utc(&UtcDateTime::new(2025, 2, 3, 4, 5, 6, 0).unwrap())
        .unwrap()
        .0;
    let p = C * 0.01;
    let fc = carrier.round() as u64;
    let (mut pairs, mut worst) = (0, 0.0f64);
    let mut normalised: Vec<f64> = Vec::new();
    for e in &got {
        let t_k = (e.time_ns - start_ns) as f64 * 1e-9;
        let [a, b] = e.measurements.as_slice() else {
            continue;
        };
        assert_eq!(
            (a.tx.clone(), b.tx.clone()),
            (TransmitterId::lte(fc, 216), TransmitterId::lte(fc, 457))
        );
        // One branch: the cells' pseudoranges within half a frame of each other.
        let d = a.pseudorange_m - b.pseudorange_m;
        assert!(d.abs() < p / 2.0, "{d}");
        if a.lock_time_s.min(b.lock_time_s) < 0.3 {
            continue;
        }
        // Carried to the same instant: the difference is the true one.
        let truth = lte_truth_m(&truths, 216, t_k, t0_m) - lte_truth_m(&truths, 457, t_k, t0_m);
        let err = d - truth;
        let sigma = a.sigma_m.hypot(b.sigma_m);
        // As the live agent test: 4 sigma and 1 m of the scene's synthesis.
        assert!(
            err.abs() < 4.0 * sigma + 1.0,
            "t {t_k}: {d} vs {truth} (sigma {sigma})"
        );
        worst = worst.max(err.abs());
        normalised.push(err / sigma);
        pairs += 1;
    }
    let rms =
        (normalised.iter().map(|q| q * q).sum::<f64>() / normalised.len().max(1) as f64).sqrt();
    let worst_ratio = normalised.iter().fold(0.0f64, |m, q| m.max(q.abs()));
    eprintln!(
        "PCI 216 - PCI 457: {pairs} settled epochs, worst error {worst:.2} m, rms error/sigma \
         {rms:.2}, worst error/sigma {worst_ratio:.2}"
    );
    assert!(pairs >= 20, "{pairs} epochs with both cells settled");
    // And the sigma is not inflated to pass: the errors fill it (1.5 sigma RMS measured, the
    // eq. (41) sigma a little optimistic for two cells of one branch; a sigma inflated
    // threefold, or halved, fails).
    assert!((0.5..2.5).contains(&rms), "rms error / sigma {rms:.2}");
}

// ---------------------------------------------------------------- bad flag combinations

fn fails_with(args: &[&str], needles: &[&str]) {
    let out = cellnav(args);
    assert!(!out.status.success(), "{args:?} succeeded");
    let err = stderr(&out);
    for n in needles {
        assert!(err.contains(n), "{args:?}: {n:?} not in {err}");
    }
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn bad_publish_flags_give_clear_errors() {
    let tmp = TempDir::new("publish-flags");
    let raw = tmp.path().join("x.cf32");
    std::fs::write(&raw, vec![0u8; 8 * 1000]).expect("write raw");
    let r = raw.to_str().expect("utf-8");
    let cdma = [
        "rx",
        "cdma",
        r,
        "--format",
        "cf32",
        "--sample-rate",
        "2457600",
    ];
    let lte = [
        "rx",
        "lte",
        r,
        "--format",
        "cf32",
        "--sample-rate",
        "1.92e6",
    ];
    fn with<'a>(base: &[&'a str], more: &[&'a str]) -> Vec<&'a str> {
        base.iter().chain(more).copied().collect()
    }
    // Zenoh settings without --publish.
    for flag in [
        ["--connect", "tcp/127.0.0.1:7447"],
        ["--fleet", "f"],
        ["--start-time", "2024-05-01T12:00:00Z"],
    ] {
        fails_with(&with(&cdma, &flag), &[flag[0], "--publish"]);
    }
    // An LTE identity needs the carrier.
    fails_with(&with(&lte, &["--publish"]), &["--center-frequency"]);
    let lte_fc = with(&lte, &["--center-frequency", "1.8e9", "--publish"]);
    fails_with(
        &with(&lte_fc, &["--vehicle", "car/1"]),
        &["--vehicle", "car/1"],
    );
    fails_with(&with(&cdma, &["--publish", "--fleet", "*"]), &["--fleet"]);
    fails_with(
        &with(&cdma, &["--publish", "--start-time", "yesterday"]),
        &["--start-time", "yesterday", "ISO 8601"],
    );
    fails_with(
        &with(&cdma, &["--publish", "--start-time", "2024-05-01T12:00:00"]),
        &["--start-time", "ISO 8601", "time zone"],
    );
    fails_with(
        &with(&cdma, &["--publish", "--role", "pilot"]),
        &["pilot", "expected mapper or navigator"],
    );
    fails_with(
        &with(&cdma, &["--publish", "--mode", "router2"]),
        &["zenoh mode", "router2"],
    );
    fails_with(&with(&cdma, &["--publish", "--speed", "-1"]), &["--speed"]);
    fails_with(
        &with(
            &cdma,
            &["--publish", "--zenoh-config", "/nonexistent/z.json5"],
        ),
        &["/nonexistent/z.json5"],
    );
}
