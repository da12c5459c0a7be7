//! Hand-made reports for the unit tests.

use cellnav_sim::report::{BtsReport, MethodReport, NavigatorReport, RunReport, TrackPoint};

/// A small hand-made report shared by the output tests.
pub fn sample_report() -> RunReport {
    let track = vec![
        TrackPoint {
            t_s: 0.0,
            truth_m: [0.0, 0.0, 0.0],
            estimate_m: [3.0, 4.0, 0.0],
            sigma_2d_m: 2.5,
        },
        TrackPoint {
            t_s: 0.1,
            truth_m: [10.0, 0.0, 1.5],
            estimate_m: [10.0, -1.0, 1.5],
            sigma_2d_m: 1.25,
        },
    ];
    RunReport {
        scenario: "unit".into(),
        description: "hand-made".into(),
        duration_s: 0.2,
        epochs: 2,
        origin_lat_lon_h: [40.0, -83.0, 200.0],
        navigators: vec![NavigatorReport {
            vehicle: "car".into(),
            methods: vec![
                MethodReport::summarise("wnls", track.clone(), 1, Some(2.04)),
                MethodReport::summarise("ekf", track, 0, None),
            ],
        }],
        bts: vec![
            BtsReport {
                tx: "s1/0".into(),
                system: "cdma".into(),
                position_m: [500.0, 500.0, 30.0],
                clock_bias_rmse_m: Some(1.234),
                clock_epochs: 20,
                mapped_position_m: Some([501.0, 500.0, 30.0]),
                mapped_position_error_m: Some(1.0),
                mapped_position_sigma_m: Some(0.8),
                prior: "surveyed".into(),
                inside_95_ellipse: Some(true),
                mapping_track: Vec::new(),
                unmapped_reason: None,
            },
            BtsReport {
                tx: "s2/1".into(),
                system: "lte".into(),
                position_m: [-400.0, 200.0, 25.0],
                clock_bias_rmse_m: None,
                clock_epochs: 0,
                mapped_position_m: None,
                mapped_position_error_m: None,
                mapped_position_sigma_m: None,
                prior: "none".into(),
                inside_95_ellipse: None,
                mapping_track: vec![cellnav_sim::report::MappingPoint {
                    t_s: 0.0,
                    error_2d_m: None,
                    ellipse_95_major_m: None,
                }],
                unmapped_reason: Some("no observations yet".into()),
            },
        ],
        surveyed_wnls_rmse_2d_m: Default::default(),
        map_complete_s: None,
        wnls_rmse_after_map_complete_m: Default::default(),
    }
}
