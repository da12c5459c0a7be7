//! Tests of the tracking loops against a synthesized pilot.

use super::*;
use crate::testutil::Gauss;
use crate::transmit::{ForwardLink, ReceivedTiming, add_awgn, synthesize};

const SPC: usize = 2;
const FS: f64 = CHIP_RATE_HZ * SPC as f64;
const PN: u16 = 37;
const FC: f64 = 882.75e6;

/// One code period of the pilot as received in update `k`: delay `tau0 - nu R_c t_k` beyond
/// the PN offset, Doppler `f` (code Doppler `f / f_c`), noise for pilot C/N0 `cn0`.
fn epoch(
    code: &ShortCode,
    k: usize,
    tau0: f64,
    f: f64,
    cn0: Option<f64>,
    g: &mut Gauss,
) -> Vec<Complex<f32>> {
    let n = SHORT_CODE_LENGTH * SPC;
    let t_k = (k * n) as f64 / FS;
    let nu = f / FC;
    let link = ForwardLink::pilot_only(PN);
    let timing = ReceivedTiming {
        sample_rate_hz: FS,
        code_delay_chips: tau0 - nu * CHIP_RATE_HZ * t_k,
        doppler_hz: f,
        code_doppler_ratio: nu,
        carrier_phase_rad: 0.4 + 2.0 * std::f64::consts::PI * f * t_k,
        power: if cn0.is_some() { 1.0 } else { 0.0 },
    };
    let mut x = synthesize(code, &link, &timing, n).unwrap();
    let cn0_db = cn0.unwrap_or(45.0);
    add_awgn(&mut x, 1.0, cn0_db, FS, || g.sample()).unwrap();
    x
}

/// Chapter eq. (17) in chips^2, with R_c, R_c' of the Table 3 filter.
fn eq17_var_chips2(b: f64, t_eml: f64, cn0_db: f64) -> f64 {
    let r = CdmaAutocorrelation::new();
    let t_sub = SHORT_CODE_LENGTH as f64 / CHIP_RATE_HZ;
    let q = (1.0 - r.value(t_eml)) / r.derivative_per_chip(t_eml / 2.0).powi(2);
    b * q / (2.0 * (1.0 - 2.0 * b * t_sub) * 10f64.powf(cn0_db / 10.0))
}

#[test]
fn dll_gain_is_chapter_eq_15() {
    // K = 2 B / R_c'(t_eml / 2), with the slope taken here by a central difference of R_c.
    let code = ShortCode::new();
    let cfg = TrackingConfig {
        early_late_spacing_chips: 1.2,
        ..Default::default()
    };
    let t = Tracker::new(&code, cfg, 0, 0.0, 0.0).unwrap();
    let r = CdmaAutocorrelation::new();
    let d = 1e-4;
    let slope = (r.value(0.6 - d) - r.value(0.6 + d)) / (2.0 * d);
    assert!(
        (t.dll_gain() - 2.0 * 0.5 / slope).abs() < 1e-4,
        "K = {}",
        t.dll_gain()
    );
    // The chapter states K ~ 4 B_n,DLL for t_eml = 1.2; with the discriminator in chips and
    // the Table 3 autocorrelation, R_c'(0.6) = 1.40 per chip, so K = 1.43 B_n,DLL here.
    eprintln!(
        "K = {:.4} (B = 0.5 Hz, t_eml = 1.2), R_c'(0.6) = {slope:.4} per chip",
        t.dll_gain()
    );
    assert!(
        Tracker::new(
            &code,
            TrackingConfig {
                samples_per_chip: 1,
                ..cfg
            },
            0,
            0.0,
            0.0
        )
        .is_err()
    );
    assert!(Tracker::new(&code, cfg, 512, 0.0, 0.0).is_err());
    let mut t = Tracker::new(&code, cfg, 0, 0.0, 0.0).unwrap();
    assert!(t.update(&[Complex::new(0.0, 0.0); 5]).is_err());
}

/// Runs the loops on a synthesized pilot and returns the pseudorange errors after warm-up.
fn run(b: f64, t_eml: f64, cn0: f64, updates: usize, seed: u64) -> Vec<f64> {
    let code = ShortCode::new();
    let cfg = TrackingConfig {
        dll_bandwidth_hz: b,
        early_late_spacing_chips: t_eml,
        ..Default::default()
    };
    let (tau0, f) = (12.3, -180.0);
    // Start from an acquisition-like estimate: 0.3 chip and 2 Hz off.
    let mut trk = Tracker::new(&code, cfg, PN, 64.0 * f64::from(PN) + tau0 + 0.3, f + 2.0).unwrap();
    let mut g = Gauss::new(seed);
    let warmup = 60usize;
    let mut errs = Vec::new();
    for k in 0..warmup + updates {
        let x = epoch(&code, k, tau0, f, Some(cn0), &mut g);
        let out = trk.update(&x).unwrap();
        if k >= warmup {
            assert!(
                out.phase_locked && out.code_locked && !out.lost_lock,
                "update {k}: {out:?}"
            );
            assert!(
                (out.doppler_hz - f).abs() < 2.0,
                "Doppler {}",
                out.doppler_hz
            );
            let t_k = (k * SHORT_CODE_LENGTH * SPC) as f64 / FS;
            let true_range_m =
                SPEED_OF_LIGHT_M_S / CHIP_RATE_HZ * (tau0 - f / FC * CHIP_RATE_HZ * t_k);
            errs.push(out.pseudorange_m - true_range_m);
            if k == warmup + updates - 1 {
                eprintln!("C/N0 estimate {:.2} dB-Hz (true {cn0})", out.cn0_db_hz);
                assert!((out.cn0_db_hz - cn0).abs() < 1.5);
            }
        }
    }
    errs
}

#[test]
fn tracks_delay_and_doppler_and_pseudorange_std_matches_eq_17() {
    // (B_DLL, t_eml, C/N0, updates). The errors are AR(1) with rho = 1 - 4 B T_sub (chapter
    // eq. (11)): N (1 - rho) / (1 + rho) = 48 and 28 effective samples, so the sample std
    // spreads by about 10 % and 13 %; the bounds are about 2.5 of those spreads.
    for (b, t_eml, cn0, updates, seed) in [(2.0, 1.0, 45.0, 400, 51), (1.0, 1.25, 40.0, 500, 53)] {
        let errs = run(b, t_eml, cn0, updates, seed);
        let n = errs.len() as f64;
        let mean = errs.iter().sum::<f64>() / n;
        let std = (errs.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let expected = eq17_var_chips2(b, t_eml, cn0).sqrt() * SPEED_OF_LIGHT_M_S / CHIP_RATE_HZ;
        eprintln!(
            "B {b} Hz, t_eml {t_eml}, C/N0 {cn0} dB-Hz: pseudorange error mean {mean:.3} m, \
             std {std:.3} m, chapter eq. (17) {expected:.3} m"
        );
        assert!(mean.abs() < 3.0 * expected, "bias {mean}");
        assert!(
            std > 0.7 * expected && std < 1.35 * expected,
            "std {std} vs {expected}"
        );
    }
}

#[test]
fn declares_loss_of_lock_when_the_signal_disappears() {
    let code = ShortCode::new();
    let mut trk = Tracker::new(
        &code,
        TrackingConfig::default(),
        PN,
        64.0 * f64::from(PN) + 3.0,
        40.0,
    )
    .unwrap();
    let mut g = Gauss::new(52);
    for k in 0..30 {
        let out = trk
            .update(&epoch(&code, k, 3.0, 40.0, Some(50.0), &mut g))
            .unwrap();
        assert!(!out.lost_lock);
    }
    let mut lost_at = None;
    for k in 30..150 {
        let out = trk
            .update(&epoch(&code, k, 3.0, 40.0, None, &mut g))
            .unwrap();
        if out.lost_lock && lost_at.is_none() {
            lost_at = Some(k);
        }
    }
    eprintln!("loss of lock declared at update {lost_at:?} (signal off from 30)");
    assert!(lost_at.is_some_and(|k| k > 30 + LOSS_OF_LOCK_UPDATES));
}

/// The closed loop on a noise-free pilot settles on the true delay whatever the fractional
/// delay, at 2 and at 4 samples per chip: within 1 cm (measured 3-4 mm at 2, 0.5 mm at 4; the
/// Table 3 filter's own stopband aliases at 2). The triangle-interpolated pulse used before
/// left up to 0.74 m here, an 8-lobe Lanczos one 6 cm (`cellnav_dsp::pulse_shape::cdma_pulse`).
#[test]
fn noise_free_loop_settles_on_the_true_delay_at_any_fraction() {
    let code = ShortCode::new();
    let link = ForwardLink::pilot_only(PN);
    for spc in [2usize, 4] {
        let fs = CHIP_RATE_HZ * spc as f64;
        for tau0 in [12.1, 12.3, 12.45, 12.7] {
            let timing = ReceivedTiming {
                sample_rate_hz: fs,
                code_delay_chips: tau0,
                doppler_hz: 0.0,
                code_doppler_ratio: 0.0,
                carrier_phase_rad: 0.4,
                power: 1.0,
            };
            let clean = synthesize(&code, &link, &timing, SHORT_CODE_LENGTH * spc).unwrap();
            let cfg = TrackingConfig {
                samples_per_chip: spc,
                dll_bandwidth_hz: 2.0,
                early_late_spacing_chips: 1.25,
                ..Default::default()
            };
            let start = 64.0 * f64::from(PN) + tau0 + 0.05;
            let mut trk = Tracker::new(&code, cfg, PN, start, 0.0).unwrap();
            let mut err = f64::NAN;
            for _ in 0..200 {
                let out = trk.update(&clean).unwrap();
                err = out.pseudorange_m - SPEED_OF_LIGHT_M_S / CHIP_RATE_HZ * tau0;
            }
            assert!(
                err.abs() < 0.01,
                "{spc} samples/chip, delay {tau0} chips: settled {err:+.4} m off"
            );
        }
    }
}
