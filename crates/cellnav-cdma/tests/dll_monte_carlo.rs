//! Monte Carlo check of the closed-loop code tracking against chapter eq. (17) (issue 4,
//! "Checks"): the pseudorange standard deviation of the carrier-aided DLL (coherent
//! discriminator, `T_sub` one code period, `t_eml` = 1.25 chips as in chapter Figure 19),
//! within +-15 % of eq. (17) for C/N0 from 35 to 60 dB-Hz at `B_n,DLL` = 0.05 and 0.5 Hz.
//!
//! The signal: one BTS's pilot at 2 samples per chip, a fixed fractional code delay and zero
//! Doppler (so the noise-free period repeats and is synthesised once), fresh complex white
//! Gaussian noise for every period at the stated C/N0 (chapter Section 5.1.6). The loops start
//! from an acquisition-like estimate (0.3 chip, 2 Hz off) and run `12 / (4 B T)` periods (twelve
//! time constants of the first-order loop) before errors are collected: after five, the
//! 0.3-chip start still leaves a 0.5 m transient, which at B = 0.05 Hz and 60 dB-Hz (eq. (17):
//! 3 cm) doubled the measured spread.
//!
//! Sample size: the DLL errors are AR(1) with `rho = 1 - 4 B T_sub` (chapter eq. (11)), so `N`
//! updates give `N_eff = N (1 - rho) / (1 + rho)` independent samples and the sample standard
//! deviation spreads by `1 / sqrt(2 N_eff)`. `N_eff` = 200 puts the +-15 % bound at three of
//! those spreads: 7 500 updates (200 s of signal) at 0.5 Hz, 75 000 (33 min) at 0.05 Hz.
//!
//! Run: `cargo test -p cellnav-cdma --test dll_monte_carlo -- --nocapture`.

use cellnav_cdma::short_code::{CHIP_RATE_HZ, SHORT_CODE_LENGTH, ShortCode};
use cellnav_cdma::tracking::{SPEED_OF_LIGHT_M_S, Tracker, TrackingConfig};
use cellnav_cdma::transmit::{ForwardLink, ReceivedTiming, synthesize};
use cellnav_dsp::pulse_shape::CdmaAutocorrelation;
use num_complex::Complex;
use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};

/// Samples per chip of the standard-deviation checks.
const SPC: usize = 2;
const PN: u16 = 37;
/// Code delay beyond the PN offset (chips): a fractional value, away from the sample grid.
const TAU0: f64 = 12.3;
const T_EML: f64 = 1.25;
/// Independent samples per point (see the module docs); `CELLNAV_MC_NEFF` overrides it for
/// quick looks (the bound then no longer sits at three spreads).
fn n_eff() -> f64 {
    std::env::var("CELLNAV_MC_NEFF")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(200.0)
}
const TOLERANCE: f64 = 0.15;

/// Chapter eq. (17) (chips^2) with `R_c`, `R_c'` of the Table 3 pulse.
fn eq17_var_chips2(b: f64, t_eml: f64, cn0_db: f64) -> f64 {
    let r = CdmaAutocorrelation::new();
    let t_sub = SHORT_CODE_LENGTH as f64 / CHIP_RATE_HZ;
    let q = (1.0 - r.value(t_eml)) / r.derivative_per_chip(t_eml / 2.0).powi(2);
    b * q / (2.0 * (1.0 - 2.0 * b * t_sub) * 10f64.powf(cn0_db / 10.0))
}

/// Standard normal pairs by the Marsaglia polar method (two uniforms per 64-bit draw).
struct Normals(ChaCha8Rng);

impl Normals {
    fn pair(&mut self) -> (f32, f32) {
        loop {
            let w = self.0.next_u64();
            let u = (w >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0;
            let v = (w >> 8 & 0xff_ffff) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0;
            let s = u * u + v * v;
            if s > 0.0 && s < 1.0 {
                let f = (-2.0 * s.ln() / s).sqrt();
                return (u * f, v * f);
            }
        }
    }
}

/// Pseudorange errors (m) after warm-up, and the last C/N0 estimate.
fn run(spc: usize, b: f64, cn0_db: f64, updates: usize, seed: u64) -> (Vec<f64>, f64) {
    let code = ShortCode::new();
    let fs = CHIP_RATE_HZ * spc as f64;
    let n = SHORT_CODE_LENGTH * spc;
    let link = ForwardLink::pilot_only(PN);
    let timing = ReceivedTiming {
        sample_rate_hz: fs,
        code_delay_chips: TAU0,
        doppler_hz: 0.0,
        code_doppler_ratio: 0.0,
        carrier_phase_rad: 0.4,
        power: 1.0,
    };
    let clean = synthesize(&code, &link, &timing, n).expect("pilot");
    let sigma = (fs / 10f64.powf(cn0_db / 10.0) / 2.0).sqrt() as f32;
    let cfg = TrackingConfig {
        samples_per_chip: spc,
        dll_bandwidth_hz: b,
        early_late_spacing_chips: T_EML,
        ..Default::default()
    };
    let start = 64.0 * f64::from(PN) + TAU0 + 0.3;
    let mut trk = Tracker::new(&code, cfg, PN, start, 2.0).expect("tracker");
    let t_sub = n as f64 / fs;
    let warmup = (12.0 / (4.0 * b * t_sub)).ceil() as usize;
    let mut rng = Normals(ChaCha8Rng::seed_from_u64(seed));
    let mut x = clean.clone();
    let true_m = SPEED_OF_LIGHT_M_S / CHIP_RATE_HZ * TAU0;
    let mut errs = Vec::with_capacity(updates);
    let mut cn0_est = f64::NAN;
    for k in 0..warmup + updates {
        for (o, c) in x.iter_mut().zip(&clean) {
            let (a, bb) = rng.pair();
            *o = Complex::new(c.re + sigma * a, c.im + sigma * bb);
        }
        let out = trk.update(&x).expect("one code period");
        assert!(
            !out.lost_lock,
            "B {b}, C/N0 {cn0_db}: lost lock at update {k}"
        );
        if k >= warmup {
            errs.push(out.pseudorange_m - true_m);
            cn0_est = out.cn0_db_hz;
        }
    }
    (errs, cn0_est)
}

/// Runs the points of `b`; returns per point `(C/N0, mean m, std m, eq. (17) m)`.
fn measure(spc: usize, b: f64, cn0s: &[f64], seed: u64) -> Vec<(f64, f64, f64, f64)> {
    let t_sub = SHORT_CODE_LENGTH as f64 / CHIP_RATE_HZ;
    let rho = 1.0 - 4.0 * b * t_sub;
    let updates = (n_eff() * (1.0 + rho) / (1.0 - rho)).ceil() as usize;
    cn0s.iter()
        .enumerate()
        .map(|(i, &cn0)| {
            let (errs, cn0_est) = run(spc, b, cn0, updates, seed + i as u64);
            let n = errs.len() as f64;
            let mean = errs.iter().sum::<f64>() / n;
            let std = (errs.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
            let expected =
                eq17_var_chips2(b, T_EML, cn0).sqrt() * SPEED_OF_LIGHT_M_S / CHIP_RATE_HZ;
            eprintln!(
                "{spc} samples/chip, B_n,DLL {b} Hz, C/N0 {cn0} dB-Hz (estimated {cn0_est:.1}), {updates} updates: \
                 pseudorange error mean {mean:+.3} m, std {std:.3} m, eq. (17) {expected:.3} m, \
                 ratio {:.3}",
                std / expected
            );
            (cn0, mean, std, expected)
        })
        .collect()
}

/// The check: the standard deviation within +-15 % of eq. (17).
fn check_std(b: f64, cn0s: &[f64], seed: u64) {
    let failures: Vec<String> = measure(SPC, b, cn0s, seed)
        .into_iter()
        .filter(|&(_, _, std, expected)| (std / expected - 1.0).abs() > TOLERANCE)
        .map(|(cn0, _, std, expected)| {
            format!("C/N0 {cn0}: std {std:.3} m vs eq. (17) {expected:.3} m")
        })
        .collect();
    assert!(failures.is_empty(), "B_n,DLL {b} Hz: {failures:?}");
}

#[test]
fn dll_std_matches_eq_17_at_half_a_hertz() {
    check_std(0.5, &[35.0, 45.0, 60.0], 17);
}

// B = 0.05 Hz: 75 000 updates per point (about 2.5 minutes each here), one test per point so
// the test harness runs them side by side.
#[test]
fn dll_std_matches_eq_17_at_five_hundredths_of_a_hertz_35_db_hz() {
    check_std(0.05, &[35.0], 27);
}

#[test]
fn dll_std_matches_eq_17_at_five_hundredths_of_a_hertz_45_db_hz() {
    check_std(0.05, &[45.0], 28);
}

#[test]
fn dll_std_matches_eq_17_at_five_hundredths_of_a_hertz_60_db_hz() {
    check_std(0.05, &[60.0], 29);
}

/// Zero-mean tracking error (chapter Section 5.3.2 assumes `E{Delta t} = 0`): the mean within
/// four standard errors of the AR(1) mean, `sigma / sqrt(N_eff)`.
///
/// Noise-free, the loop settles 3-4 mm from the truth at 2 samples per chip and within 0.5 mm
/// at 4, depending on the fractional delay (what remains of the Table 3 filter's stopband
/// aliasing). With the triangle-interpolated pulse used before the mean was +0.66 m, with an
/// 8-lobe Lanczos pulse +0.06 m (`cellnav_dsp::pulse_shape::cdma_pulse`).
#[test]
fn dll_is_unbiased() {
    let failures: Vec<String> = measure(SPC, 0.5, &[45.0, 60.0], 37)
        .into_iter()
        .filter(|&(_, mean, _, expected)| mean.abs() > 4.0 * expected / n_eff().sqrt())
        .map(|(cn0, mean, _, _)| format!("C/N0 {cn0}: bias {mean:+.3} m"))
        .collect();
    assert!(failures.is_empty(), "{failures:?}");
}
