//! Tests of the forward-link synthesis.

use super::*;
use crate::testutil::Gauss;

fn pilot_only(pn: u16) -> ForwardLink<'static> {
    ForwardLink::pilot_only(pn)
}

fn timing(delay: f64) -> ReceivedTiming {
    ReceivedTiming {
        sample_rate_hz: 4.0 * CHIP_RATE_HZ,
        code_delay_chips: delay,
        doppler_hz: 0.0,
        code_doppler_ratio: 0.0,
        carrier_phase_rad: 0.0,
        power: 1.0,
    }
}

/// Correlation with the unshaped chip replica `c_I + j c_Q` (chapter eq. (7)), normalised.
fn correlate(x: &[Complex<f32>], code: &ShortCode, spc: usize, shift_chips: i64) -> Complex<f64> {
    let mut z = Complex::new(0.0, 0.0);
    for (m, v) in x.iter().enumerate() {
        let n = (m / spc) as i64 - shift_chips;
        let (ci, cq) = code.chip(n.rem_euclid(32768) as u64);
        let rep = Complex::new(1.0 - 2.0 * f64::from(ci), 1.0 - 2.0 * f64::from(cq));
        z += Complex::new(f64::from(v.re), f64::from(v.im)) * rep;
    }
    z / x.len() as f64
}

#[test]
fn unit_power_and_pilot_peak_at_the_pn_offset() {
    let code = ShortCode::new();
    let x = synthesize(&code, &pilot_only(3), &timing(0.0), 4 * 8192).unwrap();
    let p: f64 = x.iter().map(|v| f64::from(v.norm_sqr())).sum::<f64>() / x.len() as f64;
    assert!((p - 1.0).abs() < 0.03, "power {p}");
    // The replica delayed by 64 * 3 chips lines up (sampling mid-chip: shift 0 or by 1/4 chip).
    let z = correlate(&x, &code, 4, 192);
    let off = correlate(&x, &code, 4, 192 + 64);
    assert!(z.norm() > 0.5 && off.norm() < 0.05, "{z} {off}");
    // (c_I - j c_Q)(c_I + j c_Q) = 2: the peak is real and positive at zero phase.
    assert!(z.re > 0.0 && z.im.abs() < 0.05 * z.re);
}

#[test]
fn code_delay_shifts_the_peak_and_phase_rotates_it() {
    let code = ShortCode::new();
    let t = ReceivedTiming {
        carrier_phase_rad: 1.0,
        ..timing(10.0)
    };
    let x = synthesize(&code, &pilot_only(0), &t, 4 * 4096).unwrap();
    let z = correlate(&x, &code, 4, 10);
    assert!(z.norm() > 0.5);
    assert!((z.arg() - 1.0).abs() < 0.05, "{}", z.arg());
    assert!(correlate(&x, &code, 4, 0).norm() < 0.05);
}

#[test]
fn channels_are_orthogonal_on_walsh_codes() {
    // Despreading the Sync Channel (Walsh 32) over one symbol returns its data sign; the pilot
    // and paging parts cancel over the 64-chip Walsh period.
    let code = ShortCode::new();
    let sync = [1u8, 0, 1, 1];
    let link = ForwardLink {
        pilot_fraction: 0.2,
        sync_fraction: 0.1,
        paging_fraction: 0.3,
        sync_symbols: &sync,
        paging_symbols: &[0, 1, 1, 0],
        ..pilot_only(0)
    };
    let x = synthesize(&code, &link, &timing(0.0), 4 * 1024).unwrap();
    for (k, &d) in sync.iter().enumerate() {
        let mut z = 0.0;
        for c in 256 * k + 8..256 * (k + 1) - 8 {
            let (ci, cq) = code.chip(c as u64);
            let w = 1.0 - 2.0 * f64::from(walsh_chip(SYNC_WALSH, c % 64));
            // Sample at the chip centre (4 samples per chip, pulse centred on sample 4c).
            let v = x[4 * c];
            let rep = Complex::new(1.0 - 2.0 * f64::from(ci), 1.0 - 2.0 * f64::from(cq));
            z += (Complex::new(f64::from(v.re), f64::from(v.im)) * rep).re * w;
        }
        let expected_sign = 1.0 - 2.0 * f64::from(d);
        assert!(z * expected_sign > 0.0, "symbol {k}: {z}");
    }
}

#[test]
fn awgn_has_the_requested_density() {
    let mut g = Gauss::new(5);
    let fs = 2.0 * CHIP_RATE_HZ;
    let mut x = vec![Complex::new(0.0f32, 0.0); 200_000];
    let n0 = add_awgn(&mut x, 1.0, 50.0, fs, || g.sample()).unwrap();
    let var: f64 = x.iter().map(|v| f64::from(v.norm_sqr())).sum::<f64>() / x.len() as f64;
    // Expected N0 fs = 1e-5 * 2.4576e6 = 24.576; 200k samples: 0.3 % standard error.
    assert!((var / (n0 * fs) - 1.0).abs() < 0.015, "{var}");
    assert!(add_awgn(&mut x, 0.0, 50.0, fs, || 0.0).is_err());
}

#[test]
fn bad_parameters_are_errors() {
    let code = ShortCode::new();
    let t = ReceivedTiming {
        sample_rate_hz: 1.0e6,
        ..timing(0.0)
    };
    assert!(synthesize(&code, &pilot_only(0), &t, 10).is_err());
    assert!(synthesize(&code, &pilot_only(512), &timing(0.0), 10).is_err());
    let bad = ForwardLink {
        pilot_fraction: 1.5,
        ..pilot_only(0)
    };
    assert!(synthesize(&code, &bad, &timing(0.0), 10).is_err());
    let t = ReceivedTiming {
        code_delay_chips: f64::NAN,
        ..timing(0.0)
    };
    assert!(synthesize(&code, &pilot_only(0), &t, 10).is_err());
}

#[test]
fn misaligned_i_and_q_replicas_quarter_the_correlation_power() {
    // Chapter Section 5.2.1 / Figure 9: with c_Q shifted (34 chips) against c_I the peak of
    // |Z|^2 is a quarter of the aligned one (only the I x I term survives: |Z| halves).
    let code = ShortCode::new();
    let x = synthesize(&code, &pilot_only(0), &timing(0.0), 4 * 16384).unwrap();
    let corr = |q_shift: usize| -> f64 {
        let mut z = Complex::new(0.0, 0.0);
        for (m, v) in x.iter().enumerate() {
            let c = m / 4;
            let ci = code.i_chips()[c];
            let cq = code.q_chips()[(c + q_shift) % 32768];
            let rep = Complex::new(1.0 - 2.0 * f64::from(ci), 1.0 - 2.0 * f64::from(cq));
            z += Complex::new(f64::from(v.re), f64::from(v.im)) * rep;
        }
        z.norm_sqr()
    };
    let ratio = corr(0) / corr(34);
    assert!((ratio - 4.0).abs() < 0.3, "ratio {ratio}");
}
