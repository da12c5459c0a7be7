//! Speed of the LTE receiver stages (run with `cargo bench -p cellnav-lte --bench lte`):
//! (a) cell search (PSS over +-100 kHz, SSS, MIB) on 10 ms at 1.92 Msps beside the bare
//!     rustfft cost of the same transforms;
//! (b) tracking plus CRS timing of one 20 MHz cell at 30.72 Msps, per second of signal;
//! (c) the multi-cell scan (`cellnav_lte::scan`) over +-200 kHz and 1 s at 1.92 Msps beside
//!     the bare rustfft cost of its PSS transforms (issue 16, item 8).
//! Wall-clock figures are printed, never asserted.

use cellnav_lte::cell_search::{CellSearchConfig, decode_mib, search_cell};
use cellnav_lte::cfo::mix;
use cellnav_lte::frame::DuplexMode;
use cellnav_lte::mib::{Mib, PhichDuration, PhichResource};
use cellnav_lte::ofdm::{Bandwidth, CyclicPrefix};
use cellnav_lte::pseudorange::{CrsTimingInput, crs_delay_s};
use cellnav_lte::receiver::{LteReceiver, ReceiverConfig};
use cellnav_lte::tracking::{SssTracker, TrackingConfig};
use cellnav_lte::transmitter::{CellConfig, build_frame, modulate_frame};
use num_complex::Complex32;
use rustfft::FftPlanner;
use std::hint::black_box;
use std::time::Instant;

fn frames(bw: Bandwidth, n: usize, ports: usize, cfo_hz: f64) -> Vec<Complex32> {
    let cfg = CellConfig {
        cell_id: 150,
        cp: CyclicPrefix::Normal,
        duplex: DuplexMode::Fdd,
        n_ports: ports,
        mib: Mib::new(bw, PhichDuration::Normal, PhichResource::One, 0).unwrap(),
    };
    let mut x = Vec::new();
    for f in 0..n {
        let g = build_frame(&cfg, f as u16).unwrap();
        let p = modulate_frame(&g, bw.n_rb(), bw.fft_size(), cfg.cp).unwrap();
        for i in 0..p[0].len() {
            x.push(p.iter().map(|v| v[i]).sum());
        }
    }
    mix(&x, cfo_hz, bw.sample_rate_hz())
}

/// Median wall time of `runs` calls, seconds.
fn median_s(runs: usize, mut f: impl FnMut()) -> f64 {
    let mut t: Vec<f64> = (0..runs)
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64()
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[runs / 2]
}

fn cell_search_bench() {
    let x = frames(Bandwidth::Mhz1_4, 1, 2, 42_000.0);
    let mut shifted = vec![Complex32::new(0.0, 0.0); 500];
    shifted.extend_from_slice(&x[..x.len() - 500]);
    let cfg = CellSearchConfig::default();
    let cell = search_cell(&shifted, 128, &cfg).unwrap();
    assert_eq!(cell.cell_id, 150);
    let search = median_s(9, || {
        black_box(search_cell(black_box(&shifted), 128, &cfg).unwrap());
    });
    let mib = median_s(9, || {
        black_box(decode_mib(&shifted, 128, &cell).unwrap());
    });
    // The floor: the transforms `pss_search` does, one forward of the input and a forward and
    // an inverse per root and CFO bin (3 x 41), at the padded length, plus the 128-point
    // transforms of SSS (6 candidates x 5 symbols) and PBCH (10 symbols x the frames tried).
    let n = 19_200usize;
    let l = (n + 128).next_power_of_two();
    let bins = 2 * (cfg.max_cfo_hz / cfg.cfo_step_hz).floor() as usize + 1;
    let big = 1 + 3 * bins * 2;
    let small = 6 * 5 + 10;
    let mut planner = FftPlanner::<f32>::new();
    let fwd = planner.plan_fft_forward(l);
    let fwd128 = planner.plan_fft_forward(128);
    let mut buf = shifted.clone();
    buf.resize(l, Complex32::new(0.0, 0.0));
    let mut small_buf = vec![Complex32::new(1.0, 0.0); 128];
    let mut scratch = vec![Complex32::new(0.0, 0.0); fwd.get_inplace_scratch_len()];
    let floor = median_s(9, || {
        for _ in 0..big {
            fwd.process_with_scratch(&mut buf, &mut scratch);
        }
        for _ in 0..small {
            fwd128.process(&mut small_buf);
        }
        black_box(&buf);
    });
    println!("(a) cell search on 10 ms at 1.92 Msps (PSS over +-100 kHz in 5 kHz bins, SSS, MIB)");
    println!("| stage | time ms |");
    println!("|---|---|");
    println!("| PSS + SSS search (`search_cell`) | {:.2} |", search * 1e3);
    println!("| MIB decoding (`decode_mib`) | {:.2} |", mib * 1e3);
    println!("| total | {:.2} |", (search + mib) * 1e3);
    println!(
        "| rustfft floor: {big} FFTs of {l} + {small} of 128 | {:.2} |",
        floor * 1e3
    );
    println!(
        "| search / floor | {:.2} |\n",
        (search + mib) / floor.max(1e-12)
    );
}

fn tracking_bench() {
    let bw = Bandwidth::Mhz20;
    let fs = bw.sample_rate_hz();
    // 10 frames (100 ms) of one 20 MHz cell, 1 kHz off, played 10 times: 1 s of signal.
    let x = frames(bw, 10, 2, 1_000.0);
    let reps = 10usize;
    let signal_s = reps as f64 * x.len() as f64 / fs;
    let cell = search_cell(&x, 2048, &CellSearchConfig::default()).unwrap();
    // SSS tracker alone.
    let tracker_s = {
        let mut t = SssTracker::new(&cell, 2048, TrackingConfig::default()).unwrap();
        let s = Instant::now();
        let mut epochs = 0;
        for r in 0..reps {
            let off = r * x.len();
            while t.update_at(&x, off).is_ok() {
                epochs += 1;
            }
            // Next repetition: the same samples at the next stream offset.
        }
        let e = s.elapsed().as_secs_f64();
        assert!(epochs >= 90, "{epochs} epochs");
        e
    };
    // CRS timing (100 RB, 2 symbols) once per frame.
    let crs_s = {
        let input = CrsTimingInput {
            cell_id: 150,
            n_rb: 100,
            cp: CyclicPrefix::Normal,
            frame_start_s: cell.frame_start as f64 / fs,
            doppler_hz: cell.cfo_hz,
        };
        let s = Instant::now();
        for _ in 0..reps * 10 {
            black_box(crs_delay_s(&x, 0, 2048, &input).unwrap());
        }
        s.elapsed().as_secs_f64()
    };
    // The whole streaming receiver, blocks of 1 ms; SI decoding off (the cell sends none) or,
    // in the last row, at its default (the first 2 s of the serving cell: SIB1 looked for in
    // every subframe, the whole bench's second here).
    let receiver = |rate_hz: f64, si_decode_s: f64| {
        let mut cfg = ReceiverConfig::new(fs);
        cfg.pseudorange_rate_hz = rate_hz;
        cfg.si_decode_s = si_decode_s;
        let mut rx = LteReceiver::new(cfg).unwrap();
        let s = Instant::now();
        let mut n = 0;
        for _ in 0..reps {
            for b in x.chunks(30_720) {
                n += rx.push(b).unwrap().len();
            }
        }
        let e = s.elapsed().as_secs_f64();
        assert_eq!(rx.cells().len(), 1);
        assert!(n > 0);
        e
    };
    let rx10 = receiver(10.0, 0.0);
    let rx100 = receiver(100.0, 0.0);
    let rx_si = receiver(10.0, ReceiverConfig::new(fs).si_decode_s);
    println!(
        "(b) one 20 MHz cell at 30.72 Msps, {signal_s:.1} s of signal, one core (target: at least 2x faster than real time)"
    );
    println!("| work | time per s of signal | x real time |");
    println!("|---|---|---|");
    for (name, t) in [
        ("SSS tracker (100 epochs/s)", tracker_s),
        ("CRS timing, 100 RB x 2 symbols, 100 per s", crs_s),
        ("receiver push: search + tracking + CRS at 10 Hz", rx10),
        ("receiver push: search + tracking + CRS at 100 Hz", rx100),
        (
            "receiver push at 10 Hz during the default SI decoding window",
            rx_si,
        ),
    ] {
        let per_s = t / signal_s;
        println!("| {name} | {:.1} ms | {:.1} |", per_s * 1e3, 1.0 / per_s);
    }
}

fn scan_bench() {
    use cellnav_lte::scan::{ScanContext, scan_cells};
    // One second of a 2-port cell 42 kHz off, in noise 10 dB below it per sample.
    let mut x = frames(Bandwidth::Mhz1_4, 100, 2, 42_000.0);
    let p: f64 = x.iter().map(|v| v.norm_sqr() as f64).sum::<f64>() / x.len() as f64;
    let sd = (0.1 * p / 2.0).sqrt() as f32;
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut u = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        ((state >> 11) as f64 / (1u64 << 53) as f64).max(1e-300)
    };
    for v in x.iter_mut() {
        let (a, b) = (u(), u());
        let r = (-2.0 * a.ln()).sqrt() as f32 * sd;
        let th = (2.0 * std::f64::consts::PI * b) as f32;
        *v += Complex32::new(r * th.cos(), r * th.sin());
    }
    let cfg = CellSearchConfig {
        max_cfo_hz: 200e3,
        max_search_s: 1.0,
        ..CellSearchConfig::default()
    };
    let ctx = ScanContext {
        carrier_hz: Some(1.86e9),
        only: None,
        known_cfos_hz: &[],
    };
    let found = scan_cells(&x, 128, &cfg, &ctx, &[]).unwrap();
    assert!(found.cells.iter().any(|c| c.cell_id == 150), "{found:?}");
    let scan = median_s(3, || {
        black_box(scan_cells(black_box(&x), 128, &cfg, &ctx, &[]).unwrap());
    });
    // The floor: per block of 640 new lags one forward FFT of 768 and one inverse per root and
    // offset bin (2.5 kHz bins, the configured step rounded to them, over +-200 kHz).
    let block = 768usize;
    let bin = 1.92e6 / block as f64;
    let step = (cfg.cfo_step_hz / bin).round().max(1.0) * bin;
    let bins = 2 * (cfg.max_cfo_hz / step).floor() as usize + 1;
    let blocks = x.len().div_ceil(block - 128);
    let ffts = blocks * (1 + 3 * bins);
    let mut planner = FftPlanner::<f32>::new();
    let fwd = planner.plan_fft_forward(block);
    let mut buf = x[..block].to_vec();
    let mut scratch = vec![Complex32::new(0.0, 0.0); fwd.get_inplace_scratch_len()];
    let floor = median_s(3, || {
        for _ in 0..ffts {
            fwd.process_with_scratch(&mut buf, &mut scratch);
        }
        black_box(&buf);
    });
    println!("(c) scan over +-200 kHz and 1 s at 1.92 Msps (one cell found, its CRS confirmed)");
    println!("| stage | time s |");
    println!("|---|---|");
    println!("| `scan_cells` | {scan:.3} |");
    println!("| rustfft floor: {ffts} FFTs of {block} | {floor:.3} |");
    println!("| scan / floor | {:.2} |\n", scan / floor.max(1e-12));
}

fn main() {
    // `cargo bench` passes `--bench`; any other arguments are ignored.
    cell_search_bench();
    tracking_bench();
    scan_bench();
}
