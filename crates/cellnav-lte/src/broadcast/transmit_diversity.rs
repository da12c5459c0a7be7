//! Layer mapping and precoding for transmit diversity (TS 36.211 §6.3.3.3 and §6.3.4.3), the
//! space-frequency block code (SFBC, Alamouti across adjacent resource elements) of the PBCH
//! with 2 and 4 antenna ports, and its receive-side combining.
//!
//! Two ports: `x0(i) = d(2i)`, `x1(i) = d(2i+1)`;
//! `y0(2i) = x0/sqrt2`, `y1(2i) = -x1*/sqrt2`, `y0(2i+1) = x1/sqrt2`, `y1(2i+1) = x0*/sqrt2`.
//! Four ports: `x_j(i) = d(4i + j)`; ports 0 and 2 carry the Alamouti pair (`x0`, `x1`) on
//! elements `4i`, `4i+1`, ports 1 and 3 carry (`x2`, `x3`) on `4i+2`, `4i+3`, the other ports
//! being zero there (the 16x8 matrix of §6.3.4.3).

use crate::error::{LteError, invalid};
use num_complex::Complex32;

const ZERO: Complex32 = Complex32::new(0.0, 0.0);

fn check(n_ports: usize, len: usize) -> Result<(), LteError> {
    match n_ports {
        1 => Ok(()),
        2 | 4 if len.is_multiple_of(n_ports) => Ok(()),
        2 | 4 => Err(LteError::BadLength {
            field: "symbols",
            got: len,
            expected: len.div_ceil(n_ports) * n_ports,
        }),
        _ => Err(invalid("n_ports", n_ports, "1, 2 or 4")),
    }
}

/// Per-port precoded symbols `y^(p)(0 .. M)` for the modulation symbols `d(0 .. M)`.
pub fn precode(d: &[Complex32], n_ports: usize) -> Result<Vec<Vec<Complex32>>, LteError> {
    check(n_ports, d.len())?;
    let a = std::f32::consts::FRAC_1_SQRT_2;
    let mut y = vec![vec![ZERO; d.len()]; n_ports];
    match n_ports {
        1 => y[0].copy_from_slice(d),
        2 => {
            for i in 0..d.len() / 2 {
                let (x0, x1) = (d[2 * i], d[2 * i + 1]);
                y[0][2 * i] = x0 * a;
                y[1][2 * i] = -x1.conj() * a;
                y[0][2 * i + 1] = x1 * a;
                y[1][2 * i + 1] = x0.conj() * a;
            }
        }
        _ => {
            for i in 0..d.len() / 4 {
                let x = [d[4 * i], d[4 * i + 1], d[4 * i + 2], d[4 * i + 3]];
                y[0][4 * i] = x[0] * a;
                y[2][4 * i] = -x[1].conj() * a;
                y[0][4 * i + 1] = x[1] * a;
                y[2][4 * i + 1] = x[0].conj() * a;
                y[1][4 * i + 2] = x[2] * a;
                y[3][4 * i + 2] = -x[3].conj() * a;
                y[1][4 * i + 3] = x[3] * a;
                y[3][4 * i + 3] = x[2].conj() * a;
            }
        }
    }
    Ok(y)
}

/// Alamouti combining of one pair of received elements `(r0, r1)` sent by ports with channels
/// `ha`, `hb` (taken constant over the pair): returns `(|ha|^2 + |hb|^2) / sqrt2 * (x0, x1)`
/// plus noise, i.e. estimates already weighted by the channel power (soft-bit scaling for the
/// Viterbi decoder).
fn alamouti(r0: Complex32, r1: Complex32, ha: Complex32, hb: Complex32) -> (Complex32, Complex32) {
    // r0 = (ha x0 - hb x1*)/sqrt2, r1 = (ha x1 + hb x0*)/sqrt2.
    let x0 = ha.conj() * r0 + hb * r1.conj();
    let x1 = ha.conj() * r1 - hb * r0.conj();
    (x0, x1)
}

/// Combines received elements `r` with per-port channel estimates `h[p][i]` (one per element)
/// into channel-weighted estimates of `d(i)` (a positive multiple of `d(i)` plus noise).
pub fn combine(
    r: &[Complex32],
    h: &[Vec<Complex32>],
    n_ports: usize,
) -> Result<Vec<Complex32>, LteError> {
    check(n_ports, r.len())?;
    if h.len() < n_ports || h.iter().take(n_ports).any(|hp| hp.len() != r.len()) {
        return Err(LteError::BadLength {
            field: "h",
            got: h.len(),
            expected: n_ports,
        });
    }
    let mean = |p: usize, i: usize| (h[p][i] + h[p][i + 1]) * 0.5;
    let mut out = vec![ZERO; r.len()];
    match n_ports {
        1 => {
            for i in 0..r.len() {
                out[i] = h[0][i].conj() * r[i];
            }
        }
        2 => {
            for i in (0..r.len()).step_by(2) {
                let (x0, x1) = alamouti(r[i], r[i + 1], mean(0, i), mean(1, i));
                out[i] = x0;
                out[i + 1] = x1;
            }
        }
        _ => {
            for i in (0..r.len()).step_by(4) {
                let (x0, x1) = alamouti(r[i], r[i + 1], mean(0, i), mean(2, i));
                let (x2, x3) = alamouti(r[i + 2], r[i + 3], mean(1, i + 2), mean(3, i + 2));
                out[i..i + 4].copy_from_slice(&[x0, x1, x2, x3]);
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)] // index loops mirror the standard's formulas
mod tests {
    use super::*;

    fn symbols(n: usize) -> Vec<Complex32> {
        (0..n)
            .map(|i| {
                let a = std::f32::consts::FRAC_1_SQRT_2;
                Complex32::new(
                    if i % 3 == 0 { a } else { -a },
                    if i % 5 < 2 { a } else { -a },
                )
            })
            .collect()
    }

    #[test]
    fn two_port_code_matches_6_3_4_3() {
        let d = symbols(4);
        let y = precode(&d, 2).unwrap();
        let a = std::f32::consts::FRAC_1_SQRT_2;
        assert_eq!(y[0][0], d[0] * a);
        assert_eq!(y[1][0], -d[1].conj() * a);
        assert_eq!(y[0][1], d[1] * a);
        assert_eq!(y[1][1], d[0].conj() * a);
        // Equal power per port and per element pair: total transmit power equals |d|^2.
        let p: f32 = y.iter().flatten().map(|v| v.norm_sqr()).sum();
        let q: f32 = d.iter().map(|v| v.norm_sqr()).sum();
        assert!((p - q).abs() < 1e-5);
    }

    #[test]
    fn four_port_code_uses_two_ports_per_element() {
        let d = symbols(8);
        let y = precode(&d, 4).unwrap();
        for i in 0..8 {
            let active: Vec<usize> = (0..4).filter(|&p| y[p][i].norm() > 0.0).collect();
            assert_eq!(
                active,
                if i % 4 < 2 { vec![0, 2] } else { vec![1, 3] },
                "element {i}"
            );
        }
        assert_eq!(y[3][3], d[2].conj() * std::f32::consts::FRAC_1_SQRT_2);
        assert!(precode(&d[..6], 4).is_err());
        assert!(precode(&d, 3).is_err());
    }

    #[test]
    fn combining_inverts_any_flat_channels() {
        for n_ports in [1usize, 2, 4] {
            let d = symbols(16);
            let y = precode(&d, n_ports).unwrap();
            let hs = [
                Complex32::new(0.3, -0.8),
                Complex32::new(-0.5, 0.2),
                Complex32::new(0.9, 0.4),
                Complex32::new(0.1, 0.7),
            ];
            let r: Vec<Complex32> = (0..16)
                .map(|i| (0..n_ports).map(|p| hs[p] * y[p][i]).sum())
                .collect();
            let h: Vec<Vec<Complex32>> = (0..n_ports).map(|p| vec![hs[p]; 16]).collect();
            let x = combine(&r, &h, n_ports).unwrap();
            for i in 0..16 {
                // x = g d with a real positive gain g.
                let g = x[i] / d[i];
                assert!(
                    g.re > 0.0 && g.im.abs() < 1e-4 * g.re,
                    "ports {n_ports} i {i} g {g}"
                );
            }
        }
    }
}
