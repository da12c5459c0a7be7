//! The estimation side of ingest: a mapper epoch with its fix into the BTS map, and the
//! states that changed.

use std::collections::BTreeSet;

use cellnav_estimation::bts_mapping::PositionPrior;
use cellnav_estimation::fleet::ObserveOutcome;
use cellnav_estimation::mapper::MapperObservation;
use cellnav_geo::GpsTime;
use cellnav_proto::messages::{PositionSource, PseudorangeEpoch};
use cellnav_service_common::metrics::Metrics;

use super::{Ingest, MAX_BTS, Update, outcome_label, reject};
use crate::names::{EPOCHS, OBSERVATIONS, UNKNOWN_BTS};
use crate::states::{BtsRecord, source_str, state_of};
use crate::store::{HistoryRow, PositionRow};
use crate::vehicles::EnuFix;

impl Ingest {
    /// Processes the waiting epochs of `vehicle` that can be processed now.
    pub(super) fn drain(&mut self, m: &Metrics, vehicle: &str) -> Vec<Update> {
        let tolerance_ns = self.tolerance_ns;
        let Some(v) = self.vehicles.get_mut(vehicle) else {
            return Vec::new();
        };
        if v.is_known_non_mapper() {
            let n = v.pending.len() as u64;
            v.pending.clear();
            m.add(EPOCHS, &[("kind", "navigator")], n);
            return Vec::new();
        }
        if !v.is_mapper() {
            return Vec::new();
        }
        let matched = v.take_matched(tolerance_ns);
        let mut updates = Vec::new();
        for (e, fix) in matched {
            updates.extend(self.process(m, &e, &fix));
        }
        updates
    }

    /// One mapper epoch with its fix: every pseudorange into the map.
    pub(super) fn process(
        &mut self,
        m: &Metrics,
        e: &PseudorangeEpoch,
        fix: &EnuFix,
    ) -> Vec<Update> {
        m.inc(EPOCHS, &[("kind", "mapper")]);
        let time = GpsTime(e.time_ns);
        let mut seen = BTreeSet::new();
        let mut changed = Vec::new();
        for pr in &e.measurements {
            let key = pr.tx.key();
            if !seen.insert(key.clone()) {
                reject(
                    m,
                    "duplicate_measurement",
                    &key,
                    &"the same transmitter twice in one epoch",
                );
                continue;
            }
            if !self.map.contains(&key) {
                if self.map.len() >= MAX_BTS {
                    reject(
                        m,
                        "too_many_bts",
                        &key,
                        &format!("the map holds {MAX_BTS} BTS"),
                    );
                    continue;
                }
                tracing::info!(bts = %key, vehicle = %e.vehicle, "unknown BTS: added, position to be mapped");
                self.map
                    .insert_unsurveyed(key.clone(), self.unknown_height_m, self.unknown_clock);
                self.ids.insert(key.clone(), pr.tx.clone());
                m.inc(UNKNOWN_BTS, &[]);
            } else if let Some(id) = self.ids.get_mut(&key) {
                // Keep the decoded site and global identity once a receiver reports them.
                if id.site.is_none() && pr.tx.site.is_some() {
                    id.site.clone_from(&pr.tx.site);
                }
                if id.global_id.is_none() && pr.tx.global_id.is_some() {
                    id.global_id.clone_from(&pr.tx.global_id);
                }
            }
            let obs = MapperObservation {
                mapper_position_m: fix.position_m,
                mapper_clock_bias_m: fix.clock_bias_m,
                pseudorange_m: pr.pseudorange_m,
                noise_variance_m2: pr.sigma_m * pr.sigma_m + fix.variance_m2,
            };
            let outcome = self.map.observe(&key, time, &e.vehicle, obs);
            m.inc(OBSERVATIONS, &[("outcome", outcome_label(&outcome))]);
            match outcome {
                ObserveOutcome::Updated | ObserveOutcome::Started | ObserveOutcome::Restarted => {
                    changed.push(key)
                }
                // A BTS with a database prior is listed (prior only) before it is mapped.
                ObserveOutcome::MappingOnly
                    if self
                        .map
                        .entry(&key)
                        .is_some_and(|en| en.prior != PositionPrior::None) =>
                {
                    changed.push(key)
                }
                ObserveOutcome::Rejected(err) => {
                    tracing::debug!(bts = %key, error = %err, "observation rejected")
                }
                _ => {}
            }
        }
        changed
            .into_iter()
            .filter_map(|key| self.update_of(&key, e.time_ns))
            .collect()
    }

    pub(super) fn update_of(&mut self, key: &str, now_ns: i64) -> Option<Update> {
        let entry = self.map.entry(&key.to_string())?;
        let tx = self.ids.get(key)?;
        let state = state_of(
            &self.fleet,
            tx,
            entry,
            &self.frame,
            self.position_cov.get(key).copied(),
            now_ns,
        )?;
        // A prior-only state has no clock estimate: no clock-history row.
        let history = (state.position_source != PositionSource::PriorOnly).then(|| HistoryRow {
            bts: key.to_string(),
            time_ns: state.time_ns,
            clock_bias_m: state.clock_bias_m,
            clock_drift_mps: state.clock_drift_mps,
            var_m2: state.clock_cov[0][0],
        });
        let (mut mapping_json, mut position) = (None, None);
        if !entry.surveyed {
            // A BTS being mapped: its mapping state is stored at every change of source and
            // at most every mapping_checkpoint_interval_ms (the window can be large; once
            // recursive it is small and goes every time), its position every
            // position_history_interval_ms.
            let initialised = entry.mapper.as_ref().is_some_and(|m| m.initialised());
            let last = self.mapping_checkpoint.get(key).copied();
            let changed = last.is_none_or(|c| c.source != state.position_source);
            let now = state.time_ns;
            let store_mapping = changed
                || initialised
                || last.is_none_or(|c| now - c.mapping_ns >= self.mapping_checkpoint_ns);
            let store_position =
                changed || last.is_none_or(|c| now - c.position_ns >= self.position_history_ns);
            if store_mapping {
                mapping_json = self.mapping_json(key);
            }
            if store_position {
                position = Some(PositionRow {
                    bts: key.to_string(),
                    time_ns: now,
                    source: source_str(state.position_source).to_string(),
                    position_ecef_m: state.position_ecef_m,
                    position_cov_m2: state.position_cov_m2,
                    ellipse_95: state
                        .ellipse_95
                        .map(|e| [e.semi_major_m, e.semi_minor_m, e.orientation_deg]),
                    observations: state.mapping_observations as i64,
                    mappers: state.mappers.len() as i64,
                });
            }
            let c = last.unwrap_or(super::Checkpoint {
                mapping_ns: now,
                position_ns: now,
                source: state.position_source,
            });
            self.mapping_checkpoint.insert(
                key.to_string(),
                super::Checkpoint {
                    mapping_ns: if store_mapping { now } else { c.mapping_ns },
                    position_ns: if store_position { now } else { c.position_ns },
                    source: state.position_source,
                },
            );
        }
        Some(Update {
            record: BtsRecord::new(state),
            history,
            mapping_json,
            position,
        })
    }
}
