//! Bad `robot.toml` and URDF files are typed errors naming the file and the field, never
//! panics.

use std::path::{Path, PathBuf};

use host_sim::robot_config::{ConfigError, RobotConfig};
use host_sim::sim::urdf::{Urdf, UrdfError};
use host_sim::sim::{QuadrupedWorld, WorldError};

fn robots() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../robots")
}

fn anymal_toml() -> String {
    std::fs::read_to_string(robots().join("anymal/robot.toml")).unwrap_or_else(|e| panic!("{e}"))
}

/// Writes `text` as `robot.toml` in a fresh directory (beside a copy of the real ANYmal
/// URDF: robot.toml's `urdf` must lie inside its folder) and loads it.
fn load_variant(name: &str, text: &str) -> Result<RobotConfig, ConfigError> {
    let dir = std::env::temp_dir().join(format!("host-sim-config-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{e}"));
    std::fs::copy(robots().join("anymal/anymal.urdf"), dir.join("anymal.urdf"))
        .unwrap_or_else(|e| panic!("{e}"));
    let path = dir.join("robot.toml");
    std::fs::write(&path, text).unwrap_or_else(|e| panic!("{e}"));
    let result = RobotConfig::load(&path);
    let _ = std::fs::remove_dir_all(&dir);
    result
}

fn message(result: Result<RobotConfig, ConfigError>) -> String {
    match result {
        Ok(_) => panic!("expected an error"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn both_robot_files_load() {
    for robot in ["anymal", "aliengo"] {
        let c = RobotConfig::load(&robots().join(robot).join("robot.toml")).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(c.name, robot);
        assert_eq!(c.kp, 100.0);
        assert_eq!(c.kd, 1.0);
        assert_eq!(c.action_scale, 0.3);
    }
}

#[test]
fn missing_field_is_named() {
    let text = anymal_toml().replace("kp = 100.0\n", "");
    let m = message(load_variant("missing", &text));
    assert!(m.contains("robot.toml") && m.contains("kp"), "{m}");
}

#[test]
fn non_number_is_named() {
    let text = anymal_toml().replace("kd = 1.0", "kd = \"one\"");
    let m = message(load_variant("type", &text));
    assert!(m.contains("robot.toml") && m.contains("kd"), "{m}");
}

#[test]
fn out_of_range_number_is_named() {
    let text = anymal_toml().replace("kp = 100.0", "kp = -5.0");
    let m = message(load_variant("range", &text));
    assert!(m.contains("robot.toml") && m.contains("control.kp"), "{m}");
    let text = anymal_toml().replace("friction = 0.8", "friction = nan");
    let m = message(load_variant("nan", &text));
    assert!(m.contains("ground.friction"), "{m}");
}

#[test]
fn wrong_count_is_named() {
    let text = anymal_toml().replace("    80.0, 80.0, 80.0,\n]", "]");
    let m = message(load_variant("count", &text));
    assert!(m.contains("control.torque_limits") && m.contains("12"), "{m}");
}

#[test]
fn unknown_joint_is_named() {
    let text = anymal_toml().replace("\"RF_HFE\"", "\"RF_HFX\"");
    let m = message(load_variant("joint", &text));
    assert!(m.contains("robot.toml") && m.contains("joints[4]") && m.contains("unknown joint"), "{m}");
}

#[test]
fn unknown_link_is_named() {
    let text = anymal_toml().replace("\"LH_SHANK\"", "\"LH_SHIN\"");
    let m = message(load_variant("link", &text));
    assert!(m.contains("foot_links[2]") && m.contains("LH_SHIN"), "{m}");
}

#[test]
fn unknown_key_is_rejected() {
    let text = anymal_toml().replace("kp = 100.0", "kp = 100.0\nkq = 3.0");
    let m = message(load_variant("unknown-key", &text));
    assert!(m.contains("kq"), "{m}");
}

#[test]
fn missing_file_is_an_error() {
    let m = message(RobotConfig::load(Path::new("/nonexistent/robot.toml")));
    assert!(m.contains("/nonexistent/robot.toml"), "{m}");
}

fn urdf_error(text: &str) -> String {
    match Urdf::parse(text, Path::new("bad.urdf")) {
        Ok(urdf) => match host_sim::sim::model::RobotModel::build(&urdf) {
            Ok(_) => panic!("expected an error"),
            Err(e) => e.to_string(),
        },
        Err(e) => e.to_string(),
    }
}

const TWO_LINKS: &str = r#"<robot name="r">
  <link name="a"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <link name="b"><inertial><mass value="MASS"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <joint name="j" type="revolute"><parent link="PARENT"/><child link="b"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
</robot>"#;

#[test]
fn bad_urdf_values_are_errors_with_file_and_line() {
    let ok = TWO_LINKS.replace("MASS", "2").replace("PARENT", "a");
    assert!(Urdf::parse(&ok, Path::new("ok.urdf")).is_ok());
    let m = urdf_error(&TWO_LINKS.replace("MASS", "heavy").replace("PARENT", "a"));
    assert!(m.starts_with("bad.urdf:3:") && m.contains("mass") && m.contains("heavy"), "{m}");
    let m = urdf_error(&TWO_LINKS.replace("MASS", "2").replace("PARENT", "nowhere"));
    assert!(m.contains("joint 'j'") && m.contains("nowhere"), "{m}");
    let m = urdf_error(&TWO_LINKS.replace("MASS", "-2").replace("PARENT", "a"));
    assert!(m.contains("link 'b'") && m.contains("mass"), "{m}");
    let m = urdf_error("<robot name='r'><link name='a'>");
    assert!(m.contains("bad.urdf") && m.contains("XML"), "{m}");
    let m = urdf_error(&ok.replace("revolute", "prismatic"));
    assert!(m.contains("unsupported type"), "{m}");
}

#[test]
fn world_reports_missing_urdf() {
    let mut config = RobotConfig::from_toml_str(&anymal_toml(), &robots().join("anymal/robot.toml"))
        .unwrap_or_else(|e| panic!("{e}"));
    config.urdf = PathBuf::from("missing.urdf");
    match QuadrupedWorld::new(&config, config.robot_dir()) {
        Err(WorldError::Urdf(UrdfError::Read { file, .. })) => assert!(file.ends_with("missing.urdf")),
        Err(e) => panic!("unexpected error {e}"),
        Ok(_) => panic!("expected an error"),
    }
}

#[test]
fn urdf_outside_the_robot_folder_is_refused() {
    let dir = std::env::temp_dir().join(format!("host-sim-config-{}-urdf-outside", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{e}"));
    for outside in ["../anymal/anymal.urdf", "/etc/passwd", "meshes/../../x.urdf"] {
        let text = anymal_toml().replace("urdf = \"anymal.urdf\"", &format!("urdf = {outside:?}"));
        let path = dir.join("robot.toml");
        std::fs::write(&path, text).unwrap_or_else(|e| panic!("{e}"));
        let m = message(RobotConfig::load(&path));
        assert!(m.contains("urdf") && m.contains("inside the robot folder"), "{outside}: {m}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn shipped_robots_run_the_dc_motor_plant() {
    use host_sim::sim::actuator::ActuatorModel;
    for robot in ["anymal", "aliengo"] {
        let c = RobotConfig::load(&robots().join(robot).join("robot.toml")).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            c.actuators.model,
            ActuatorModel::DcMotor,
            "{robot}: the shipped victims were trained on the dc-motor plant"
        );
        let m = *c.actuators.active_dc_motor().unwrap_or_else(|| panic!("{robot}: no [actuator.dc_motor]"));
        for k in 0..12 {
            assert!(m.effort_limit[k] <= m.saturation_torque[k], "{robot}: joint {k}");
            assert!(m.effort_limit[k] >= c.torque_limits[k] - 1e-3, "{robot}: joint {k}");
        }
    }
}

#[test]
fn unknown_actuator_model_is_named() {
    let text = anymal_toml().replace("model = \"dc-motor\"", "model = \"hydraulic\"");
    let m = message(load_variant("actuator-model", &text));
    assert!(m.contains("actuator.model") && m.contains("hydraulic"), "{m}");
}

#[test]
fn dc_motor_without_its_table_is_an_error() {
    let text = anymal_toml();
    let cut = text.find("[actuator.dc_motor]").unwrap_or(text.len());
    let m = message(load_variant("actuator-table", &text[..cut]));
    assert!(m.contains("actuator.dc_motor"), "{m}");
    let m = message(load_variant(
        "actuator-range",
        &text.replacen(
            "0.1, 0.1, 0.1,\n    0.1, 0.1, 0.1,\n    0.1",
            "-0.1, 0.1, 0.1,\n    0.1, 0.1, 0.1,\n    0.1",
            1,
        ),
    ));
    assert!(m.contains("actuator.dc_motor.coulomb_friction[0]"), "{m}");
}

#[test]
fn shipped_robots_read_ideal_sensors() {
    for robot in ["anymal", "aliengo"] {
        let c = RobotConfig::load(&robots().join(robot).join("robot.toml")).unwrap_or_else(|e| panic!("{e}"));
        assert!(c.sensors.is_ideal(), "{robot}: the shipped artifacts were made with ideal sensors");
    }
}

#[test]
fn sensor_settings_load_and_bad_ones_are_named() {
    let text = anymal_toml()
        .replace("latency_ticks = 0", "latency_ticks = 2")
        .replace("joint_vel = 0.0  # joint velocities", "joint_vel = 0.3  # joint velocities");
    let c = load_variant("sensors-on", &text).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!((c.sensors.latency_ticks, c.sensors.noise.joint_vel, c.sensors.noise.height), (2, 0.3, 0.0));
    let m = message(load_variant(
        "sensors-latency",
        &anymal_toml().replace("latency_ticks = 0", "latency_ticks = 51"),
    ));
    assert!(m.contains("sensors.latency_ticks") && m.contains("51"), "{m}");
    let m = message(load_variant("sensors-std", &anymal_toml().replace("ang_vel = 0.0", "ang_vel = -1.0")));
    assert!(m.contains("sensors.noise_std.ang_vel"), "{m}");
    let m = message(load_variant("sensors-key", &anymal_toml().replace("height = 0.0 ", "heigth = 0.0 ")));
    assert!(m.contains("heigth"), "{m}");
}

/// `[monitor]` (issue 33): the shipped files state the monitor off with fitted tolerances;
/// a bad action, gap or tolerance names its field.
#[test]
fn the_monitor_table_is_read_and_checked() {
    use firmware::monitor::MonitorAction;
    let shipped = RobotConfig::load(&robots().join("anymal/robot.toml")).unwrap();
    assert_eq!(shipped.monitor.action, MonitorAction::Off);
    assert_eq!(shipped.monitor.joint_vel_tol, 12.5);
    let base = anymal_toml();
    let with = |line: &str, value: &str| {
        let edited: String =
            base.lines()
                .map(|l| {
                    if l.starts_with(&format!("{line} ")) {
                        format!("{line} = {value}")
                    } else {
                        l.to_string()
                    }
                })
                .collect::<Vec<_>>()
                .join("\n");
        load_variant(&format!("monitor-{line}"), &edited)
    };
    assert_eq!(with("action", "\"flag\"").unwrap().monitor.action, MonitorAction::Flag);
    assert!(message(with("action", "\"loud\"")).contains("field `monitor.action`"));
    assert!(message(with("max_gap_ticks", "0")).contains("field `monitor.max_gap_ticks`"));
    assert!(message(with("ang_vel_tol", "-1.0")).contains("field `monitor.ang_vel_tol`"));
    assert!(message(with("up_norm_tol", "nan")).contains("field `monitor.up_norm_tol`"));
}
