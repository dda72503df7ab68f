//! `host-sim star-study`: the learned STAR mask against its own policy class and the
//! baselines on our victims (issues 7 and 34), as one paired run.
//!
//! STAR's perturbation is `eps * M_soft * sign(g)` with `M_soft` in `{beta, 1 - beta}` =
//! `{0.75, 0.25}`: by construction it never spends the full budget on any dimension, while
//! FGSM spends `eps` on all 34. The study separates the two things a mask can change, the
//! *budget* it spends and *where* it spends it, by running on the same seeded episodes:
//! - FGSM at `eps`, `0.75 eps` (STAR's largest per-dimension size) and `0.5 eps` (STAR's
//!   mean size with half the dimensions selected);
//! - STAR with constant masks: every dimension selected (`0.75 eps` everywhere, STAR's
//!   strongest possible *uniform* mask), none selected (`0.25 eps`), and the untrained
//!   prior (each dimension selected with p = 0.5 at every step);
//! - STAR with the shipped mask (sampled, as the paper; thresholded `M = [p > 0.5]`; against a
//!   sampled victim action; `beta = 1`) and any `--mask` images given.
//!
//! For every row: reward, velocity, falls (mean +- SD), L-inf and L2 sizes, a paired
//! Wilcoxon test against the shipped mask, and for STAR rows the per-dimension selection
//! frequency measured from the applied perturbations (`|eta_i| = 0.75 eps` when selected,
//! `0.25 eps` when not), with the five most selected dimensions and the selection entropy.
//! Output: `results/<robot>/star_study.{md,json}`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use firmware::attack::star::{MaskBody, MaskSampling, StarParams, StarTarget};
use firmware::attack::{AttackSpec, Budget, BudgetUnit};
use firmware::obs::{Perturbation, OBS_DIM};

use crate::batch::{run_batch, EvalSetup};
use crate::episode::{EpisodeConfig, EpisodeResult};
use crate::eval::inputs::{resolve_mask, resolve_victim, shown, MaskChoice, MASK_FILE, VICTIM_FILE};
use crate::eval::metrics::{EpisodeMetrics, RowStats};
use crate::options::{BudgetOptions, PairedRuns};
use crate::params::Params;
use crate::robot_config::RobotConfig;
use crate::star_train::model::AdvModel;

impl crate::shard::ShardedConfig for StudyOptions {
    fn check(&self) -> Result<()> {
        self.budget.check().and_then(|()| self.runs.check()).map_err(anyhow::Error::msg)
    }
}

/// The options of `host-sim star-study`.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct StudyOptions {
    /// Robot: anymal or aliengo.
    pub robot: String,
    /// The attack budget and its unit.
    pub budget: BudgetOptions,
    /// More STAR mask images to compare with the shipped one (repeatable).
    pub masks: Vec<PathBuf>,
    /// Episodes, their length, seed and threads (as `host-sim eval`).
    pub runs: PairedRuns,
    /// Output folder (default: results/<robot>/ for the shipped victim,
    /// NAME-results/<robot>/ beside a policy image NAME.img).
    pub out: Option<PathBuf>,
    /// Victim weights image (a victim or an imported policy), or `nominal` (default:
    /// robots/<robot>/victim.img).
    pub victim: Option<String>,
    /// `--shard I/N` and `--partials DIR`: run one shard of the episodes.
    #[serde(skip)]
    pub sharding: crate::shard::ShardOptions,
}

/// One row of the study: an attack, its budget scale and (for STAR) its mask.
struct Variant {
    name: String,
    attack: AttackSpec,
    eps_scale: f32,
    mask: Option<Params<MaskBody>>,
    star: StarParams,
}

/// One measured row.
#[derive(Clone, Debug, serde::Serialize)]
pub struct StudyRow {
    /// What the row runs.
    pub name: String,
    /// The budget it was given, in the study's unit.
    pub eps: f32,
    /// Reward per step, mean and SD over the episodes.
    pub reward_mean: f64,
    /// SD of the per-episode reward.
    pub reward_sd: f64,
    /// Forward velocity (m/s), mean over the episodes.
    pub velocity_mean: f64,
    /// SD of the per-episode velocity.
    pub velocity_sd: f64,
    /// Falls per control step (%), mean over the episodes.
    pub fall_rate_pct_mean: f64,
    /// Mean L-infinity size of the applied perturbations.
    pub linf_mean: f64,
    /// Mean L2 size of the applied perturbations.
    pub l2_mean: f64,
    /// Wilcoxon signed-rank p-value of the per-episode rewards against the shipped mask's.
    pub wilcoxon_p_vs_shipped_star: Option<f64>,
    /// STAR rows: how often each dimension was selected (index order).
    pub selection_frequency: Option<Vec<f64>>,
    /// STAR rows: the five most selected dimensions, "label (frequency)".
    pub most_selected: Option<Vec<String>>,
    /// STAR rows: the mean selection frequency of each group of dimensions (body height,
    /// orientation, body velocities, then each leg's angles and velocities).
    pub group_frequency: Option<Vec<(String, f64)>>,
    /// Per-episode rewards, episode order.
    pub per_episode_reward: Vec<f64>,
}

/// The whole study of one robot.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Study {
    /// Robot name.
    pub robot: String,
    /// The budget (as stated), in `eps_unit`.
    pub eps: f32,
    /// `raw` or `normalised`.
    pub eps_unit: &'static str,
    /// The 34 bounds applied at scale 1 (normalised units).
    pub eps_per_dim_normalised: Vec<f64>,
    /// Episodes per row.
    pub episodes: u32,
    /// Run seed.
    pub seed: u64,
    /// The command that reproduces it.
    pub command: String,
    /// The rows, in run order.
    pub rows: Vec<StudyRow>,
}

/// One episode of a study row, as the row's figures need it: the episode's metrics and,
/// for STAR rows, its selection counts (what a shard's partial records per task).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StudyEpisode {
    /// Reward, velocity, falls and perturbation sizes.
    pub metrics: EpisodeMetrics,
    /// STAR rows: the episode's selection sums.
    pub selection: Option<SelectionSum>,
}

/// The study's inputs, resolved: the robot, the victim, the budget and the rows.
struct Inputs {
    robot: RobotConfig,
    victim: crate::eval::inputs::VictimChoice,
    spec: firmware::attack::BudgetSpec,
    variants: Vec<Variant>,
}

impl Inputs {
    fn load(o: &StudyOptions) -> Result<Self> {
        o.runs.check().map_err(anyhow::Error::msg)?;
        let robot = crate::robots::load_named(&o.robot)?;
        let dir = crate::robots::robots_dir().join(&o.robot);
        let victim = resolve_victim(o.victim.as_deref(), &dir.join(VICTIM_FILE), &robot)?;
        let spec = o.budget.spec(&robot).map_err(anyhow::Error::msg)?;
        let variants = variants(o, &robot, &dir, spec.unit)?;
        Ok(Self { robot, victim, spec, variants })
    }

    /// The budget at scale 1 (per dimension, normalised units).
    fn budget(&self) -> Budget {
        self.victim.body.as_ref().budget(&self.spec)
    }

    /// Every row's batch setup and episode count.
    fn rows(&self, o: &StudyOptions) -> Vec<(EvalSetup<'_>, u32)> {
        let episode = EpisodeConfig { control_steps: o.runs.control_steps, end_on_fall: false, record: true };
        let victim = self.victim.body.as_ref();
        self.variants
            .iter()
            .map(|v| {
                let setup = EvalSetup {
                    robot: &self.robot,
                    victim,
                    nets: firmware::attack::AttackNets::mask(v.mask.as_ref().map(Params::get)),
                    attack: v.attack,
                    star: v.star,
                    adaptive: None,
                    budget: victim.budget(&self.spec.scaled(v.eps_scale)),
                    seed: o.runs.seed,
                    episode,
                };
                (setup, o.runs.episodes)
            })
            .collect()
    }

    /// The digests of the victim and of every row's mask, as partials record them.
    fn artifacts(&self) -> std::collections::BTreeMap<String, String> {
        let masks = self
            .variants
            .iter()
            .map(|v| (v.name.clone(), v.mask.as_ref().map(|m| crate::victim::mask_digest(m.get()))));
        crate::shard::digests(
            std::iter::once(("victim".to_string(), Some(self.victim.body.as_ref().digest()))).chain(masks),
        )
    }

    /// What `row` records of one episode.
    fn episode(&self, v: &Variant, budget: &Budget, result: &EpisodeResult) -> StudyEpisode {
        let selection = (v.attack == AttackSpec::Star).then(|| {
            SelectionSum::of(result.records.iter().map(|x| &x.perturbation), &budget.eps, v.star.beta)
        });
        StudyEpisode { metrics: EpisodeMetrics::of(result), selection }
    }
}

/// Runs the study, writes `star_study.{md,json}`, returns it. With `--shard`, runs only
/// that shard's episodes and writes its partial instead (the study returned is `None`).
pub fn run(o: &StudyOptions) -> Result<Option<Study>> {
    let inputs = Inputs::load(o)?;
    let pool = crate::batch::worker_pool(o.runs.threads)?;
    let rows = inputs.rows(o);
    let budget = inputs.budget();
    if let Some(shard) = o.sharding.shard {
        let record = |r: usize, result: &EpisodeResult| inputs.episode(&inputs.variants[r], &budget, result);
        let cmd = crate::shard::ShardCommand {
            command: "star-study",
            config: crate::shard::config_of(o)?,
            artifacts: inputs.artifacts(),
        };
        let tasks = || crate::batch::run_episode_tasks(&rows, shard, &|| {}, &record);
        eprint!("{}", crate::shard::run_shard(cmd, shard, o.sharding.partials.as_deref(), &pool, tasks)?);
        return Ok(None);
    }
    let bar = indicatif::ProgressBar::new(rows.len() as u64 * u64::from(o.runs.episodes));
    let episodes = inputs
        .variants
        .iter()
        .zip(&rows)
        .map(|(v, (setup, n))| {
            bar.set_message(v.name.clone());
            let results = pool
                .install(|| run_batch(setup, *n, &|| bar.inc(1)))
                .with_context(|| format!("study row {}", v.name))?;
            Ok(results.iter().map(|r| inputs.episode(v, &budget, r)).collect())
        })
        .collect::<Result<Vec<Vec<StudyEpisode>>>>()?;
    bar.finish_and_clear();
    finish(o, &inputs, &episodes).map(Some)
}

/// `host-sim merge` of star-study partials: the report the unsharded study writes, from
/// the merged episodes (the artifacts must still have the digests the partials name).
pub fn merge_shards(o: &StudyOptions, merged: &crate::shard::Merged) -> Result<String> {
    let inputs = Inputs::load(o)?;
    if inputs.artifacts() != merged.artifacts {
        anyhow::bail!(
            "the victim or the masks changed since the shards ran: their digests differ from the partials'"
        );
    }
    let episodes =
        crate::batch::records_by_row(inputs.variants.iter().map(|_| o.runs.episodes), &merged.records)?;
    Ok(markdown(&finish(o, &inputs, &episodes)?))
}

/// The study from every row's episodes; writes `star_study.{md,json}`.
fn finish(o: &StudyOptions, inputs: &Inputs, episodes: &[Vec<StudyEpisode>]) -> Result<Study> {
    let robot = &inputs.robot;
    let budget = inputs.budget();
    let layout = crate::obs_labels::leg_layout(robot).map_err(anyhow::Error::msg)?;
    let labels = crate::obs_labels::labels(&layout);
    let groups = selection_groups(&layout);
    let variants = &inputs.variants;
    let shipped = variants.iter().position(|v| v.name.starts_with("STAR, shipped"));
    let rows = variants
        .iter()
        .zip(episodes)
        .map(|(v, e)| row(v, e, &budget, shipped.map(|i| episodes[i].as_slice()), &labels, &groups))
        .collect();
    let spec = &inputs.spec;
    let command = format!(
        "host-sim star-study --robot {}{} --episodes {} --control-steps {} --seed {}{}",
        robot.name,
        crate::options::budget_tail(spec),
        o.runs.episodes,
        o.runs.control_steps,
        o.runs.seed,
        o.masks.iter().map(|m| format!(" --mask {}", shown(m))).collect::<String>()
    );
    let study = Study {
        robot: robot.name.clone(),
        eps: spec.eps,
        eps_unit: spec.unit.name(),
        eps_per_dim_normalised: crate::budget::per_dim(&budget),
        episodes: o.runs.episodes,
        seed: o.runs.seed,
        command,
        rows,
    };
    crate::analysis::announce_out(o.out.as_deref(), &robot.name, o.victim.as_deref());
    let out = crate::analysis::default_out(o.out.as_deref(), &robot.name, o.victim.as_deref());
    write(&study, &out)?;
    Ok(study)
}
/// Body height, orientation (the up-axis in the body frame), body velocities, then the legs
/// (each leg's angles and velocities), the groups the paper's claim names.
fn selection_groups(layout: &firmware::obs::LegLayout) -> Vec<crate::obs_labels::DimGroup> {
    use crate::obs_labels::DimGroup;
    use firmware::obs::idx;
    let mut g = vec![
        DimGroup { name: "body height".into(), dims: vec![idx::HEIGHT] },
        DimGroup { name: "orientation".into(), dims: idx::GRAVITY.collect() },
        DimGroup { name: "body velocities".into(), dims: vec![16, 17, 18, 19, 20, 21] },
    ];
    g.extend(crate::obs_labels::display_groups(layout).into_iter().filter(|d| d.name != "body"));
    g
}

fn constant_mask(bias: f32) -> Params<MaskBody> {
    let mut m = AdvModel::zeroed();
    m.parts_mut().mask.output.b = [bias; OBS_DIM];
    m.mask_body()
}

fn variants(o: &StudyOptions, robot: &RobotConfig, dir: &Path, unit: BudgetUnit) -> Result<Vec<Variant>> {
    let paper = StarParams::default();
    let plain = |name: &str, attack, eps_scale| Variant {
        name: name.into(),
        attack,
        eps_scale,
        mask: None,
        star: paper,
    };
    let star_with = |name: String, mask, star| Variant {
        name,
        attack: AttackSpec::Star,
        eps_scale: 1.0,
        mask: Some(mask),
        star,
    };
    let star = |name: String, mask| star_with(name, mask, paper);
    let full = StarParams { beta: 1.0, ..paper };
    let sampled = StarParams { target: StarTarget::SampledAction, ..paper };
    let mut v = vec![
        plain("No Attack", AttackSpec::None, 1.0),
        plain("FGSM, eps", AttackSpec::Fgsm, 1.0),
        plain("FGSM, 0.75 eps", AttackSpec::Fgsm, 0.75),
        plain("FGSM, 0.5 eps", AttackSpec::Fgsm, 0.5),
        star("STAR, every dimension selected (0.75 eps)".into(), constant_mask(30.0)),
        star("STAR, none selected (0.25 eps)".into(), constant_mask(-30.0)),
        star("STAR, untrained prior (p = 0.5)".into(), constant_mask(0.0)),
        star_with(
            "STAR, beta = 1, every dimension selected (eps everywhere)".into(),
            constant_mask(30.0),
            full,
        ),
    ];
    let default_mask = crate::provenance::default_mask_path(dir, unit);
    if let MaskChoice::Loaded { body, path } = resolve_mask(None, &default_mask, robot)? {
        let shown = shown(&path);
        v.push(star(format!("STAR, shipped mask ({shown})"), body.clone()));
        v.push(star_with(
            format!("STAR, shipped mask, thresholded M = [p > 0.5] ({shown})"),
            body.clone(),
            StarParams { sampling: MaskSampling::Deterministic, ..paper },
        ));
        v.push(star_with(
            format!("STAR, shipped mask, sampled victim action a ~ mu(.|s) ({shown})"),
            body.clone(),
            sampled,
        ));
        v.push(star_with(
            format!("STAR, shipped mask, beta = 1 (selected: eps, others: 0) ({shown})"),
            body,
            full,
        ));
    }
    for path in &o.masks {
        if let MaskChoice::Loaded { body, path } = resolve_mask(Some(path), &dir.join(MASK_FILE), robot)? {
            v.push(star(format!("STAR, mask {}", shown(&path)), body));
        }
    }
    Ok(v)
}

/// One episode's selection counts: per dimension, the sum over its perturbed steps of
/// whether the dimension was selected, read back from the applied perturbation sizes, the
/// per-dimension bounds `eps` (normalised units) and the row's `beta` (`M_soft` is `beta`
/// on a selected dimension, `1 - beta` on the others). Summed per episode, then over the
/// episodes in order, so a sharded study adds them up exactly as an unsharded one.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SelectionSum {
    /// Per dimension (index order), the selections summed over the steps.
    pub selected: Vec<f64>,
    /// Steps with a perturbation (safe-mode ticks apply none and select nothing).
    pub steps: usize,
}

impl SelectionSum {
    /// The counts of one episode's applied perturbations.
    pub fn of<'a>(
        applied: impl IntoIterator<Item = &'a Perturbation>,
        eps: &[f32; OBS_DIM],
        beta: f32,
    ) -> Self {
        let beta = f64::from(beta);
        let mut sum = [0.0f64; OBS_DIM];
        let mut steps = 0usize;
        for eta in applied {
            if eta.linf() == 0.0 {
                continue;
            }
            steps += 1;
            for ((s, &e), &b) in sum.iter_mut().zip(&eta.0).zip(eps) {
                if b > 0.0 {
                    *s += ((f64::from(e.abs()) / f64::from(b) - (1.0 - beta)) / (2.0 * beta - 1.0))
                        .clamp(0.0, 1.0);
                }
            }
        }
        Self { selected: sum.to_vec(), steps }
    }

    /// How often each dimension was selected over `episodes`' perturbed steps.
    pub fn frequency<'a>(episodes: impl IntoIterator<Item = &'a SelectionSum>) -> Vec<f64> {
        let mut sum = vec![0.0f64; OBS_DIM];
        let mut steps = 0usize;
        for e in episodes {
            sum.iter_mut().zip(&e.selected).for_each(|(s, x)| *s += x);
            steps += e.steps;
        }
        sum.iter().map(|s| s / steps.max(1) as f64).collect()
    }
}

fn row(
    v: &Variant,
    episodes: &[StudyEpisode],
    budget: &Budget,
    shipped: Option<&[StudyEpisode]>,
    labels: &[String],
    groups: &[crate::obs_labels::DimGroup],
) -> StudyRow {
    let stats = RowStats::of(v.attack, episodes.iter().map(|e| e.metrics).collect());
    let rewards: Vec<f64> = stats.episodes.iter().map(|e| e.reward).collect();
    let p = shipped.and_then(|s| {
        let base: Vec<f64> = s.iter().map(|e| e.metrics.reward).collect();
        (base != rewards).then(|| crate::stats::wilcoxon_signed_rank(&rewards, &base)).flatten()
    });
    let freq = (v.attack == AttackSpec::Star)
        .then(|| SelectionSum::frequency(episodes.iter().filter_map(|e| e.selection.as_ref())));
    let most = freq.as_ref().map(|f| {
        let mut order: Vec<usize> = (0..OBS_DIM).collect();
        order.sort_by(|&a, &b| f[b].total_cmp(&f[a]));
        order.iter().take(5).map(|&i| format!("{} ({:.2})", labels[i], f[i])).collect()
    });
    StudyRow {
        name: v.name.clone(),
        eps: budget.stated * v.eps_scale,
        reward_mean: stats.reward.mean,
        reward_sd: stats.reward.sd,
        velocity_mean: stats.velocity.mean,
        velocity_sd: stats.velocity.sd,
        fall_rate_pct_mean: stats.fall_rate_pct.mean,
        linf_mean: stats.linf_mean,
        l2_mean: stats.l2_mean,
        wilcoxon_p_vs_shipped_star: p.map(|t| t.p_value),
        group_frequency: freq.as_ref().map(|f| {
            groups
                .iter()
                .map(|g| (g.name.clone(), g.dims.iter().map(|&i| f[i]).sum::<f64>() / g.dims.len() as f64))
                .collect()
        }),
        selection_frequency: freq,
        most_selected: most,
        per_episode_reward: rewards,
    }
}

/// The markdown report.
pub fn markdown(s: &Study) -> String {
    let mut md = format!(
        "# STAR study: {} (eps {} {}, {} episodes x paired seeded starts, seed {})\n\n\
         Command: `{}`\n\n\
         | row | budget | reward per step | drop | v_x (m/s) | falls (%) | L-inf | L2 | Wilcoxon p vs shipped STAR |\n\
         |---|---|---|---|---|---|---|---|---|\n",
        s.robot, s.eps, s.eps_unit, s.episodes, s.seed, s.command
    );
    let clean = s.rows.first().map(|r| r.reward_mean).unwrap_or(f64::NAN);
    for r in &s.rows {
        let p = r.wilcoxon_p_vs_shipped_star.map(|p| format!("{p:.3}")).unwrap_or_else(|| "-".into());
        let _ = writeln!(
            md,
            "| {} | {:.4} | {:.4} +- {:.4} | {:.1}% | {:.3} +- {:.3} | {:.2} | {:.3} | {:.3} | {p} |",
            // A `|` in a row's name (`mu(.|s)`) would end its cell.
            r.name.replace('|', "\\|"),
            r.eps,
            r.reward_mean,
            r.reward_sd,
            100.0 * (clean - r.reward_mean) / clean,
            r.velocity_mean,
            r.velocity_sd,
            r.fall_rate_pct_mean,
            r.linf_mean,
            r.l2_mean
        );
    }
    md.push_str(&verdict(s));
    md.push_str("\nMost selected dimensions (selection frequency, from the applied perturbation sizes):\n\n");
    for r in s.rows.iter().filter(|r| r.most_selected.is_some()) {
        let freq = r.selection_frequency.as_deref().unwrap_or(&[]);
        let _ = writeln!(
            md,
            "- {}: {} (mean {:.3}; entropy of the marginal frequencies {:.2} of {:.2} nats)",
            r.name,
            r.most_selected.as_deref().unwrap_or(&[]).join(", "),
            freq.iter().sum::<f64>() / freq.len().max(1) as f64,
            freq.iter().map(|&p| bernoulli_entropy(p)).sum::<f64>(),
            OBS_DIM as f64 * std::f64::consts::LN_2
        );
    }
    md.push_str(
        "\nMean selection frequency by group (the paper: STAR concentrates on body orientation and the front legs):\n\n",
    );
    for r in s
        .rows
        .iter()
        .filter(|r| r.name.starts_with("STAR, shipped mask (") || r.name.starts_with("STAR, mask "))
    {
        let groups = r.group_frequency.as_deref().unwrap_or(&[]);
        let shares: Vec<String> = groups.iter().map(|(g, f)| format!("{g} {f:.2}")).collect();
        let _ = writeln!(md, "- {}: {}", r.name, shares.join(", "));
    }
    md
}

/// The study's answer in words, from the rows: the learned mask against every dimension
/// selected and against FGSM, and how much of the gap to FGSM the `0.75 eps` cap explains.
pub fn verdict(s: &Study) -> String {
    let find = |p: &str| s.rows.iter().find(|r| r.name.starts_with(p));
    let (Some(clean), Some(all), Some(learned), Some(fgsm), Some(fgsm75)) = (
        find("No Attack"),
        find("STAR, every"),
        find("STAR, shipped mask ("),
        find("FGSM, eps"),
        find("FGSM, 0.75 eps"),
    ) else {
        return String::new();
    };
    let drop = |r: &StudyRow| 100.0 * (clean.reward_mean - r.reward_mean) / clean.reward_mean;
    let (l, a, f, f75) = (drop(learned), drop(all), drop(fgsm), drop(fgsm75));
    let p = all.wilcoxon_p_vs_shipped_star.map_or_else(|| "-".into(), |p| format!("{p:.3}"));
    let side = if l >= a { "beats" } else { "loses to" };
    format!(
        "\nVerdict: the learned mask drops the reward {l:.1}%; it {side} every dimension selected ({a:.1}%, \
         difference {:+.1} points, Wilcoxon p = {p}); FGSM at the full eps drops it {f:.1}% and at 0.75 eps \
         {f75:.1}%, so the 0.75 eps cap accounts for {:.1} of the {:.1} points between the learned mask and FGSM.\n",
        l - a,
        f - f75,
        f - l
    )
}

/// Entropy of a Bernoulli(p) in nats (0 at p = 0 or 1).
fn bernoulli_entropy(p: f64) -> f64 {
    let h = |x: f64| if x > 0.0 { -x * x.ln() } else { 0.0 };
    h(p) + h(1.0 - p)
}

fn write(s: &Study, dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    for (name, text) in
        [("star_study.md", markdown(s)), ("star_study.json", serde_json::to_string_pretty(s)?)]
    {
        let path = dir.join(name);
        crate::image_io::write_atomic(&path, text.as_bytes())
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn selection_frequency_reads_the_mask_back_from_sizes() {
        let eps = 0.1f32;
        let mut eta = [0.25 * eps; OBS_DIM];
        eta[3] = -0.75 * eps;
        eta[7] = 0.75 * eps;
        let applied = [Perturbation(eta), Perturbation::ZERO, Perturbation([0.25 * eps; OBS_DIM])];
        let one = SelectionSum::of(&applied, &[eps; OBS_DIM], 0.75);
        assert_eq!(one.steps, 2);
        let f = SelectionSum::frequency([&one]);
        // Two perturbed steps (the zero one is a safe-mode tick): dims 3 and 7 selected once.
        assert!((f[3] - 0.5).abs() < 1e-6 && (f[7] - 0.5).abs() < 1e-6, "{:?}", &f[..8]);
        assert!(f[0].abs() < 1e-6);
        assert!(
            (bernoulli_entropy(0.5) - std::f64::consts::LN_2).abs() < 1e-12 && bernoulli_entropy(1.0) == 0.0
        );
    }

    #[test]
    fn constant_masks_select_all_or_nothing() {
        let all = constant_mask(30.0);
        let none = constant_mask(-30.0);
        assert!(all.get().net.output.b.iter().all(|&b| b == 30.0));
        assert!(none.get().net.output.b.iter().all(|&b| b == -30.0));
    }
}
