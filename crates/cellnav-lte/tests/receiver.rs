//! The streaming receiver (`cellnav_lte::receiver`) on two synthesized eNodeBs with different
//! delays and Dopplers, and on the real srsRAN recordings (skipped with a message when
//! `/work/shared/data/lte/srsran` is absent).

mod common;

use common::{gaussian, read_cf32};

use cellnav_lte::cfo::mix;
use cellnav_lte::frame::DuplexMode;
use cellnav_lte::mib::{Mib, PhichDuration, PhichResource};
use cellnav_lte::ofdm::{Bandwidth, CyclicPrefix};
use cellnav_lte::receiver::{LteReceiver, PseudorangeEpoch, ReceiverConfig, ReceiverEvent};
use cellnav_lte::tracking::TrackingConfig;
use cellnav_lte::transmitter::{CellConfig, build_frame, modulate_frame};
use num_complex::Complex32;
use rand_chacha::ChaCha8Rng;
use rand_core::SeedableRng;
use rustfft::FftPlanner;

const FS: f64 = 1.92e6;
const FRAME: f64 = 19_200.0;

/// An eNodeB: identity, ports, amplitude, delay (samples, fractional), Doppler (Hz).
struct Enb {
    pci: u16,
    ports: usize,
    amplitude: f32,
    delay: f64,
    doppler_hz: f64,
}

/// `frames` frames of one eNodeB at 1.92 Msps (ports summed with unit gains), delayed by a
/// linear phase over the whole (periodic) buffer and shifted by its Doppler.
fn enb_signal(e: &Enb, frames: usize) -> Vec<Complex32> {
    let cfg = CellConfig {
        cell_id: e.pci,
        cp: CyclicPrefix::Normal,
        duplex: DuplexMode::Fdd,
        n_ports: e.ports,
        mib: Mib::new(
            Bandwidth::Mhz1_4,
            PhichDuration::Normal,
            PhichResource::One,
            0,
        )
        .unwrap(),
    };
    let mut x = Vec::new();
    for f in 0..frames {
        let ports = modulate_frame(&build_frame(&cfg, f as u16).unwrap(), 6, 128, cfg.cp).unwrap();
        for i in 0..ports[0].len() {
            x.push(ports.iter().map(|p| p[i]).sum::<Complex32>() * e.amplitude);
        }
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

/// The sum of the eNodeBs plus complex AWGN at `snr_db` below the first one's power.
fn scene(enbs: &[Enb], frames: usize, snr_db: f64) -> Vec<Complex32> {
    let mut x = enb_signal(&enbs[0], frames);
    let pw: f64 = x.iter().map(|v| v.norm_sqr() as f64).sum::<f64>() / x.len() as f64;
    for e in &enbs[1..] {
        for (a, b) in x.iter_mut().zip(enb_signal(e, frames)) {
            *a += b;
        }
    }
    let sigma = (pw / 10f64.powf(snr_db / 10.0) / 2.0).sqrt();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for v in &mut x {
        *v += Complex32::new(
            (gaussian(&mut rng) * sigma) as f32,
            (gaussian(&mut rng) * sigma) as f32,
        );
    }
    x
}

fn run(rx: &mut LteReceiver, x: &[Complex32], block: usize) -> Vec<ReceiverEvent> {
    let mut events = Vec::new();
    for b in x.chunks(block) {
        events.extend(rx.push(b).unwrap());
    }
    events.extend(rx.finish().unwrap());
    events
}

/// Timing error (s) of a code start against `delay + j * 10 ms` for the nearest `j`.
fn timing_error_s(code_start_s: f64, delay: f64) -> f64 {
    let d = (code_start_s * FS - delay).rem_euclid(FRAME);
    (if d > FRAME / 2.0 { d - FRAME } else { d }) / FS
}

#[test]
fn two_enodebs_are_found_tracked_and_ranged_as_eq41_predicts() {
    let enbs = [
        Enb {
            pci: 150,
            ports: 2,
            amplitude: 1.0,
            delay: 1000.4,
            doppler_hz: 1234.0,
        },
        // A neighbour 6 dB weaker, another PSS root, 2.25 ms later, Doppler -2345 Hz.
        Enb {
            pci: 77,
            ports: 1,
            amplitude: 0.5,
            delay: 5321.7,
            doppler_hz: -2345.0,
        },
    ];
    let frames = 250;
    let x = scene(&enbs, frames, 5.0);
    let mut cfg = ReceiverConfig::new(FS);
    cfg.neighbour_pcis = vec![77];
    cfg.pseudorange_rate_hz = 100.0;
    // DLL 5 Hz (not the chapter's static 0.001 Hz) so that the loops settle within the 2.5 s
    // simulated; see tests/tracking_loop.rs for the loop dynamics.
    cfg.tracking = TrackingConfig {
        dll_bandwidth_hz: 5.0,
        ..Default::default()
    };
    let mut rx = LteReceiver::new(cfg).unwrap();
    let events = run(&mut rx, &x, 7777);
    let found: Vec<u16> = events
        .iter()
        .filter_map(|e| match e {
            ReceiverEvent::CellFound(c) => Some(c.cell_id),
            _ => None,
        })
        .collect();
    assert_eq!(
        found,
        vec![150, 77],
        "the strongest first, then the configured neighbour"
    );
    assert!(
        !events
            .iter()
            .any(|e| matches!(e, ReceiverEvent::Lost { .. }))
    );
    let cells = rx.cells();
    for (c, e) in cells.iter().zip(&enbs) {
        // The strongest cell's MIB must decode; the neighbour's (one frame at about -7 dB
        // SINR) need not, but if it does it must be right.
        match &c.mib {
            Some(m) => assert_eq!((m.n_ports, m.mib.bandwidth), (e.ports, Bandwidth::Mhz1_4)),
            None => assert_ne!(e.pci, 150, "the strongest cell's MIB must decode"),
        }
        eprintln!("PCI {}: MIB decoded: {}", e.pci, c.mib.is_some());
        // Within 2 Hz (the PLL's jitter with the other cell's SSS as interference) of the
        // truth, the neighbour too: its acquisition CFO comes out a few hundred Hz off (the
        // stronger cell biases the CP estimate) and the 10 ms loops cannot tell n x 100 Hz
        // aliases apart; the CRS alias test (`cfo_alias`) puts it back.
        let err = c.doppler_hz - e.doppler_hz;
        eprintln!("PCI {}: Doppler error {err:.2} Hz", e.pci);
        assert!(err.abs() < 2.0, "{}: {}", e.pci, c.doppler_hz);
        assert!(c.tracking);
    }
    let mut tail_cn0 = Vec::new();
    for e in &enbs {
        let prs: Vec<&PseudorangeEpoch> = events
            .iter()
            .filter_map(|ev| match ev {
                ReceiverEvent::Pseudorange(p) if p.cell_id == e.pci => Some(p),
                _ => None,
            })
            .collect();
        assert!(prs.len() > 200, "{}: {} pseudoranges", e.pci, prs.len());
        // Settled: the last 0.8 s (lock time above 1.4 s).
        let tail: Vec<&&PseudorangeEpoch> = prs.iter().filter(|p| p.lock_time_s > 1.4).collect();
        assert!(tail.len() >= 70, "{}", tail.len());
        let errs: Vec<f64> = tail
            .iter()
            .map(|p| timing_error_s(p.code_start_s, e.delay))
            .collect();
        let mean = errs.iter().sum::<f64>() / errs.len() as f64;
        let rms = (errs.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / errs.len() as f64).sqrt();
        let sigma_s =
            tail.iter().map(|p| p.sigma_m).sum::<f64>() / tail.len() as f64 / 299_792_458.0;
        let cn0 = tail.iter().map(|p| p.cn0_db_hz).sum::<f64>() / tail.len() as f64;
        tail_cn0.push(cn0);
        eprintln!(
            "PCI {}: C/N0 {cn0:.1} dB-Hz, error mean {:.2} ns, sd {:.2} ns, eq. (41) sigma {:.2} ns",
            e.pci,
            mean * 1e9,
            rms * 1e9,
            sigma_s * 1e9
        );
        // The pseudorange (its frame-start part) is the delay, to within 3 sigma of the mean of
        // ~10 independent loop outputs plus 2 ns of the fractional-delay model.
        assert!(mean.abs() < 3.0 * sigma_s + 2e-9, "{}: mean {mean}", e.pci);
        // Spread consistent with eq. (41) within a factor of two either way (eq. (41) is a
        // first-order-loop result; the DLL here is second order).
        assert!(
            rms > 0.5 * sigma_s && rms < 2.0 * sigma_s,
            "{}: sd {rms} vs {sigma_s}",
            e.pci
        );
        // The CRS correction is present and agrees with the SSS timing (one path).
        let crs: Vec<f64> = tail
            .iter()
            .filter_map(|p| {
                p.crs_pseudorange_m
                    .map(|c| c / 299_792_458.0 - p.code_start_s)
            })
            .collect();
        let crs_mean = crs.iter().sum::<f64>() / crs.len().max(1) as f64;
        eprintln!(
            "PCI {}: {} CRS-corrected epochs of {}, mean CRS tau {:.1} ns",
            e.pci,
            crs.len(),
            tail.len(),
            crs_mean * 1e9
        );
        // Checked on the strongest cell only: the neighbour's 6-RB CRS at about -7 dB SINR
        // (the stronger cell's data REs on its pilots) gives first peaks on interference,
        // mostly beyond the 2 us the receiver takes (rejected).
        if e.pci == 150 {
            assert!(crs.len() >= tail.len() / 2, "{} CRS corrections", crs.len());
            assert!(crs_mean.abs() < 50e-9, "{}: CRS tau {crs_mean}", e.pci);
        }
    }
    // C/N0 counts the other cell as interference (the untransmitted SSS sees it too). Per SSS
    // subcarrier the stronger cell has power 1, the neighbour 0.25, the noise 0.18 (5 dB over
    // 72 of 128 bins): SINR 1 / 0.43 = 3.7 dB against 0.25 / 1.18 = -6.7 dB, 10.4 dB apart.
    let d = tail_cn0[0] - tail_cn0[1];
    assert!((d - 10.4).abs() < 2.0, "C/N0 difference {d} dB");
}

/// The cell goes quiet for 1.2 s (noise only: a tunnel; the running C/N0 takes about 0.5 s
/// to fall below the 20 dB-Hz threshold, then 0.5 s below it declare the loss) and comes back: the receiver
/// declares it lost, finds it again once it is back, and ranges it as before.
#[test]
fn a_lost_cell_is_found_again_when_it_returns() {
    let enb = Enb {
        pci: 412,
        ports: 2,
        amplitude: 1.0,
        delay: 3210.3,
        doppler_hz: -876.0,
    };
    let (frames, quiet) = (300, 50..170);
    let mut x = scene(std::slice::from_ref(&enb), frames, 5.0);
    let clean = enb_signal(&enb, frames);
    let quiet_samples = quiet.start * FRAME as usize..quiet.end * FRAME as usize;
    for i in quiet_samples.clone() {
        x[i] -= clean[i];
    }
    let mut cfg = ReceiverConfig::new(FS);
    cfg.pseudorange_rate_hz = 100.0;
    cfg.si_decode_s = 0.0;
    cfg.tracking = TrackingConfig {
        dll_bandwidth_hz: 5.0,
        ..Default::default()
    };
    let mut rx = LteReceiver::new(cfg).unwrap();
    let events = run(&mut rx, &x, 4096);
    let found_at: Vec<f64> = events
        .iter()
        .filter_map(|e| match e {
            ReceiverEvent::CellFound(c) if c.cell_id == enb.pci => Some(c.frame_start as f64 / FS),
            _ => None,
        })
        .collect();
    let lost_at: Vec<f64> = events
        .iter()
        .filter_map(|e| match e {
            ReceiverEvent::Lost {
                cell_id, time_s, ..
            } if *cell_id == enb.pci => Some(*time_s),
            _ => None,
        })
        .collect();
    eprintln!("found at {found_at:?} s, lost at {lost_at:?} s");
    let (q0, q1) = (quiet.start as f64 * 0.01, quiet.end as f64 * 0.01);
    assert_eq!(lost_at.len(), 1, "lost once");
    assert!(lost_at[0] > q0 && lost_at[0] < q1, "lost while quiet");
    assert_eq!(found_at.len(), 2, "found, then found again");
    // Found again within 0.1 s of its return (the blind search slides by a frame).
    assert!(
        found_at[1] > q1 - 0.03 && found_at[1] < q1 + 0.1,
        "{}",
        found_at[1]
    );
    let cells = rx.cells();
    assert_eq!(cells.len(), 1, "the channel is reused, not duplicated");
    assert!(cells[0].tracking);
    assert!(
        (cells[0].doppler_hz - enb.doppler_hz).abs() < 2.0,
        "{}",
        cells[0].doppler_hz
    );
    // Ranged as before: settled epochs after the return (lock time from zero again) within
    // 3 sigma of the delay on average.
    let tail: Vec<&PseudorangeEpoch> = events
        .iter()
        .filter_map(|ev| match ev {
            ReceiverEvent::Pseudorange(p) if p.code_start_s > q1 && p.lock_time_s > 0.8 => Some(p),
            _ => None,
        })
        .collect();
    assert!(tail.len() >= 30, "{} epochs after the return", tail.len());
    let mean = tail
        .iter()
        .map(|p| timing_error_s(p.code_start_s, enb.delay))
        .sum::<f64>()
        / tail.len() as f64;
    let sigma_s = tail.iter().map(|p| p.sigma_m).sum::<f64>() / tail.len() as f64 / 299_792_458.0;
    eprintln!(
        "after the return: mean error {:.2} ns, sigma {:.2} ns",
        mean * 1e9,
        sigma_s * 1e9
    );
    assert!(mean.abs() < 3.0 * sigma_s + 2e-9, "mean {mean}");
}

#[test]
fn a_rate_outside_table_4_is_resampled() {
    // 2.5 Msps input (resampled from 1.92 Msps); the receiver works at 3.84 Msps.
    let enbs = [Enb {
        pci: 301,
        ports: 4,
        amplitude: 1.0,
        delay: 777.0,
        doppler_hz: 15_000.0,
    }];
    let x = scene(&enbs, 6, 20.0);
    let mut up = cellnav_dsp::resample::Resampler::new(FS, 2.5e6).unwrap();
    let mut y = Vec::new();
    up.process(&x, &mut y);
    let mut rx = LteReceiver::new(ReceiverConfig::new(2.5e6)).unwrap();
    assert_eq!((rx.fft_size(), rx.processing_rate_hz()), (256, 3.84e6));
    run(&mut rx, &y, 100_000);
    let cells = rx.cells();
    assert_eq!(cells.len(), 1);
    assert_eq!(cells[0].cell.cell_id, 301);
    assert!((cells[0].cell.cfo_hz - 15_000.0).abs() < 50.0);
    assert_eq!(cells[0].mib.as_ref().map(|m| m.n_ports), Some(4));
    assert!(LteReceiver::new(ReceiverConfig::new(1.0e6)).is_err());
    let mut bad = ReceiverConfig::new(FS);
    bad.neighbour_pcis = vec![504];
    assert!(LteReceiver::new(bad).is_err());
}

#[test]
fn real_recordings_give_the_documented_cell_ports_and_mib() {
    // SOURCE.md: PCI 150, 2 ports, n50, PHICH normal, Ng = 1, SFN 28.
    for name in ["signal.1.92M.dat", "h3g.mib.dat"] {
        let Some(x) = read_cf32(name) else { return };
        let mut rx = LteReceiver::new(ReceiverConfig::new(FS)).unwrap();
        let events = run(&mut rx, &x, 4096);
        let cells = rx.cells();
        assert_eq!(cells.len(), 1, "{name}");
        let c = &cells[0];
        assert_eq!(
            (c.cell.cell_id, c.cell.duplex, c.cell.cp),
            (150, DuplexMode::Fdd, CyclicPrefix::Normal)
        );
        let m = c.mib.as_ref().expect("MIB");
        assert_eq!(
            (m.n_ports, m.sfn, m.mib.bandwidth),
            (2, 28, Bandwidth::Mhz10),
            "{name}"
        );
        assert_eq!(
            (m.mib.phich_duration, m.mib.phich_resource),
            (PhichDuration::Normal, PhichResource::One)
        );
        assert!(
            events
                .iter()
                .any(|e| matches!(e, ReceiverEvent::Mib { cell_id: 150, .. }))
        );
        // At least one tracking epoch: a C/N0 well above the loss threshold.
        assert!(c.cn0_db_hz.unwrap() > 40.0, "{name}: {:?}", c.cn0_db_hz);
    }
    // signal.10M.dat: 0.5 ms at 15.36 Msps, slot 0 only: identity but no PBCH.
    let Some(x) = read_cf32("signal.10M.dat") else {
        return;
    };
    let mut rx = LteReceiver::new(ReceiverConfig::new(15.36e6)).unwrap();
    run(&mut rx, &x, 1000);
    let cells = rx.cells();
    assert_eq!(cells.len(), 1);
    assert_eq!(cells[0].cell.cell_id, 150);
    assert!(cells[0].mib.is_none());
    // The CRS of slot 0 still give the ports and the bandwidth (SOURCE.md: 2 ports, 50 PRB).
    let crs = cells[0].crs.as_ref().expect("CRS report");
    assert_eq!((crs.n_ports, crs.n_rb), (2, Some(50)));
    // PCI 1, 1 port, 6 PRB (signal.1.92M.amar.dat).
    let Some(x) = read_cf32("signal.1.92M.amar.dat") else {
        return;
    };
    let mut rx = LteReceiver::new(ReceiverConfig::new(FS)).unwrap();
    run(&mut rx, &x, 5000);
    let c = &rx.cells()[0];
    assert_eq!(c.cell.cell_id, 1);
    let m = c.mib.as_ref().expect("MIB");
    assert_eq!((m.n_ports, m.mib.bandwidth), (1, Bandwidth::Mhz1_4));
}
