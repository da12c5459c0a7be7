//! The simulator's data (chapter scenario 5.4.2) as wire messages: the almanac, every
//! vehicle's fixes and pseudorange epochs, and the true BTS clocks.
#![allow(dead_code)]

use std::collections::{BTreeMap, HashMap};

use cellnav_proto::SCHEMA_VERSION;
use cellnav_proto::ids::{Role, TransmitterId};
use cellnav_proto::messages::{BtsSurvey, GnssFix, PseudorangeEpoch, PseudorangeMeasurement};
use nalgebra::Vector3;

/// The chapter scenario of Section 5.4.2, cut to `duration_s`.
pub fn scenario(duration_s: f64) -> cellnav_sim::Scenario {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/cdma_ground_5_4_2.toml"
    );
    let text = std::fs::read_to_string(path).expect("scenario file");
    let mut s = cellnav_sim::Scenario::from_toml_str(&text, "cdma_ground_5_4_2.toml")
        .expect("valid scenario");
    s.duration_s = duration_s;
    s
}

/// One simulated epoch as wire messages.
#[derive(Debug, Clone)]
pub struct SimEpoch {
    pub time_ns: i64,
    /// Per vehicle: its fix (if any) and its pseudorange epoch.
    pub vehicles: Vec<(Option<GnssFix>, PseudorangeEpoch, Role)>,
    /// True clock bias (m) per BTS key.
    pub truth: BTreeMap<String, f64>,
}

/// A simulated run as wire messages.
#[derive(Debug, Clone)]
pub struct SimData {
    pub origin: [f64; 3],
    pub almanac: Vec<BtsSurvey>,
    pub epochs: Vec<SimEpoch>,
}

impl SimData {
    /// BTS keys of the scenario.
    pub fn bts_keys(&self) -> Vec<String> {
        self.almanac.iter().map(|s| s.tx.key()).collect()
    }

    /// Number of epochs in which `vehicle` had a fix.
    pub fn fixes_of(&self, vehicle: &str) -> usize {
        self.epochs
            .iter()
            .filter(|e| {
                e.vehicles
                    .iter()
                    .any(|(f, p, _)| f.is_some() && p.vehicle == vehicle)
            })
            .count()
    }
}

/// Runs the simulator on `scenario` into wire messages for `fleet`.
pub fn sim_data(scenario: &cellnav_sim::Scenario, fleet: &str) -> SimData {
    let sim = cellnav_sim::Simulator::new(scenario).expect("simulator");
    let frame = *sim.frame();
    let ecef = |p: &[f64; 3]| {
        let v = frame.enu_to_ecef(&Vector3::from(*p));
        [v.x, v.y, v.z]
    };
    let ids: HashMap<cellnav_sim::TxId, TransmitterId> = sim
        .transmitters()
        .iter()
        .map(|t| {
            let carrier = t.carrier_hz.round() as u64;
            let id = match t.system {
                cellnav_sim::System::Cdma => {
                    TransmitterId::cdma(carrier, t.pn_offset.expect("pn offset"))
                }
                cellnav_sim::System::Lte => TransmitterId::lte(carrier, t.pci.expect("pci")),
            };
            (t.tx.clone(), id)
        })
        .collect();
    let almanac = sim
        .transmitters()
        .iter()
        .map(|t| BtsSurvey {
            schema_version: SCHEMA_VERSION,
            tx: ids[&t.tx].clone(),
            position_ecef_m: ecef(&t.position_m),
            position_sigma_m: 0.0,
            clock_h0: t.clock.h0,
            clock_h_minus2: t.clock.h_minus2,
            kind: cellnav_proto::messages::SurveyKind::Survey,
        })
        .collect();
    let roles: HashMap<String, cellnav_sim::Role> =
        sim.vehicles().map(|(v, r)| (v.to_string(), r)).collect();
    let mut seq: HashMap<String, u64> = HashMap::new();
    let epochs = sim
        .map(|epoch| {
            let time_ns = epoch.time.0;
            let vehicles = epoch
                .vehicles
                .iter()
                .map(|v| {
                    let fix = v.gnss.as_ref().map(|g| {
                        let s2 = g.position_sigma_m * g.position_sigma_m;
                        GnssFix {
                            schema_version: SCHEMA_VERSION,
                            fleet: fleet.into(),
                            vehicle: v.vehicle.clone(),
                            time_ns,
                            position_ecef_m: ecef(&g.position_m),
                            position_cov_m2: [[s2, 0.0, 0.0], [0.0, s2, 0.0], [0.0, 0.0, s2]],
                            clock_bias_m: g.clock_bias_m,
                            clock_bias_var_m2: g.clock_sigma_m * g.clock_sigma_m,
                            velocity_ecef_mps: None,
                        }
                    });
                    let n = seq.entry(v.vehicle.clone()).or_insert(0);
                    *n += 1;
                    let pr = PseudorangeEpoch {
                        schema_version: SCHEMA_VERSION,
                        fleet: fleet.into(),
                        vehicle: v.vehicle.clone(),
                        seq: *n,
                        time_ns,
                        measurements: v
                            .pseudoranges
                            .iter()
                            .map(|p| PseudorangeMeasurement {
                                tx: ids[&p.tx].clone(),
                                pseudorange_m: p.pseudorange_m,
                                sigma_m: p.sigma_m,
                                cn0_db_hz: p.cn0_db_hz,
                                doppler_hz: p.doppler_hz,
                                carrier_phase_cycles: None,
                                lock_time_s: epoch.t_s,
                            })
                            .collect(),
                    };
                    let role = match roles[&v.vehicle] {
                        cellnav_sim::Role::Mapper => Role::Mapper,
                        cellnav_sim::Role::Navigator => Role::Navigator,
                    };
                    (fix, pr, role)
                })
                .collect();
            let truth = epoch
                .transmitters
                .iter()
                .map(|t| (ids[&t.tx].key(), t.clock_bias_m))
                .collect();
            SimEpoch {
                time_ns,
                vehicles,
                truth,
            }
        })
        .collect();
    SimData {
        origin: [
            scenario.origin.lat_deg,
            scenario.origin.lon_deg,
            scenario.origin.height_m,
        ],
        almanac,
        epochs,
    }
}
