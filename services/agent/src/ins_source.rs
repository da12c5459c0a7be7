//! [`InsScenarioSource`]: the vehicle of a cellular-aided INS scenario (`kind = "ins"`,
//! chapter Sections 9.2-9.3) as an agent publishes it: per cellular epoch (the scenario's
//! 5 Hz) the GNSS fix (1 Hz, until the cutoff), the IMU samples since the previous epoch, and
//! the pseudoranges to the towers.
//!
//! Mapping (scenario -> wire):
//! - run 0 of [`cellnav_sim::ins_scenario::generate_run`] without ephemerides (the agent
//!   publishes GNSS *fixes*; the GPS pseudorange simulation serves the offline pipeline);
//! - IMU sample `k` covers `[k dt, (k+1) dt]` and is stamped at its end;
//! - GNSS fix: the true position and velocity plus white noise of `gnss.sigma_m` per axis and
//!   `FIX_VELOCITY_SIGMA_MPS` (a single-frequency receiver's solution), covariance
//!   `gnss.sigma_m^2 I`, clock unknown (variance 1e8 m^2);
//! - towers: `TransmitterId::cdma(carrier_hz, pn_offset)` / `lte(carrier_hz, pci)`; C/N0 is not
//!   simulated at this level (reported as 0), lock time = time since the start.

use anyhow::Context;
use cellnav_proto::SCHEMA_VERSION;
use cellnav_proto::ids::{Role, System, TransmitterId};
use cellnav_proto::messages::{BtsSurvey, ImuSample, PseudorangeMeasurement};
use cellnav_sim::ins_scenario::{InsRunData, ResolvedIns, generate_run};
use cellnav_sim::rng::SimRng;

use crate::source::{AgentEpoch, GnssState, MeasurementSource};

/// GNSS fix velocity noise (m/s): Doppler-derived velocity of an L1 receiver.
pub const FIX_VELOCITY_SIGMA_MPS: f64 = 0.1;

/// One INS scenario's vehicle.
#[derive(Debug)]
pub struct InsScenarioSource {
    scenario: ResolvedIns,
    run: InsRunData,
    txs: Vec<TransmitterId>,
    next: usize,
    next_imu: usize,
    noise: SimRng,
}

/// The wire identity of tower `i`.
fn tower_tx(scenario: &ResolvedIns, i: usize) -> anyhow::Result<TransmitterId> {
    let t = &scenario.scenario.towers[i];
    let carrier = t.carrier_hz.round() as u64;
    Ok(match (t.system, t.pn_offset, t.pci) {
        (cellnav_sim::System::Cdma, Some(pn), _) => TransmitterId::cdma(carrier, pn),
        (cellnav_sim::System::Lte, _, Some(pci)) => TransmitterId::lte(carrier, pci),
        _ => anyhow::bail!("tower {} has no PN offset or PCI", t.id),
    })
}

impl InsScenarioSource {
    /// The scenario's run 0.
    pub fn new(scenario: &ResolvedIns) -> anyhow::Result<Self> {
        let run = generate_run(scenario, &[], None, 0)
            .with_context(|| format!("simulating {}", scenario.scenario.name))?;
        let txs = (0..scenario.scenario.towers.len())
            .map(|i| tower_tx(scenario, i))
            .collect::<anyhow::Result<_>>()?;
        Ok(Self {
            noise: SimRng::for_key(
                scenario.scenario.seed,
                &format!("ins/{}/agent/gnss-fix", scenario.scenario.name),
            ),
            scenario: scenario.clone(),
            run,
            txs,
            next: 0,
            next_imu: 0,
        })
    }

    /// The run the source publishes (truth included), for tests and reports.
    pub fn run(&self) -> &InsRunData {
        &self.run
    }

    fn time_ns(&self, step: usize) -> i64 {
        self.scenario.start.0 + (step as f64 * self.run.dt_s * 1e9).round() as i64
    }
}

/// The towers of an INS scenario as the almanac of surveyed BTS (the positions its filters
/// start from: the truth plus the scenario's survey error, with that sigma).
pub fn ins_almanac(scenario: &ResolvedIns) -> anyhow::Result<Vec<BtsSurvey>> {
    let run = generate_run(scenario, &[], None, 0)?;
    scenario
        .scenario
        .towers
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let p = run.tower_priors[i].position_ecef_m;
            let clock = t.clock.model();
            Ok(BtsSurvey {
                schema_version: SCHEMA_VERSION,
                tx: tower_tx(scenario, i)?,
                position_ecef_m: [p.x, p.y, p.z],
                position_sigma_m: t.prior_position_sigma_m,
                clock_h0: clock.h0,
                clock_h_minus2: clock.h_minus2,
                kind: cellnav_proto::messages::SurveyKind::Survey,
            })
        })
        .collect()
}

impl MeasurementSource for InsScenarioSource {
    fn next_epoch(&mut self) -> Option<AgentEpoch> {
        let (step, meas) = self.run.cellular.get(self.next)?.clone();
        self.next += 1;
        let s = &self.scenario.scenario;
        let t_s = step as f64 * self.run.dt_s;
        let truth = self.run.truth[step];
        let gnss =
            (t_s <= s.gnss_cutoff_s + 1e-9 && step % self.scenario.gnss_every == 0).then(|| {
                let sigma = s.gnss.sigma_m;
                let mut n = |sd: f64| [0; 3].map(|_| self.noise.normal(0.0, sd));
                let (dp, dv) = (n(sigma), n(FIX_VELOCITY_SIGMA_MPS));
                let p = truth.position_ecef_m;
                let v = truth.velocity_ecef_mps;
                let c = sigma * sigma;
                GnssState {
                    position_ecef_m: [p.x + dp[0], p.y + dp[1], p.z + dp[2]],
                    position_cov_m2: [[c, 0.0, 0.0], [0.0, c, 0.0], [0.0, 0.0, c]],
                    clock_bias_m: 0.0,
                    clock_bias_var_m2: 1e8,
                    velocity_ecef_mps: Some([v.x + dv[0], v.y + dv[1], v.z + dv[2]]),
                }
            });
        let imu: Vec<ImuSample> = (self.next_imu..step)
            .map(|k| ImuSample {
                time_ns: self.time_ns(k + 1),
                specific_force_mps2: self.run.imu[k].specific_force_mps2.into(),
                angular_rate_rad_s: self.run.imu[k].angular_rate_rad_s.into(),
            })
            .collect();
        self.next_imu = step;
        let pseudoranges = meas
            .iter()
            .filter_map(|m| {
                let i = s.towers.iter().position(|t| t.id == m.tower_id)?;
                Some(PseudorangeMeasurement {
                    tx: self.txs[i].clone(),
                    pseudorange_m: m.pseudorange_m,
                    sigma_m: m.sigma_m,
                    cn0_db_hz: 0.0,
                    doppler_hz: 0.0,
                    carrier_phase_cycles: None,
                    lock_time_s: t_s,
                })
            })
            .collect();
        Some(AgentEpoch {
            time_ns: self.time_ns(step),
            pseudoranges,
            gnss,
            imu: Some(imu),
        })
    }

    fn period_ns(&self) -> i64 {
        (1e9 / self.scenario.scenario.cellular.rate_hz).round() as i64
    }

    fn role(&self) -> Option<Role> {
        Some(Role::Navigator)
    }

    fn systems(&self) -> Vec<System> {
        let mut v = Vec::new();
        for t in &self.scenario.scenario.towers {
            let s = match t.system {
                cellnav_sim::System::Cdma => System::Cdma,
                cellnav_sim::System::Lte => System::Lte,
            };
            if !v.contains(&s) {
                v.push(s);
            }
        }
        v
    }
}
