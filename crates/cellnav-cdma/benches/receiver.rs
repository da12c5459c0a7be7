//! cdma2000 receiver timing (issue 4, "Speed"), each figure beside its baseline in the same run:
//! - acquisition over the full code (one 26.67 ms period) and -500..500 Hz in 10 Hz steps at
//!   2 samples per chip, beside the bare rustfft transforms it needs (one forward and one
//!   inverse 65 536-point FFT per Doppler bin). Target: at most 1.5x the transforms.
//! - tracking one channel at 4 samples per chip, beside real time. Target: at least 30x.
//!
//! Run: `cargo bench -p cellnav-cdma --bench receiver`.

use std::hint::black_box;
use std::time::Instant;

use cellnav_cdma::acquisition::{Acquisition, AcquisitionConfig};
use cellnav_cdma::short_code::{CHIP_RATE_HZ, SHORT_CODE_LENGTH, ShortCode};
use cellnav_cdma::tracking::{Tracker, TrackingConfig};
use cellnav_cdma::transmit::{ForwardLink, ReceivedTiming, add_awgn, synthesize};
use num_complex::Complex;
use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};
use rustfft::FftPlanner;

const PN: u16 = 37;
const CN0_DB_HZ: f64 = 45.0;

/// A standard normal draw (Box-Muller).
fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u = |r: &mut ChaCha8Rng| ((r.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
    let (u1, u2) = (u(rng), u(rng));
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// `periods` code periods of one BTS's pilot at `spc` samples per chip, with noise.
fn signal(code: &ShortCode, spc: usize, periods: usize, rng: &mut ChaCha8Rng) -> Vec<Complex<f32>> {
    let fs = CHIP_RATE_HZ * spc as f64;
    let link = ForwardLink::pilot_only(PN);
    let timing = ReceivedTiming {
        sample_rate_hz: fs,
        code_delay_chips: 5.3,
        doppler_hz: 210.0,
        code_doppler_ratio: 210.0 / 882.75e6,
        carrier_phase_rad: 0.3,
        power: 1.0,
    };
    let mut x =
        synthesize(code, &link, &timing, SHORT_CODE_LENGTH * spc * periods).expect("signal");
    add_awgn(&mut x, 1.0, CN0_DB_HZ, fs, || normal(rng)).expect("noise");
    x
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let code = ShortCode::new();
    let mut rng = ChaCha8Rng::seed_from_u64(4);

    // (a) Acquisition vs its FFT floor, alternating runs.
    let acq = Acquisition::new(&code, AcquisitionConfig::default()).expect("acquisition");
    let x = signal(&code, 2, 1, &mut rng);
    let bins = acq.doppler_bins().len();
    let n = x.len();
    let mut planner = FftPlanner::<f32>::new();
    let (fwd, inv) = (planner.plan_fft_forward(n), planner.plan_fft_inverse(n));
    let mut buf = x.clone();
    // The baseline transforms get their scratch once, as the search does.
    let mut scratch = vec![
        Complex::new(0.0f32, 0.0);
        fwd.get_inplace_scratch_len()
            .max(inv.get_inplace_scratch_len())
    ];
    let (mut t_acq, mut t_fft, mut t_pair) = (Vec::new(), Vec::new(), Vec::new());
    let (forward, _) = acq.transform_counts();
    let mut found = 0;
    for _ in 0..5 {
        let t = Instant::now();
        let r = acq.search(black_box(&x)).expect("search");
        t_acq.push(t.elapsed().as_secs_f64());
        found = r.peaks.iter().filter(|p| p.pn_offset == PN).count();
        // The transforms the search needs: S forward (sub-bin spectra), one inverse per bin.
        let t = Instant::now();
        for _ in 0..forward {
            fwd.process_with_scratch(&mut buf, &mut scratch);
        }
        for _ in 0..bins {
            inv.process_with_scratch(&mut buf, &mut scratch);
        }
        black_box(&buf);
        t_fft.push(t.elapsed().as_secs_f64());
        // For comparison: a forward and an inverse per Doppler bin (time-domain wipe-off).
        let t = Instant::now();
        for _ in 0..bins {
            fwd.process_with_scratch(&mut buf, &mut scratch);
            inv.process_with_scratch(&mut buf, &mut scratch);
        }
        black_box(&buf);
        t_pair.push(t.elapsed().as_secs_f64());
    }
    let (acq_s, fft_s, pair_s) = (median(t_acq), median(t_fft), median(t_pair));

    // (b) Tracking one channel at 4 samples per chip.
    let spc = 4;
    let periods = 40;
    let y = signal(&code, spc, periods, &mut rng);
    let cfg = TrackingConfig {
        samples_per_chip: spc,
        ..TrackingConfig::default()
    };
    let per = SHORT_CODE_LENGTH * spc;
    let mut t_track = Vec::new();
    let mut locked = false;
    for _ in 0..3 {
        let mut tr =
            Tracker::new(&code, cfg, PN, 64.0 * f64::from(PN) + 5.3, 210.0).expect("tracker");
        let t = Instant::now();
        for k in 0..periods {
            let e = tr
                .update(black_box(&y[k * per..(k + 1) * per]))
                .expect("update");
            locked = e.code_locked;
        }
        t_track.push(t.elapsed().as_secs_f64());
    }
    let track_s = median(t_track);
    let signal_s = (periods * SHORT_CODE_LENGTH) as f64 / CHIP_RATE_HZ;

    println!("| work | s | baseline | ratio (target) |");
    println!("|---|---|---|---|");
    println!(
        "| acquisition, {bins} Doppler bins x {n} samples (PN {PN} found: {found}) | {acq_s:.4} | its transforms ({forward} FFT + {bins} IFFT): {fft_s:.4} s | {:.2}x the transforms (<= 1.5x) |",
        acq_s / fft_s
    );
    println!(
        "| (same search) | {acq_s:.4} | one FFT + IFFT per bin ({bins} pairs): {pair_s:.4} s | {:.2}x |",
        acq_s / pair_s
    );
    println!(
        "| tracking 1 channel, 4 samples/chip, {periods} periods (code lock: {locked}) | {track_s:.4} | real time: {signal_s:.4} s | {:.0}x real time (>= 30x) |",
        signal_s / track_s
    );
}
