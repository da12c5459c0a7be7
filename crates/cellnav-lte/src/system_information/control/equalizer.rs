//! Channel estimate of one subframe and equalisation of its control and shared channel
//! elements.
//!
//! The estimate is [`crate::channel_estimate::estimate_channels`] over every CRS symbol of the
//! subframe (chapter eq. (24), `H(k) = S*(k) R(k)`): per port, the pilots of the subframe are
//! averaged per subcarrier and interpolated linearly across frequency, held constant over the
//! subframe's 1 ms (adequate for the static or slowly fading channels of the recordings and
//! the simulations; no time interpolation).
//!
//! Noise: each raw pilot estimate of port 0 minus the mean of its two neighbours (6
//! subcarriers either side) is noise only for a channel linear over 12 subcarriers, of variance
//! `1.5 sigma^2`.
//!
//! A grid may hold the first slot only (`N_symb` symbols, as from a 0.5 ms recording): the
//! estimate then uses that slot's pilots, enough for the control region.
//!
//! Equalisation: [`crate::transmit_diversity::combine`] (maximum-ratio for one port, Alamouti
//! for 2 and 4 ports) gives `z = g x + w` with the real gain `g = |h|^2` (one port) or
//! `(|h_a|^2 + |h_b|^2) / sqrt 2` (an SFBC pair) and `var w = |h|^2 sigma^2` or
//! `(|h_a|^2 + |h_b|^2) sigma^2`; returned are `x_hat = z / g` and the per-symbol SNR
//! `g^2 / var w`, which scales the soft demapper.

use super::ControlConfig;
use crate::channel_estimate::{GridSymbol, estimate_channels};
use crate::crs::crs_elements;
use crate::error::LteError;
use crate::frame::SymbolIndex;
use crate::transmit_diversity::combine;
use num_complex::Complex32;

/// Smallest noise variance, relative to the mean pilot power (a noiseless simulation would
/// otherwise give infinite soft values).
const MIN_RELATIVE_NOISE: f32 = 1e-4;

/// The channel of every port over one subframe.
#[derive(Debug, Clone)]
pub struct SubframeChannel {
    /// `h[port][k]`, constant over the subframe.
    pub h: Vec<Vec<Complex32>>,
    /// Noise variance per element `sigma^2`.
    pub noise_var: f32,
}

/// Equalised symbols and their reliabilities.
#[derive(Debug, Clone, PartialEq)]
pub struct Equalized {
    /// Estimates `x_hat` of the transmitted modulation symbols.
    pub symbols: Vec<Complex32>,
    /// Per-symbol SNR `g^2 / var w` (linear).
    pub snr: Vec<f32>,
}

/// Estimates the channel of ports `0..n_ports` from the CRS of a demodulated subframe grid
/// (`2 N_symb` symbols of subframe `subframe`, or the `N_symb` of its first slot).
pub fn estimate_subframe_channel(
    grid: &[Vec<Complex32>],
    cfg: &ControlConfig,
    subframe: usize,
) -> Result<SubframeChannel, LteError> {
    cfg.validate()?;
    super::check_grid(grid, cfg)?;
    super::check_subframe(subframe)?;
    let n_symb = cfg.symbols_per_slot();
    let n_slots = grid.len() / n_symb;
    let mut symbols = Vec::new();
    for s in 0..n_slots {
        for l in [0, 1, n_symb - 3] {
            symbols.push(GridSymbol {
                index: SymbolIndex {
                    slot: 2 * subframe + s,
                    l,
                },
                values: grid[s * n_symb + l].clone(),
            });
        }
    }
    let ch = estimate_channels(&symbols, cfg.cell_id, cfg.n_rb, cfg.cp, cfg.n_ports)?;
    // Noise: each raw port-0 pilot against the mean of its two neighbours in frequency.
    let (mut err, mut power, mut count) = (0.0f32, 0.0f32, 0usize);
    for s in 0..n_slots {
        for l in [0, n_symb - 3] {
            let el = crs_elements(0, 2 * subframe + s, l, cfg.cell_id, cfg.n_rb, cfg.cp)?;
            let raw: Vec<Complex32> = el
                .iter()
                .map(|e| grid[s * n_symb + l][e.k] * e.value.conj())
                .collect();
            for w in raw.windows(3) {
                err += (w[1] - (w[0] + w[2]) * 0.5).norm_sqr();
                power += w[1].norm_sqr();
                count += 1;
            }
        }
    }
    let n = count.max(1) as f32;
    // For a channel linear across 12 subcarriers the residual is noise of variance 1.5 sigma^2.
    let (diff, power) = (err / (1.5 * n), power / n);
    Ok(SubframeChannel {
        h: ch.into_iter().map(|p| p.h).collect(),
        noise_var: diff.max(MIN_RELATIVE_NOISE * power).max(f32::MIN_POSITIVE),
    })
}

/// Equalises the received elements `r` on subcarriers `ks` (one per element, in mapping order)
/// sent with transmit diversity over `n_ports` ports (1: none).
pub fn equalize(
    r: &[Complex32],
    ks: &[usize],
    ch: &SubframeChannel,
    n_ports: usize,
) -> Result<Equalized, LteError> {
    if ks.len() != r.len() {
        return Err(LteError::BadLength {
            field: "ks",
            got: ks.len(),
            expected: r.len(),
        });
    }
    if ch.h.len() < n_ports {
        return Err(LteError::BadLength {
            field: "channel ports",
            got: ch.h.len(),
            expected: n_ports,
        });
    }
    let mut h = Vec::with_capacity(n_ports);
    for hp in &ch.h[..n_ports] {
        let mut v = Vec::with_capacity(ks.len());
        for &k in ks {
            v.push(*hp.get(k).ok_or(LteError::BadLength {
                field: "channel subcarriers",
                got: hp.len(),
                expected: k + 1,
            })?);
        }
        h.push(v);
    }
    let z = combine(r, &h, n_ports)?;
    // Power of the port pair that carried element i (as `combine` averages it over the pair).
    let pair_power = |i: usize| -> f32 {
        let first = i - i % 2;
        let mean = |p: usize| (h[p][first] + h[p][first + 1]) * 0.5;
        match (n_ports, i % 4) {
            (2, _) => mean(0).norm_sqr() + mean(1).norm_sqr(),
            (_, 0 | 1) => mean(0).norm_sqr() + mean(2).norm_sqr(),
            _ => mean(1).norm_sqr() + mean(3).norm_sqr(),
        }
    };
    let sigma2 = ch.noise_var.max(f32::MIN_POSITIVE);
    let mut symbols = Vec::with_capacity(z.len());
    let mut snr = Vec::with_capacity(z.len());
    for (i, zi) in z.iter().enumerate() {
        let (g, s) = if n_ports == 1 {
            let p = h[0][i].norm_sqr();
            (p, p / sigma2)
        } else {
            let p = pair_power(i);
            (p * std::f32::consts::FRAC_1_SQRT_2, p / (2.0 * sigma2))
        };
        if g > 0.0 {
            symbols.push(zi / g);
            snr.push(s);
        } else {
            symbols.push(Complex32::new(0.0, 0.0));
            snr.push(0.0);
        }
    }
    Ok(Equalized { symbols, snr })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::transmit_diversity::precode;

    #[test]
    fn equalizes_sfbc_to_the_sent_symbols() {
        let a = std::f32::consts::FRAC_1_SQRT_2;
        let d: Vec<Complex32> = (0..8)
            .map(|i| {
                Complex32::new(
                    if i % 3 == 0 { a } else { -a },
                    if i % 2 == 0 { a } else { -a },
                )
            })
            .collect();
        let hs = [
            Complex32::new(0.3, -0.8),
            Complex32::new(-0.5, 0.2),
            Complex32::new(0.9, 0.4),
            Complex32::new(0.1, 0.7),
        ];
        for n_ports in [1usize, 2, 4] {
            let y = precode(&d, n_ports).unwrap();
            let r: Vec<Complex32> = (0..8)
                .map(|i| (0..n_ports).map(|p| hs[p] * y[p][i]).sum())
                .collect();
            let ch = SubframeChannel {
                h: (0..4).map(|p| vec![hs[p]; 20]).collect(),
                noise_var: 0.01,
            };
            let ks: Vec<usize> = (3..11).collect();
            let e = equalize(&r, &ks, &ch, n_ports).unwrap();
            for (x, s) in e.symbols.iter().zip(&d) {
                assert!((x - s).norm() < 1e-5, "ports {n_ports}: {x} vs {s}");
            }
            let p = |i: usize| hs[i].norm_sqr();
            let want = match n_ports {
                1 => [p(0) / 0.01; 2],
                2 => [(p(0) + p(1)) / 0.02; 2],
                _ => [(p(0) + p(2)) / 0.02, (p(1) + p(3)) / 0.02],
            };
            assert!((e.snr[0] - want[0]).abs() < 1e-3 * want[0], "{n_ports}");
            assert!((e.snr[2] - want[1]).abs() < 1e-3 * want[1], "{n_ports}");
            assert!(equalize(&r, &ks[..4], &ch, n_ports).is_err());
        }
    }
}
