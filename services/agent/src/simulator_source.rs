//! [`SimulatorSource`]: one vehicle of a scenario through the measurement-level simulator
//! ([`cellnav_sim::Simulator`]), in the wire's terms.
//!
//! Mapping (simulator -> wire):
//! - transmitter: the simulator's [`cellnav_sim::TransmitterInfo`] of the `TxId` gives
//!   `TransmitterId::cdma(carrier_hz, pn_offset)` or `TransmitterId::lte(carrier_hz, pci)`
//!   (carrier rounded to whole Hz), with `site` = the scenario's site id;
//! - pseudorange, sigma, C/N0 and Doppler unchanged; no carrier phase;
//! - lock time = time since the link was last acquired: since the first epoch of the current
//!   unbroken run of epochs in which the link was above threshold (a link that drops out
//!   and comes back relocks from zero, like a receiver's tracking loops);
//! - GNSS fix: ENU -> ECEF with the scenario frame ([`cellnav_geo::EnuFrame::enu_to_ecef`]);
//!   covariance `R^T diag(sigma^2) R` with `R` the ECEF-to-ENU rotation; clock bias and
//!   variance `clock_sigma^2`.
//!
//! The truth of every epoch produced is kept in a [`TruthLog`] (for tests and the demo's
//! accuracy summary); clone it with [`SimulatorSource::truth`] before handing the source to
//! the agent.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex, MutexGuard};

use anyhow::{Context, bail};
use cellnav_geo::EnuFrame;
use cellnav_proto::SCHEMA_VERSION;
use cellnav_proto::ids::{Role, System, TransmitterId};
use cellnav_proto::messages::{BtsSurvey, PseudorangeMeasurement, SurveyKind};
use cellnav_sim::measurement::to_vector3;
use cellnav_sim::offline::estimator_clock_model;
use cellnav_sim::scenario::TrajectorySpec;
use cellnav_sim::{Scenario, Simulator, TxId, VehicleTruth};
use nalgebra::{Matrix3, Vector3};

use crate::source::{AgentEpoch, GnssState, MeasurementSource};

/// The truth of every epoch a [`SimulatorSource`] produced, shared with its clones.
#[derive(Debug, Clone)]
pub struct TruthLog {
    frame: EnuFrame,
    entries: Arc<Mutex<Vec<(i64, VehicleTruth)>>>,
}

impl TruthLog {
    fn lock(&self) -> MutexGuard<'_, Vec<(i64, VehicleTruth)>> {
        // A panic elsewhere while holding the lock leaves the data intact (pushes only).
        self.entries.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The scenario frame the truth positions refer to (ENU m).
    pub fn frame(&self) -> &EnuFrame {
        &self.frame
    }

    /// The vehicle's truth at the epoch `time_ns` (GPS ns), if that epoch was produced.
    pub fn truth_at(&self, time_ns: i64) -> Option<VehicleTruth> {
        let entries = self.lock();
        let i = entries.binary_search_by_key(&time_ns, |(t, _)| *t).ok()?;
        entries.get(i).map(|(_, v)| v.clone())
    }

    /// Every `(time_ns, truth)` produced so far, in time order.
    pub fn snapshot(&self) -> Vec<(i64, VehicleTruth)> {
        self.lock().clone()
    }

    /// Number of epochs produced so far.
    pub fn len(&self) -> usize {
        self.lock().len()
    }

    /// Whether no epoch was produced yet.
    pub fn is_empty(&self) -> bool {
        self.lock().is_empty()
    }

    fn push(&self, time_ns: i64, truth: VehicleTruth) {
        self.lock().push((time_ns, truth));
    }
}

/// One vehicle of a simulated scenario as a [`MeasurementSource`].
#[derive(Debug)]
pub struct SimulatorSource {
    sim: Simulator,
    vehicle: String,
    role: Role,
    systems: Vec<System>,
    known_height_m: Option<f64>,
    tx_ids: BTreeMap<TxId, TransmitterId>,
    /// Per link: (time the current lock started, index of the last epoch it was seen).
    locks: BTreeMap<TxId, (i64, u64)>,
    truth: TruthLog,
}

fn proto_role(role: cellnav_sim::Role) -> Role {
    match role {
        cellnav_sim::Role::Mapper => Role::Mapper,
        cellnav_sim::Role::Navigator => Role::Navigator,
    }
}

fn proto_system(system: cellnav_sim::System) -> System {
    match system {
        cellnav_sim::System::Cdma => System::Cdma,
        cellnav_sim::System::Lte => System::Lte,
    }
}

/// The constant ENU up coordinate of a trajectory, if it has one.
fn constant_up_m(spec: &TrajectorySpec) -> Option<f64> {
    match spec {
        TrajectorySpec::Static { position_m } => Some(position_m[2]),
        TrajectorySpec::Orbit { center_m, .. } => Some(center_m[2]),
        TrajectorySpec::Waypoints { points_m, .. } => {
            let up = points_m.first()?[2];
            points_m.iter().all(|p| p[2] == up).then_some(up)
        }
    }
}

impl SimulatorSource {
    /// The vehicle `vehicle` of `scenario`. Fails when the scenario does not build, has no
    /// such vehicle, or has a transmitter the wire cannot name (a CDMA sector without PN
    /// offset, an LTE cell without PCI, a carrier that is not a positive frequency).
    pub fn new(scenario: &Scenario, vehicle: &str) -> anyhow::Result<Self> {
        let sim = Simulator::new(scenario).context("building the simulator")?;
        let Some(config) = scenario.vehicles.iter().find(|v| v.id == vehicle) else {
            let ids: Vec<&str> = scenario.vehicles.iter().map(|v| v.id.as_str()).collect();
            bail!(
                "vehicle {vehicle:?} is not in scenario {:?} (vehicles: {ids:?})",
                scenario.name
            );
        };
        let mut tx_ids = BTreeMap::new();
        let mut systems = Vec::new();
        for info in sim.transmitters() {
            if !(info.carrier_hz.is_finite() && info.carrier_hz >= 1.0) {
                bail!(
                    "transmitter {}: carrier_hz {} is not a frequency",
                    info.tx,
                    info.carrier_hz
                );
            }
            let carrier_hz = info.carrier_hz.round() as u64;
            let mut id = match (info.system, info.pn_offset, info.pci) {
                (cellnav_sim::System::Cdma, Some(pn), _) => TransmitterId::cdma(carrier_hz, pn),
                (cellnav_sim::System::Lte, _, Some(pci)) => TransmitterId::lte(carrier_hz, pci),
                (system, ..) => bail!(
                    "transmitter {}: a {system} transmitter without PN offset / PCI",
                    info.tx
                ),
            };
            id.site = Some(info.tx.site.clone());
            id.validate()
                .with_context(|| format!("transmitter {}", info.tx))?;
            let system = proto_system(info.system);
            if !systems.contains(&system) {
                systems.push(system);
            }
            tx_ids.insert(info.tx.clone(), id);
        }
        systems.sort();
        let frame = *sim.frame();
        Ok(Self {
            vehicle: vehicle.to_owned(),
            role: proto_role(config.role),
            systems,
            known_height_m: constant_up_m(&config.trajectory)
                .map(|up| frame.origin().height_m + up),
            tx_ids,
            locks: BTreeMap::new(),
            truth: TruthLog {
                frame,
                entries: Arc::default(),
            },
            sim,
        })
    }

    /// The scenario frame (ENU positions of the truth and of the scenario file).
    pub fn frame(&self) -> &EnuFrame {
        self.sim.frame()
    }

    /// The vehicle's truth log (shared: clone it before boxing the source).
    pub fn truth(&self) -> TruthLog {
        self.truth.clone()
    }

    /// The vehicle's truth at the epoch `time_ns`, if that epoch was produced already.
    pub fn truth_at(&self, time_ns: i64) -> Option<VehicleTruth> {
        self.truth.truth_at(time_ns)
    }

    /// Number of epochs of the whole scenario.
    pub fn epoch_count(&self) -> u64 {
        self.sim.epoch_count()
    }

    fn gnss_state(&self, fix: &cellnav_sim::GnssFix) -> GnssState {
        let frame = self.sim.frame();
        let p = frame.enu_to_ecef(&Vector3::from(fix.position_m));
        let r = frame.rotation();
        let cov_enu = Matrix3::from_diagonal_element(fix.position_sigma_m.powi(2));
        let cov = r.transpose() * cov_enu * r;
        GnssState {
            position_ecef_m: [p.x, p.y, p.z],
            position_cov_m2: std::array::from_fn(|i| std::array::from_fn(|j| cov[(i, j)])),
            clock_bias_m: fix.clock_bias_m,
            clock_bias_var_m2: fix.clock_sigma_m.powi(2),
            velocity_ecef_mps: None,
        }
    }
}

impl MeasurementSource for SimulatorSource {
    fn next_epoch(&mut self) -> Option<AgentEpoch> {
        let epoch = self.sim.next()?;
        let time_ns = epoch.time.0;
        // A vehicle absent from an epoch would be a simulator change; end the stream then.
        let v = epoch
            .vehicles
            .into_iter()
            .find(|v| v.vehicle == self.vehicle)?;
        let mut pseudoranges = Vec::with_capacity(v.pseudoranges.len());
        for pr in &v.pseudoranges {
            let Some(tx) = self.tx_ids.get(&pr.tx) else {
                tracing::warn!(tx = %pr.tx, "pseudorange of an unknown transmitter dropped");
                continue;
            };
            let k = epoch.index;
            let lock = self.locks.entry(pr.tx.clone()).or_insert((time_ns, k));
            if lock.1 + 1 < k {
                lock.0 = time_ns;
            }
            lock.1 = k;
            pseudoranges.push(PseudorangeMeasurement {
                tx: tx.clone(),
                pseudorange_m: pr.pseudorange_m,
                sigma_m: pr.sigma_m,
                cn0_db_hz: pr.cn0_db_hz,
                doppler_hz: pr.doppler_hz,
                carrier_phase_cycles: None,
                lock_time_s: (time_ns - lock.0) as f64 * 1e-9,
            });
        }
        let gnss = v.gnss.as_ref().map(|f| self.gnss_state(f));
        self.truth.push(time_ns, v.truth);
        Some(AgentEpoch {
            time_ns,
            pseudoranges,
            gnss,
            imu: None,
        })
    }

    fn period_ns(&self) -> i64 {
        self.sim.period_ns()
    }

    fn role(&self) -> Option<Role> {
        Some(self.role)
    }

    fn systems(&self) -> Vec<System> {
        self.systems.clone()
    }

    fn known_height_m(&self) -> Option<f64> {
        self.known_height_m
    }
}

/// The surveyed BTS list (almanac) of a scenario, positions in ECEF, for the mapper's
/// `almanac` setting: every transmitter with a 0.5 m position sigma and the clock model the
/// offline estimators use for it.
pub fn almanac(scenario: &Scenario) -> anyhow::Result<Vec<BtsSurvey>> {
    let sim = Simulator::new(scenario)?;
    let frame = sim.frame();
    let mut per_site = std::collections::BTreeMap::<&str, usize>::new();
    for t in sim.transmitters() {
        *per_site.entry(t.tx.site.as_str()).or_default() += 1;
    }
    sim.transmitters()
        .iter()
        .map(|t| {
            let carrier = t.carrier_hz.round() as u64;
            let mut tx = match (t.system, t.pn_offset, t.pci) {
                (cellnav_sim::System::Cdma, Some(pn), _) => TransmitterId::cdma(carrier, pn),
                (cellnav_sim::System::Lte, _, Some(pci)) => TransmitterId::lte(carrier, pci),
                _ => bail!("transmitter {} has no PN offset or PCI", t.tx),
            };
            tx.site = Some(t.tx.site.clone());
            let clock = estimator_clock_model(
                t,
                scenario,
                per_site.get(t.tx.site.as_str()).copied().unwrap_or(1),
            );
            // The fleet's knowledge of the site (`position_prior`): a survey, a coarse
            // database entry (the mapper's prior), or nothing (left out: the mapper maps it).
            let (position_m, sigma_m, kind) = match t.prior {
                cellnav_sim::SitePrior::Surveyed => (t.position_m, 0.5, SurveyKind::Survey),
                cellnav_sim::SitePrior::Coarse {
                    position_m,
                    sigma_m,
                } => (position_m, sigma_m, SurveyKind::Database),
                cellnav_sim::SitePrior::None => return Ok(None),
            };
            let ecef = frame.enu_to_ecef(&to_vector3(&position_m));
            Ok(Some(BtsSurvey {
                schema_version: SCHEMA_VERSION,
                tx,
                position_ecef_m: [ecef.x, ecef.y, ecef.z],
                position_sigma_m: sigma_m,
                clock_h0: clock.h0,
                clock_h_minus2: clock.h_minus2,
                kind,
            }))
        })
        .filter_map(Result::transpose)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const SCENARIO: &str = r#"
        name = "unit"
        duration_s = 3
        seed = 7
        origin = { lat_deg = 33.97, lon_deg = -117.33, height_m = 300 }

        [[bts]]
        id = "north"
        system = "cdma"
        position_m = [0, 1500, 30]
        carrier_hz = 882.75e6
        pn_offset = 20

        [[bts]]
        id = "east"
        system = "lte"
        position_m = [1200, -300, 25]
        carrier_hz = 1955e6
        pci = 216

        [[vehicles]]
        id = "m1"
        role = "mapper"
        gnss_sigma_m = 2.0
        gnss_clock_sigma_m = 3.0
        trajectory = { type = "static", position_m = [10, 20, 2] }
    "#;

    fn source() -> SimulatorSource {
        let s = Scenario::from_toml_str(SCENARIO, "unit.toml").expect("valid scenario");
        SimulatorSource::new(&s, "m1").expect("vehicle exists")
    }

    #[test]
    fn maps_transmitters_gnss_and_lock_time() {
        let mut src = source();
        assert_eq!(src.role(), Some(Role::Mapper));
        assert_eq!(src.systems(), vec![System::Cdma, System::Lte]);
        assert_eq!(src.known_height_m(), Some(302.0));
        let first = src.next_epoch().expect("epoch 0");
        let keys: Vec<String> = first.pseudoranges.iter().map(|m| m.tx.key()).collect();
        assert_eq!(keys, ["cdma-882750000-pn20", "lte-1955000000-pci216"]);
        assert_eq!(first.pseudoranges[0].tx.site.as_deref(), Some("north"));
        assert!(first.pseudoranges.iter().all(|m| m.lock_time_s == 0.0));
        let gnss = first.gnss.expect("mappers have a fix at epoch 0");
        // Isotropic covariance stays 4 I under any rotation.
        for (i, row) in gnss.position_cov_m2.iter().enumerate() {
            for (j, c) in row.iter().enumerate() {
                let want = if i == j { 4.0 } else { 0.0 };
                assert!((c - want).abs() < 1e-9, "cov[{i}][{j}] = {c}");
            }
        }
        assert_eq!(gnss.clock_bias_var_m2, 9.0);
        let enu = src
            .frame()
            .ecef_to_enu(&Vector3::from(gnss.position_ecef_m));
        assert!(
            (enu - Vector3::new(10.0, 20.0, 2.0)).norm() < 10.0,
            "fix {enu}"
        );
        let truth = src.truth_at(first.time_ns).expect("truth of epoch 0");
        assert_eq!(truth.position_m, [10.0, 20.0, 2.0]);
        let second = src.next_epoch().expect("epoch 1");
        let dt_s = (second.time_ns - first.time_ns) as f64 * 1e-9;
        assert!(
            second
                .pseudoranges
                .iter()
                .all(|m| (m.lock_time_s - dt_s).abs() < 1e-12)
        );
        assert_eq!(second.time_ns - first.time_ns, src.period_ns());
    }

    #[test]
    fn unknown_vehicle_is_an_error_naming_it() {
        let s = Scenario::from_toml_str(SCENARIO, "unit.toml").expect("valid scenario");
        let err = SimulatorSource::new(&s, "nobody").expect_err("no such vehicle");
        assert!(err.to_string().contains("nobody"), "{err}");
    }
}
