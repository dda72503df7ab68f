//! `host-sim eval` on a tiny configuration: determinism (same seed, same table; 1 vs 2
//! threads, same table), the files it writes, the missing-mask note, bad inputs.

mod support;
use support::temp_dir;

use firmware::attack::star::MaskBody;
use firmware::attack::AttackSpec;
use firmware::demo::{random_mask, random_victim};
use firmware::image::RobotId;
use firmware::policy::VictimBody;
use firmware::rng::FirmwareRng;
use host_sim::eval::report::{EvalMeta, RobotEval};
use host_sim::eval::rows::Plan;
use host_sim::eval::{evaluate, run, EvalOptions};
use host_sim::options::PairedRuns;
use host_sim::params::Params;
use host_sim::robot_config::RobotConfig;
use host_sim::robots::load_named;

fn robot() -> RobotConfig {
    load_named("anymal").unwrap_or_else(|e| panic!("{e}"))
}

fn mask() -> Params<MaskBody> {
    let mut m = Params::<MaskBody>::zeroed();
    random_mask(m.get_mut(), &mut FirmwareRng::seed_from_u64(11));
    m
}

/// A random victim (its actions depend on the observation, so the attacks bite).
fn victim() -> Params<VictimBody> {
    let mut v = Params::<VictimBody>::zeroed();
    random_victim(v.get_mut(), &mut FirmwareRng::seed_from_u64(5));
    v
}

fn meta(seed: u64) -> EvalMeta {
    EvalMeta {
        robot: "anymal".into(),
        budget: firmware::attack::Budget::normalised(0.1),
        episodes: 2,
        control_steps: 6,
        seed,
        victim: "random".into(),
        mask: Some("random".into()),
        command: "test".into(),
        extra_notes: vec![],
    }
}

/// All 18 rows x 2 episodes x 6 control steps on `threads` workers.
fn tiny(threads: usize, seed: u64) -> RobotEval {
    let (robot, victim, mask) = (robot(), victim(), mask());
    let plan = Plan {
        robot: &robot,
        victim: host_sim::victim::PolicyRef::Fixed(victim.get()),
        nets: firmware::attack::AttackNets::mask(Some(mask.get())),
        budget: firmware::attack::BudgetSpec::new(0.1, firmware::attack::BudgetUnit::Normalised),
        episodes: 2,
        control_steps: 6,
        seed,
    };
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap_or_else(|e| panic!("{e}"));
    let bar = indicatif::ProgressBar::hidden();
    pool.install(|| evaluate(&plan, meta(seed), threads, &bar)).unwrap_or_else(|e| panic!("{e:#}"))
}

#[test]
fn same_seed_same_table_any_thread_count() {
    let a = tiny(1, 3);
    let b = tiny(2, 3);
    let c = tiny(2, 4);
    // The paper's 18 rows, then the beyond-the-paper rows (MAD).
    let rows = 18 + AttackSpec::BEYOND.len();
    assert_eq!(a.rows.len(), rows);
    assert_eq!(a.rows[18..].iter().map(|r| r.spec).collect::<Vec<_>>(), AttackSpec::BEYOND);
    assert_eq!(a.rows, b.rows, "1 vs 2 threads");
    assert_eq!(a.comparisons, b.comparisons);
    assert_eq!(a.notes, b.notes);
    assert_eq!(a.rows[17].spec, AttackSpec::Star);
    assert_ne!(a.rows, c.rows, "another seed, other episode starts");
    // Sizes of what was applied: nothing without an attack, within the budget otherwise.
    assert_eq!((a.rows[0].linf_mean, a.rows[0].l2_mean), (0.0, 0.0));
    for r in &a.rows[1..] {
        assert!(r.linf_mean > 0.0 && r.linf_mean <= 0.1 + 1e-6, "{:?} {}", r.spec, r.linf_mean);
        assert!(r.l2_mean >= r.linf_mean && r.l2_mean <= 0.1 * 34f64.sqrt() + 1e-5);
    }
    assert_eq!(a.comparisons.len(), 3);
    let md = host_sim::eval::table::markdown(&a);
    assert!(md.contains("**") && md.contains("<u>") && md.contains("normalised observation units"));
}

fn tiny_opts(out: &std::path::Path) -> EvalOptions {
    EvalOptions {
        victim: Some("nominal".into()),
        runs: PairedRuns { episodes: 1, control_steps: 2, ..PairedRuns::default() },
        out: Some(out.to_path_buf()),
        ..EvalOptions::new("anymal")
    }
}

#[test]
fn writes_the_three_files_and_the_json() {
    let dir = temp_dir("files");
    let mask_path = dir.join("mask.img");
    host_sim::image_io::write_image(&mask_path, RobotId::Anymal, mask().get())
        .unwrap_or_else(|e| panic!("{e}"));
    let json = dir.join("all.json");
    let opts = EvalOptions { mask: Some(mask_path), json: Some(json.clone()), ..tiny_opts(&dir.join("out")) };
    let reports = run(&opts).unwrap_or_else(|e| panic!("{e:#}"));
    // No --eps and no --eps-unit: both conventions, the robot's default (raw) first.
    assert_eq!(reports.len(), 2);
    let rows = 18 + AttackSpec::BEYOND.len();
    assert_eq!(reports[0].rows.len(), rows);
    assert_eq!(reports[0].meta.budget.stated, 0.1, "robot.toml's attack.eps");
    assert_eq!(
        reports[0].meta.budget.unit,
        firmware::attack::BudgetUnit::Raw,
        "robot.toml's attack.eps_unit"
    );
    assert_eq!(reports[1].meta.budget.unit, firmware::attack::BudgetUnit::Normalised);
    for f in ["attacks_raw.md", "attacks_raw.csv", "attacks_raw.json", "attacks_normalised.md"] {
        assert!(dir.join("out").join(f).is_file(), "{f}");
    }
    let md = std::fs::read_to_string(dir.join("out/attacks_raw.md")).unwrap_or_default();
    // The paper's table beside ours (the rank agreement needs rows that differ: see
    // eval::paper's tests; this tiny standing run has none).
    assert!(md.contains("Beside the paper") && md.contains("| FGSM | - |"), "{md}");
    let csv = std::fs::read_to_string(dir.join("out/attacks_raw.csv")).unwrap_or_default();
    assert_eq!(csv.lines().count(), rows + 1);
    assert!(md.contains("| *beyond the paper* |") && md.contains("| MAD | 10 |"), "{md}");
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap_or_default()).unwrap_or_default();
    assert_eq!(doc["robots"][0]["robot"], "anymal");
    let command = doc["robots"][0]["command"].as_str().unwrap_or_default();
    assert!(command.starts_with("host-sim eval --robot anymal --victim nominal --mask "), "{command}");
    assert_eq!(doc["robots"][0]["rows"].as_array().map(Vec::len), Some(rows));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn missing_mask_skips_star_with_a_note_and_bad_inputs_are_errors() {
    let dir = temp_dir("inputs");
    let robot = robot();
    let choice = host_sim::eval::inputs::resolve_mask(None, &dir.join("none.img"), &robot)
        .unwrap_or_else(|e| panic!("{e:#}"));
    match choice {
        host_sim::eval::inputs::MaskChoice::Missing(note) => {
            assert!(note.contains("STAR row skipped"), "{note}")
        }
        host_sim::eval::inputs::MaskChoice::Loaded { .. } => panic!("no mask file, yet loaded"),
    }
    let explicit = host_sim::eval::inputs::resolve_mask(Some(&dir.join("none.img")), &dir.join("x"), &robot);
    assert!(explicit.is_err(), "an explicit mask that does not exist is an error");
    let missing_victim = host_sim::eval::inputs::resolve_victim(None, &dir.join("victim.img"), &robot);
    let msg = format!("{:#}", missing_victim.err().map(|e| e.to_string()).unwrap_or_default());
    assert!(msg.contains("no trained victim"), "{msg}");
    let bad = |o: EvalOptions| run(&o).is_err();
    assert!(bad(EvalOptions {
        budget: host_sim::bounds::BudgetOptions { eps: Some(f32::NAN), eps_unit: None },
        ..tiny_opts(&dir)
    }));
    assert!(bad(EvalOptions { runs: PairedRuns { episodes: 0, ..tiny_opts(&dir).runs }, ..tiny_opts(&dir) }));
    assert!(bad(EvalOptions { robot: "spot".into(), ..tiny_opts(&dir) }));
    assert!(bad(EvalOptions { robot: "all".into(), mask: Some(dir.join("m.img")), ..tiny_opts(&dir) }));
    assert!(bad(EvalOptions { victim: Some(dir.join("v.img").display().to_string()), ..tiny_opts(&dir) }));
    let _ = std::fs::remove_dir_all(&dir);
}

/// The budget-unit finding, checked on the result (it can fail): in raw sensor units the
/// paper's eps makes FGSM cost the shipped ANYmal victim more than 10% of its reward over
/// 20 paired episodes (in normalised units it costs about 1.5%).
#[test]
fn fgsm_in_raw_units_costs_the_shipped_anymal_victim_over_10_percent() {
    let robot = robot();
    let dir = host_sim::robots::robots_dir().join("anymal");
    let shipped = host_sim::victim::load_victim(&dir.join("victim.img")).unwrap_or_else(|e| panic!("{e}"));
    let plan = Plan {
        robot: &robot,
        victim: host_sim::victim::PolicyRef::Fixed(shipped.body.get()),
        nets: firmware::attack::AttackNets::default(),
        budget: robot.attack_budget,
        episodes: 20,
        control_steps: 400,
        seed: 1,
    };
    assert_eq!(robot.attack_budget.unit, firmware::attack::BudgetUnit::Raw, "robot.toml's default");
    let row = |spec| host_sim::eval::rows::run_row(&plan, spec, &|| {}).unwrap_or_else(|e| panic!("{e}"));
    let clean = row(AttackSpec::None).reward.mean;
    let fgsm = row(AttackSpec::Fgsm).reward.mean;
    let drop = 100.0 * (clean - fgsm) / clean;
    assert!(drop > 10.0, "FGSM at eps 0.1 raw drops the reward {drop:.1}% ({clean:.4} -> {fgsm:.4})");
}

/// `eval --monitor ACTION` (issue 33 item 6): the table with the monitor acting goes to its own
/// files beside the plain one, and says so in its notes; the plain table is not written.
#[test]
fn a_monitored_table_goes_beside_the_plain_one() {
    let dir = temp_dir("monitor");
    let opts = EvalOptions {
        monitor: Some(firmware::monitor::MonitorAction::Substitute),
        budget: host_sim::bounds::BudgetOptions {
            eps: None,
            eps_unit: Some(firmware::attack::BudgetUnit::Raw),
        },
        ..tiny_opts(&dir)
    };
    let reports = host_sim::eval::run(&opts).unwrap_or_else(|e| panic!("{e:#}"));
    for ext in ["md", "csv", "json"] {
        assert!(dir.join(format!("attacks_raw_monitor-substitute.{ext}")).is_file(), "{ext}");
    }
    assert!(!dir.join("attacks_raw.md").exists());
    assert!(
        reports[0].notes.iter().any(|n| n.starts_with("Sensor-consistency monitor: substitute")),
        "{:?}",
        reports[0].notes
    );
    let config = host_sim::shard::config_of(&opts).unwrap();
    assert_eq!(config["monitor"], "substitute", "a shard records the action");
    assert!(reports[0].meta.command.ends_with(" --monitor substitute"), "{}", reports[0].meta.command);
}
