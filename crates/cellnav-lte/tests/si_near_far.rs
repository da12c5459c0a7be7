//! The near-far effect overcome with SIB4 (chapter Section 6.2.2): two simulated eNodeBs at
//! 1.92 Msps, the neighbour 6 dB below the serving cell (at 12 dB the known-identity SSS search of
//! `known_sss` misses it too: metric 0.12 against a threshold of 0.21). The blind search only ever yields the
//! strongest cell, so without SIB4 (and without configured neighbour PCIs) the receiver never
//! tracks the neighbour; with the serving cell broadcasting SIB1 and SIB4
//! ([`cellnav_lte::si_broadcast`]) the receiver decodes them, searches for the listed PCI by
//! identity, tracks it and emits its pseudoranges, whose difference to the serving cell's
//! matches the true delay difference.

use cellnav_lte::cfo::mix;
use cellnav_lte::frame::DuplexMode;
use cellnav_lte::mib::{Mib, PhichDuration, PhichResource};
use cellnav_lte::ofdm::{Bandwidth, CyclicPrefix};
use cellnav_lte::receiver::{LteReceiver, PseudorangeEpoch, ReceiverConfig, ReceiverEvent};
use cellnav_lte::si_broadcast::{SiBroadcast, build_frame_with_si};
use cellnav_lte::tracking::TrackingConfig;
use cellnav_lte::transmitter::{CellConfig, build_frame, modulate_frame};
use num_complex::Complex32;
use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};
use rustfft::FftPlanner;

const FS: f64 = 1.92e6;
const FRAME: f64 = 19_200.0;
const C_M_S: f64 = 299_792_458.0;
/// Frames simulated (2.5 s).
const FRAMES: usize = 250;
/// Budget on the mean pseudorange difference (neighbour minus serving) over the settled
/// epochs against the true delay difference: 3 sigma of a mean of about 10 independent loop
/// outputs (1.1 s of a 5 Hz DLL) at the neighbour's eq. (41) sigma (the serving cell's is
/// smaller), plus 2 ns (0.6 m) of the fractional-delay model per cell, as in `tests/receiver.rs`.
fn max_mean_diff_error_m(neighbour_sigma_m: f64) -> f64 {
    3.0 * neighbour_sigma_m / 10f64.sqrt() + 2.0 * 0.6
}

struct Enb {
    pci: u16,
    amplitude: f32,
    delay: f64,
    doppler_hz: f64,
    si: Option<SiBroadcast>,
}

fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u1 = (rng.next_u32() as f64 + 0.5) / 4_294_967_296.0;
    let u2 = (rng.next_u32() as f64 + 0.5) / 4_294_967_296.0;
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// `FRAMES` frames of one eNodeB (1 port, 6 PRB), delayed by a linear phase over the whole
/// periodic buffer (exact fractional delay) and shifted by its Doppler.
fn enb_signal(e: &Enb) -> Vec<Complex32> {
    let mib = Mib::new(
        Bandwidth::Mhz1_4,
        PhichDuration::Normal,
        PhichResource::One,
        0,
    )
    .unwrap();
    let cfg = CellConfig {
        cell_id: e.pci,
        cp: CyclicPrefix::Normal,
        duplex: DuplexMode::Fdd,
        n_ports: 1,
        mib,
    };
    let mut x = Vec::with_capacity(FRAMES * FRAME as usize);
    for f in 0..FRAMES {
        let sfn = f as u16;
        let mut c = cfg.clone();
        c.mib = Mib::new(
            Bandwidth::Mhz1_4,
            PhichDuration::Normal,
            PhichResource::One,
            sfn,
        )
        .unwrap();
        let grid = match &e.si {
            Some(si) => build_frame_with_si(&c, si, sfn).unwrap().0,
            None => build_frame(&c, sfn).unwrap(),
        };
        let port = modulate_frame(&grid, 6, 128, cfg.cp).unwrap().remove(0);
        x.extend(port.into_iter().map(|v| v * e.amplitude));
    }
    let n = x.len();
    let mut p = FftPlanner::new();
    p.plan_fft_forward(n).process(&mut x);
    for (k, v) in x.iter_mut().enumerate() {
        let kk = if k < n / 2 {
            k as f64
        } else {
            k as f64 - n as f64
        };
        let ph = -2.0 * std::f64::consts::PI * kk * e.delay / n as f64;
        *v *= Complex32::new(ph.cos() as f32, ph.sin() as f32) / n as f32;
    }
    p.plan_fft_inverse(n).process(&mut x);
    mix(&x, e.doppler_hz, FS)
}

/// Serving plus neighbour plus AWGN 10 dB below the serving cell.
fn scene(enbs: &[Enb]) -> Vec<Complex32> {
    let mut x = enb_signal(&enbs[0]);
    let pw: f64 = x.iter().map(|v| v.norm_sqr() as f64).sum::<f64>() / x.len() as f64;
    for (a, b) in x.iter_mut().zip(enb_signal(&enbs[1])) {
        *a += b;
    }
    let sigma = (pw / 10.0 / 2.0).sqrt();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for v in &mut x {
        *v += Complex32::new(
            (gaussian(&mut rng) * sigma) as f32,
            (gaussian(&mut rng) * sigma) as f32,
        );
    }
    x
}

fn run(mut cfg: ReceiverConfig, x: &[Complex32]) -> (Vec<ReceiverEvent>, LteReceiver) {
    // DLL 5 Hz so that the loops settle within the 2.5 s simulated (as in tests/receiver.rs).
    cfg.tracking = TrackingConfig {
        dll_bandwidth_hz: 5.0,
        ..Default::default()
    };
    cfg.pseudorange_rate_hz = 100.0;
    let mut rx = LteReceiver::new(cfg).unwrap();
    let mut events = Vec::new();
    for b in x.chunks(9_600) {
        events.extend(rx.push(b).unwrap());
    }
    events.extend(rx.finish().unwrap());
    (events, rx)
}

fn found(events: &[ReceiverEvent]) -> Vec<u16> {
    events
        .iter()
        .filter_map(|e| match e {
            ReceiverEvent::CellFound(c) => Some(c.cell_id),
            _ => None,
        })
        .collect()
}

fn wrap_s(d_samples: f64) -> f64 {
    let d = d_samples.rem_euclid(FRAME);
    (if d > FRAME / 2.0 { d - FRAME } else { d }) / FS
}

#[test]
fn sib4_neighbours_are_tracked_and_ranged() {
    let (serving, neighbour) = (10u16, 224u16);
    let enbs = [
        Enb {
            pci: serving,
            amplitude: 1.0,
            delay: 1000.4,
            doppler_hz: 1500.0,
            si: Some(SiBroadcast::new(
                [0, 0, 1],
                &[0, 1],
                7,
                0x0012_3456,
                &[neighbour],
            )),
        },
        // 6 dB weaker, another PSS root, 2.3 ms later, its own Doppler; it broadcasts its
        // own SI too (undecodable at this level).
        Enb {
            pci: neighbour,
            amplitude: 0.5,
            delay: 5421.7,
            doppler_hz: -700.0,
            si: Some(SiBroadcast::new(
                [0, 0, 1],
                &[0, 1],
                7,
                0x0012_3457,
                &[serving],
            )),
        },
    ];
    let x = scene(&enbs);

    // Without SI decoding and without configured neighbours: the serving cell only.
    let mut plain = ReceiverConfig::new(FS);
    plain.si_decode_s = 0.0;
    let (ev, _) = run(plain, &x);
    assert_eq!(found(&ev), vec![serving], "blind search alone");
    assert!(
        !ev.iter()
            .any(|e| matches!(e, ReceiverEvent::SystemInformation { .. }))
    );

    // With SI decoding (the default).
    let (ev, rx) = run(ReceiverConfig::new(FS), &x);
    assert_eq!(
        found(&ev),
        vec![serving, neighbour],
        "{:?}",
        rx.last_search_error()
    );
    let si_at = ev
        .iter()
        .position(|e| {
            matches!(e, ReceiverEvent::SystemInformation { cell_id, info }
                if *cell_id == serving && info.neighbour_pcis() == vec![neighbour])
        })
        .expect("SIB4 of the serving cell decoded");
    let nb_at = ev
        .iter()
        .position(|e| matches!(e, ReceiverEvent::CellFound(c) if c.cell_id == neighbour))
        .unwrap();
    assert!(si_at < nb_at, "the neighbour is found after SIB4");
    let info = rx.cells()[0].system_information.clone().expect("SI status");
    assert_eq!(info.plmns(), vec!["001-01".to_owned()]);
    assert_eq!((info.sib1.tac, info.sib1.cell_identity), (7, 0x0012_3456));
    assert_eq!(
        info.global_cell_id().as_deref(),
        Some("ecgi:001-01-1193046")
    );

    // Pseudorange differences against the truth over the settled epochs (lock > 1.4 s).
    let prs = |pci: u16| -> Vec<PseudorangeEpoch> {
        ev.iter()
            .filter_map(|e| match e {
                ReceiverEvent::Pseudorange(p) if p.cell_id == pci && p.lock_time_s > 1.4 => {
                    Some(p.clone())
                }
                _ => None,
            })
            .collect()
    };
    let (ps, pn) = (prs(serving), prs(neighbour));
    assert!(pn.len() >= 5, "{} settled neighbour pseudoranges", pn.len());
    let truth_s = wrap_s(enbs[1].delay - enbs[0].delay);
    let mut errs = Vec::new();
    for n in &pn {
        // The serving cell's epoch nearest in time (both at 100 Hz).
        let s = ps
            .iter()
            .min_by(|a, b| {
                let da = (a.code_start_s - n.code_start_s).abs();
                let db = (b.code_start_s - n.code_start_s).abs();
                da.total_cmp(&db)
            })
            .unwrap();
        let d = wrap_s((n.code_start_s - s.code_start_s) * FS);
        errs.push((d - truth_s) * C_M_S);
    }
    for (p, e) in [(&ps, &enbs[0]), (&pn, &enbs[1])] {
        let own: Vec<f64> = p
            .iter()
            .map(|q| wrap_s(q.code_start_s * FS - e.delay) * C_M_S)
            .collect();
        let m = own.iter().sum::<f64>() / own.len() as f64;
        eprintln!(
            "PCI {}: mean own timing error {m:.2} m (delay {})",
            e.pci, e.delay
        );
    }
    let mean = errs.iter().sum::<f64>() / errs.len() as f64;
    let sigma = pn.iter().map(|p| p.sigma_m).sum::<f64>() / pn.len() as f64;
    let cn0 = pn.iter().map(|p| p.cn0_db_hz).sum::<f64>() / pn.len() as f64;
    eprintln!(
        "neighbour: {} settled epochs, C/N0 {cn0:.1} dB-Hz, eq. (41) sigma {sigma:.2} m, \
         difference error mean {mean:.2} m, max {:.2} m",
        errs.len(),
        errs.iter().fold(0.0f64, |a, e| a.max(e.abs()))
    );
    let budget = max_mean_diff_error_m(sigma);
    eprintln!("budget {budget:.2} m");
    assert!(mean.abs() < budget, "mean {mean} m, budget {budget} m");
}
