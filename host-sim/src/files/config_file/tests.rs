use super::*;
use firmware::config::EstimatorConfig;
use firmware::config::{BallConfig, LinearInitConfig, LmConfig, RobustLoss};
use firmware::control::ServoConfig;
use firmware::plan::InterceptionConfig;
use nalgebra::Vector3;

#[test]
fn the_printed_defaults_parse_back_to_exactly_the_defaults() {
    let text = to_toml(&ConfigFile::default()).unwrap();
    assert!(text.starts_with("format = 1\n"), "{text}");
    assert_eq!(parse_config(&text).unwrap(), ConfigFile::default());
    assert_eq!(parse_config("").unwrap(), ConfigFile::default());
    assert_eq!(parse_config("[estimator.lm]\n").unwrap(), ConfigFile::default());
}

/// Every field set to a non-default value, as a file and as the firmware struct (an
/// exhaustive literal, so a new firmware field fails to compile here).
const EVERY_FIELD: &str = r#"
        [estimator]
        gravity_m_s2 = [0.1, -9.8, -0.0]
        integration_step_s = 0.005
        max_horizon_s = 3.0
        min_observations = 8
        min_depth_m = 0.03
        max_speed_m_s = 40.0
        max_range_m = 30.0

        [estimator.ball]
        radius_m = 0.04
        mass_kg = 0.057
        drag_coefficient = 0.5
        air_density_kg_m3 = 1.2

        [estimator.linear]
        recency_weight_ratio = 2.5
        max_condition = 1e8
        reweighting_passes = 3

        [estimator.lm]
        max_iterations = 12
        gradient_tolerance = 1e-10
        step_tolerance = 1e-11
        cost_tolerance = 1e-9
        initial_damping = 0.001
        estimate_drag = false
        drag_prior_relative_sigma = 0.2
        measurement_sigma = 0.002
        robust_loss = { huber = { scale = 0.005 } }
    "#;

fn every_field() -> EstimatorConfig {
    EstimatorConfig {
        ball: BallConfig { radius_m: 0.04, mass_kg: 0.057, drag_coefficient: 0.5, air_density_kg_m3: 1.2 },
        gravity_m_s2: Vector3::new(0.1, -9.8, -0.0),
        integration_step_s: 0.005,
        max_horizon_s: 3.0,
        min_observations: 8,
        min_depth_m: 0.03,
        max_speed_m_s: 40.0,
        max_range_m: 30.0,
        linear: LinearInitConfig { recency_weight_ratio: 2.5, max_condition: 1e8, reweighting_passes: 3 },
        lm: LmConfig {
            max_iterations: 12,
            gradient_tolerance: 1e-10,
            step_tolerance: 1e-11,
            cost_tolerance: 1e-9,
            initial_damping: 0.001,
            robust_loss: RobustLoss::Huber { scale: 0.005 },
            estimate_drag: false,
            drag_prior_relative_sigma: 0.2,
            measurement_sigma: 0.002,
        },
    }
}

#[test]
fn a_file_setting_every_field_round_trips() {
    let parsed = parse_config(EVERY_FIELD).unwrap().estimator;
    assert_eq!(parsed, every_field());
    assert!(parsed.gravity_m_s2.z.is_sign_negative());
    let printed = to_toml(&ConfigFile { estimator: parsed, ..Default::default() }).unwrap();
    assert_eq!(parse_config(&printed).unwrap().estimator, parsed);
}

#[test]
fn every_robust_loss_kind_parses() {
    for (text, want) in [
        (r#"robust_loss = "squared""#, RobustLoss::Squared),
        (r#"robust_loss = { huber = { scale = 0.005 } }"#, RobustLoss::Huber { scale: 0.005 }),
        (r#"robust_loss = { cauchy = { scale = 0.01 } }"#, RobustLoss::Cauchy { scale: 0.01 }),
    ] {
        let config = parse_config(&format!("[estimator.lm]\n{text}\n")).unwrap();
        assert_eq!(config.estimator.lm.robust_loss, want);
        assert_eq!(parse_config(&to_toml(&config).unwrap()).unwrap(), config);
    }
    for bad in [
        r#"robust_loss = { tukey = { scale = 1.0 } }"#,
        r#"robust_loss = { huber = {} }"#,
        r#"robust_loss = { huber = { scale = 0.1, width = 2.0 } }"#,
        r#"robust_loss = "huber""#,
        r#"robust_loss = { squared = { scale = 1.0 } }"#,
        r#"robust_loss = { huber = { scale = 0.1 }, cauchy = { scale = 0.1 } }"#,
    ] {
        assert!(
            matches!(parse_config(&format!("[estimator.lm]\n{bad}\n")), Err(ConfigFileErrorKind::Parse(_))),
            "{bad}"
        );
    }
}

#[test]
fn unknown_fields_and_bad_types_are_named_with_line_and_column() {
    let message = parse_config("[estimator.ball]\nradius_m = 0.04\nradius = 0.04\n").unwrap_err().to_string();
    assert!(message.contains("line 3, column 1") && message.contains("unknown field `radius`"), "{message}");
    let message = parse_config("[estimator]\nmax_horizon_s = \"long\"\n").unwrap_err().to_string();
    assert!(message.contains("line 2") && message.contains("max_horizon_s"), "{message}");
    let message = parse_config("[estimator.lm]\nmax_iterations = -3\n").unwrap_err().to_string();
    assert!(message.contains("line 2") && message.contains("max_iterations"), "{message}");
    assert!(matches!(parse_config("[world]\n"), Err(ConfigFileErrorKind::Parse(_))));
    assert!(matches!(parse_config("[estimator\n"), Err(ConfigFileErrorKind::Parse(_))));
}

#[test]
fn out_of_range_values_name_the_field_and_the_file() {
    let e = parse_config("[estimator.lm]\nrobust_loss = { cauchy = { scale = -1.0 } }\n").unwrap_err();
    assert!(matches!(
        e,
        ConfigFileErrorKind::Invalid(ConfigError { field: "estimator.lm.robust_loss.cauchy.scale", .. })
    ));
    let e = ConfigFileError {
        path: "my.toml".into(),
        kind: parse_config("[estimator]\nmin_observations = 2\n").unwrap_err(),
    };
    assert_eq!(
        e.to_string(),
        "my.toml: config field `estimator.min_observations`: must be in 3..=512 (6 unknowns, 2 equations each; the buffer holds 512)"
    );
}

#[test]
fn every_field_the_firmware_can_reject_is_a_key_of_the_file() {
    let printed = to_toml(&ConfigFile { estimator: every_field(), ..Default::default() }).unwrap();
    let table: toml::Table = toml::from_str(&printed).unwrap();
    let has_key = |path: &str| {
        let mut value = &toml::Value::Table(table.clone());
        for key in path.split('.') {
            match value.get(key) {
                Some(v) => value = v,
                None => return false,
            }
        }
        true
    };
    let breakers: [fn(&mut EstimatorConfig); 22] = [
        |c| c.ball.radius_m = 0.0,
        |c| c.ball.mass_kg = 0.0,
        |c| c.ball.drag_coefficient = -1.0,
        |c| c.ball.air_density_kg_m3 = -1.0,
        |c| c.gravity_m_s2 = Vector3::zeros(),
        |c| c.integration_step_s = 0.0,
        |c| c.max_horizon_s = 0.0,
        |c| c.min_observations = 0,
        |c| c.min_depth_m = 0.0,
        |c| c.max_speed_m_s = 0.0,
        |c| c.max_range_m = 0.0,
        |c| c.linear.recency_weight_ratio = 0.0,
        |c| c.linear.max_condition = 0.0,
        |c| c.linear.reweighting_passes = 1000,
        |c| c.lm.max_iterations = 0,
        |c| c.lm.gradient_tolerance = -1.0,
        |c| c.lm.step_tolerance = -1.0,
        |c| c.lm.cost_tolerance = -1.0,
        |c| c.lm.initial_damping = 0.0,
        |c| c.lm.robust_loss = RobustLoss::Huber { scale: 0.0 },
        |c| c.lm.drag_prior_relative_sigma = 0.0,
        |c| c.lm.measurement_sigma = 0.0,
    ];
    for breaker in breakers {
        let mut c = every_field();
        breaker(&mut c);
        let field = c.validate().unwrap_err().field;
        assert!(has_key(field), "{field} is not a key of\n{printed}");
    }
}

#[test]
fn servo_and_interception_fields_are_keys_of_the_file() {
    let printed = to_toml(&ConfigFile::default()).unwrap();
    let table: toml::Table = toml::from_str(&printed).unwrap();
    let has_key = |path: &str| {
        let mut value = &toml::Value::Table(table.clone());
        path.split('.').all(|key| match value.get(key) {
            Some(v) => {
                value = v;
                true
            }
            None => false,
        })
    };
    let servo: [fn(&mut ServoConfig); 4] =
        [|c| c.k_o = 0.0, |c| c.e_b1_px = 500.0, |c| c.beta = -1.0, |c| c.k_p = f64::NAN];
    for breaker in servo {
        let mut c = ServoConfig::default();
        breaker(&mut c);
        let field = c.validate().unwrap_err().field;
        assert!(has_key(field), "{field}");
    }
    let interception: [fn(&mut InterceptionConfig); 5] = [
        |c| c.candidates = 0,
        |c| c.lead_s = 0.0,
        |c| c.spacing_s = -1.0,
        |c| c.max_hand_speed_m_s = f64::NAN,
        |c| c.reach_iterations = 0,
    ];
    for breaker in interception {
        let mut c = InterceptionConfig::default();
        breaker(&mut c);
        let field = c.validate().unwrap_err().field;
        assert!(has_key(field), "{field}");
    }
    let file = parse_config("[servo]\nk_o = 5.0\n[interception]\ncandidates = 8\n").unwrap();
    assert_eq!((file.servo.k_o, file.interception.candidates), (5.0, 8));
}

/// `[supervisor]` from a file: the budget and a jerk limit read, survive TOML and postcard
/// (the log's encoding: an optional array must write and read its tag), and a wrong
/// length or range is named.
#[test]
fn the_supervisor_table_reads_round_trips_and_names_its_errors() {
    let text = "[supervisor]\njerk_max = [20, 150, 150, 200, 400, 400, 600]\n\
                [supervisor.transient]\ntolerated = 5\nrecovery_s = 0.5\n";
    let config = parse_config(text).unwrap();
    assert_eq!(config.supervisor.jerk_max, Some([20.0, 150.0, 150.0, 200.0, 400.0, 400.0, 600.0]));
    assert_eq!((config.supervisor.transient.tolerated, config.supervisor.transient.recovery_s), (5, 0.5));
    assert_eq!(parse_config(&to_toml(&config).unwrap()).unwrap(), config);
    for c in [config, ConfigFile::default()] {
        let bytes = postcard::to_stdvec(&c).unwrap();
        assert_eq!(postcard::from_bytes::<ConfigFile>(&bytes).unwrap(), c);
    }
    let short = parse_config("[supervisor]\njerk_max = [20, 150]\n").unwrap_err().to_string();
    assert!(short.contains("invalid length 2, expected an array of length 7"), "{short}");
    let zero = parse_config("[supervisor]\njerk_max = [0, 0, 0, 0, 0, 0, 0]\n").unwrap_err().to_string();
    assert!(zero.contains("supervisor.jerk_max"), "{zero}");
    let none = parse_config("[supervisor.transient]\ntolerated = 101\n").unwrap_err().to_string();
    assert!(none.contains("supervisor.transient.tolerated"), "{none}");
}

const TWO_BOXES: &str = "
    [supervisor]
    hand_radius_m = 0.15

    [[supervisor.keep_out]]
    min = [-2.0, -1.0, -2.0]
    max = [2.0, 0.1, 2.0]

    [[supervisor.keep_out]]
    min = [-0.5, 0.0, 3.0]
    max = [0.5, 2.5, 4.0]
";

#[test]
fn keep_out_boxes_are_an_array_of_tables_that_round_trips_through_toml_and_postcard() {
    use firmware::supervisor::{KeepOut, KeepOutBox};
    let file = parse_config(TWO_BOXES).unwrap();
    let boxes = [
        KeepOutBox { min: [-2.0, -1.0, -2.0], max: [2.0, 0.1, 2.0] },
        KeepOutBox { min: [-0.5, 0.0, 3.0], max: [0.5, 2.5, 4.0] },
    ];
    assert_eq!(file.supervisor.keep_out.boxes(), &boxes);
    assert_eq!(file.supervisor.hand_radius_m, 0.15);
    // Given boxes replace the default ones; `keep_out = []` is none.
    let none = parse_config("[supervisor]\nkeep_out = []\n").unwrap();
    assert_eq!(none.supervisor.keep_out, KeepOut::NONE);
    assert_eq!(parse_config("").unwrap().supervisor.keep_out, KeepOut::default());
    for config in [file, none, ConfigFile::default()] {
        let text = to_toml(&config).unwrap();
        assert_eq!(parse_config(&text).unwrap(), config, "{text}");
        let bytes = postcard::to_stdvec(&config).unwrap();
        assert_eq!(postcard::from_bytes::<ConfigFile>(&bytes).unwrap(), config);
    }
    // Printed, the boxes are `[[supervisor.keep_out]]` tables.
    assert_eq!(to_toml(&file).unwrap().matches("[[supervisor.keep_out]]").count(), 2);
}

#[test]
fn a_ninth_box_a_wrong_corner_length_and_a_bad_box_are_refused_by_name() {
    let ninth = "[[supervisor.keep_out]]\nmin = [0.0, 0.0, 0.0]\nmax = [1.0, 1.0, 1.0]\n".repeat(9);
    let message = parse_config(&ninth).unwrap_err().to_string();
    assert!(message.contains("supervisor.keep_out: more than 8 boxes"), "{message}");
    assert_eq!(parse_config(&ninth[..ninth.len() / 9 * 8]).unwrap().supervisor.keep_out.boxes().len(), 8);
    let four = "[[supervisor.keep_out]]\nmin = [0.0, 0.0, 0.0, 0.0]\nmax = [1.0, 1.0, 1.0]\n";
    let message = parse_config(four).unwrap_err().to_string();
    assert!(message.contains("invalid length 4, expected an array of length 3"), "{message}");
    let flat = "[[supervisor.keep_out]]\nmin = [0.0, 1.0, 0.0]\nmax = [1.0, 1.0, 1.0]\n";
    assert!(matches!(
        parse_config(flat),
        Err(ConfigFileErrorKind::Invalid(ConfigError { field: "supervisor.keep_out", .. }))
    ));
    assert!(matches!(
        parse_config("[supervisor]\nhand_radius_m = -0.1\n"),
        Err(ConfigFileErrorKind::Invalid(ConfigError { field: "supervisor.hand_radius_m", .. }))
    ));
}
