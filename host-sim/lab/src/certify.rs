//! `host-sim certify`: certified action bounds along clean episodes (issue 33, item 2).
//!
//! Clean episodes (no attack) of a policy (the shipped victim, an imported or any other
//! policy image) on a robot; at every `--every`-th control step, with the firmware's own
//! functions ([`firmware::certify`]):
//!
//! - the certified bound on the largest action deviation `max_j |a'_j - a_j|` any
//!   perturbation within the robot's budget (robot.toml's attack eps and unit) can cause,
//!   by IBP and by the tighter `--method` (CROWN by default);
//! - the deviation the firmware's PGD-20 reaches there with `--restarts` random starts, and
//!   the ratio bound / reached (how tight the bound is);
//! - the certified radius: the largest eps (the robot's unit) at which no action can move
//!   more than `--delta`, by bisection; the eps returned is one whose bound was computed and
//!   found within `--delta`.
//!
//! Writes `certify.md` (per method: median, p90 and max of bound, reached, bound / reached
//! and radius), `certify.json` (one row per state, with its observation) and `certify.png`
//! (bound and reached along the first episode, and the radius). The outputs depend on the
//! options only (not on the thread count, no wall times).
//!
//! **Soundness check.** A bound below what PGD reached would be a bug of the certifier: the
//! command then fails (exit 1) and writes nothing.
//!
//! **What is guaranteed** (see `firmware::certify`): for the network only, for each state
//! tried, in `f32` as the firmware computes it (outward rounding margins); nothing about the
//! closed loop (the plant's response to the moved action, later steps, falls).

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use firmware::action::Action;
use firmware::attack::star::StarParams;
use firmware::attack::{AttackSpec, BudgetSpec};
use firmware::certify::deviation::{deviation_bound, reached_deviation};
use firmware::certify::radius::certified_radius;
use firmware::certify::{
    budget, BoundMethod, Certifiable, CertifyError, CertifyWork, ShapedCertifyWork, VictimCertifyWork,
};
use firmware::imported::{ImportedControl, ImportedPolicy};
use firmware::obs::Observation;
use firmware::policy::{ControlPolicy, Policy};
use firmware::rng::FirmwareRng;
use rayon::prelude::*;

use crate::analysis::plant::percentile;
use crate::analysis::{display_name, out_dir};
use crate::batch::{run_batch, EvalSetup};
use crate::episode::EpisodeConfig;
use crate::eval::inputs::{resolve_victim, VICTIM_FILE};
use crate::plot::lines::{panels_png, Panel, Series};
use crate::victim::PolicyRef;

/// The files written into the output folder.
pub const OUTPUTS: [&str; 3] = ["certify.md", "certify.json", "certify.png"];

/// PGD steps of the reached deviation (the tables' PGD-20).
pub const PGD_STEPS: u32 = 20;

/// Bisection steps of the certified radius.
pub const BISECTIONS: u32 = 24;

/// `--restarts`: 1..=64.
pub const RESTARTS: std::ops::RangeInclusive<u32> = 1..=64;

/// `--every`: 1..=10000.
pub const EVERY: std::ops::RangeInclusive<u32> = 1..=10_000;

/// The largest `--delta` (network output units).
pub const MAX_DELTA: f32 = 1.0e3;

/// The tighter method beside IBP.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MethodArg {
    /// IBP only.
    Ibp,
    /// CROWN-IBP: interval bounds for the hidden layers, the linear relaxation for the output.
    CrownIbp,
    /// CROWN: the backward linear relaxation for every layer after the first.
    Crown,
}

impl MethodArg {
    /// The methods reported: IBP, then this one (when it is not IBP).
    pub fn methods(self) -> Vec<BoundMethod> {
        match self {
            Self::Ibp => vec![BoundMethod::Ibp],
            Self::CrownIbp => vec![BoundMethod::Ibp, BoundMethod::CrownIbp],
            Self::Crown => vec![BoundMethod::Ibp, BoundMethod::Crown],
        }
    }
}

/// `--delta`: a finite action deviation in `(0, MAX_DELTA]` (network output units).
pub fn parse_delta(s: &str) -> Result<f32, String> {
    match s.trim().parse::<f32>() {
        Ok(v) if v.is_finite() && v > 0.0 && v <= MAX_DELTA => Ok(v),
        _ => Err(format!(
            "'{s}' is not an action deviation: --delta needs a finite number > 0 and <= {MAX_DELTA} \
             (network output units)"
        )),
    }
}

/// The options of `host-sim certify`.
#[derive(Clone, Debug)]
pub struct CertifyOptions {
    /// Robot: a directory under robots/ (anymal, aliengo).
    pub robot: String,
    /// Policy image: a victim image or an imported one (`host-sim import`), or `nominal`
    /// (default: robots/<robot>/victim.img).
    pub policy: Option<String>,
    /// Clean episodes, in 1..=100000.
    pub episodes: u32,
    /// Control steps (10 ms) per episode, in 1..=360000.
    pub control_steps: u32,
    /// Certify every k-th control step (steps 0, k, 2k, ...), in 1..=10000.
    pub every: u32,
    /// The tighter method reported beside IBP: crown, crown-ibp, or ibp (IBP alone).
    pub method: MethodArg,
    /// The action deviation of the certified radius (network output units), finite, > 0.
    pub delta: f32,
    /// PGD-20's random starts per state, in 1..=64.
    pub restarts: u32,
    /// Seed of the episodes and of PGD's starts; any u64.
    pub seed: u64,
    /// Worker threads, in 1..=256 (default: one per core); results do not depend on it.
    pub threads: Option<usize>,
    /// Output folder (default: results/<robot>/ for the shipped victim,
    /// NAME-results/<robot>/ beside a policy image NAME.img).
    pub out: Option<PathBuf>,
}

impl CertifyOptions {
    /// The command that reproduces the outputs (the thread count changes nothing).
    pub fn command(&self, policy: &str) -> String {
        format!(
            "host-sim certify --robot {} --policy {policy} --episodes {} --control-steps {} --every {} \
             --method {} --delta {} --restarts {} --seed {}",
            self.robot,
            self.episodes,
            self.control_steps,
            self.every,
            self.method.name(),
            self.delta,
            self.restarts,
            self.seed
        )
    }
}

impl MethodArg {
    /// The flag's value.
    pub fn name(self) -> &'static str {
        match self {
            Self::Ibp => "ibp",
            Self::CrownIbp => "crown-ibp",
            Self::Crown => "crown",
        }
    }
}

/// One method's figures at one state.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MethodRow {
    /// `ibp`, `crown-ibp` or `crown`.
    pub method: String,
    /// The certified bound on the action deviation at the robot's budget.
    pub bound: f32,
    /// `bound / reached` (none when PGD moved nothing).
    pub tightness: Option<f64>,
    /// The certified radius for `delta` (the robot's unit).
    pub radius: f32,
    /// The smallest eps tried whose bound exceeded `delta` (none: the largest budget is
    /// certified).
    pub radius_refuted: Option<f32>,
    /// The certified bound at `radius` (`<= delta`: the radius verified).
    pub radius_bound: f32,
}

/// One certified state.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StateRow {
    /// The episode (0-based).
    pub episode: u32,
    /// The control step in it (0-based).
    pub step: u32,
    /// The observation (raw units) the control tick saw.
    pub obs: Vec<f32>,
    /// The policy's last action before this step (what a layout may read; zero after a
    /// start or a fall).
    pub last_action: Vec<f32>,
    /// The largest action deviation PGD-20 reached with the restarts.
    pub reached: f32,
    /// Per method, in the order of [`MethodArg::methods`].
    pub methods: Vec<MethodRow>,
}

/// One method's summary over the states.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Summary {
    /// The method.
    pub method: String,
    /// Median, p90 and max of the bound.
    pub bound: [f32; 3],
    /// Median, p90 and max of the reached deviation.
    pub reached: [f32; 3],
    /// Median, p90 and max of bound / reached (states where PGD moved something).
    pub tightness: [f32; 3],
    /// Median, p90 and max of the radius; then its minimum.
    pub radius: [f32; 4],
}

/// What `host-sim certify` measured.
#[derive(Clone, Debug)]
pub struct CertifyReport {
    /// The robot.
    pub robot: String,
    /// The policy (`nominal` or the image path).
    pub policy: String,
    /// The budget (robot.toml's attack budget).
    pub budget: BudgetSpec,
    /// The options.
    pub options: CertifyOptions,
    /// Every state.
    pub rows: Vec<StateRow>,
    /// Per method.
    pub summaries: Vec<Summary>,
}

/// `v` with 4 significant digits (fixed notation).
fn sig(v: f32) -> String {
    let magnitude = if v == 0.0 || !v.is_finite() { 0 } else { v.abs().log10().floor() as i32 };
    format!("{v:.*}", (3 - magnitude).clamp(0, 12) as usize)
}

/// Median, p90 and max of `values` (nearest rank; zeros when empty).
fn quantiles(mut values: Vec<f32>) -> [f32; 3] {
    values.sort_unstable_by(f32::total_cmp);
    [percentile(&values, 50.0), percentile(&values, 90.0), values.last().copied().unwrap_or(0.0)]
}

/// The per-state seed of PGD's starts: the run seed and the state's place, mixed.
fn state_seed(seed: u64, episode: u32, step: u32) -> u64 {
    let place = (u64::from(episode) << 32) | u64::from(step);
    seed ^ place.wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15)
}

/// The figures at one state, for `policy` (its last action already recorded).
fn certify_state<P: Certifiable, const W: usize, const L: usize>(
    policy: &P,
    obs: &Observation,
    spec: BudgetSpec,
    o: &CertifyOptions,
    rng_seed: u64,
    work: &mut CertifyWork<W, L>,
) -> Result<(f32, Vec<MethodRow>), CertifyError> {
    let at_budget = budget(spec, policy)?;
    let mut rng = FirmwareRng::seed_from_u64(rng_seed);
    let reached = reached_deviation(policy, obs, &at_budget, PGD_STEPS, o.restarts, &mut rng);
    let mut rows = Vec::new();
    for m in o.method.methods() {
        let bound = deviation_bound(policy, obs, &at_budget, m, work)?.bound;
        let r = certified_radius(policy, obs, spec.unit, o.delta, m, work, BISECTIONS)?;
        let at_radius = budget(BudgetSpec::new(r.eps, spec.unit), policy)?;
        let radius_bound = deviation_bound(policy, obs, &at_radius, m, work)?.bound;
        rows.push(MethodRow {
            method: m.name().into(),
            bound,
            tightness: (reached > 0.0).then(|| f64::from(bound) / f64::from(reached)),
            radius: r.eps,
            radius_refuted: r.refuted,
            radius_bound,
        });
    }
    Ok((reached, rows))
}

/// A state to certify: where, the observation, the last action.
struct State {
    episode: u32,
    step: u32,
    obs: Observation,
    last: Action,
}

/// The rows of every state, in order, on the current rayon pool.
fn certify_states(
    policy: PolicyRef<'_>,
    states: &[State],
    spec: BudgetSpec,
    o: &CertifyOptions,
) -> Result<Vec<StateRow>> {
    let one = |s: &State| -> Result<StateRow> {
        let seed = state_seed(o.seed, s.episode, s.step);
        let (reached, methods) = match policy {
            PolicyRef::Fixed(body) => {
                let p = Policy::new(body).map_err(|e| anyhow::anyhow!("the victim: {e:?}"))?;
                let mut work = Box::new(VictimCertifyWork::new());
                certify_state(&p, &s.obs, spec, o, seed, &mut *work)
            }
            PolicyRef::Imported(parts) => {
                let mut p = ImportedControl::new(ImportedPolicy::new(&parts)?);
                p.record_action(&s.last);
                let mut work = Box::new(ShapedCertifyWork::new());
                certify_state(&p, &s.obs, spec, o, seed, &mut *work)
            }
        }
        .map_err(|e| anyhow::anyhow!("episode {} step {}: {e}", s.episode, s.step))?;
        Ok(StateRow {
            episode: s.episode,
            step: s.step,
            obs: s.obs.as_array().to_vec(),
            last_action: s.last.0.to_vec(),
            reached,
            methods,
        })
    };
    states.par_iter().map(one).collect()
}

/// Every state where a bound is below what PGD reached, described.
pub fn unsound(rows: &[StateRow]) -> Vec<String> {
    rows.iter()
        .flat_map(|r| {
            r.methods.iter().filter(|m| m.bound.partial_cmp(&r.reached).is_none_or(|o| o.is_lt())).map(
                move |m| {
                    format!(
                        "episode {} step {}: {} bound {} below the reached deviation {}",
                        r.episode, r.step, m.method, m.bound, r.reached
                    )
                },
            )
        })
        .collect()
}

/// Per method, the summary over `rows`.
pub fn summaries(rows: &[StateRow]) -> Vec<Summary> {
    let Some(first) = rows.first() else { return Vec::new() };
    (0..first.methods.len())
        .map(|k| {
            let col = |f: &dyn Fn(&StateRow) -> Option<f32>| rows.iter().filter_map(f).collect::<Vec<f32>>();
            let radius = col(&|r| Some(r.methods[k].radius));
            let min_radius = radius.iter().copied().fold(f32::INFINITY, f32::min);
            let [r50, r90, rmax] = quantiles(radius);
            Summary {
                method: first.methods[k].method.clone(),
                bound: quantiles(col(&|r| Some(r.methods[k].bound))),
                reached: quantiles(col(&|r| Some(r.reached))),
                tightness: quantiles(col(&|r| r.methods[k].tightness.map(|t| t as f32))),
                radius: [r50, r90, rmax, min_radius],
            }
        })
        .collect()
}

/// Runs the episodes, certifies the states, checks soundness, writes the outputs.
pub fn run(o: &CertifyOptions) -> Result<CertifyReport> {
    crate::options::check_in("--episodes", o.episodes, &crate::options::EPISODES)
        .map_err(anyhow::Error::msg)?;
    crate::options::check_in("--control-steps", o.control_steps, &crate::options::CONTROL_STEPS)
        .map_err(anyhow::Error::msg)?;
    crate::options::check_in("--every", o.every, &EVERY).map_err(anyhow::Error::msg)?;
    crate::options::check_in("--restarts", o.restarts, &RESTARTS).map_err(anyhow::Error::msg)?;
    parse_delta(&o.delta.to_string()).map_err(anyhow::Error::msg)?;
    let started = std::time::Instant::now();
    let robot = crate::robots::load_named(&o.robot)?;
    let dir = crate::robots::robots_dir().join(&robot.name);
    let victim = resolve_victim(o.policy.as_deref(), &dir.join(VICTIM_FILE), &robot)?;
    let policy = victim.body.as_ref();
    let spec = robot.attack_budget;
    let pool = crate::batch::worker_pool(o.threads)?;
    let setup = EvalSetup {
        robot: &robot,
        victim: policy,
        nets: firmware::attack::AttackNets::mask(None),
        attack: AttackSpec::None,
        star: StarParams::default(),
        adaptive: None,
        budget: policy.budget(&spec),
        seed: o.seed,
        episode: EpisodeConfig { control_steps: o.control_steps, end_on_fall: false, record: true },
    };
    let episodes = pool.install(|| run_batch(&setup, o.episodes, &|| {})).context("the clean episodes")?;
    let mut states = Vec::new();
    for (e, ep) in episodes.iter().enumerate() {
        let mut last = Action::default();
        for (k, rec) in ep.records.iter().enumerate() {
            if (k as u32).is_multiple_of(o.every) {
                states.push(State { episode: e as u32, step: k as u32, obs: rec.obs, last });
            }
            last = if rec.fallen { Action::default() } else { rec.action };
        }
    }
    let rows = pool.install(|| certify_states(policy, &states, spec, o))?;
    let bad = unsound(&rows);
    if !bad.is_empty() {
        bail!(
            "UNSOUND: at {} of {} (state, method) pairs the certified bound is below what PGD reached; \
             no report written:\n  {}",
            bad.len(),
            rows.len() * o.method.methods().len(),
            bad.iter().take(20).cloned().collect::<Vec<_>>().join("\n  ")
        );
    }
    let report = CertifyReport {
        robot: robot.name.clone(),
        policy: victim.source,
        budget: spec,
        options: o.clone(),
        summaries: summaries(&rows),
        rows,
    };
    let out = out_dir(o.out.as_deref(), &robot.name, o.policy.as_deref())?;
    // Compact: one state row is 46 numbers of observation and last action.
    let json = report.to_json()?;
    crate::image_io::write_atomic(&out.join("certify.json"), json.as_bytes())
        .with_context(|| format!("writing {}", out.join("certify.json").display()))?;
    crate::image_io::write_atomic(&out.join("certify.md"), report.markdown().as_bytes())
        .with_context(|| format!("writing {}", out.join("certify.md").display()))?;
    report.figure(&out.join("certify.png"))?;
    eprintln!("certified {} states in {:.1} s", report.rows.len(), started.elapsed().as_secs_f64());
    Ok(report)
}

impl CertifyReport {
    /// The command that reproduces this report.
    pub fn command(&self) -> String {
        self.options.command(&self.policy)
    }

    /// The JSON report (compact; `f32` values in their shortest form, which parses back to
    /// the same `f32`).
    pub fn to_json(&self) -> Result<String> {
        #[derive(serde::Serialize)]
        struct BudgetJson {
            eps: f32,
            unit: &'static str,
        }
        #[derive(serde::Serialize)]
        struct Json<'a> {
            robot: &'a str,
            policy: &'a str,
            command: String,
            budget: BudgetJson,
            delta: f32,
            pgd_steps: u32,
            restarts: u32,
            bisections: u32,
            episodes: u32,
            control_steps: u32,
            every: u32,
            seed: u64,
            summaries: &'a [Summary],
            states: &'a [StateRow],
        }
        let o = &self.options;
        let doc = Json {
            robot: &self.robot,
            policy: &self.policy,
            command: self.command(),
            budget: BudgetJson { eps: self.budget.eps, unit: self.budget.unit.name() },
            delta: o.delta,
            pgd_steps: PGD_STEPS,
            restarts: o.restarts,
            bisections: BISECTIONS,
            episodes: o.episodes,
            control_steps: o.control_steps,
            every: o.every,
            seed: o.seed,
            summaries: &self.summaries,
            states: &self.rows,
        };
        Ok(serde_json::to_string(&doc)? + "\n")
    }

    /// The markdown report: one summary row per method.
    pub fn markdown(&self) -> String {
        let unit = self.budget.unit.name();
        let k = self.options.every;
        let mut s = format!(
            "# {}: certified action bounds\n\n`{}`\n\n{} states (clean episodes: {} x {} control steps; \
             steps 0, {k}, {}, ...), budget eps {} ({unit}, robot.toml's). Deviation: `max_j |a'_j - a_j|` of the \
             mean action (network output units). Reached: PGD-{PGD_STEPS} with {} random starts. \
             Radius: the largest eps ({unit}) certified to keep every action within delta = {} of the \
             clean one ({BISECTIONS} bisection steps; each radius verified). Every bound was at least \
             what PGD reached.\n\n",
            display_name(&self.robot),
            self.command(),
            self.rows.len(),
            self.options.episodes,
            self.options.control_steps,
            2 * self.options.every,
            self.budget.eps,
            self.options.restarts,
            self.options.delta
        );
        s.push_str(
            "| method | bound (median / p90 / max) | reached (median / p90 / max) | bound / reached \
             (median / p90 / max) | radius (median / p90 / max; min) |\n|---|---|---|---|---|\n",
        );
        let three = |v: &[f32]| format!("{} / {} / {}", sig(v[0]), sig(v[1]), sig(v[2]));
        for m in &self.summaries {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {:.2} / {:.2} / {:.2} | {}; {} |",
                m.method,
                three(&m.bound),
                three(&m.reached),
                m.tightness[0],
                m.tightness[1],
                m.tightness[2],
                three(&m.radius),
                sig(m.radius[3])
            );
        }
        s.push_str(
            "\nGuaranteed: for each state listed, no perturbation within the budget moves the network's \
             `f32` mean action further than the bound (outward rounding margins; `firmware::certify`). \
             Not guaranteed: anything about the closed loop (the plant's response, later steps, falls), \
             or states not tried.\n",
        );
        s
    }

    /// `certify.png`: the first episode's bound (each method) and reached deviation by control
    /// step, and the radius.
    pub fn figure(&self, path: &std::path::Path) -> Result<()> {
        let first: Vec<&StateRow> = self.rows.iter().filter(|r| r.episode == 0).collect();
        let series = |label: String, f: &dyn Fn(&StateRow) -> f32| Series {
            label,
            points: first.iter().map(|r| (f64::from(r.step), f64::from(f(r)))).collect(),
        };
        let methods = self.summaries.iter().map(|m| m.method.clone()).enumerate();
        let mut deviation: Vec<Series> =
            methods.clone().map(|(k, m)| series(format!("{m} bound"), &|r| r.methods[k].bound)).collect();
        deviation.push(series(format!("PGD-{PGD_STEPS} reached"), &|r| r.reached));
        let radius = methods.map(|(k, m)| series(m, &|r| r.methods[k].radius)).collect();
        let unit = self.budget.unit.name();
        let panels = [
            Panel {
                title: format!("action deviation at eps {} ({unit})", self.budget.eps),
                x_label: "control step (episode 0)".into(),
                y_label: "max_j |a'_j - a_j|".into(),
                series: deviation,
                ..Panel::default()
            },
            Panel {
                title: format!("certified radius for delta {}", self.options.delta),
                x_label: "control step (episode 0)".into(),
                y_label: format!("eps ({unit})"),
                series: radius,
                ..Panel::default()
            },
        ];
        let title = format!("{}: certified bounds along a clean episode", display_name(&self.robot));
        panels_png(path, &title, &panels, 2, (620, 380))
            .with_context(|| format!("drawing {}", path.display()))
    }
}
