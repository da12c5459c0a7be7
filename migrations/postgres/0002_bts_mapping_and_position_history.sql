-- Position mapping of unsurveyed BTS (postgres dialect; twin in ../sqlite/). Immutable once landed.
--
-- bts_mapping: the whole state of each unsurveyed BTS's position mapping
-- (cellnav_estimation::bts_mapping::BtsPositionMapper, JSON: the buffered window while the
-- position is not yet determined, then the recursive estimate and its covariance), written
-- with every flush that changed it, so a restarted mapper continues where it stopped.
CREATE TABLE IF NOT EXISTS bts_mapping (
    fleet TEXT NOT NULL,
    key TEXT NOT NULL,
    state_json TEXT NOT NULL,
    updated_ns BIGINT NOT NULL,
    PRIMARY KEY (fleet, key)
);

-- position_history: the position of a mapped (or prior-only) BTS against time, one row per
-- BTS at most every position_history_interval_ms of GPS time and at every change of source.
-- cov_json is the ECEF position covariance (3x3, m^2); the ellipse columns are its 95 %
-- horizontal ellipse (NULL when the covariance is zero).
CREATE TABLE IF NOT EXISTS position_history (
    fleet TEXT NOT NULL,
    bts TEXT NOT NULL,
    time_ns BIGINT NOT NULL,
    source TEXT NOT NULL,
    ecef_x DOUBLE PRECISION NOT NULL,
    ecef_y DOUBLE PRECISION NOT NULL,
    ecef_z DOUBLE PRECISION NOT NULL,
    cov_json TEXT NOT NULL,
    semi_major_m DOUBLE PRECISION,
    semi_minor_m DOUBLE PRECISION,
    orientation_deg DOUBLE PRECISION,
    observations BIGINT NOT NULL,
    mappers BIGINT NOT NULL,
    PRIMARY KEY (fleet, bts, time_ns)
);
