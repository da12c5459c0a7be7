//! Monte Carlo check of the chapter's closed-loop SSS code-phase variances (Section 6.3):
//! eq. (30) for the coherent baseband discriminator, eq. (41) for the dot product and eq. (43)
//! for early power minus late power, each through the receiver's own [`SssTracker`] (its FFT,
//! correlators, FLL-assisted PLL, C/N0 normalisation and a first-order DLL, the loop of the
//! chapter's analysis) on synthetic frames: the 1.4 MHz SSS of one cell at a fixed fractional
//! delay in complex white Gaussian noise at a given C/N0, nothing else (the tracker reads only
//! the SSS window).
//!
//! The predictions are written out here from the chapter, not taken from the crate
//! (`tracking_sigma_s` is what the receiver publishes; `crate_agrees_with_the_chapter_written_out`
//! holds it to these):
//! - eq. (30) as its derivation gives it: the steady state of eq. (29) with `K_L = 4 B T /
//!   k_SSS`, `k_SSS = 4 sqrt(C) W h(t)`, `h(t) = 2 sin(pi t / 2) / (pi t^2) - cos(pi t / 2) / t`
//!   and eq. (28)'s `var{D} = N0 (1 - R(t T_c)) / T`, i.e. `var = B (1 - sinc t) / (8 (1 - 2 B
//!   T) W^2 C/N0 h(t)^2)`. (The typeset `g` of eq. (30) divides by `pi t` where `k_SSS` has
//!   `pi t^2`; with `k_SSS`'s form `g` equals eq. (42)'s `g_alpha`.)
//! - eqs. (41) and (43)-(44) as printed, `R(t T_c) = sinc(t)`, `W_SSS = 63 x 15 kHz`.
//!
//! C/N0: the synthesis sets the SNR of one prompt correlation, `|S_p|^2 / E|n_p|^2`, to
//! `C T_sub / N0` (the receiver's convention, `cellnav_lte::pseudorange`). Each model has its
//! own: eq. (30)'s correlations (amplitude `sqrt(C)`, noise `N0 / (2 T_sub)` per component, the
//! statistics above eq. (26)) have exactly that prompt SNR; eqs. (31)-(32), behind (41) and
//! (43), put `N0 / (4 T_sub)` per component, a prompt SNR of `2 C T_sub / N0`, so their C/N0 is
//! the synthesis' halved (3.01 dB less). Measured before the conversion: eq. (41) at the
//! prompt-SNR C/N0 predicted `1 / sqrt(2)` of the dot-product loop's spread at high C/N0.
//!
//! Each point: 12 loop time constants of warm-up, then enough frames for about 400 independent
//! errors (`N_eff = N (1 - rho) / (1 + rho)`, `rho = 1 - 4 B T`), so the standard deviation is
//! known to about 3.5 %; the bound is the issue's +-15 %.
//!
//! Run: `cargo test -p cellnav-lte --test dll_monte_carlo -- --nocapture`.

mod common;

use common::gaussian;

use cellnav_lte::cell_search::CellSearchResult;
use cellnav_lte::frame::{DuplexMode, FrameTiming, sss_symbols};
use cellnav_lte::ofdm::{CyclicPrefix, Ofdm};
use cellnav_lte::pseudorange::tracking_sigma_s;
use cellnav_lte::sss::{SssSubframe, sss_sequence};
use cellnav_lte::tracking::{DllDiscriminator, DllOrder, SssTracker, T_SUB_S, TrackingConfig};
use num_complex::Complex32;
use rand_chacha::ChaCha8Rng;
use rand_core::SeedableRng;

const N: usize = 128;
const FS: f64 = 1.92e6;
const FRAME: usize = 150 * N;
const CELL_ID: u16 = 301;
/// True frame start (samples): a fractional delay.
const DELAY: f64 = 1000.37;
/// The bound on the ratio of the measured to the predicted standard deviation.
const BOUND: f64 = 0.15;

/// SSS bandwidth `W_SSS = 63 x 15 kHz` (chapter Section 6.2.3).
const W_SSS_HZ: f64 = 945e3;

fn sinc(x: f64) -> f64 {
    if x == 0.0 {
        1.0
    } else {
        (std::f64::consts::PI * x).sin() / (std::f64::consts::PI * x)
    }
}

/// `k_SSS / (4 sqrt(C) W)` (the slope of the coherent discriminator, chapter after eq. (28)).
fn h(t: f64) -> f64 {
    let a = std::f64::consts::PI * t / 2.0;
    2.0 * a.sin() / (std::f64::consts::PI * t * t) - a.cos() / t
}

/// Eq. (42): `g_alpha(t) = t^2 [1 - R(t T_c)] / [sinc(t / 2) - cos(pi t / 2)]^2`.
fn g_alpha(t: f64) -> f64 {
    let d = sinc(t / 2.0) - (std::f64::consts::PI * t / 2.0).cos();
    t * t * (1.0 - sinc(t)) / (d * d)
}

/// Eq. (30) (s), from the steady state of eq. (29): `C/N0` the synthesis' (dB-Hz).
fn eq_30(cn0_db_hz: f64, b: f64, t: f64, t_sub: f64) -> f64 {
    let cn0 = 10f64.powf(cn0_db_hz / 10.0);
    // Steady state of (29): var = K_L^2 var{D} / (1 - (1 - 4 B T)^2).
    let k = 4.0 * W_SSS_HZ * h(t); // k_SSS / sqrt(C)
    let k_l2 = (4.0 * b * t_sub / k).powi(2); // K_L^2 C
    let var_d = (1.0 - sinc(t)) / t_sub; // eq. (28): var{D} / N0
    let var = k_l2 * var_d / cn0 / (1.0 - (1.0 - 4.0 * b * t_sub).powi(2));
    var.sqrt()
}

/// Eq. (41) (s) at the synthesis' C/N0 (dB-Hz), halved for the model of eqs. (31)-(32).
fn eq_41(cn0_db_hz: f64, b: f64, t: f64, t_sub: f64) -> f64 {
    let cn0 = 10f64.powf(cn0_db_hz / 10.0) / 2.0;
    let var = b * g_alpha(t) * (1.0 + 1.0 / (2.0 * t_sub * cn0))
        / (16.0 * (1.0 - 2.0 * b * t_sub) * W_SSS_HZ * W_SSS_HZ * cn0);
    var.sqrt()
}

/// Eqs. (43)-(44) (s) at the synthesis' C/N0 (dB-Hz), halved for the model of eqs. (31)-(32).
fn eq_43(cn0_db_hz: f64, b: f64, t: f64, t_sub: f64) -> f64 {
    let cn0 = 10f64.powf(cn0_db_hz / 10.0) / 2.0;
    let g_beta = (1.0 + sinc(t)) / sinc(t / 2.0).powi(2) * g_alpha(t);
    let var = b * (g_beta / cn0 + 4.0 * t_sub * g_alpha(t))
        / (64.0 * (1.0 - 2.0 * b * t_sub) * t_sub * W_SSS_HZ * W_SSS_HZ * cn0);
    var.sqrt()
}

/// Grid subcarrier (6 RB) and signed frequency of SSS element `n`.
fn sss_subcarrier(n: usize) -> (usize, f64) {
    let k = n + 36 - 31;
    let signed = if k < 36 {
        k as f64 - 36.0
    } else {
        k as f64 - 35.0
    };
    (k, signed * 15e3)
}

/// Closed-loop code-phase error standard deviation (s) and its mean (s) of `discriminator` at
/// `cn0_db_hz` (the synthesis' convention), `b_hz`, spacing `t_eml`.
fn run(
    discriminator: DllDiscriminator,
    cn0_db_hz: f64,
    b_hz: f64,
    t_eml: f64,
    seed: u64,
) -> (f64, f64) {
    let ofdm = Ofdm::new(N, 6, CyclicPrefix::Normal).unwrap();
    let timing = FrameTiming::new(N, CyclicPrefix::Normal).unwrap();
    let sss_sym = sss_symbols(DuplexMode::Fdd, CyclicPrefix::Normal)[0];
    let d = sss_sequence(CELL_ID / 3, (CELL_ID % 3) as u8, SssSubframe::Zero).unwrap();
    // The SSS symbol (prefix and useful part) delayed by DELAY's fraction.
    let frac = DELAY - DELAY.floor();
    let mut grid = vec![Complex32::new(0.0, 0.0); 72];
    for (n, &v) in d.iter().enumerate() {
        let (k, f) = sss_subcarrier(n);
        let ph = -2.0 * std::f64::consts::PI * f * frac / FS;
        grid[k] = Complex32::new(v * ph.cos() as f32, v * ph.sin() as f32);
    }
    let symbol = ofdm.modulate_symbol(sss_sym.l, &grid).unwrap();
    let start = DELAY.floor() as usize + timing.symbol_start(sss_sym);
    // Unit-energy resource elements: a prompt of 62 with noise variance 62 sigma^2 per
    // correlation, so sigma^2 = 62 / (C/N0 T_sub).
    let cn0 = 10f64.powf(cn0_db_hz / 10.0);
    let sigma = (62.0 / (cn0 * T_SUB_S) / 2.0).sqrt();
    let cfg = TrackingConfig {
        dll_bandwidth_hz: b_hz,
        early_late_chips: t_eml,
        discriminator,
        dll_order: DllOrder::First,
        ..Default::default()
    };
    let cell = CellSearchResult {
        cell_id: CELL_ID,
        n_id_1: CELL_ID / 3,
        n_id_2: (CELL_ID % 3) as u8,
        duplex: DuplexMode::Fdd,
        cp: CyclicPrefix::Normal,
        sss_subframe: SssSubframe::Zero,
        pss_sample: 0,
        frame_start: DELAY.round() as i64,
        cfo_hz: 0.0,
        pss_metric: 1.0,
        sss_metric: 1.0,
        sss_threshold: 0.5,
        half_frames: 1,
        raster_offset_hz: 0.0,
        sampling_offset_ppm: 0.0,
    };
    let mut tracker = SssTracker::new(&cell, N, cfg).unwrap();
    let rho = 1.0 - 4.0 * b_hz * T_SUB_S;
    let warm = (12.0 / (4.0 * b_hz) / T_SUB_S).ceil() as usize;
    let frames = warm + (400.0 * (1.0 + rho) / (1.0 - rho)).ceil() as usize;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut buf = vec![Complex32::new(0.0, 0.0); FRAME + 2 * N];
    let (mut sum, mut sum2, mut count) = (0.0f64, 0.0f64, 0usize);
    for f in 0..frames {
        buf.iter_mut().for_each(|v| *v = Complex32::new(0.0, 0.0));
        for (i, &v) in symbol.iter().enumerate() {
            let noise = Complex32::new(
                (sigma * gaussian(&mut rng)) as f32,
                (sigma * gaussian(&mut rng)) as f32,
            );
            buf[start + i] = v + noise;
        }
        let e = tracker.update_at(&buf, f * FRAME).unwrap();
        if f >= warm {
            let err = e.frame_start_s - (f * FRAME) as f64 / FS - DELAY / FS;
            sum += err;
            sum2 += err * err;
            count += 1;
        }
    }
    let mean = sum / count as f64;
    ((sum2 / count as f64 - mean * mean).sqrt(), mean)
}

/// One discriminator over three C/N0s: measured against predicted within the bound.
fn check(
    discriminator: DllDiscriminator,
    b_hz: f64,
    t_eml: f64,
    predicted: impl Fn(f64) -> f64,
    label: &str,
) {
    let mut bad = Vec::new();
    for (i, cn0) in [35.0, 45.0, 60.0].into_iter().enumerate() {
        let (sd, mean) = run(discriminator, cn0, b_hz, t_eml, 7 + i as u64);
        let want = predicted(cn0);
        let ratio = sd / want;
        eprintln!(
            "{label}, B = {b_hz} Hz, t_eml = {t_eml}, {cn0} dB-Hz: sd {:.3} m, predicted {:.3} m, \
             ratio {ratio:.3}; mean {:.3} m",
            sd * 299_792_458.0,
            want * 299_792_458.0,
            mean * 299_792_458.0
        );
        if (ratio - 1.0).abs() > BOUND {
            bad.push(format!("{cn0} dB-Hz: ratio {ratio:.3}"));
        }
    }
    assert!(bad.is_empty(), "{label}: {bad:?}");
}

#[test]
fn coherent_dll_follows_eq_30() {
    for t_eml in [0.5, 1.0] {
        check(
            DllDiscriminator::Coherent,
            0.5,
            t_eml,
            |c| eq_30(c, 0.5, t_eml, T_SUB_S),
            "coherent, eq. (30)",
        );
    }
}

#[test]
fn dot_product_dll_follows_eq_41() {
    check(
        DllDiscriminator::DotProduct,
        0.5,
        1.0,
        |c| eq_41(c, 0.5, 1.0, T_SUB_S),
        "dot product, eq. (41)",
    );
}

#[test]
fn dot_product_dll_follows_eq_41_at_the_chapters_bandwidth() {
    check(
        DllDiscriminator::DotProduct,
        0.05,
        1.0,
        |c| eq_41(c, 0.05, 1.0, T_SUB_S),
        "dot product, eq. (41)",
    );
}

#[test]
fn power_dll_follows_eq_43() {
    check(
        DllDiscriminator::EarlyMinusLatePower,
        0.5,
        1.0,
        |c| eq_43(c, 0.5, 1.0, T_SUB_S),
        "early minus late power, eq. (43)",
    );
}

#[test]
fn crate_agrees_with_the_chapter_written_out() {
    // What the receiver publishes is the chapter's equations at the conventions above.
    for cn0 in [30.0, 45.0, 60.0] {
        for b in [0.05, 0.5] {
            for t in [0.5, 1.0] {
                let pairs = [
                    (DllDiscriminator::Coherent, eq_30(cn0, b, t, T_SUB_S)),
                    (DllDiscriminator::DotProduct, eq_41(cn0, b, t, T_SUB_S)),
                    (
                        DllDiscriminator::EarlyMinusLatePower,
                        eq_43(cn0, b, t, T_SUB_S),
                    ),
                ];
                for (d, want) in pairs {
                    let got = tracking_sigma_s(d, cn0, b, t, T_SUB_S).unwrap();
                    assert!(
                        (got / want - 1.0).abs() < 1e-9,
                        "{d:?} {cn0} dB-Hz B {b} t {t}: crate {got:e} s, chapter {want:e} s"
                    );
                }
            }
        }
    }
}
