//! The truth both simulation levels share: geometry, clocks and C/N0 of every link of one
//! receiving vehicle at any instant.
//!
//! The clock realisations are the measurement-level simulator's own: a
//! [`Simulator::noise_free`] of the same scenario (same seed, hence the same keyed streams
//! `bts-clock/{site}`, `sector-bias/{tx}`, `vehicle-clock/{id}`, `link/{id}/{tx}`) is stepped
//! alongside the signal, and its epochs give the clock states `[c dt, c dt_dot]` and the link
//! C/N0 at `t_k = k T`. Two changes to the copy of the scenario change no draw: the duration is
//! one period longer (so the last interval has an end), and the C/N0 thresholds are lowered to
//! [`LINK_CN0_FLOOR_DB_HZ`] (every link draws the same words whether tracked or not,
//! [`crate::impairments`]), so weak links still report their C/N0.
//!
//! Between epochs:
//! - position and velocity come exactly from the trajectory at `t`;
//! - each clock bias is the cubic Hermite interpolant of its bias and drift at `t_k` and
//!   `t_(k+1)` (de Boor, *A Practical Guide to Splines*, 2001, Ch. IV): it passes through both
//!   states with the drifts as slopes, so bias and drift are continuous, and equals the
//!   simulator's state exactly at every epoch;
//! - C/N0 is linear in dB.
//!
//! The pseudorange is chapter eq. (3) without noise or multipath, `rho = ||r_r - r_s|| +
//! c dt_r - c dt_s`, summed in [`crate::PseudorangeTruth::noiseless_m`]'s order, so at an epoch
//! it is bit-identical to the measurement-level simulator's noise-free pseudorange.

use cellnav_geo::SPEED_OF_LIGHT_M_S;
use nalgebra::Vector3;

use crate::clocks::ClockState;
use crate::link::range_and_rate;
use crate::measurement::{Epoch, to_vector3};
use crate::scenario::Scenario;
use crate::simulator::Simulator;
use crate::trajectory::Trajectory;
use crate::{SimError, System};

/// C/N0 threshold (dB-Hz) given to the truth copy of the simulator, the lowest the scenario
/// validation accepts: links weaker than this are synthesised with zero amplitude.
pub const LINK_CN0_FLOOR_DB_HZ: f64 = -50.0;

/// One link's true state at an instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkState {
    /// Geometric range (m).
    pub range_m: f64,
    /// Its rate (m/s).
    pub range_rate_mps: f64,
    /// `c dt_r` (m).
    pub rx_clock_bias_m: f64,
    /// `c dt_r_dot` (m/s).
    pub rx_clock_drift_mps: f64,
    /// `c dt_s` of the transmitter (m).
    pub tx_clock_bias_m: f64,
    /// `c dt_s_dot` (m/s).
    pub tx_clock_drift_mps: f64,
    /// Link C/N0 (dB-Hz); `-inf` when even the floor threshold drops the link.
    pub cn0_db_hz: f64,
}

impl LinkState {
    /// Chapter eq. (3) without noise and multipath (m), summed as
    /// [`crate::PseudorangeTruth::noiseless_m`] sums it.
    pub fn pseudorange_m(&self) -> f64 {
        self.range_m + self.rx_clock_bias_m - self.tx_clock_bias_m
    }

    /// `d rho / dt` (m/s).
    pub fn pseudorange_rate_mps(&self) -> f64 {
        self.range_rate_mps + self.rx_clock_drift_mps - self.tx_clock_drift_mps
    }

    /// Signal delay `rho / c` (s).
    pub fn delay_s(&self) -> f64 {
        self.pseudorange_m() / SPEED_OF_LIGHT_M_S
    }
}

#[derive(Debug, Clone)]
struct EpochTruth {
    t_s: f64,
    rx: ClockState,
    tx: Vec<ClockState>,
    cn0_db_hz: Vec<Option<f64>>,
}

/// Cubic Hermite bias and its derivative at `s = (t - t0) / h`.
fn hermite(a: ClockState, b: ClockState, s: f64, h: f64) -> ClockState {
    let (s2, s3) = (s * s, s * s * s);
    let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
    let h10 = s3 - 2.0 * s2 + s;
    let h01 = -2.0 * s3 + 3.0 * s2;
    let h11 = s3 - s2;
    let bias_m = h00 * a.bias_m + h10 * h * a.drift_mps + h01 * b.bias_m + h11 * h * b.drift_mps;
    let drift_mps = (6.0 * s2 - 6.0 * s) * (a.bias_m - b.bias_m) / h
        + (3.0 * s2 - 4.0 * s + 1.0) * a.drift_mps
        + (3.0 * s2 - 2.0 * s) * b.drift_mps;
    ClockState { bias_m, drift_mps }
}

/// The truth of one vehicle's links to a set of transmitters.
#[derive(Debug, Clone)]
pub(crate) struct TruthModel {
    sim: Simulator,
    vehicle: String,
    trajectory: Trajectory,
    /// Indices into `Simulator::transmitters`.
    tx_index: Vec<usize>,
    tx_position_m: Vec<Vector3<f64>>,
    period_s: f64,
    /// Consecutive epochs, `window[0]` has index `first`.
    window: Vec<EpochTruth>,
    first: u64,
}

/// Epochs kept behind the one in use (blocks may look a few microseconds back).
const KEEP_BEHIND: u64 = 2;

impl TruthModel {
    /// The truth of vehicle `vehicle` towards the transmitters `tx_index` of the simulator.
    pub(crate) fn new(
        scenario: &Scenario,
        vehicle: &str,
        tx_index: Vec<usize>,
    ) -> Result<Self, SimError> {
        let mut copy = scenario.clone();
        let period_s = 1.0 / scenario.measurement_rate_hz;
        copy.duration_s = scenario.duration_s + 2.0 * period_s;
        copy.receiver.cdma.cn0_min_db_hz = LINK_CN0_FLOOR_DB_HZ;
        copy.receiver.lte.cn0_min_db_hz = LINK_CN0_FLOOR_DB_HZ;
        // The synthesis scales every link to its C/N0 against thermal noise; co-channel
        // interference, where the scenario models it, is then in the samples themselves.
        copy.propagation.lte_co_channel_interference = false;
        let sim = Simulator::noise_free(&copy)?;
        let v = scenario
            .vehicles
            .iter()
            .find(|v| v.id == vehicle)
            .ok_or_else(|| SimError::Invalid {
                file: scenario.label(),
                field: "signal.vehicle".to_owned(),
                reason: format!(
                    "unknown vehicle \"{vehicle}\" (the scenario has {})",
                    scenario
                        .vehicles
                        .iter()
                        .map(|v| format!("\"{}\"", v.id))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            })?;
        let trajectory = Trajectory::new(&v.trajectory)?;
        let tx_position_m = tx_index
            .iter()
            .filter_map(|&i| sim.transmitters().get(i))
            .map(|t| to_vector3(&t.position_m))
            .collect();
        Ok(Self {
            period_s: sim.period_ns() as f64 / 1e9,
            sim,
            vehicle: vehicle.to_owned(),
            trajectory,
            tx_index,
            tx_position_m,
            window: Vec::new(),
            first: 0,
        })
    }

    /// The simulator the truth comes from (its frame, start time and transmitters).
    pub(crate) fn simulator(&self) -> &Simulator {
        &self.sim
    }

    /// Transmitters of `system` in simulator order.
    pub(crate) fn transmitters_of(sim: &Simulator, system: System) -> Vec<usize> {
        sim.transmitters()
            .iter()
            .enumerate()
            .filter(|(_, t)| t.system == system)
            .map(|(i, _)| i)
            .collect()
    }

    fn epoch_truth(&self, e: &Epoch) -> EpochTruth {
        let v = e.vehicle(&self.vehicle);
        let rx = v.map_or_else(ClockState::default, |v| ClockState {
            bias_m: v.truth.clock_bias_m,
            drift_mps: v.truth.clock_drift_mps,
        });
        let infos = self.sim.transmitters();
        let tx = self
            .tx_index
            .iter()
            .map(|&i| {
                e.transmitters
                    .get(i)
                    .map_or_else(ClockState::default, |t| ClockState {
                        bias_m: t.clock_bias_m,
                        drift_mps: t.clock_drift_mps,
                    })
            })
            .collect();
        let cn0_db_hz = self
            .tx_index
            .iter()
            .map(|&i| {
                let id = &infos.get(i)?.tx;
                v?.pseudoranges
                    .iter()
                    .find(|p| &p.tx == id)
                    .map(|p| p.cn0_db_hz)
            })
            .collect();
        EpochTruth {
            t_s: e.t_s,
            rx,
            tx,
            cn0_db_hz,
        }
    }

    /// Makes epochs `k` and `k + 1` available; returns the window position of `k`.
    fn ensure(&mut self, k: u64) -> Option<usize> {
        let k = k.max(self.first);
        while self.first + (self.window.len() as u64) < k + 2 {
            let e = self.sim.next()?;
            let et = self.epoch_truth(&e);
            self.window.push(et);
        }
        let drop = k.saturating_sub(KEEP_BEHIND).saturating_sub(self.first) as usize;
        if drop > 0 {
            self.window.drain(..drop);
            self.first += drop as u64;
        }
        usize::try_from(k - self.first).ok()
    }

    /// The state of link `link` (position in `tx_index`) at `t_s`; `None` past the run.
    pub(crate) fn state(&mut self, t_s: f64, link: usize) -> Option<LinkState> {
        let k = (t_s / self.period_s).floor().max(0.0) as u64;
        let i = self.ensure(k)?;
        let (a, b) = (self.window.get(i)?, self.window.get(i + 1)?);
        let h = b.t_s - a.t_s;
        let s = (t_s - a.t_s) / h;
        let rx = hermite(a.rx, b.rx, s, h);
        let tx = hermite(*a.tx.get(link)?, *b.tx.get(link)?, s, h);
        let cn0_db_hz = match (a.cn0_db_hz.get(link)?, b.cn0_db_hz.get(link)?) {
            (Some(x), Some(y)) => x + s * (y - x),
            (Some(x), None) | (None, Some(x)) => *x,
            (None, None) => f64::NEG_INFINITY,
        };
        let st = self.trajectory.state(t_s);
        let (range_m, range_rate_mps) = range_and_rate(
            &st.position_m,
            &st.velocity_mps,
            self.tx_position_m.get(link)?,
        );
        Some(LinkState {
            range_m,
            range_rate_mps,
            rx_clock_bias_m: rx.bias_m,
            rx_clock_drift_mps: rx.drift_mps,
            tx_clock_bias_m: tx.bias_m,
            tx_clock_drift_mps: tx.drift_mps,
            cn0_db_hz,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hermite_hits_both_ends_with_their_slopes() {
        let a = ClockState {
            bias_m: 10.0,
            drift_mps: 2.0,
        };
        let b = ClockState {
            bias_m: 10.5,
            drift_mps: -1.0,
        };
        let h = 0.1;
        assert_eq!(hermite(a, b, 0.0, h), a);
        let end = hermite(a, b, 1.0, h);
        assert!(
            (end.bias_m - b.bias_m).abs() < 1e-12 && (end.drift_mps - b.drift_mps).abs() < 1e-9
        );
        // The derivative is the slope of the bias (central difference).
        let s = 0.37;
        let d = 1e-6;
        let fd = (hermite(a, b, s + d, h).bias_m - hermite(a, b, s - d, h).bias_m) / (2.0 * d * h);
        assert!((fd - hermite(a, b, s, h).drift_mps).abs() < 1e-6, "{fd}");
        // A linear clock is reproduced exactly.
        let lin = ClockState {
            bias_m: 10.0 + 2.0 * h,
            drift_mps: 2.0,
        };
        assert!((hermite(a, lin, 0.5, h).bias_m - (10.0 + 2.0 * 0.05)).abs() < 1e-12);
    }
}
