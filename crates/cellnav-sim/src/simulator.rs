//! The measurement-level simulator: an iterator of [`Epoch`]s.
//!
//! Epochs are at `t_k = k T`, `T = 1 / measurement_rate_hz` rounded to whole nanoseconds,
//! for every `k >= 0` with `t_k < duration_s` (the start is included, the end excluded; at
//! least one epoch). Between epochs every clock steps by exactly `T` (chapter eq. 2) and
//! every sector discrepancy by eq. (46). At each epoch, for every vehicle and transmitter,
//! the link budget ([`crate::link`]) gives C/N0 (with
//! [`PropagationConfig::lte_co_channel_interference`], LTE links against thermal noise plus
//! the other eNodeBs of their carrier); links at or above the system's threshold
//! give a pseudorange (chapter eq. 3) with the DLL noise of eq. (17) / (41) and the
//! multipath of [`crate::impairments`]. Mappers (and navigators given
//! `gnss_available_until_s`) get a noisy GNSS fix at the GNSS epochs: `k = 0` and every
//! epoch that starts a new GNSS period.
//!
//! Random streams ([`crate::rng`]), keyed so that adding a vehicle or a site changes no other
//! draw: `bts-clock/{site}` (initial bias and drift, then the steps), `sector-bias/{site}/{k}`,
//! `vehicle-clock/{id}`, `gnss/{id}`, `link/{id}/{site}/{k}`. Earth rotation during the
//! flight time (Sagnac, below 1 cm over 5 km) is not modelled.

use cellnav_geo::{EnuFrame, GpsTime, NANOS_PER_SECOND, SPEED_OF_LIGHT_M_S};

pub use build::{
    DEFAULT_BTS_BIAS_HALF_RANGE_S, DEFAULT_BTS_DRIFT_SIGMA, DEFAULT_RX_BIAS_HALF_RANGE_S,
    DEFAULT_RX_DRIFT_SIGMA,
};

use crate::SimError;
use crate::clocks::{ClockProcess, SectorBiasProcess};
use crate::impairments::LinkImpairments;
use crate::link::{
    LinkBudget, RangingModel, azimuth_deg, co_channel_cn0_db_hz, doppler_hz, path_loss_db,
    range_and_rate, sector_gain_db,
};
use crate::measurement::{
    Epoch, GnssFix, Pseudorange, PseudorangeTruth, TransmitterInfo, TransmitterTruth, TxId,
    VehicleEpoch, VehicleTruth, to_array3, to_vector3,
};
use crate::rng::SimRng;
use crate::scenario::{PropagationConfig, Role, Scenario, System};
use crate::trajectory::Trajectory;

#[derive(Debug, Clone)]
struct TxSim {
    site: usize,
    ranging: RangingModel,
    cn0_min_db_hz: f64,
    sector_bias: Option<SectorBiasProcess>,
}

#[derive(Debug, Clone)]
struct VehicleSim {
    id: String,
    role: Role,
    trajectory: Trajectory,
    clock: ClockProcess,
    antenna_gain_db: f64,
    gnss_rng: SimRng,
    gnss_until_s: f64,
    gnss_sigma_m: f64,
    gnss_clock_sigma_m: f64,
    links: Vec<LinkImpairments>,
}

/// A running simulation. Build it with [`Simulator::new`], then iterate.
#[derive(Debug, Clone)]
pub struct Simulator {
    name: String,
    frame: EnuFrame,
    start: GpsTime,
    period_ns: i64,
    gnss_period_ns: i64,
    step_s: f64,
    epoch_count: u64,
    next_index: u64,
    noise_free: bool,
    propagation: PropagationConfig,
    noise_figure_db: f64,
    transmitters: Vec<TransmitterInfo>,
    tx: Vec<TxSim>,
    site_clocks: Vec<ClockProcess>,
    vehicles: Vec<VehicleSim>,
}

impl Simulator {
    /// [`Simulator::new`] with `noise_free` forced on: the same clocks, links and C/N0, but
    /// no measurement noise, multipath or GNSS error.
    pub fn noise_free(scenario: &Scenario) -> Result<Self, SimError> {
        let mut s = Self::new(scenario)?;
        s.noise_free = true;
        Ok(s)
    }

    /// Whether noise, multipath and GNSS errors are zeroed.
    pub fn is_noise_free(&self) -> bool {
        self.noise_free
    }

    /// The scenario's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The ENU frame every position refers to.
    pub fn frame(&self) -> &EnuFrame {
        &self.frame
    }

    /// Every transmitter, in scenario order (sites, then sectors).
    pub fn transmitters(&self) -> &[TransmitterInfo] {
        &self.transmitters
    }

    /// The transmitter `tx`, if the scenario has it.
    pub fn transmitter(&self, tx: &TxId) -> Option<&TransmitterInfo> {
        self.transmitters.iter().find(|t| &t.tx == tx)
    }

    /// Vehicle identifiers and roles, in scenario order.
    pub fn vehicles(&self) -> impl Iterator<Item = (&str, Role)> {
        self.vehicles.iter().map(|v| (v.id.as_str(), v.role))
    }

    /// GPS time of epoch 0.
    pub fn start_time(&self) -> GpsTime {
        self.start
    }

    /// Epoch period (ns).
    pub fn period_ns(&self) -> i64 {
        self.period_ns
    }

    /// Number of epochs of the whole run.
    pub fn epoch_count(&self) -> u64 {
        self.epoch_count
    }

    fn step_processes(&mut self) {
        self.site_clocks.iter_mut().for_each(ClockProcess::step);
        for t in &mut self.tx {
            if let Some(p) = t.sector_bias.as_mut() {
                p.step();
            }
        }
        self.vehicles.iter_mut().for_each(|v| v.clock.step());
    }

    fn transmitter_truth(&self) -> Vec<TransmitterTruth> {
        self.transmitters
            .iter()
            .zip(&self.tx)
            .map(|(info, t)| {
                let site = self
                    .site_clocks
                    .get(t.site)
                    .map(ClockProcess::state)
                    .unwrap_or_default();
                let eps_m = t
                    .sector_bias
                    .as_ref()
                    .map_or(0.0, |p| SPEED_OF_LIGHT_M_S * p.epsilon_s());
                TransmitterTruth {
                    tx: info.tx.clone(),
                    system: info.system,
                    position_m: info.position_m,
                    clock_bias_m: site.bias_m + eps_m,
                    clock_drift_mps: site.drift_mps,
                    sector_bias_m: eps_m,
                }
            })
            .collect()
    }

    fn vehicle_epoch(
        &mut self,
        vi: usize,
        t_s: f64,
        gnss_epoch: bool,
        txs: &[TransmitterTruth],
    ) -> Option<VehicleEpoch> {
        let noise_free = self.noise_free;
        let (step_s, noise_figure_db, prop) = (self.step_s, self.noise_figure_db, self.propagation);
        let infos = &self.transmitters;
        let tx_models = &self.tx;
        let v = self.vehicles.get_mut(vi)?;
        let state = v.trajectory.state(t_s);
        let clock = v.clock.state();
        let truth = VehicleTruth {
            position_m: to_array3(&state.position_m),
            velocity_mps: to_array3(&state.velocity_mps),
            clock_bias_m: clock.bias_m,
            clock_drift_mps: clock.drift_mps,
        };
        let gnss = if gnss_epoch {
            let n: [f64; 4] = std::array::from_fn(|_| v.gnss_rng.standard_normal());
            let k = if noise_free { 0.0 } else { 1.0 };
            let p = truth.position_m;
            (t_s < v.gnss_until_s).then(|| GnssFix {
                position_m: std::array::from_fn(|i| p[i] + k * v.gnss_sigma_m * n[i]),
                position_sigma_m: v.gnss_sigma_m,
                clock_bias_m: truth.clock_bias_m + k * v.gnss_clock_sigma_m * n[3],
                clock_sigma_m: v.gnss_clock_sigma_m,
            })
        } else {
            None
        };

        // First every link's budget against thermal noise, then (with
        // `lte_co_channel_interference`) the other eNodeBs of each LTE carrier as noise.
        let links: Vec<_> = infos
            .iter()
            .zip(&mut v.links)
            .map(|(info, link)| {
                let imp = link.sample(&state.position_m, step_s);
                let tx_pos = to_vector3(&info.position_m);
                let (range_m, rate_mps) =
                    range_and_rate(&state.position_m, &state.velocity_mps, &tx_pos);
                let gain = match (info.azimuth_deg, info.beamwidth_deg) {
                    (Some(az), Some(bw)) => {
                        sector_gain_db(azimuth_deg(&tx_pos, &state.position_m), az, bw)
                    }
                    _ => 0.0,
                };
                let cn0_db_hz = LinkBudget {
                    tx_power_dbm: info.tx_power_dbm,
                    sector_gain_db: gain,
                    rx_gain_db: v.antenna_gain_db,
                    path_loss_db: path_loss_db(range_m, info.carrier_hz, prop.exponent),
                    excess_loss_db: prop.excess_loss_db,
                    shadowing_db: imp.shadowing_db,
                    noise_figure_db,
                }
                .cn0_db_hz();
                (imp, range_m, rate_mps, cn0_db_hz)
            })
            .collect();
        let mut pseudoranges = Vec::new();
        for (i, (((info, model), &(imp, range_m, rate_mps, thermal_db_hz)), tx)) in
            infos.iter().zip(tx_models).zip(&links).zip(txs).enumerate()
        {
            let cn0_db_hz = if prop.lte_co_channel_interference && info.system == System::Lte {
                let others = infos
                    .iter()
                    .zip(&links)
                    .enumerate()
                    .filter(|&(j, (o, _))| {
                        j != i
                            && o.system == System::Lte
                            && (o.carrier_hz - info.carrier_hz).abs() < 1.0
                    })
                    .map(|(_, (_, l))| l.3);
                co_channel_cn0_db_hz(thermal_db_hz, others)
            } else {
                thermal_db_hz
            };
            // NaN C/N0 fails the comparison and drops the link too.
            if cn0_db_hz.is_nan() || cn0_db_hz < model.cn0_min_db_hz {
                continue;
            }
            let Some(sigma_m) = model.ranging.sigma_m(cn0_db_hz) else {
                continue;
            };
            let (noise_m, multipath_m) = if noise_free {
                (0.0, 0.0)
            } else {
                (sigma_m * imp.noise_unit, imp.multipath_m)
            };
            let truth = PseudorangeTruth {
                range_m,
                rx_clock_bias_m: clock.bias_m,
                tx_clock_bias_m: tx.clock_bias_m,
                noise_m,
                multipath_m,
            };
            pseudoranges.push(Pseudorange {
                tx: info.tx.clone(),
                system: info.system,
                pseudorange_m: truth.pseudorange_m(),
                sigma_m,
                cn0_db_hz,
                doppler_hz: doppler_hz(
                    rate_mps,
                    clock.drift_mps,
                    tx.clock_drift_mps,
                    info.carrier_hz,
                ),
                truth,
            });
        }
        Some(VehicleEpoch {
            vehicle: v.id.clone(),
            role: v.role,
            truth,
            gnss,
            pseudoranges,
        })
    }
}

impl Iterator for Simulator {
    type Item = Epoch;

    fn next(&mut self) -> Option<Epoch> {
        if self.next_index >= self.epoch_count {
            return None;
        }
        let k = self.next_index;
        if k > 0 {
            self.step_processes();
        }
        let t_ns = i64::try_from(k).ok()?.checked_mul(self.period_ns)?;
        let t_s = t_ns as f64 / NANOS_PER_SECOND as f64;
        let gp = self.gnss_period_ns.max(1);
        let gnss_epoch = k == 0 || t_ns / gp != (t_ns - self.period_ns) / gp;
        let transmitters = self.transmitter_truth();
        let vehicles = (0..self.vehicles.len())
            .filter_map(|i| self.vehicle_epoch(i, t_s, gnss_epoch, &transmitters))
            .collect();
        self.next_index += 1;
        Some(Epoch {
            index: k,
            time: self.start + t_ns,
            t_s,
            vehicles,
            transmitters,
        })
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let left =
            usize::try_from(self.epoch_count.saturating_sub(self.next_index)).unwrap_or(usize::MAX);
        (left, Some(left))
    }
}

mod build;
#[cfg(test)]
mod tests;
