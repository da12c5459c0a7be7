//! Tests of the pilot acquisition.

use super::*;
use crate::testutil::Gauss;
use crate::transmit::add_awgn;

const SPC: usize = 2;
const FS: f64 = CHIP_RATE_HZ * SPC as f64;

fn pilot(pn: u16) -> ForwardLink<'static> {
    ForwardLink::pilot_only(pn)
}

fn received(code: &ShortCode, bts: &[(u16, f64, f64, f64)], g: &mut Gauss) -> Vec<Complex<f32>> {
    // Noise density N0 = 1; each pilot's power C = 10^(C/N0 / 10).
    let n = SHORT_CODE_LENGTH * SPC;
    let mut x = vec![Complex::new(0.0f32, 0.0); n];
    for &(pn, delay, doppler, cn0) in bts {
        let t = ReceivedTiming {
            sample_rate_hz: FS,
            code_delay_chips: delay,
            doppler_hz: doppler,
            code_doppler_ratio: doppler / 882.75e6,
            carrier_phase_rad: 0.7,
            power: 10f64.powf(cn0 / 10.0),
        };
        let s = synthesize(code, &pilot(pn), &t, n).unwrap();
        x.iter_mut().zip(s).for_each(|(a, b)| *a += b);
    }
    add_awgn(&mut x, 1.0, 0.0, FS, || g.sample()).unwrap();
    x
}

#[test]
fn detects_three_bts_with_their_pn_offsets_delays_and_dopplers() {
    let code = ShortCode::new();
    let acq = Acquisition::new(&code, AcquisitionConfig::default()).unwrap();
    let mut g = Gauss::new(41);
    let bts = [
        (12u16, 5.3, -310.0, 50.0),
        (200, 17.8, 55.0, 45.0),
        (455, -3.6, 423.0, 42.0),
    ];
    let x = received(&code, &bts, &mut g);
    let res = acq.search(&x).unwrap();
    assert_eq!(res.peaks.len(), 3, "{:?}", res.peaks);
    for (k, &(pn, delay, doppler, cn0)) in bts.iter().enumerate() {
        let p = res.peaks[k];
        eprintln!(
            "PN {pn}: residual {:.3} chips (true {delay}), Doppler {} Hz (true {doppler}), \
             C/N0 {:.2} dB-Hz (true {cn0}), statistic {:.1}, threshold {:.2}",
            p.residual_chips, p.doppler_hz, p.cn0_db_hz, p.statistic, res.threshold
        );
        assert_eq!(p.pn_offset, pn);
        assert!(
            (p.residual_chips - delay).abs() < 0.3,
            "delay {}",
            p.residual_chips
        );
        assert!(
            (p.doppler_hz - doppler).abs() <= 5.0 + 1e-9,
            "Doppler {}",
            p.doppler_hz
        );
        // Grid losses (<= 1/4 chip, <= 5 Hz) bias the estimate low by up to about 1.5 dB.
        assert!(
            p.cn0_db_hz < cn0 + 0.7 && p.cn0_db_hz > cn0 - 2.0,
            "C/N0 {}",
            p.cn0_db_hz
        );
    }
}

#[test]
fn noise_only_statistic_is_unit_exponential() {
    // Per-cell false-alarm rate at thresholds -ln p against the design p.
    let code = ShortCode::new();
    let cfg = AcquisitionConfig {
        doppler_min_hz: 0.0,
        doppler_max_hz: 0.0,
        ..Default::default()
    };
    let acq = Acquisition::new(&code, cfg).unwrap();
    let mut g = Gauss::new(42);
    let mut counts = [0usize; 3];
    let ps: [f64; 3] = [1e-2, 1e-3, 1e-4];
    let mut cells = 0usize;
    for _ in 0..8 {
        let x = received(&code, &[], &mut g);
        let row = acq.correlate(&x, 0.0).unwrap();
        // The same estimator as the search.
        let mut tmp = row.clone();
        let mid = tmp.len() / 2;
        let (_, median, _) = tmp.select_nth_unstable_by(mid, f32::total_cmp);
        let sigma2 = f64::from(*median) / std::f64::consts::LN_2;
        // Analytic sigma^2 = N0 fs E_q with N0 = 1.
        let analytic = FS * acq.replica_energy();
        assert!(
            (sigma2 / analytic - 1.0).abs() < 0.03,
            "sigma2 {sigma2} vs {analytic}"
        );
        for v in &row {
            let s = f64::from(*v) / sigma2;
            for (c, p) in counts.iter_mut().zip(ps) {
                *c += usize::from(s > -p.ln());
            }
        }
        cells += row.len();
    }
    for (c, p) in counts.iter().zip(ps) {
        let rate = *c as f64 / cells as f64;
        eprintln!("per-cell false alarms: design {p:e}, measured {rate:e} ({c} of {cells})");
        // 524288 cells; neighbouring cells correlate (2 samples per chip), so allow 25 %
        // beyond a few binomial standard deviations.
        let sd = (p / cells as f64).sqrt();
        assert!((rate - p).abs() < 0.25 * p + 4.0 * sd, "p {p}: {rate}");
    }
}

#[test]
fn search_false_alarm_rate_is_at_most_design() {
    // 20 noise-only searches over 3 Doppler bins with P_FA = 0.2: expect <= 4 (design) and,
    // cells being positively correlated, typically fewer.
    let code = ShortCode::new();
    let cfg = AcquisitionConfig {
        doppler_min_hz: -10.0,
        doppler_max_hz: 10.0,
        false_alarm_probability: 0.2,
        ..Default::default()
    };
    let acq = Acquisition::new(&code, cfg).unwrap();
    let mut g = Gauss::new(43);
    let mut alarms = 0;
    for _ in 0..20 {
        let res = acq.search(&received(&code, &[], &mut g)).unwrap();
        alarms += usize::from(!res.peaks.is_empty());
    }
    eprintln!("search false alarms: {alarms} of 20 at design P_FA 0.2");
    // Binomial(20, 0.2): P(X >= 9) = 0.01.
    assert!(alarms <= 8, "{alarms}");
}

#[test]
fn threshold_and_config_checks() {
    let code = ShortCode::new();
    let acq = Acquisition::new(&code, AcquisitionConfig::default()).unwrap();
    // -500..500 Hz in steps of 37.5 / 4 = 9.375 Hz (the largest 37.5 / S <= 10 Hz): k = -53..=53.
    let bins = acq.doppler_bins();
    assert_eq!(bins.len(), 107);
    assert!((bins[1] - bins[0] - 9.375).abs() < 1e-9 && bins[53].abs() < 1e-9);
    // One cell: P(S > gamma) = e^-gamma = P_FA.
    assert!((acq.threshold(1) - (1e3f64).ln()).abs() < 1e-9);
    let m = 65536 * 107;
    let g = acq.threshold(m);
    assert!((1.0 - (1.0 - (-g).exp()).powi(m as i32) - 1e-3).abs() < 1e-6);
    for bad in [
        AcquisitionConfig {
            doppler_step_hz: 13.0,
            ..Default::default()
        },
        AcquisitionConfig {
            samples_per_chip: 1,
            ..Default::default()
        },
        AcquisitionConfig {
            false_alarm_probability: 0.0,
            ..Default::default()
        },
        AcquisitionConfig {
            doppler_max_hz: -600.0,
            ..Default::default()
        },
    ] {
        assert!(Acquisition::new(&code, bad).is_err());
    }
    assert!(acq.search(&[Complex::new(0.0, 0.0); 10]).is_err());
}

/// The search's one-pass scan (each PN bin's best while the next bin's product is written)
/// against the plain route: every Doppler bin correlated on its own with [`Acquisition::correlate`]
/// and each PN bin's maximum taken over all of them. The per-bin maxima agree up to the common
/// noise normalisation, and each detected peak sits at the direct route's code phase and
/// Doppler, with its neighbours (the interpolation) read from the same row. One pilot is
/// placed on a PN-bin edge so its peak's neighbour lies in the run the pass has overwritten.
#[test]
fn one_pass_scan_matches_per_bin_correlation() {
    let code = ShortCode::new();
    let acq = Acquisition::new(&code, AcquisitionConfig::default()).unwrap();
    let mut g = Gauss::new(7);
    // PN 300 at a delay of exactly -32 chips puts its peak on the first sample of its
    // 64-chip bin (bins are centred on the PN offsets).
    let bts = [(40u16, 2.2, 130.0, 48.0), (300, -32.0, -75.0, 48.0)];
    let x = received(&code, &bts, &mut g);
    let res = acq.search(&x).unwrap();
    let n = SHORT_CODE_LENGTH * SPC;
    let bins = usize::from(PN_OFFSET_COUNT);
    let mut direct = vec![(0.0f32, 0usize, 0usize); bins];
    let mut rows = Vec::new();
    for (d, &f) in acq.doppler_bins().iter().enumerate() {
        let row = acq.correlate(&x, f).unwrap();
        for (tau, &v) in row.iter().enumerate() {
            let b = usize::from(pn_offset_of_code_phase(tau as f64 / SPC as f64).0);
            if v > direct[b].0 {
                direct[b] = (v, tau, d);
            }
        }
        rows.push(row);
    }
    // Common scale: the search divides by its noise estimate.
    let k = res.bin_maxima[40] / f64::from(direct[40].0);
    for (b, (&searched, &(plain, _, _))) in res.bin_maxima.iter().zip(&direct).enumerate() {
        let rel = (searched / (k * f64::from(plain)) - 1.0).abs();
        assert!(rel < 1e-3, "PN bin {b}: {searched} vs {plain}");
    }
    // (The edge pilot's energy also lifts the neighbouring bin 299 over the threshold.)
    for pn in [40, 300] {
        assert!(
            res.peaks.iter().any(|p| p.pn_offset == pn),
            "{:?}",
            res.peaks
        );
    }
    for p in &res.peaks {
        let (_, tau, d) = direct[usize::from(p.pn_offset)];
        assert_eq!(p.doppler_hz, acq.doppler_bins()[d], "PN {}", p.pn_offset);
        // The interpolated phase from the direct row's neighbours.
        let row = &rows[d];
        let (ym, y0, yp) = (
            f64::from(row[(tau + n - 1) % n]),
            f64::from(row[tau]),
            f64::from(row[(tau + 1) % n]),
        );
        let den = ym - 2.0 * y0 + yp;
        let frac = if den < 0.0 {
            (0.5 * (ym - yp) / den).clamp(-0.5, 0.5)
        } else {
            0.0
        };
        let phase = ((tau as f64 + frac) / SPC as f64).rem_euclid(SHORT_CODE_LENGTH as f64);
        assert!(
            (p.code_phase_chips - phase).abs() < 1e-3,
            "PN {}: {} vs {phase}",
            p.pn_offset,
            p.code_phase_chips
        );
    }
}
