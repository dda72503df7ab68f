//! The sensor-consistency monitor on the host (issue 33): robot.toml's `[monitor]` reaches
//! the controller every episode runs, flagging leaves the tick bit for bit unchanged, and
//! `host-sim monitor` sees the plain attacks and not the ones that know the monitor.

use firmware::attack::iterative::{Iterative, Method};
use firmware::attack::{AttackSpec, BudgetSpec, BudgetUnit};
use firmware::monitor::{MonitorAction, MonitorConfig};
use host_sim::batch::{run_batch, EvalSetup};
use host_sim::episode::EpisodeConfig;
use host_sim::robot_config::RobotConfig;

const PGD10: AttackSpec = AttackSpec::Iterative(Iterative { method: Method::Pgd, steps: 10 });

fn anymal(action: MonitorAction) -> RobotConfig {
    let r = host_sim::robots::load_named("anymal").unwrap();
    RobotConfig { monitor: MonitorConfig { action, ..r.monitor }, ..r }
}

fn pgd_episodes(
    robot: &RobotConfig,
    adaptive: Option<MonitorConfig>,
) -> Vec<host_sim::episode::EpisodeResult> {
    let dir = host_sim::robots::robots_dir().join("anymal");
    let victim = host_sim::eval::inputs::resolve_victim(None, &dir.join("victim.img"), robot).unwrap().body;
    let budget = BudgetSpec::new(0.1, BudgetUnit::Raw).resolve_with_std(&victim.as_ref().obs_std());
    let setup = EvalSetup {
        robot,
        victim: victim.as_ref(),
        nets: firmware::attack::AttackNets::mask(None),
        attack: PGD10,
        star: firmware::attack::star::StarParams::default(),
        adaptive,
        budget,
        seed: 3,
        episode: EpisodeConfig { control_steps: 80, end_on_fall: false, record: false },
    };
    run_batch(&setup, 2, &|| {}).unwrap()
}

#[test]
fn flagging_leaves_the_tick_unchanged_and_counts_alarms() {
    let off = pgd_episodes(&anymal(MonitorAction::Off), None);
    let flag = pgd_episodes(&anymal(MonitorAction::Flag), None);
    for (a, b) in off.iter().zip(&flag) {
        assert_eq!(a.summary.trace_digest, b.summary.trace_digest);
        assert_eq!(a.summary.monitor, None);
        let counts = b.summary.monitor.expect("counts with the monitor on");
        assert_eq!(counts.checked, 80);
        assert!(counts.alarms > 40, "PGD-10 at raw 0.1 flagged on {} of 80 ticks", counts.alarms);
    }
    // Substituting changes what the policy sees, so the trace.
    let sub = pgd_episodes(&anymal(MonitorAction::Substitute), None);
    assert_ne!(sub[0].summary.trace_digest, off[0].summary.trace_digest);
    // An attacker that knows the tolerances stays under them almost always.
    let flagged = anymal(MonitorAction::Flag);
    let aware = pgd_episodes(&flagged, Some(flagged.monitor));
    for e in &aware {
        let counts = e.summary.monitor.unwrap();
        assert!(counts.alarms <= 4, "monitor-aware PGD-10 flagged on {} of 80 ticks", counts.alarms);
    }
}

#[test]
fn the_study_writes_its_tables() {
    use host_sim::monitor_study::{markdown, run, MonitorOptions};
    let o = MonitorOptions {
        robot: "aliengo".into(),
        victim: None,
        budget: host_sim::bounds::BudgetOptions { eps: None, eps_unit: Some(BudgetUnit::Raw) },
        sensors: None,
        runs: host_sim::options::PairedRuns { episodes: 2, control_steps: 40, seed: 1, threads: Some(2) },
        report: host_sim::options::OutputOptions { out: None, quiet: true },
    };
    let s = run(&o).unwrap();
    assert_eq!(s.units.len(), 1);
    let rows = &s.units[0].rows;
    let alarms = |name: &str| {
        rows.iter().find(|r| r.name == name).unwrap_or_else(|| panic!("{name}")).alarms_flag_pct.mean
    };
    assert!(alarms("No Attack") < 5.0, "false alarms {}", alarms("No Attack"));
    assert!(alarms("FGSM") > 50.0 && alarms("FGSM (monitor-aware)") < 10.0);
    assert!(s.clean_noisy.ang_vel > s.clean_ideal.ang_vel, "noise raises the residuals");
    let md = markdown(&s);
    assert!(md.contains("| STAR (monitor-aware) |") && md.contains("## raw units"), "{md}");
}

/// Both of issue 33's features on an imported policy: the Isaac Lab ONNX fixture, imported
/// with the one command, is monitored (the monitor reads the robot's sensors, whatever the
/// policy's input layout) and certified (CROWN's bound at least what PGD reached).
#[test]
fn the_monitor_and_certify_run_an_imported_policy() {
    use host_sim::monitor_study::{run, MonitorOptions};
    let dir = std::env::temp_dir().join(format!("host-sim-monitor-imported-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let image = dir.join("policy.img");
    let onnx =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/fixtures/onnx/isaac_lab_anymal.onnx");
    let run_cli = |args: &[&str]| {
        use clap::Parser;
        let line: Vec<&str> = std::iter::once("host-sim").chain(args.iter().copied()).collect();
        let cli = host_sim::cli::Cli::try_parse_from(&line).unwrap();
        host_sim::cli::execute(cli.command.unwrap(), &line.join(" ")).unwrap_or_else(|e| panic!("{e:#}"))
    };
    let s = |p: &std::path::Path| p.to_str().unwrap().to_string();
    run_cli(&[
        "import",
        "--onnx",
        &s(&onnx),
        "--robot",
        "anymal",
        "--layout",
        "legged-gym",
        "--out",
        &s(&image),
    ]);
    let o = MonitorOptions {
        robot: "anymal".into(),
        victim: Some(s(&image)),
        budget: host_sim::bounds::BudgetOptions { eps: None, eps_unit: Some(BudgetUnit::Raw) },
        sensors: None,
        runs: host_sim::options::PairedRuns { episodes: 1, control_steps: 40, seed: 1, threads: Some(2) },
        report: host_sim::options::OutputOptions { out: Some(dir.join("out")), quiet: true },
    };
    let study = run(&o).unwrap();
    let rows = &study.units[0].rows;
    let fgsm = rows.iter().find(|r| r.name == "FGSM").unwrap().alarms_flag_pct.mean;
    let aware = rows.iter().find(|r| r.name == "FGSM (monitor-aware)").unwrap().alarms_flag_pct.mean;
    assert!(fgsm > aware, "imported policy: FGSM flagged {fgsm}%, monitor-aware {aware}%");
    let out = dir.join("certify");
    run_cli(&[
        "certify",
        "--robot",
        "anymal",
        "--policy",
        &s(&image),
        "--episodes",
        "1",
        "--control-steps",
        "8",
        "--every",
        "4",
        "--threads",
        "2",
        "--out",
        &s(&out),
    ]);
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("certify.json")).unwrap()).unwrap();
    assert!(!j["states"].as_array().unwrap().is_empty(), "{j}");
    let _ = std::fs::remove_dir_all(&dir);
}
