//! Carrier wipe-off by a rotation recurrence: `x[m] e^{j (theta0 + w m)}` without a `sin_cos`
//! per sample (the acquisition applies it to 65 536 samples per Doppler bin, the tracker to
//! every code period). Eight interleaved phasors are advanced by one complex multiplication per
//! sample in f64 and re-anchored exactly every `ANCHOR` samples, so the error stays below 1e-12.

use num_complex::Complex;

/// Samples between exact phasor evaluations.
const ANCHOR: usize = 1024;

/// Independent phasor lanes: sample `m` of a chunk is rotated by lane `m mod LANES`, each lane
/// stepping by `e^{j w LANES}`, so the recurrences do not wait on each other.
const LANES: usize = 8;

/// `x[m] e^{j (theta0_rad + w_rad m)}`, into a new buffer.
pub(crate) fn mix(x: &[Complex<f32>], theta0_rad: f64, w_rad: f64) -> Vec<Complex<f32>> {
    let step = Complex::from_polar(1.0, w_rad * LANES as f64);
    let mut out = vec![Complex::new(0.0f32, 0.0); x.len()];
    for (c, (chunk, o)) in x.chunks(ANCHOR).zip(out.chunks_mut(ANCHOR)).enumerate() {
        let m0 = c * ANCHOR;
        let mut p: [Complex<f64>; LANES] =
            std::array::from_fn(|t| Complex::from_polar(1.0, theta0_rad + w_rad * (m0 + t) as f64));
        let mut blocks = chunk.chunks_exact(LANES).zip(o.chunks_exact_mut(LANES));
        for (xs, os) in &mut blocks {
            for t in 0..LANES {
                os[t] = xs[t] * Complex::new(p[t].re as f32, p[t].im as f32);
                p[t] *= step;
            }
        }
        // A chunk shorter than LANES samples only at the end of the input.
        let done = chunk.len() / LANES * LANES;
        for (t, (xs, os)) in chunk[done..].iter().zip(&mut o[done..]).enumerate() {
            *os = xs * Complex::new(p[t].re as f32, p[t].im as f32);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_direct_evaluation() {
        let x: Vec<Complex<f32>> = (0..70_003)
            .map(|m| Complex::new((m as f32 * 0.37).sin(), (m as f32 * 0.11).cos()))
            .collect();
        let (theta0, w) = (0.3, -2.0 * std::f64::consts::PI * 487.0 / 2.4576e6);
        let fast = mix(&x, theta0, w);
        let worst = x
            .iter()
            .zip(&fast)
            .enumerate()
            .map(|(m, (s, f))| {
                let (sn, cs) = (theta0 + w * m as f64).sin_cos();
                (s * Complex::new(cs as f32, sn as f32) - f).norm()
            })
            .fold(0.0f32, f32::max);
        assert!(worst < 1e-5, "{worst}");
    }
}
