//! The simulator's output: epochs, transmitter and vehicle truth, GNSS fixes and
//! pseudoranges.
//!
//! Pseudoranges follow chapter eq. (3):
//! `rho = ||r_r - r_s|| + c dt_r - c dt_s + v + m`, with `v ~ N(0, sigma^2)` the DLL noise of
//! eq. (17) / (41) and `m` the multipath / NLOS error; every term is kept in
//! [`PseudorangeTruth`].
//!
//! Vectors are `[f64; 3]` ENU metres (or m/s) of the scenario frame, because the workspace
//! builds nalgebra without its serde feature; the `*_vec` accessors return
//! `nalgebra::Vector3`.

use cellnav_estimation::clock::ClockModel;
use cellnav_geo::GpsTime;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::scenario::{Role, System};

/// A `[f64; 3]` as a `Vector3`.
pub fn to_vector3(a: &[f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

/// A `Vector3` as a `[f64; 3]`.
pub fn to_array3(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// Identity of one transmitter: a site and one of its sectors (sector 0 is the site's clock
/// reference, chapter Section 7.2).
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct TxId {
    /// Site (BTS / eNodeB) identifier from the scenario.
    pub site: String,
    /// Sector index within the site.
    pub sector: u8,
}

impl std::fmt::Display for TxId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.site, self.sector)
    }
}

/// Static description of one transmitter (what a BTS database could hold).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TransmitterInfo {
    /// Identity.
    pub tx: TxId,
    /// System.
    pub system: System,
    /// Antenna position (ENU m).
    pub position_m: [f64; 3],
    /// Carrier frequency (Hz).
    pub carrier_hz: f64,
    /// CDMA PN offset.
    pub pn_offset: Option<u16>,
    /// LTE physical cell identity.
    pub pci: Option<u16>,
    /// The site oscillator's model.
    pub clock: ClockModel,
    /// Ranging bandwidth the DLL sees (Hz): the cdma2000 chip rate 1.2288 MHz, or the LTE
    /// `W` (`N_r * 15 kHz` with CRS timing, 930 kHz with the SSS alone).
    pub bandwidth_hz: f64,
    /// EIRP towards boresight (dBm).
    pub tx_power_dbm: f64,
    /// Sector boresight azimuth (deg from north); `None` for an omnidirectional site.
    pub azimuth_deg: Option<f64>,
    /// Sector half-power beamwidth (deg); `None` for an omnidirectional site.
    pub beamwidth_deg: Option<f64>,
    /// LTE antenna ports.
    pub lte_ports: Option<u8>,
    /// What the estimators are told of the position.
    #[serde(default)]
    pub prior: SitePrior,
}

/// A site position as the fleet's estimators first know it.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum SitePrior {
    /// The true position (a survey).
    #[default]
    Surveyed,
    /// Nothing.
    None,
    /// A coarse database entry.
    Coarse {
        /// Centroid (ENU m; the height is the true one).
        position_m: [f64; 3],
        /// Per-axis horizontal standard deviation (m).
        sigma_m: f64,
    },
}

/// True state of one transmitter at an epoch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TransmitterTruth {
    /// Identity.
    pub tx: TxId,
    /// System.
    pub system: System,
    /// Antenna position (ENU m).
    pub position_m: [f64; 3],
    /// `c dt_s` of this sector (m): the site clock plus this sector's discrepancy.
    pub clock_bias_m: f64,
    /// `c dt_s_dot` (m/s), the site oscillator's. The discrepancy is a delay: its slow rate
    /// (mean `-alpha eps c`, a few cm/s) is not added.
    pub clock_drift_mps: f64,
    /// `c eps` of chapter Section 7.2 (m); 0 for sector 0 and for single-sector sites.
    pub sector_bias_m: f64,
}

/// True state of a vehicle at an epoch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VehicleTruth {
    /// Position (ENU m).
    pub position_m: [f64; 3],
    /// Velocity (ENU m/s).
    pub velocity_mps: [f64; 3],
    /// `c dt_r` (m).
    pub clock_bias_m: f64,
    /// `c dt_r_dot` (m/s).
    pub clock_drift_mps: f64,
}

impl VehicleTruth {
    /// Position as a vector.
    pub fn position_vec(&self) -> Vector3<f64> {
        to_vector3(&self.position_m)
    }

    /// Velocity as a vector.
    pub fn velocity_vec(&self) -> Vector3<f64> {
        to_vector3(&self.velocity_mps)
    }
}

/// A vehicle's own GNSS solution: truth plus independent Gaussian errors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GnssFix {
    /// Position (ENU m).
    pub position_m: [f64; 3],
    /// Standard deviation per axis (m).
    pub position_sigma_m: f64,
    /// Receiver clock bias estimate `c dt_r` (m).
    pub clock_bias_m: f64,
    /// Its standard deviation (m).
    pub clock_sigma_m: f64,
}

/// The terms of one pseudorange (chapter eq. 3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PseudorangeTruth {
    /// Geometric range `||r_r - r_s||` (m).
    pub range_m: f64,
    /// `c dt_r` (m).
    pub rx_clock_bias_m: f64,
    /// `c dt_s` of the sector (m).
    pub tx_clock_bias_m: f64,
    /// DLL noise `v` (m).
    pub noise_m: f64,
    /// Multipath / NLOS error (m).
    pub multipath_m: f64,
}

impl PseudorangeTruth {
    /// Eq. (3) without the noise and multipath terms: `range + c dt_r - c dt_s` (m).
    pub fn noiseless_m(&self) -> f64 {
        self.range_m + self.rx_clock_bias_m - self.tx_clock_bias_m
    }

    /// Eq. (3): the pseudorange these terms make (m).
    pub fn pseudorange_m(&self) -> f64 {
        self.noiseless_m() + self.noise_m + self.multipath_m
    }
}

/// One pseudorange measurement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Pseudorange {
    /// Transmitter.
    pub tx: TxId,
    /// System.
    pub system: System,
    /// The measurement (m).
    pub pseudorange_m: f64,
    /// Standard deviation of its DLL noise (m), eq. (17) or (41) at `cn0_db_hz`.
    pub sigma_m: f64,
    /// Carrier-to-noise density (dB-Hz).
    pub cn0_db_hz: f64,
    /// Doppler (Hz), noiseless.
    pub doppler_hz: f64,
    /// The terms of the measurement.
    pub truth: PseudorangeTruth,
}

/// Everything one vehicle produces (and truly is) at an epoch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VehicleEpoch {
    /// Vehicle identifier.
    pub vehicle: String,
    /// Role.
    pub role: Role,
    /// Truth.
    pub truth: VehicleTruth,
    /// GNSS fix, at GNSS epochs while GNSS is available to this vehicle.
    pub gnss: Option<GnssFix>,
    /// Pseudoranges of every transmitter tracked (C/N0 at or above the threshold), in
    /// [`crate::Simulator::transmitters`] order.
    pub pseudoranges: Vec<Pseudorange>,
}

/// One measurement epoch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Epoch {
    /// Epoch number, from 0.
    pub index: u64,
    /// GPS time of the epoch (ns).
    pub time: GpsTime,
    /// Seconds since the start of the run.
    pub t_s: f64,
    /// Every vehicle, in scenario order.
    pub vehicles: Vec<VehicleEpoch>,
    /// Every transmitter, in [`crate::Simulator::transmitters`] order.
    pub transmitters: Vec<TransmitterTruth>,
}

impl Epoch {
    /// The epoch of vehicle `id`.
    pub fn vehicle(&self, id: &str) -> Option<&VehicleEpoch> {
        self.vehicles.iter().find(|v| v.vehicle == id)
    }

    /// The truth of transmitter `tx`.
    pub fn transmitter(&self, tx: &TxId) -> Option<&TransmitterTruth> {
        self.transmitters.iter().find(|t| &t.tx == tx)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn txid_displays_site_slash_sector_and_orders() {
        let a = TxId {
            site: "bts1".into(),
            sector: 2,
        };
        assert_eq!(a.to_string(), "bts1/2");
        let b = TxId {
            site: "bts1".into(),
            sector: 10,
        };
        assert!(a < b);
    }

    #[test]
    fn eq_3_terms_add_up() {
        let t = PseudorangeTruth {
            range_m: 1000.0,
            rx_clock_bias_m: 30.0,
            tx_clock_bias_m: -5.0,
            noise_m: 0.5,
            multipath_m: 2.0,
        };
        assert_eq!(t.noiseless_m(), 1035.0);
        assert_eq!(t.pseudorange_m(), 1037.5);
        let v = Vector3::new(1.0, -2.0, 3.5);
        assert_eq!(to_vector3(&to_array3(&v)), v);
    }
}
