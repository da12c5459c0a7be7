//! The ingest state machine: payloads from the fleet's keys in, BTS updates out. Synchronous
//! and free of I/O, so every refusal path is unit-testable; the Zenoh loop in
//! [`crate::zenoh_io`] feeds it.
//!
//! A pseudorange epoch is a mapper observation when its vehicle is a mapper (announced so, or
//! holds an `alive/mapper/...` token) and a GNSS fix of that vehicle with the same time
//! (within `gnss_match_tolerance_ns`) is known; epochs wait (a few) for a fix that arrives
//! after them. Each pseudorange then gives [`MapperObservation`] with the fix in the fleet
//! frame and `noise_variance_m2 = sigma^2 + mean(diag C_enu) + var(c dt_r)` (the
//! [`BtsMap`] adds the configured floor, `pseudorange_sigma_floor_m^2`), chapter Section 4.1.

use std::collections::{BTreeMap, BTreeSet, HashMap};

use cellnav_estimation::ClockModel;
use cellnav_estimation::bts_mapping::{BtsPositionMapper, PositionPrior};
use cellnav_estimation::fleet::{BtsMap, ObserveOutcome};
use cellnav_geo::EnuFrame;
use cellnav_proto::ids::{Role, TransmitterId};
use cellnav_proto::keys;
use cellnav_proto::messages::{
    AgentAnnouncement, BtsState, BtsSurvey, GnssFix, PositionSource, PseudorangeEpoch, SurveyKind,
    Validate,
};
use cellnav_proto::{ProtoError, SCHEMA_VERSION};
use cellnav_service_common::metrics::Metrics;
use nalgebra::Vector3;
use serde::de::DeserializeOwned;

use crate::config::Config;
use crate::names::{EPOCHS, MESSAGES, REJECTED};
use crate::states::{ecef_cov_to_enu, restore_into};
use crate::vehicles::{EnuFix, SeqCheck, Vehicle};

/// Most BTS in the map: a flood of invented transmitter ids is refused beyond it.
pub const MAX_BTS: usize = 50_000;

/// One BTS whose state changed, with the rows it queues.
pub type Update = crate::store::QueuedRows;

/// The ingest state.
#[derive(Debug)]
pub struct Ingest {
    fleet: String,
    frame: EnuFrame,
    map: BtsMap<String>,
    ids: BTreeMap<String, TransmitterId>,
    position_cov: BTreeMap<String, [[f64; 3]; 3]>,
    vehicles: HashMap<String, Vehicle>,
    allowed: Option<BTreeSet<String>>,
    rate_factor: f64,
    undeclared_rate_hz: f64,
    max_vehicles: usize,
    tolerance_ns: i64,
    unknown_height_m: f64,
    unknown_clock: ClockModel,
    /// Per BTS being mapped: GPS time of the last stored mapping state and last
    /// position-history row, and the source of that row.
    mapping_checkpoint: BTreeMap<String, Checkpoint>,
    mapping_checkpoint_ns: i64,
    position_history_ns: i64,
}

/// When a BTS's mapping state and position history were last queued.
#[derive(Debug, Clone, Copy)]
struct Checkpoint {
    mapping_ns: i64,
    position_ns: i64,
    source: PositionSource,
}

fn reject(m: &Metrics, reason: &'static str, key: &str, detail: &dyn std::fmt::Display) {
    m.inc(REJECTED, &[("reason", reason)]);
    match reason {
        // Expected under load or on a lossy replay: not worth a warning each.
        "rate_limited" | "duplicate" | "out_of_order" => {
            tracing::debug!(%key, reason, %detail, "message refused")
        }
        _ => tracing::warn!(%key, reason, %detail, "message refused"),
    }
}

fn proto_reason(e: &ProtoError) -> &'static str {
    match e {
        ProtoError::TooLarge { .. } => "too_large",
        ProtoError::Malformed(_) => "malformed",
        ProtoError::UnknownSchemaVersion { .. } => "schema_version",
        _ => "invalid",
    }
}

fn decode<T: DeserializeOwned + Validate>(m: &Metrics, key: &str, payload: &[u8]) -> Option<T> {
    cellnav_proto::decode(payload)
        .map_err(|e| reject(m, proto_reason(&e), key, &e))
        .ok()
}

fn outcome_label(o: &ObserveOutcome) -> &'static str {
    match o {
        ObserveOutcome::Updated => "updated",
        ObserveOutcome::Started => "started",
        ObserveOutcome::Gated => "gated",
        ObserveOutcome::Restarted => "restarted",
        ObserveOutcome::MappingOnly => "mapping_only",
        ObserveOutcome::UnknownBts => "unknown_bts",
        ObserveOutcome::Rejected(_) => "rejected",
    }
}

impl Ingest {
    /// An empty map for `config` (already validated into `frame`).
    pub fn new(config: &Config, frame: EnuFrame) -> Self {
        Self {
            fleet: config.fleet.clone(),
            frame,
            map: BtsMap::new(config.fleet_config),
            ids: BTreeMap::new(),
            position_cov: BTreeMap::new(),
            vehicles: HashMap::new(),
            allowed: config
                .allowed_agents
                .as_ref()
                .map(|l| l.iter().cloned().collect()),
            rate_factor: config.rate_limit_factor,
            undeclared_rate_hz: config.undeclared_rate_hz,
            max_vehicles: config.max_vehicles,
            tolerance_ns: config.gnss_match_tolerance_ns,
            unknown_height_m: config.unknown_bts_height_m,
            unknown_clock: config.unknown_bts_clock,
            mapping_checkpoint: BTreeMap::new(),
            mapping_checkpoint_ns: config.mapping_checkpoint_interval_ms as i64 * 1_000_000,
            position_history_ns: config.position_history_interval_ms as i64 * 1_000_000,
        }
    }

    /// Number of BTS in the map (with or without a clock estimate).
    pub fn bts_count(&self) -> usize {
        self.map.len()
    }

    /// The estimator's map.
    pub fn map(&self) -> &BtsMap<String> {
        &self.map
    }

    /// Restores a stored state, with its position mapping's stored state (JSON) for a BTS
    /// that is not surveyed; `false` (and nothing restored) if it is not this fleet's or not
    /// a valid state. A mapped BTS whose mapping state is missing, does not decode or is
    /// inconsistent restarts its mapping from its stored position and covariance as a prior
    /// (with a warning): it is prior-only until a batch passes again.
    pub fn restore(&mut self, state: &BtsState, mapping_json: Option<&str>) -> bool {
        if state.fleet != self.fleet
            || state.schema_version != SCHEMA_VERSION
            || state.validate().is_err()
        {
            return false;
        }
        let key = state.tx.key();
        self.ids.insert(key.clone(), state.tx.clone());
        let clock = ClockModel {
            h0: state.clock_h0,
            h_minus2: state.clock_h_minus2,
        };
        if state.position_source == PositionSource::Surveyed {
            restore_into(&mut self.map, key.clone(), state, &self.frame);
            self.position_cov.insert(key, state.position_cov_m2);
            return true;
        }
        let mapper = mapping_json.and_then(|j| {
            serde_json::from_str::<BtsPositionMapper>(j)
                .map_err(|e| tracing::warn!(bts = %key, error = %e, "stored position mapping does not decode"))
                .ok()
                .filter(|m| {
                    let ok = m.is_consistent();
                    if !ok {
                        tracing::warn!(bts = %key, "stored position mapping is inconsistent (dimensions or values)");
                    }
                    ok
                })
        });
        match mapper {
            Some(m) => self.map.restore_mapping(
                key.clone(),
                clock,
                m,
                state.updates,
                state.mappers.clone(),
            ),
            None => {
                tracing::warn!(bts = %key, "no stored position mapping: restarting it from the stored position as a prior");
                let position_m = self
                    .frame
                    .ecef_to_enu(&Vector3::from(state.position_ecef_m));
                let c = ecef_cov_to_enu(&self.frame, &state.position_cov_m2);
                let sigma_m = c[(0, 0)].max(c[(1, 1)]).max(1.0).sqrt();
                let prior = PositionPrior::Coarse {
                    position_m,
                    sigma_m,
                };
                self.map
                    .insert_with_prior(key.clone(), position_m.z, clock, prior);
            }
        }
        self.mapping_checkpoint.remove(&key);
        true
    }

    /// The position mapping of `key` as JSON, when the BTS is mapped here.
    pub fn mapping_json(&self, key: &str) -> Option<String> {
        let m = self.map.position_mapper(&key.to_string())?;
        serde_json::to_string(m)
            .map_err(|e| tracing::warn!(bts = %key, error = %e, "encoding a position mapping"))
            .ok()
    }

    /// Adds a surveyed BTS unless the map already has it (restored from the database);
    /// returns whether it was added.
    pub fn add_survey(&mut self, s: &BtsSurvey) -> bool {
        let key = s.tx.key();
        if self.map.contains(&key) {
            return false;
        }
        let position_m = self.frame.ecef_to_enu(&Vector3::from(s.position_ecef_m));
        let clock = ClockModel {
            h0: s.clock_h0,
            h_minus2: s.clock_h_minus2,
        };
        self.ids.insert(key.clone(), s.tx.clone());
        if s.kind == SurveyKind::Database {
            // A coarse database entry: the prior of the BTS's position mapping, at the
            // entry's height (a database without heights gives the terrain plus a mast).
            let prior = PositionPrior::Coarse {
                position_m,
                sigma_m: s.position_sigma_m.max(1.0),
            };
            self.map.insert_with_prior(key, position_m.z, clock, prior);
            return true;
        }
        self.map.insert_surveyed(key.clone(), position_m, clock);
        let v = s.position_sigma_m * s.position_sigma_m;
        self.position_cov
            .insert(key, [[v, 0.0, 0.0], [0.0, v, 0.0], [0.0, 0.0, v]]);
        true
    }

    /// Fleet, vehicle and allow-list checks of a decoded message.
    fn admit_origin(
        &self,
        m: &Metrics,
        key: &str,
        key_vehicle: Option<&str>,
        fleet: &str,
        vehicle: &str,
    ) -> bool {
        if fleet != self.fleet {
            reject(
                m,
                "fleet_mismatch",
                key,
                &format!("message of fleet {fleet:?} on this fleet's key"),
            );
            return false;
        }
        if key_vehicle != Some(vehicle) {
            reject(
                m,
                "vehicle_mismatch",
                key,
                &format!("message of vehicle {vehicle:?}"),
            );
            return false;
        }
        if self.allowed.as_ref().is_some_and(|a| !a.contains(vehicle)) {
            reject(
                m,
                "not_allowed",
                key,
                &format!("vehicle {vehicle:?} is not in allowed_agents"),
            );
            return false;
        }
        true
    }

    fn vehicle_mut(&mut self, m: &Metrics, key: &str, vehicle: &str) -> Option<&mut Vehicle> {
        if !self.vehicles.contains_key(vehicle) {
            if self.vehicles.len() >= self.max_vehicles {
                reject(
                    m,
                    "too_many_vehicles",
                    key,
                    &format!("max_vehicles = {}", self.max_vehicles),
                );
                return None;
            }
            let rate = self.rate_factor * self.undeclared_rate_hz;
            self.vehicles
                .insert(vehicle.to_string(), Vehicle::new(rate));
        }
        self.vehicles.get_mut(vehicle)
    }

    /// An agent announcement (`cellnav/v1/{fleet}/announce/{vehicle}`).
    pub fn on_announcement(&mut self, m: &Metrics, key: &str, payload: &[u8]) -> Vec<Update> {
        let Some(a) = decode::<AgentAnnouncement>(m, key, payload) else {
            return Vec::new();
        };
        let key_vehicle = key.rsplit('/').next();
        if !self.admit_origin(m, key, key_vehicle, &a.fleet, &a.vehicle) {
            return Vec::new();
        }
        let rate = self.rate_factor * a.declared_rate_hz;
        let Some(v) = self.vehicle_mut(m, key, &a.vehicle) else {
            return Vec::new();
        };
        if v.start_time_ns.is_some_and(|t| t != a.start_time_ns) {
            tracing::info!(vehicle = %a.vehicle, "agent restarted: its epoch counter starts again");
            v.last_seq = None;
        }
        v.start_time_ns = Some(a.start_time_ns);
        v.announced_mapper = Some(a.role == Role::Mapper);
        v.bucket.set_rate(rate);
        m.inc(MESSAGES, &[("kind", "announce")]);
        self.drain(m, &a.vehicle)
    }

    /// A liveliness token appearing (`alive`) or disappearing
    /// (`cellnav/v1/{fleet}/alive/{role}/{vehicle}`).
    pub fn on_alive(&mut self, m: &Metrics, key: &str, alive: bool) -> Vec<Update> {
        let mut chunks = key.rsplit('/');
        let (vehicle, role) = (
            chunks.next().unwrap_or_default(),
            chunks.next().unwrap_or_default(),
        );
        if cellnav_proto::ids::check_id("vehicle", vehicle).is_err()
            || !matches!(role, "mapper" | "navigator")
        {
            reject(m, "bad_key", key, &"not an alive/{role}/{vehicle} key");
            return Vec::new();
        }
        if self.allowed.as_ref().is_some_and(|a| !a.contains(vehicle)) {
            reject(
                m,
                "not_allowed",
                key,
                &format!("vehicle {vehicle:?} is not in allowed_agents"),
            );
            return Vec::new();
        }
        let vehicle = vehicle.to_string();
        let Some(v) = self.vehicle_mut(m, key, &vehicle) else {
            return Vec::new();
        };
        if role == "mapper" {
            if alive && !v.alive_mapper && v.last_seq.is_some() {
                // The token came back: the agent restarted (or reconnected); accept its
                // counter from wherever it is now.
                v.last_seq = None;
            }
            v.alive_mapper = alive;
        }
        m.inc(MESSAGES, &[("kind", "alive")]);
        self.drain(m, &vehicle)
    }

    /// A GNSS fix (`cellnav/v1/{fleet}/obs/{vehicle}/gnss`).
    pub fn on_gnss(&mut self, m: &Metrics, key: &str, payload: &[u8]) -> Vec<Update> {
        let Some(f) = decode::<GnssFix>(m, key, payload) else {
            return Vec::new();
        };
        if !self.admit_origin(m, key, keys::vehicle_of(key), &f.fleet, &f.vehicle) {
            return Vec::new();
        }
        let c_enu = ecef_cov_to_enu(&self.frame, &f.position_cov_m2);
        let fix = EnuFix {
            time_ns: f.time_ns,
            position_m: self.frame.ecef_to_enu(&Vector3::from(f.position_ecef_m)),
            clock_bias_m: f.clock_bias_m,
            variance_m2: c_enu.trace() / 3.0 + f.clock_bias_var_m2,
        };
        let Some(v) = self.vehicle_mut(m, key, &f.vehicle) else {
            return Vec::new();
        };
        if !v.add_fix(fix) {
            reject(
                m,
                "duplicate",
                key,
                &format!("a fix at {} ns is already known", f.time_ns),
            );
            return Vec::new();
        }
        m.inc(MESSAGES, &[("kind", "gnss")]);
        self.drain(m, &f.vehicle)
    }

    /// A pseudorange epoch (`cellnav/v1/{fleet}/obs/{vehicle}/pr`).
    pub fn on_pseudoranges(&mut self, m: &Metrics, key: &str, payload: &[u8]) -> Vec<Update> {
        let Some(e) = decode::<PseudorangeEpoch>(m, key, payload) else {
            return Vec::new();
        };
        if !self.admit_origin(m, key, keys::vehicle_of(key), &e.fleet, &e.vehicle) {
            return Vec::new();
        }
        let tolerance_ns = self.tolerance_ns;
        let Some(v) = self.vehicle_mut(m, key, &e.vehicle) else {
            return Vec::new();
        };
        match v.check_seq(e.seq) {
            SeqCheck::Fresh => {}
            SeqCheck::Duplicate => {
                reject(m, "duplicate", key, &format!("seq {} already seen", e.seq));
                return Vec::new();
            }
            SeqCheck::OutOfOrder => {
                reject(
                    m,
                    "out_of_order",
                    key,
                    &format!("seq {} after {:?}", e.seq, v.last_seq),
                );
                return Vec::new();
            }
        }
        if !v.bucket.admit(e.time_ns) {
            reject(
                m,
                "rate_limited",
                key,
                &"above rate_limit_factor x the declared rate",
            );
            return Vec::new();
        }
        m.inc(MESSAGES, &[("kind", "pr")]);
        if v.is_known_non_mapper() {
            m.inc(EPOCHS, &[("kind", "navigator")]);
            return Vec::new();
        }
        let fix = v
            .is_mapper()
            .then(|| v.fix_at(e.time_ns, tolerance_ns))
            .flatten();
        match fix {
            Some(fix) => self.process(m, &e, &fix),
            None => {
                if v.wait_for_fix(e).is_some() {
                    m.inc(EPOCHS, &[("kind", "no_fix")]);
                }
                Vec::new()
            }
        }
    }
}

mod epoch;

#[cfg(test)]
mod tests;
