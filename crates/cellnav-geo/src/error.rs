//! The crate error type, [`GeoError`].
//!
//! Every variant names the offending field (or geometry) and, where there is one, the value
//! that was rejected, so a message read in a log is enough to find the bad input.

/// Errors returned by the geodesy and time functions of this crate.
///
/// No function in the crate panics on bad input; it returns one of these instead.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum GeoError {
    /// A floating-point input was NaN or infinite (or a derived quantity overflowed).
    #[error("{field} must be finite, got {value}")]
    NonFinite {
        /// Name of the offending input, e.g. `"lat_deg"` or `"ecef.x"`.
        field: &'static str,
        /// The rejected value.
        value: f64,
    },

    /// A finite floating-point input lay outside its valid interval.
    #[error("{field} = {value} is out of range [{min}, {max}]")]
    OutOfRange {
        /// Name of the offending input, e.g. `"lat_deg"`.
        field: &'static str,
        /// The rejected value.
        value: f64,
        /// Smallest accepted value.
        min: f64,
        /// Largest accepted value.
        max: f64,
    },

    /// An integer input (a week number, a calendar field, a count of nanoseconds) lay outside
    /// its valid interval, or a result would not fit in the integer nanosecond time scale.
    #[error("{field} = {value} is out of range [{min}, {max}]")]
    IntegerOutOfRange {
        /// Name of the offending input, e.g. `"tow_ns"` or `"month"`.
        field: &'static str,
        /// The rejected value.
        value: i64,
        /// Smallest accepted value.
        min: i64,
        /// Largest accepted value.
        max: i64,
    },

    /// `second = 60` was given for an instant that is not a positive leap second.
    #[error(
        "second = 60 at {year:04}-{month:02}-{day:02}T{hour:02}:{minute:02} is not a leap second \
         (leap seconds are inserted only at 23:59:60 UTC on the dates in the IERS table)"
    )]
    NotALeapSecond {
        /// Year of the rejected date.
        year: i32,
        /// Month of the rejected date.
        month: u8,
        /// Day of the rejected date.
        day: u8,
        /// Hour of the rejected time.
        hour: u8,
        /// Minute of the rejected time.
        minute: u8,
    },

    /// A text was not an ISO 8601 UTC instant; `reason` says what was wrong.
    #[error(
        "{text:?} is not an ISO 8601 UTC time ({reason}; expected YYYY-MM-DDTHH:MM:SS[.f]Z or an offset +HH:MM instead of Z)"
    )]
    BadUtcText {
        /// The rejected text.
        text: String,
        /// What was wrong with it.
        reason: String,
    },

    /// Too few points were supplied to define a geometric object.
    #[error("{field} has {count} points; at least {min} are needed")]
    TooFewPoints {
        /// Name of the offending input, e.g. `"points_ecef"`.
        field: &'static str,
        /// Number of points supplied.
        count: usize,
        /// Number of points needed.
        min: usize,
    },

    /// The input geometry does not define the requested object (collinear points, the Earth's
    /// centre, ...). `reason` says which degeneracy was found.
    #[error("degenerate geometry: {reason}")]
    DegenerateGeometry {
        /// Human-readable description naming the degeneracy and the offending input.
        reason: String,
    },

    /// An iterative algorithm failed to converge.
    #[error("{algorithm} did not converge after {iterations} iterations")]
    NoConvergence {
        /// Name of the algorithm.
        algorithm: &'static str,
        /// Number of iterations performed.
        iterations: usize,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_field_and_value() {
        let e = GeoError::OutOfRange {
            field: "lat_deg",
            value: 91.0,
            min: -90.0,
            max: 90.0,
        };
        assert_eq!(e.to_string(), "lat_deg = 91 is out of range [-90, 90]");
        let e = GeoError::NonFinite {
            field: "ecef.x",
            value: f64::NAN,
        };
        assert_eq!(e.to_string(), "ecef.x must be finite, got NaN");
        let e = GeoError::NotALeapSecond {
            year: 2016,
            month: 6,
            day: 30,
            hour: 23,
            minute: 59,
        };
        assert!(
            e.to_string()
                .starts_with("second = 60 at 2016-06-30T23:59 is not")
        );
        let e = GeoError::TooFewPoints {
            field: "points_ecef",
            count: 2,
            min: 3,
        };
        assert_eq!(
            e.to_string(),
            "points_ecef has 2 points; at least 3 are needed"
        );
    }
}
