//! The acquisition batch of [`super::BtsPositionMapper`]: a weighted Gauss-Newton fit of the
//! BTS position and of its clock over a sliding window, the clock a chain of bins joined by
//! the clock model of chapter Section 3.
//!
//! Unknowns `x = [r_s (d), b_0, d_0, ..., b_{K-1}, d_{K-1}]`: the position and, for each bin
//! `k` starting at `t_k = t_first + k T`, the clock `[c dt_s, c dt_s_dot]` at `t_k`. An
//! observation at `t` in bin `k` predicts `y = ||r_r - r_s|| - (b_k + d_k (t - t_k))`;
//! consecutive bins are tied by `x_{k+1} = F(T) x_k + w`, `w ~ N(0, Q_clk(T))` (eq. (5) and
//! (7) of Section 3), and a coarse prior adds `r_s ~ N(r_prior, sigma^2 I)`. The cost is
//! minimised by damped Gauss-Newton from several starts. Within a 60 s bin an OCXO departs
//! from a straight line by `c sqrt(S_ddt T^3 / 3)`, 0.07 m for chapter Table 2 row 1, so the
//! window can hold tens of minutes of driving, which is what the geometry of moving mappers
//! needs (a 2-minute window with one linear clock never determined a BTS several km away).

use cellnav_geo::GpsTime;
use nalgebra::{DMatrix, DVector, Matrix2, Vector3};
use serde::{Deserialize, Serialize};

use super::{Ekf, PositionMapperConfig, PositionPrior, observable_y};
use crate::clock::ClockModel;
use crate::error::EstimationError;
use crate::linalg::spd_inverse;
use crate::mapper::MapperObservation;
use crate::stats::chi2_quantile;

/// One buffered observation: `obs` with its marginal noise variance, and the factor
/// (`>= 1`) the fit's weight divides it by for the errors it shares with its neighbours in
/// time (`error_correlation_s`). Gates and the chi-square test use the marginal variance, the
/// weights the inflated one.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub(super) struct Sample {
    pub time: GpsTime,
    pub obs: MapperObservation,
    pub inflation: f64,
}

/// Added to the diagonal of the bin-to-bin clock noise (m^2, (m/s)^2) so a noiseless clock
/// model (`h0 = h_-2 = 0`) keeps the normal matrix invertible.
const Q_FLOOR: [f64; 2] = [1e-6, 1e-10];

/// The clock bins of one window.
#[derive(Debug, Clone, Copy)]
struct Layout {
    d: usize,
    t0: GpsTime,
    bin_ns: i64,
    bins: usize,
}

impl Layout {
    fn new(config: &PositionMapperConfig, data: &[Sample]) -> Self {
        let t0 = data.first().map(|s| s.time).unwrap_or(GpsTime(0));
        let t1 = data.last().map(|s| s.time).unwrap_or(t0);
        let bin_ns = ((config.clock_bin_s * 1e9) as i64).max(1);
        let bins = ((t1.0 - t0.0).max(0) / bin_ns) as usize + 1;
        Self {
            d: config.dims(),
            t0,
            bin_ns,
            bins,
        }
    }

    fn n(&self) -> usize {
        self.d + 2 * self.bins
    }

    fn bin(&self, t: GpsTime) -> usize {
        (((t.0 - self.t0.0).max(0) / self.bin_ns) as usize).min(self.bins - 1)
    }

    fn bin_start(&self, k: usize) -> GpsTime {
        GpsTime(self.t0.0 + k as i64 * self.bin_ns)
    }

    fn bin_s(&self) -> f64 {
        self.bin_ns as f64 * 1e-9
    }
}

/// A fitted window.
#[derive(Debug, Clone)]
pub(super) struct Fit {
    layout: Layout,
    /// The solution.
    pub x: DVector<f64>,
    /// Data and clock-chain cost (the prior's terms excluded), with the fit's weights.
    pub cost: f64,
    /// The data's squared residuals normalised by their marginal variances.
    pub marginal_cost: f64,
    /// Inverse of the full normal matrix (prior included).
    pub cov: DMatrix<f64>,
    /// Inverse of the normal matrix without the position prior, when it is invertible.
    pub data_cov: Option<DMatrix<f64>>,
}

fn clock_weight(model: &ClockModel, t_s: f64) -> Matrix2<f64> {
    let mut q = model.q_range(t_s);
    q[(0, 0)] += Q_FLOOR[0];
    q[(1, 1)] += Q_FLOOR[1];
    q.try_inverse().unwrap_or_else(Matrix2::zeros)
}

struct Normal {
    n: DMatrix<f64>,
    g: DVector<f64>,
    data_cost: f64,
    marginal_cost: f64,
    prior_cost: f64,
}

/// The normal equations at `x` (`prior` adds the position prior's terms).
fn normal(
    config: &PositionMapperConfig,
    data: &[Sample],
    layout: &Layout,
    x: &DVector<f64>,
    with_prior: bool,
) -> Result<Normal, EstimationError> {
    let d = layout.d;
    let n = layout.n();
    let mut nm = DMatrix::zeros(n, n);
    let mut g = DVector::zeros(n);
    let mut data_cost = 0.0;
    let mut marginal_cost = 0.0;
    let r_s = config.position(x);
    let mut idx = [0usize; 5];
    let mut j = [0.0f64; 5];
    for sample in data {
        let (t, obs) = (&sample.time, &sample.obs);
        let y = observable_y(obs)?;
        let k = layout.bin(*t);
        let dt = (t.0 - layout.bin_start(k).0) as f64 * 1e-9;
        let los = obs.mapper_position_m - r_s;
        let range = los.norm().max(1e-3);
        let (cb, cd) = (d + 2 * k, d + 2 * k + 1);
        let res = y - (range - x[cb] - x[cd] * dt);
        let w = 1.0 / (obs.noise_variance_m2 * sample.inflation);
        marginal_cost += res * res / obs.noise_variance_m2;
        for a in 0..d {
            idx[a] = a;
            j[a] = -los[a] / range;
        }
        idx[d] = cb;
        j[d] = -1.0;
        idx[d + 1] = cd;
        j[d + 1] = -dt;
        let m = d + 2;
        for a in 0..m {
            g[idx[a]] += j[a] * w * res;
            for b in 0..m {
                nm[(idx[a], idx[b])] += j[a] * w * j[b];
            }
        }
        data_cost += w * res * res;
    }
    // The clock chain: e = x_{k+1} - F x_k, weight Q^-1.
    let t = layout.bin_s();
    let f = ClockModel::f(t);
    let wq = clock_weight(&config.clock, t);
    let ftw = f.transpose() * wq;
    let ftwf = ftw * f;
    for k in 0..layout.bins.saturating_sub(1) {
        let (a, b) = (d + 2 * k, d + 2 * k + 2);
        let xk = nalgebra::Vector2::new(x[a], x[a + 1]);
        let xk1 = nalgebra::Vector2::new(x[b], x[b + 1]);
        let e = xk1 - f * xk;
        data_cost += (e.transpose() * wq * e)[(0, 0)];
        let gk = ftw * e;
        let gk1 = -(wq * e);
        for r in 0..2 {
            g[a + r] += gk[r];
            g[b + r] += gk1[r];
            for c in 0..2 {
                nm[(a + r, a + c)] += ftwf[(r, c)];
                nm[(a + r, b + c)] -= ftw[(r, c)];
                nm[(b + r, a + c)] -= (wq * f)[(r, c)];
                nm[(b + r, b + c)] += wq[(r, c)];
            }
        }
    }
    let mut prior_cost = 0.0;
    if with_prior
        && let PositionPrior::Coarse {
            position_m,
            sigma_m,
        } = config.prior
    {
        let w = 1.0 / (sigma_m * sigma_m);
        for a in 0..d.min(2) {
            let res = position_m[a] - x[a];
            g[a] += w * res;
            nm[(a, a)] += w;
            prior_cost += w * res * res;
        }
    }
    Ok(Normal {
        n: nm,
        g,
        data_cost,
        marginal_cost,
        prior_cost,
    })
}

fn gauss_newton(
    config: &PositionMapperConfig,
    data: &[Sample],
    layout: &Layout,
    mut x: DVector<f64>,
) -> Result<Fit, EstimationError> {
    const WHAT: &str = "BTS mapping normal matrix (geometry or clock ambiguity)";
    let mut ne = normal(config, data, layout, &x, true)?;
    for iteration in 0..60 {
        let cov = spd_inverse(&ne.n, WHAT)?;
        let dx = &cov * &ne.g;
        if x.iter().chain(dx.iter()).any(|v| !v.is_finite()) || dx.norm() > 1e7 {
            return Err(EstimationError::Diverged {
                what: "BTS mapping batch",
                iteration,
                step_m: dx.norm(),
            });
        }
        // Damped: halve a step that raises the cost (far starts overshoot).
        let before = ne.data_cost + ne.prior_cost;
        let mut step = 1.0;
        let (x_new, ne_new) = loop {
            let cand = &x + &dx * step;
            let cand_ne = normal(config, data, layout, &cand, true)?;
            if cand_ne.data_cost + cand_ne.prior_cost <= before * (1.0 + 1e-12) {
                break (cand, cand_ne);
            }
            if step < 1e-3 {
                // No descent along the Gauss-Newton direction: converged if the full step is
                // negligible (rounding at the minimum), else not a minimum at all.
                if dx.norm() < 1e-3 {
                    break (x.clone(), ne);
                }
                return Err(EstimationError::NotConverged {
                    what: "BTS mapping batch (no descent)",
                    iterations: iteration + 1,
                    last_step_m: dx.norm(),
                });
            }
            step *= 0.5;
        };
        let moved = (&x_new - &x).norm();
        x = x_new;
        ne = ne_new;
        if moved < 1e-4 {
            let cov = spd_inverse(&ne.n, WHAT)?;
            let data_cov = if matches!(config.prior, PositionPrior::Coarse { .. }) {
                let nd = normal(config, data, layout, &x, false)?;
                spd_inverse(&nd.n, WHAT).ok()
            } else {
                Some(cov.clone())
            };
            return Ok(Fit {
                layout: *layout,
                x,
                cost: ne.data_cost,
                marginal_cost: ne.marginal_cost,
                cov,
                data_cov,
            });
        }
    }
    Err(EstimationError::NotConverged {
        what: "BTS mapping batch",
        iterations: 60,
        last_step_m: f64::NAN,
    })
}

/// The starts of the multi-start fit: the prior, the previous fit, and a ring around the
/// mappers (not their centroid, where the spurious fits of `min_mapper_distance_m` live).
fn starts(
    config: &PositionMapperConfig,
    data: &[Sample],
    warm: Option<Vector3<f64>>,
) -> Vec<Vector3<f64>> {
    let centroid = data
        .iter()
        .fold(Vector3::zeros(), |a, s| a + s.obs.mapper_position_m)
        / data.len().max(1) as f64;
    let spread = data
        .iter()
        .map(|s| (s.obs.mapper_position_m - centroid).norm())
        .fold(0.0, f64::max);
    let mut out = Vec::with_capacity(10);
    if let PositionPrior::Coarse { position_m, .. } = config.prior {
        out.push(position_m);
    }
    out.extend(warm);
    let radius = spread + 1000.0;
    for k in 0..8 {
        let a = k as f64 * std::f64::consts::FRAC_PI_4;
        out.push(centroid + Vector3::new(radius * a.cos(), radius * a.sin(), 0.0));
    }
    out
}

fn best_of(
    config: &PositionMapperConfig,
    data: &[Sample],
    starts: &[Vector3<f64>],
) -> Result<Fit, EstimationError> {
    let layout = Layout::new(config, data);
    let mut best: Option<(f64, Fit)> = None;
    let mut last_err = EstimationError::Unobservable {
        what: "no start converged".into(),
    };
    for start in starts {
        let mut x = DVector::zeros(layout.n());
        for k in 0..layout.d {
            x[k] = start[k];
        }
        match gauss_newton(config, data, &layout, x) {
            Ok(fit) => {
                let total = fit.cost + prior_cost(config, &fit.x);
                if best.as_ref().is_none_or(|(c, _)| total < *c) {
                    best = Some((total, fit));
                }
            }
            Err(e) => last_err = e,
        }
    }
    best.map(|(_, f)| f).ok_or(last_err)
}

fn prior_cost(config: &PositionMapperConfig, x: &DVector<f64>) -> f64 {
    match config.prior {
        PositionPrior::Coarse {
            position_m,
            sigma_m,
        } => {
            (0..config.dims().min(2))
                .map(|a| (position_m[a] - x[a]).powi(2))
                .sum::<f64>()
                / (sigma_m * sigma_m)
        }
        PositionPrior::None => 0.0,
    }
}

/// The squared residual of one observation under `fit`, normalised by its marginal variance.
fn residual2(config: &PositionMapperConfig, fit: &Fit, sample: &Sample) -> f64 {
    let (t, o) = (sample.time, &sample.obs);
    let l = &fit.layout;
    let k = l.bin(t);
    let dt = (t.0 - l.bin_start(k).0) as f64 * 1e-9;
    let (cb, cd) = (l.d + 2 * k, l.d + 2 * k + 1);
    let range = (o.mapper_position_m - config.position(&fit.x)).norm();
    let res = o.pseudorange_m - o.mapper_clock_bias_m - (range - fit.x[cb] - fit.x[cd] * dt);
    res * res / o.noise_variance_m2
}

/// Largest angle (deg) between two bearings from `bts` to the mapper positions of `data`:
/// 360 minus the largest gap between consecutive bearings.
pub(super) fn bearing_spread_deg(bts: &Vector3<f64>, data: &[Sample]) -> f64 {
    let mut b: Vec<f64> = data
        .iter()
        .map(|s| {
            let v = s.obs.mapper_position_m - bts;
            v.y.atan2(v.x).to_degrees()
        })
        .collect();
    if b.len() < 2 {
        return 0.0;
    }
    b.sort_by(f64::total_cmp);
    let mut gap = 360.0 - (b[b.len() - 1] - b[0]);
    for w in b.windows(2) {
        gap = gap.max(w[1] - w[0]);
    }
    360.0 - gap
}

fn worst_sigma(cov: &DMatrix<f64>, d: usize) -> f64 {
    cov.view((0, 0), (d, d))
        .into_owned()
        .symmetric_eigenvalues()
        .max()
        .max(0.0)
        .sqrt()
}

/// Why a batch was refused, with the position it fitted when it got that far.
pub(super) type Refusal = (EstimationError, Option<Vector3<f64>>);

/// The batch of the buffered window: the fit, its outlier refit, and the checks a position
/// must pass before it is published. On success the EKF seed at the window's last epoch
/// (position, last bin's clock moved to that epoch) and the fitted position.
pub(super) fn batch_fit(
    config: &PositionMapperConfig,
    data: &[Sample],
    warm: Option<Vector3<f64>>,
) -> Result<(Ekf, usize), Refusal> {
    let d = config.dims();
    // Correlated observations: the window holds `sum 1 / inflation` independent ones, and
    // fewer than `min_effective_observations` cannot vouch for a fit (a chi-square test on
    // 30 observations that are 3 independent ones passes wrong minima).
    let effective: f64 = data.iter().map(|s| 1.0 / s.inflation).sum();
    if effective < config.min_effective_observations {
        return Err((
            EstimationError::Unobservable {
                what: format!(
                    "{effective:.1} independent observations in the window (< {})",
                    config.min_effective_observations
                ),
            },
            None,
        ));
    }
    let first = best_of(config, data, &starts(config, data, warm)).map_err(|e| (e, None))?;
    let fitted = config.position(&first.x);
    // Drop the observations whose squared normalised residual exceeds the gate (multipath,
    // NLOS) and fit again, once, from the first solution.
    let kept: Vec<Sample> = data
        .iter()
        .filter(|s| residual2(config, &first, s) <= config.outlier_gate)
        .copied()
        .collect();
    let outliers = data.len() - kept.len();
    let (fit, used, rejected) = if outliers == 0 || kept.len() < config.min_observations {
        (first, data, 0)
    } else {
        match best_of(config, &kept, &[fitted]) {
            Ok(f) => (f, &kept[..], outliers),
            Err(e) => return Err((e, Some(fitted))),
        }
    };
    let position = config.position(&fit.x);
    let fail = |what: String| {
        Err((
            EstimationError::Unobservable { what },
            Some(config.position(&fit.x)),
        ))
    };
    // The fit must explain the data: the residuals normalised by their marginal variances
    // sum to about chi-square with (observations - position - 2) dof (the clock chain adds
    // as many terms as unknowns beyond one bin); correlation in time changes the spread of
    // that sum, not its mean. A larger one is a wrong minimum or unmodelled errors
    // (multipath), and its covariance would be over-confident.
    let l = &fit.layout;
    let dof = used.len().saturating_sub(d + 2);
    if dof > 0 && fit.marginal_cost > chi2_quantile(0.999, dof as f64) {
        return fail(format!(
            "the best fit does not explain the data (normalised residuals {:.0} for {dof} dof)",
            fit.marginal_cost
        ));
    }
    let closest = used
        .iter()
        .map(|s| (s.obs.mapper_position_m - position).norm())
        .fold(f64::INFINITY, f64::min);
    if closest < config.min_mapper_distance_m {
        return fail(format!(
            "best fit lies {closest:.1} m from a mapper position (< {} m): the mappers' \
             geometry does not determine the BTS",
            config.min_mapper_distance_m
        ));
    }
    let spread = bearing_spread_deg(&position, used);
    if spread < config.min_bearing_spread_deg {
        return fail(format!(
            "the mappers span {spread:.1} deg as seen from the fit (< {} deg)",
            config.min_bearing_spread_deg
        ));
    }
    // Observability from the data alone: the prior may make the posterior small, but a
    // position is published only where the pseudoranges determine it.
    let data_sigma = fit
        .data_cov
        .as_ref()
        .map_or(f64::INFINITY, |c| worst_sigma(c, d));
    if data_sigma > config.max_position_sigma_m {
        return fail(format!(
            "position sigma from the data {data_sigma:.1} m from {} observations exceeds {} m",
            used.len(),
            config.max_position_sigma_m
        ));
    }
    // The EKF seed: position and the last bin's clock, with their joint covariance, moved
    // from the bin start to the last epoch with F and Q_clk.
    let k = l.bins - 1;
    let sel: Vec<usize> = (0..d).chain([d + 2 * k, d + 2 * k + 1]).collect();
    let m = d + 2;
    let mut x = DVector::zeros(m);
    let mut p = DMatrix::zeros(m, m);
    for (a, &ia) in sel.iter().enumerate() {
        x[a] = fit.x[ia];
        for (b, &ib) in sel.iter().enumerate() {
            p[(a, b)] = fit.cov[(ia, ib)];
        }
    }
    let t_last = used.last().map(|s| s.time).unwrap_or(l.t0);
    let dt = (t_last.0 - l.bin_start(k).0) as f64 * 1e-9;
    let mut phi = DMatrix::identity(m, m);
    phi[(d, d + 1)] = dt;
    let q = config.clock.q_range(dt);
    let x = &phi * x;
    let mut p = &phi * p * phi.transpose();
    for a in 0..2 {
        for b in 0..2 {
            p[(d + a, d + b)] += q[(a, b)];
        }
    }
    crate::linalg::symmetrize(&mut p);
    Ok((
        Ekf {
            time: t_last,
            x,
            P: p,
        },
        rejected,
    ))
}
