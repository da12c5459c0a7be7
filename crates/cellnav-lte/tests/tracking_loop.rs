//! SSS tracking loops (chapter Section 6.2.3) on a synthetic signal with a fractional delay and
//! a residual carrier offset.

mod common;

use common::gaussian;

use cellnav_lte::cell_search::{CellSearchConfig, search_cell};
use cellnav_lte::cfo::mix;
use cellnav_lte::ofdm::CyclicPrefix;
use cellnav_lte::tracking::{SssTracker, TrackingConfig};
use cellnav_lte::transmitter::{CellConfig, build_frame, modulate_frame};
use num_complex::Complex32;
use rand_chacha::ChaCha8Rng;
use rand_core::SeedableRng;
use rustfft::FftPlanner;

const FS: f64 = 1.92e6;

/// `frames` frames of cell 123 (1.4 MHz, FDD, 1 port) delayed by `delay_samples` (fractional,
/// applied as a linear phase in the frequency domain over the whole, periodic, buffer), with a
/// carrier offset and AWGN.
fn signal(frames: usize, delay_samples: f64, cfo_hz: f64, snr_db: f64) -> Vec<Complex32> {
    let cfg = CellConfig::fdd_1_4_mhz(123, CyclicPrefix::Normal, 1).unwrap();
    let mut x = Vec::new();
    for f in 0..frames {
        let g = build_frame(&cfg, f as u16).unwrap();
        x.extend(modulate_frame(&g, 6, 128, cfg.cp).unwrap().remove(0));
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
        let ph = -2.0 * std::f64::consts::PI * kk * delay_samples / n as f64;
        *v *= Complex32::new(ph.cos() as f32, ph.sin() as f32) / n as f32;
    }
    p.plan_fft_inverse(n).process(&mut x);
    let pw: f64 = x.iter().map(|v| v.norm_sqr() as f64).sum::<f64>() / n as f64;
    let sigma = (pw / 10f64.powf(snr_db / 10.0) / 2.0).sqrt();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let noisy: Vec<Complex32> = x
        .iter()
        .map(|v| {
            v + Complex32::new(
                (gaussian(&mut rng) * sigma) as f32,
                (gaussian(&mut rng) * sigma) as f32,
            )
        })
        .collect();
    mix(&noisy, cfo_hz, FS)
}

#[test]
fn loops_converge_on_fractional_delay_and_residual_cfo() {
    let (delay, cfo) = (1000.4, 1234.0);
    let x = signal(300, delay, cfo, 5.0);
    let mut cell = search_cell(&x, 128, &CellSearchConfig::default()).unwrap();
    assert_eq!(cell.cell_id, 123);
    assert_eq!(cell.frame_start.rem_euclid(19_200), 1000);
    // Start the loops 0.4 samples (208 ns) and 1 Hz off.
    cell.frame_start = 1000;
    cell.cfo_hz = cfo + 1.0;
    // Chapter PLL/FLL bandwidths (4 Hz, 0.2 Hz); DLL 5 Hz instead of the chapter's 0.001 Hz (a
    // static receiver) so that the loops settle within the 3 s simulated: the type-2 DLL has
    // about 20 % overshoot (damping 0.707) and settles in about 1 s; the third-order PLL of
    // eq. (22) has closed-loop poles s / omega_0 = -2.10 and -0.148 +- 0.674 j (damping 0.21
    // on the complex pair, period 1.8 s, e-folding 1.3 s at omega_0 = 5.1 rad/s).
    let cfg = TrackingConfig {
        dll_bandwidth_hz: 5.0,
        ..Default::default()
    };
    let mut trk = SssTracker::new(&cell, 128, cfg).unwrap();
    let mut epochs = Vec::new();
    while let Ok(e) = trk.update(&x) {
        epochs.push(e);
    }
    assert!(epochs.len() >= 298, "{}", epochs.len());
    let truth_s = |k: usize| (delay + 19_200.0 * k as f64) / FS;
    let first_err_ns = (epochs[0].frame_start_s - truth_s(0)) * 1e9;
    assert!((first_err_ns + 208.3).abs() < 1.0, "{first_err_ns}");
    let tail: Vec<(usize, &cellnav_lte::tracking::TrackingEpoch)> =
        epochs.iter().enumerate().skip(epochs.len() - 30).collect();
    let errs: Vec<f64> = tail
        .iter()
        .map(|(k, e)| (e.frame_start_s - truth_s(*k)) * 1e9)
        .collect();
    let mean = errs.iter().sum::<f64>() / errs.len() as f64;
    let rms = (errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt();
    // Jitter budget: with early/late a chip apart their noises are nearly uncorrelated, and the
    // normalised discriminator has sigma_e = 1 / (2 |R'(Delta)| sqrt(SNR_p)); with
    // |R'(T_c / 2)| = 1.22e6 /s for the 62 SSS subcarriers and a prompt SNR of about 25 dB
    // (62 subcarriers at 5 dB sample SNR) that is 22 ns per epoch, and the loop leaves
    // sigma_e sqrt(2 B_n T) = 7.0 ns rms. Allow 1.65 times that over 30 correlated epochs, and a
    // 5 ns mean (bias).
    eprintln!("timing error over the last 30 epochs: mean {mean:.2} ns, rms {rms:.2} ns");
    assert!(
        mean.abs() < 5.0 && rms < 11.6,
        "timing error mean {mean:.2} ns rms {rms:.2} ns"
    );
    for (k, e) in tail {
        assert!(
            (e.doppler_hz - cfo).abs() < 0.5,
            "epoch {k}: Doppler {}",
            e.doppler_hz
        );
        // Phase lock: the prompt's phase stays near zero.
        assert!(
            e.e_pll_rad.abs() < 0.3,
            "epoch {k}: phase error {}",
            e.e_pll_rad
        );
    }
}

#[test]
fn dot_product_discriminator_reads_the_timing_error_in_seconds() {
    // Noiseless, no CFO: with the estimate 0.1 sample (52 ns) early the first epoch's
    // discriminator must read -52 ns (sign: the signal is later than the estimate) within 5 %.
    for (delay, expect_ns) in [(500.1, -52.08), (499.9, 52.08)] {
        let x = signal(2, delay, 0.0, 200.0);
        let mut cell = search_cell(&x, 128, &CellSearchConfig::default()).unwrap();
        cell.frame_start = 500;
        cell.cfo_hz = 0.0;
        let mut trk = SssTracker::new(&cell, 128, TrackingConfig::default()).unwrap();
        let e = trk.update(&x).unwrap();
        let got_ns = e.e_dll_s * 1e9;
        assert!(
            (got_ns - expect_ns).abs() < 0.05 * expect_ns.abs(),
            "delay {delay}: {got_ns} ns vs {expect_ns}"
        );
    }
    let cell = search_cell(
        &signal(1, 10.0, 0.0, 30.0),
        128,
        &CellSearchConfig::default(),
    )
    .unwrap();
    let bad = TrackingConfig {
        early_late_chips: 0.0,
        ..Default::default()
    };
    assert!(SssTracker::new(&cell, 128, bad).is_err());
}
