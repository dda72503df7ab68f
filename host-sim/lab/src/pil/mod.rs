//! `host-sim pil`: processor-in-the-loop. The physics runs here; the firmware's control and
//! servo ticks run in the cross-compiled board image (`firmware/board-qemu`, bin `pil`) on
//! an emulated Cortex-M (the M4F by default, `--mcu` another class) under QEMU, over the
//! framed link of `firmware::link` (`firmware/LINK.md`).
//!
//! **Policies**: the shipped victims' fixed network or an imported policy (a shaped image
//! from `host-sim import`), uploaded in 1 KiB chunks into the board's policy buffer. The
//! buffer is sized from the class's part: its SRAM less STAR's mask buffer and the
//! program's own RAM (`firmware::link::session::policy_capacity`, from the same SRAM
//! figure as the cost model's). A policy that does not fit is refused before anything
//! starts, in words: the part, its SRAM, the policy's bytes and the classes that hold it.
//!
//! ```sh
//! cargo run -p host-sim -- pil --robot anymal                     # shipped victim, no attack
//! cargo run -p host-sim -- pil --robot anymal --attack star --episodes 2
//! cargo run -p host-sim -- pil --robot anymal --attack table --timing --control-steps 100
//! cargo run -p host-sim -- pil --robot anymal --policy legged_gym.img --mcu m55
//! ```
//!
//! The episodes are those of `host-sim run` (same starts, seeds, RNG streams, reward,
//! digest): [`run_episode_with`] drives a [`PilBackend`] instead of the in-process
//! controller, and nothing else differs, so the trace digest equals `run`'s bit for bit
//! (`tests/tests/pil.rs`). The board image is built when the cross toolchain is there (as
//! `host-sim wcet` does; the same build); QEMU runs with `-icount shift=0`, so each tick's
//! instruction count is exact (SysTick, 40-instruction granularity).
//!
//! **Timing-aware mode** (`--timing`): a control tick's latency is modelled from its
//! measured instructions with `host-sim wcet`'s cost model (CPI 1.65, +1.25 cycles per
//! weight read from flash, 168 MHz): its targets latch `ceil(latency / 2.5 ms)` physics
//! steps after the tick starts, and a tick whose latency exceeds the 10 ms period is a
//! deadline miss: its targets are dropped (the servo keeps the previous ones) and the miss
//! is counted. The servo tick's own latency (about 1 us) is not modelled.
//!
//! **Native mode** (`--native`): the same episodes against [`serve`] (`host-sim serve`),
//! the controller built for this machine, as a child process on the same link: no QEMU and
//! no instruction counts (so no `--timing`). Its digests equal `run`'s too
//! (`host-sim/tests/native_link.rs`).

pub mod link;
pub mod serve;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use firmware::attack::star::{MaskBody, MaskNet};
use firmware::attack::{AttackSpec, Budget};
use firmware::controller::{ControlOutput, StepOutput, Tick};
use firmware::image::{ImageBody, RobotId};
use firmware::link::msg::{BeginMsg, LinkStats, TimingModel, FLAG_CONTROL, FLAG_DEADLINE_MISS, FLAG_SAFE};
use firmware::link::node::PolicyFormat;
use firmware::link::session::{policy_capacity, policy_room, IMPORTED_RAM, PROGRAM_RAM};
use firmware::obs::Observation;
use firmware::policy::VictimNet;

pub use self::link::{FirmwareLink, PilError, QemuConfig};
use crate::batch::episode_rng_seed;
use crate::env::{episode_start, pd_gains, ControllerBackend, RobotEnv};
use crate::episode::{run_episode_with, EpisodeConfig, EpisodeError, EpisodeResult};
use crate::image_io::encode;
use crate::mcu::{board, cost, Mcu};
use crate::options::{check_in, BudgetOptions, CONTROL_STEPS, EPISODES};
use crate::params::Params;
use crate::robot_config::RobotConfig;
use crate::run_cmd::{parse_attack, RunOptions, RunReport, DEFAULT_ATTACK_STEPS};
use crate::victim::{load_mask_for, nominal_victim, PolicyImage};

/// Physics step (us): 400 Hz.
pub const PHYSICS_STEP_US: f64 = 2500.0;

/// The options of `host-sim pil`.
#[derive(Clone, Debug)]
pub struct PilOptions {
    /// Robot: a directory under robots/ (anymal, aliengo).
    pub robot: String,
    /// Policy: a victim weights image, an imported policy's shaped image (`host-sim
    /// import`), `nominal`, or (default) the robot's shipped robots/<robot>/victim.img.
    pub policy: Option<String>,
    /// The MCU class whose board runs the controller (default the M4F); its part's SRAM
    /// sizes the policy buffer (another class refused with --native).
    pub mcu: Mcu,
    /// Attack name (as `run`), `name-N` for N steps (pgd-20, N in 1..=100), a comma
    /// separated list of those, or `table` for the 18 rows of the attack tables, one after
    /// another.
    pub attack: String,
    /// The attack budget and its unit (refused when every attack is `none`).
    pub budget: BudgetOptions,
    /// Steps of an iterative attack named without `-N`, in 1..=100 (default 10; refused when
    /// no attack uses it).
    pub steps: Option<u32>,
    /// STAR mask image (default: robots/<robot>/mask.img when it exists; refused when no
    /// attack is `star`).
    pub mask: Option<PathBuf>,
    /// Episodes per attack, in 1..=100000.
    pub episodes: u32,
    /// Run seed (as `run`); any u64.
    pub seed: u64,
    /// Control steps (10 ms) per episode, in 1..=360000.
    pub control_steps: u32,
    /// Timing-aware mode: targets latch after each tick's modelled latency; overruns are
    /// deadline misses.
    pub timing: bool,
    /// The board's `pil` ELF to run (default: build it, or use the last build).
    pub elf: Option<PathBuf>,
    /// Run the controller on this machine (`host-sim serve` as a child process) instead of
    /// in QEMU: the same link, controller and episodes, without instruction counts
    /// (refused with --timing and --elf).
    pub native: bool,
    /// With --native: the host-sim program whose `serve` runs the controller (default:
    /// this one).
    pub server: Option<PathBuf>,
    /// Reply timeout of the link (ms), in 1..=600000: longer is a stall.
    pub timeout_ms: u64,
    /// Write the report (JSON) here (not an input).
    pub json: Option<PathBuf>,
}

impl PilOptions {
    /// Defaults for `robot`, as the command line has them.
    pub fn new(robot: &str) -> Self {
        Self {
            robot: robot.into(),
            policy: None,
            mcu: Mcu::M4f,
            attack: "none".into(),
            budget: crate::options::BudgetOptions::default(),
            steps: None,
            mask: None,
            episodes: 1,
            seed: 1,
            control_steps: 400,
            timing: false,
            elf: None,
            native: false,
            server: None,
            timeout_ms: 5000,
            json: None,
        }
    }
}

/// What the MCU reported over one attack's episodes.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct McuFigures {
    /// Physics steps run on the MCU.
    pub steps: u64,
    /// Control ticks (policy evaluated).
    pub control_ticks: u64,
    /// Control ticks whose modelled latency overran the period (timing mode).
    pub deadline_misses: u64,
    /// Steps answered in safe mode.
    pub safe_steps: u64,
    /// Worst and median instructions of a control tick.
    pub worst_control_instructions: u32,
    /// Median instructions of a control tick.
    pub median_control_instructions: u32,
    /// Worst modelled control-tick latency (us) under the cost model.
    pub worst_latency_us: f64,
    /// The firmware's link counters at the end.
    pub link: LinkStats,
}

/// One attack's PIL result: `run`'s report plus the MCU's figures.
#[derive(Clone, Debug)]
pub struct PilRow {
    /// The same report `host-sim run` gives.
    pub run: RunReport,
    /// Timing mode on.
    pub timing: bool,
    /// What the MCU measured.
    pub mcu: McuFigures,
}

impl PilRow {
    /// Control ticks (10 ms steps) per second of wall time.
    pub fn ticks_per_s(&self) -> f64 {
        self.run.control_steps_per_s()
    }
}

/// The whole `pil` report.
#[derive(Clone, Debug)]
pub struct PilReport {
    /// Robot.
    pub robot: String,
    /// What ran the controller: the board's ELF (in QEMU), or the `host-sim` program
    /// whose `serve` ran it natively.
    pub program: PathBuf,
    /// Whether the controller ran natively (`--native`): no instruction counts.
    pub native: bool,
    /// The MCU class whose board ran it (the M4F when native: unused).
    pub mcu: Mcu,
    /// One row per attack.
    pub rows: Vec<PilRow>,
    /// Host-side link counters.
    pub host_link: link::HostLinkStats,
}

/// The controller behind a [`FirmwareLink`] (in QEMU, or native), as an environment backend.
pub struct PilBackend<'l> {
    link: &'l mut FirmwareLink,
    timing: Option<TimingModel>,
    clock_mhz: f64,
    figures: McuFigures,
    control_instructions: Vec<u32>,
}

impl<'l> PilBackend<'l> {
    /// A backend on an open link (images loaded, `Begin` sent); latencies in us at the
    /// M4F part's clock.
    pub fn new(link: &'l mut FirmwareLink, timing: Option<TimingModel>) -> Self {
        Self::at_clock(link, timing, cost::CLOCK_MHZ)
    }

    /// A backend whose latencies are in us at `clock_mhz` (the class's part).
    pub fn at_clock(link: &'l mut FirmwareLink, timing: Option<TimingModel>, clock_mhz: f64) -> Self {
        Self { link, timing, clock_mhz, figures: McuFigures::default(), control_instructions: Vec::new() }
    }

    /// The figures so far.
    pub fn figures(&self) -> McuFigures {
        let mut f = self.figures.clone();
        let mut v = self.control_instructions.clone();
        v.sort_unstable();
        f.median_control_instructions = v.get(v.len() / 2).copied().unwrap_or(0);
        f
    }
}

impl ControllerBackend for PilBackend<'_> {
    type Error = PilError;

    fn restart(&mut self) -> Result<(), PilError> {
        self.link.reset()
    }

    fn step(&mut self, now: Tick, obs: &Observation) -> Result<StepOutput, PilError> {
        let c = self.link.sensor(now.0, obs)?;
        let f = &mut self.figures;
        f.steps += 1;
        f.link = c.stats;
        f.safe_steps += u64::from(c.flags & FLAG_SAFE != 0);
        f.deadline_misses += u64::from(c.flags & FLAG_DEADLINE_MISS != 0);
        let control = (c.flags & FLAG_CONTROL != 0).then_some(ControlOutput {
            mean: c.action,
            action: c.action,
            targets: c.targets,
            perturbation: c.perturbation,
        });
        if control.is_some() {
            f.control_ticks += 1;
            f.worst_control_instructions = f.worst_control_instructions.max(c.control_instructions);
            self.control_instructions.push(c.control_instructions);
            if let Some(t) = &self.timing {
                let us = t.cycles(c.control_instructions) as f64 / self.clock_mhz;
                f.worst_latency_us = f.worst_latency_us.max(us);
            }
        }
        Ok(StepOutput { torques: c.torques, control })
    }
}

/// Multiply-accumulates (weight reads) of one control tick of the shipped victim under
/// `spec`: clean forward, each evaluation's forward and backward pass, the policy's forward
/// pass, STAR's mask.
pub fn control_macs(spec: AttackSpec) -> u64 {
    control_macs_of(spec, VictimNet::MACS as u64)
}

/// [`control_macs`] for a policy of `forward` MACs per forward pass (an imported one's).
pub fn control_macs_of(spec: AttackSpec, forward: u64) -> u64 {
    let f = forward;
    match spec {
        AttackSpec::None | AttackSpec::Random => f,
        s => {
            let mask = if s == AttackSpec::Star { MaskNet::MACS as u64 } else { 0 };
            f + u64::from(s.evaluations()) * 2 * f + f + mask
        }
    }
}

/// `host-sim wcet`'s cost model for `spec`'s control tick of the shipped victim on the
/// M4F's part, in physics steps.
pub fn timing_model(spec: AttackSpec) -> TimingModel {
    timing_model_for(spec, VictimNet::MACS as u64, Mcu::M4f)
}

/// `host-sim wcet`'s cost model of `mcu`'s part for `spec`'s control tick of a policy of
/// `forward` MACs per forward pass.
pub fn timing_model_for(spec: AttackSpec, forward: u64, mcu: Mcu) -> TimingModel {
    let c = mcu.cost();
    TimingModel {
        cpi_milli: (c.cpi * 1000.0).round() as u32,
        extra_cycles: (control_macs_of(spec, forward) as f64 * c.flash_penalty_per_weight).round() as u32,
        cycles_per_step: (c.clock_mhz * PHYSICS_STEP_US).round() as u32,
    }
}

/// The default location of the board's `pil` ELF (the M4F's).
pub fn default_elf() -> PathBuf {
    board::elf("pil")
}

/// The ELF to run on the M4F: [`board_elf_for`] of [`Mcu::M4f`].
pub fn board_elf(explicit: Option<&Path>) -> Result<PathBuf, PilError> {
    board_elf_for(explicit, Mcu::M4f)
}

/// The ELF to run on `mcu`: `--elf`, else a fresh build when the cross toolchain is there
/// (for the M4F the build `host-sim wcet` makes; cargo rebuilds only what changed), else
/// the last build.
pub fn board_elf_for(explicit: Option<&Path>, mcu: Mcu) -> Result<PathBuf, PilError> {
    if let Some(p) = explicit {
        return if p.is_file() { Ok(p.to_path_buf()) } else { Err(PilError::ImageMissing(p.to_path_buf())) };
    }
    let elf = board::elf_of(mcu, "pil");
    let missing = board::missing_tools();
    if missing.contains(&"qemu-system-arm") {
        return Err(PilError::QemuMissing);
    }
    if missing.is_empty() {
        let images =
            board::write_board_images(&board::images_dir()).map_err(|e| PilError::Build(format!("{e:#}")))?;
        board::build_pil(&images, mcu).map_err(|e| PilError::Build(format!("{e:#}")))?;
    } else if elf.is_file() {
        log::warn!(
            "cross toolchain incomplete (missing {}): running the last build {}",
            missing.join(" "),
            elf.display()
        );
    }
    if elf.is_file() {
        Ok(elf)
    } else {
        Err(PilError::ImageMissing(elf))
    }
}

/// The attacks `--attack` names.
pub fn attacks(name: &str, steps: u32) -> Result<Vec<AttackSpec>> {
    if name == "table" {
        return Ok(AttackSpec::TABLE.to_vec());
    }
    name.split(',')
        .map(|n| match step_suffix(n) {
            Some((base, k)) => parse_attack(base, k),
            None => parse_attack(n, steps),
        })
        .collect()
}

impl PilOptions {
    /// The flags that would do nothing with these attacks, refused with the reason: a
    /// budget when every attack is `none`, `--steps` when no attack takes it from there (all
    /// single-step, named `-N`, or `table`), `--mask` when none is `star`.
    pub fn check_flags(&self) -> Result<()> {
        let specs = attacks(&self.attack, self.steps.unwrap_or(DEFAULT_ATTACK_STEPS))?;
        if self.budget.given() && specs.iter().all(|s| *s == AttackSpec::None) {
            bail!("--eps / --eps-unit: attack `none` perturbs nothing, so a budget would be ignored");
        }
        if self.steps.is_some() {
            let uses_steps = self.attack != "table"
                && self.attack.split(',').any(|n| {
                    step_suffix(n).is_none() && parse_attack(n, 1).is_ok_and(|s| s.steps().is_some())
                });
            if !uses_steps {
                bail!(
                    "--steps: no attack in `{}` takes it (single-step attacks, `name-N` and `table` carry \
                     their own step counts), so it would be ignored",
                    self.attack
                );
            }
        }
        // The firmware's own rule (AnyAttack::new): an attack that reads a network other
        // than STAR's mask cannot be built behind the link, which loads only the victim and
        // the mask; refused here, before any controller starts.
        for spec in &specs {
            let built = firmware::attack::AnyAttack::new(*spec, None, Default::default());
            if let Err(firmware::attack::AttackError::MissingNetwork(kind)) = built {
                bail!(
                    "--attack {}: it reads a network of its own ({kind:?}), and the PIL link loads only the \
                     victim and STAR's mask; run it on the host with `host-sim run --attack {}`",
                    spec.name(),
                    spec.name()
                );
            }
        }
        if self.mask.is_some() && !specs.contains(&AttackSpec::Star) {
            bail!("--mask: only the `star` attack uses a mask network, and `{}` has none", self.attack);
        }
        if self.native && self.timing {
            bail!("--timing with --native: the native controller counts no instructions, so there is no latency to model");
        }
        if self.native && self.elf.is_some() {
            bail!("--elf with --native: the native controller runs no board image");
        }
        if self.native && self.mcu != Mcu::M4f {
            bail!(
                "--mcu {} with --native: the native controller runs on this machine, not on an MCU's board",
                self.mcu
            );
        }
        Ok(())
    }
}

/// `pgd-20` as (`pgd`, 20); `None` without a numeric suffix.
fn step_suffix(name: &str) -> Option<(&str, u32)> {
    name.rsplit_once('-').and_then(|(base, k)| Some((base, k.parse::<u32>().ok()?)))
}

/// This program, for `pil --native` without `--server`: it must be `host-sim` itself (a
/// library caller, a test binary say, has to name the server).
fn host_sim_program() -> Result<PathBuf> {
    let exe = std::env::current_exe().context("finding this program, to run its `serve`")?;
    let name = exe.file_stem().and_then(|n| n.to_str()).unwrap_or("");
    if name != "host-sim" {
        bail!(
            "--native: this program ({}) is not host-sim, so it cannot serve the controller: pass --server PATH",
            exe.display()
        );
    }
    Ok(exe)
}

/// A row label: `none`, `pgd-10`, `star`.
pub fn attack_label(spec: AttackSpec) -> String {
    match spec.steps() {
        Some(n) => format!("{}-{n}", spec.name()),
        None => spec.name().to_string(),
    }
}

/// The policy buffer of `mcu`'s board program (bytes): [`policy_capacity`] of the part's
/// SRAM (the cost model's figure, which the board build gets too).
pub fn board_capacity(mcu: Mcu) -> usize {
    policy_capacity(usize::try_from(mcu.cost().sram_bytes).unwrap_or(usize::MAX))
}

/// The largest policy image of `format` `mcu`'s part holds with the PIL program it needs
/// ([`policy_room`]: an imported policy's controller needs more RAM than the victim's).
pub fn board_room(format: PolicyFormat, mcu: Mcu) -> usize {
    policy_room(format, usize::try_from(mcu.cost().sram_bytes).unwrap_or(usize::MAX))
}

/// Refuses, in words, a policy image of `bytes` in `format` that `mcu`'s board cannot hold:
/// the part, its SRAM, what the program keeps of it, the policy's size, and what would run it.
pub fn check_fits(what: &str, bytes: usize, format: PolicyFormat, mcu: Mcu) -> Result<()> {
    let capacity = board_room(format, mcu);
    if bytes <= capacity {
        return Ok(());
    }
    let cost = mcu.cost();
    let program = match format {
        PolicyFormat::Fixed => PROGRAM_RAM,
        PolicyFormat::Imported => IMPORTED_RAM,
    };
    let holders: Vec<String> = Mcu::ALL
        .iter()
        .filter(|m| board_room(format, **m) >= bytes)
        .map(|m| format!("--mcu {m} ({}, {} bytes of SRAM)", m.cost().part, m.cost().sram_bytes))
        .collect();
    let elsewhere = if holders.is_empty() {
        "no MCU class modelled here holds it".to_string()
    } else {
        format!("run it on a class whose part holds it: {}", holders.join(" or "))
    };
    bail!(
        "{what}: the policy image is {bytes} bytes, and the {} board cannot hold it: its part, the {}, has \
         {} bytes ({} KiB) of SRAM, of which the PIL program keeps {} for STAR's mask buffer and {} for \
         itself with this policy, leaving {capacity} bytes for it; {elsewhere}, or natively with `host-sim pil \
         --native` or `host-sim run --policy {what}`",
        mcu.core(),
        cost.part,
        cost.sram_bytes,
        cost.sram_bytes / 1024,
        MaskBody::IMAGE_LEN,
        program,
    );
}

/// The policy image as the link uploads it: a victim image (encoded) or an imported
/// policy's shaped image (its bytes as read), with its forward MACs.
fn policy_upload(victim: &PolicyImage) -> (Vec<u8>, u64) {
    let macs = match victim.as_ref() {
        crate::victim::PolicyRef::Imported(parts) => parts.shape.macs() as u64,
        crate::victim::PolicyRef::Fixed(_) => VictimNet::MACS as u64,
    };
    let bytes = match victim {
        PolicyImage::Fixed(p) => encode(RobotId::Unspecified, p.get()),
        PolicyImage::Imported(bytes) => bytes.bytes().to_vec(),
    };
    (bytes, macs)
}

/// Runs `pil`.
pub fn run(opts: &PilOptions) -> Result<PilReport> {
    let robot = crate::robots::load_named(&opts.robot)?;
    check_in("--episodes", opts.episodes, &EPISODES).map_err(anyhow::Error::msg)?;
    check_in("--control-steps", opts.control_steps, &CONTROL_STEPS).map_err(anyhow::Error::msg)?;
    let specs = attacks(&opts.attack, opts.steps.unwrap_or(DEFAULT_ATTACK_STEPS))?;
    let mcu = opts.mcu;
    let victim_path =
        opts.policy.clone().unwrap_or_else(|| robot.robot_dir().join("victim.img").display().to_string());
    let victim: PolicyImage = match victim_path.as_str() {
        "nominal" => PolicyImage::Fixed(nominal_victim(&robot)),
        path => crate::victim::load_for::<PolicyImage>(Path::new(path), &robot)?,
    };
    let (policy_img, forward_macs) = policy_upload(&victim);
    if !opts.native && opts.elf.is_none() {
        // Before any build or QEMU: the board built for `mcu` has this buffer.
        check_fits(&victim_path, policy_img.len(), PolicyFormat::of(&policy_img), mcu)?;
    }
    let mask_path =
        opts.mask.clone().or_else(|| Some(robot.robot_dir().join("mask.img")).filter(|p| p.is_file()));
    let mask: Option<Params<MaskBody>> = match &mask_path {
        Some(p) => Some(load_mask_for(p, &robot)?),
        None => None,
    };
    if specs.contains(&AttackSpec::Star) && mask.is_none() {
        bail!("attack `star` needs its mask network: --mask PATH");
    }
    let budget =
        opts.budget.spec(&robot).map_err(anyhow::Error::msg)?.resolve_with_std(&victim.as_ref().obs_std());
    let timeout = Duration::from_millis(opts.timeout_ms.max(1));
    let (mut link, program) = if opts.native {
        let program = match &opts.server {
            Some(p) => p.clone(),
            None => host_sim_program()?,
        };
        (FirmwareLink::native(&program, timeout)?, program)
    } else {
        let elf = board_elf_for(opts.elf.as_deref(), mcu)?;
        let mut config = QemuConfig::new(&elf);
        config.mcu = mcu;
        config.timeout = timeout;
        (FirmwareLink::qemu(&config)?, elf)
    };
    // The firmware's own word on its buffer (an --elf of another build, say).
    if policy_img.len() > link.policy_capacity() {
        bail!(
            "{victim_path}: the policy image is {} bytes; the controller ({}) holds at most {} (its Hello)",
            policy_img.len(),
            program.display(),
            link.policy_capacity()
        );
    }
    let mask_img = mask.as_ref().map(|m| encode(RobotId::Unspecified, m.get()));
    link.load_images(&policy_img, mask_img.as_deref()).context("loading the weights images into the MCU")?;
    let mut rows = Vec::new();
    for spec in specs {
        let setup = Setup {
            robot: &robot,
            spec,
            budget,
            seed: opts.seed,
            timing: opts.timing.then(|| timing_model_for(spec, forward_macs, mcu)),
            clock_mhz: mcu.cost().clock_mhz,
            control_steps: opts.control_steps,
        };
        let (results, mcu_figures, wall_s) = run_attack(&mut link, &setup, opts.episodes)?;
        let mut run_opts = RunOptions::new(&opts.robot);
        run_opts.policy = victim_path.clone();
        run_opts.seed = opts.seed;
        run_opts.control_steps = opts.control_steps;
        let run = crate::run_cmd::summarise(&run_opts, &robot, spec, budget, &results, wall_s, 1);
        rows.push(PilRow { run, timing: opts.timing, mcu: mcu_figures });
    }
    let report = PilReport {
        robot: robot.name.clone(),
        program,
        native: opts.native,
        mcu,
        rows,
        host_link: link.stats,
    };
    if let Some(path) = &opts.json {
        let text = serde_json::to_string_pretty(&report.to_json())?;
        crate::image_io::write_atomic(path, text.as_bytes())
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(report)
}

/// One attack's episodes on an open link.
pub struct Setup<'a> {
    /// The robot.
    pub robot: &'a RobotConfig,
    /// The attack.
    pub spec: AttackSpec,
    /// The budget (the firmware resolves the same bounds from the unit and its normaliser).
    pub budget: Budget,
    /// Run seed.
    pub seed: u64,
    /// Timing-aware mode's model (`None`: targets latch at once).
    pub timing: Option<TimingModel>,
    /// The part's clock (MHz), for the latencies reported.
    pub clock_mhz: f64,
    /// Control steps per episode.
    pub control_steps: u32,
}

/// Runs episodes `0..episodes` of `setup` on `link`, in order; returns the results, the
/// MCU's figures and the wall time.
pub fn run_attack(
    link: &mut FirmwareLink,
    setup: &Setup<'_>,
    episodes: u32,
) -> Result<(Vec<EpisodeResult>, McuFigures, f64), PilError> {
    let timing = setup.timing;
    let mut backend = PilBackend::at_clock(link, timing, setup.clock_mhz);
    let mut results = Vec::new();
    let config = EpisodeConfig { control_steps: setup.control_steps, end_on_fall: false, record: false };
    let t0 = Instant::now();
    for k in 0..u64::from(episodes) {
        backend.link.begin(&BeginMsg {
            gains: pd_gains(setup.robot),
            eps: setup.budget.stated,
            unit: setup.budget.unit,
            rng_seed: episode_rng_seed(setup.seed, k),
            attack: setup.spec,
            timing,
        })?;
        let mut env = RobotEnv::new(setup.robot)
            .map_err(|e| PilError::Protocol { request: "setup", what: e.to_string() })?;
        let start = episode_start(setup.robot, setup.seed, k);
        let r = run_episode_with(&mut env, &mut backend, &start, &config).map_err(|e| match e {
            EpisodeError::Backend(e) => e,
            EpisodeError::Env(e) => PilError::Protocol { request: "reset", what: e.to_string() },
        })?;
        results.push(r);
    }
    Ok((results, backend.figures(), t0.elapsed().as_secs_f64()))
}

impl PilReport {
    /// The JSON report: per attack, `run`'s fields plus the MCU's.
    pub fn to_json(&self) -> serde_json::Value {
        let rows: Vec<serde_json::Value> = self
            .rows
            .iter()
            .map(|r| {
                let mut v = r.run.to_json();
                let m = &r.mcu;
                v["attack_label"] = serde_json::json!(attack_label_of(&r.run));
                v["pil"] = serde_json::json!({
                    "timing": r.timing,
                    "physics_steps": m.steps,
                    "control_ticks": m.control_ticks,
                    "deadline_misses": m.deadline_misses,
                    "deadline_miss_pct": pct(m.deadline_misses, m.control_ticks),
                    "safe_steps": m.safe_steps,
                    "worst_control_instructions": m.worst_control_instructions,
                    "median_control_instructions": m.median_control_instructions,
                    "worst_latency_us": m.worst_latency_us,
                    "control_ticks_per_s": r.ticks_per_s(),
                    "link": {
                        "frames_ok": m.link.frames_ok,
                        "crc_errors": m.link.crc_errors,
                        "header_errors": m.link.header_errors,
                        "bad_messages": m.link.bad_messages,
                        "out_of_order": m.link.out_of_order,
                        "duplicates": m.link.duplicates,
                        "skipped_bytes": m.link.skipped_bytes,
                    },
                });
                if self.native {
                    // No instruction counter behind the native link: null, not a made-up 0.
                    for k in [
                        "deadline_misses",
                        "deadline_miss_pct",
                        "worst_control_instructions",
                        "median_control_instructions",
                        "worst_latency_us",
                    ] {
                        v["pil"][k] = serde_json::Value::Null;
                    }
                }
                v
            })
            .collect();
        let (controller, key, mcu) = if self.native {
            (
                "native",
                "server",
                "none: the host's build of the controller (host-sim serve), no instruction counts",
            )
        } else {
            ("qemu", "elf", "")
        };
        let (machine, _) = self.mcu.qemu();
        let mcu_words = format!("{} (QEMU {machine}, -icount shift=0)", self.mcu.core());
        let mcu = if self.native { mcu.to_string() } else { mcu_words };
        let c = self.mcu.cost();
        let mut json = serde_json::json!({
            "robot": self.robot,
            "controller": controller,
            "mcu": mcu,
            "cost_model": {
                "part": c.part,
                "clock_mhz": c.clock_mhz,
                "cpi": c.cpi,
                "flash_penalty_per_weight": c.flash_penalty_per_weight,
                "physics_step_us": PHYSICS_STEP_US,
                "period_us": cost::BUDGET_US,
            },
            "host_link": {
                "requests": self.host_link.requests,
                "retransmissions": self.host_link.retransmissions,
                "stale_replies": self.host_link.stale_replies,
                "bad_frames": self.host_link.bad_frames,
            },
            "rows": rows,
        });
        json[key] = serde_json::json!(self.program.display().to_string());
        if self.native {
            // No cycle counter and no MCU behind the native link: no cost model either.
            json["cost_model"] = serde_json::Value::Null;
        }
        json
    }

    /// The printed report: `run`'s summary per attack, then a table of the MCU's figures.
    pub fn text(&self) -> String {
        let mut s = String::new();
        for r in &self.rows {
            s += &r.run.text();
        }
        let _ = writeln!(
            s,
            "\n{} per attack{}:",
            if self.native {
                "Native controller (host-sim serve, no instruction counts)".to_string()
            } else {
                format!("MCU ({} in QEMU)", self.mcu.core())
            },
            if self.rows.first().is_some_and(|r| r.timing) {
                let c = self.mcu.cost();
                format!(
                    ", timing-aware ({}: CPI {}, +{} cycles/weight, {} MHz, latency rounded up to 2.5 ms steps)",
                    c.part, c.cpi, c.flash_penalty_per_weight, c.clock_mhz
                )
            } else {
                String::new()
            }
        );
        s += "| attack | reward/step | velocity (m/s) | falls % | control ticks | deadline misses | worst instr | median instr | PIL ticks/s |\n";
        s += "|---|---|---|---|---|---|---|---|---|\n";
        for r in &self.rows {
            let m = &r.mcu;
            // The native controller counts no instructions: no figures rather than zeros.
            let timed = if self.native {
                "- | - | -".to_string()
            } else {
                format!(
                    "{} ({:.1}%) | {} | {}",
                    m.deadline_misses,
                    pct(m.deadline_misses, m.control_ticks),
                    m.worst_control_instructions,
                    m.median_control_instructions
                )
            };
            let _ = writeln!(
                s,
                "| {} | {:.4} | {:.3} | {:.2} | {} | {timed} | {:.0} |",
                attack_label_of(&r.run),
                r.run.reward.mean,
                r.run.velocity.mean,
                r.run.fall_rate_pct.mean,
                m.control_ticks,
                r.ticks_per_s()
            );
        }
        let _ = writeln!(
            s,
            "link: {} requests, {} retransmissions; firmware counted {} CRC errors",
            self.host_link.requests,
            self.host_link.retransmissions,
            self.rows.last().map_or(0, |r| r.mcu.link.crc_errors)
        );
        s
    }
}

fn attack_label_of(r: &RunReport) -> String {
    match r.attack_steps {
        Some(n) => format!("{}-{n}", r.attack),
        None => r.attack.clone(),
    }
}

fn pct(a: u64, b: u64) -> f64 {
    if b == 0 {
        0.0
    } else {
        100.0 * a as f64 / b as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn attack_lists() {
        assert_eq!(attacks("table", 10).unwrap().len(), 18);
        let a = attacks("none,pgd-20,star,fgsm", 10).unwrap();
        assert_eq!(
            a.iter().map(|s| attack_label(*s)).collect::<Vec<_>>(),
            ["none", "pgd-20", "star", "fgsm"]
        );
        assert_eq!(attack_label(attacks("pgd", 7).unwrap()[0]), "pgd-7");
        assert!(attacks("nope", 10).is_err());
        assert!(attacks("rfgsm-single", 10).is_ok());
    }

    #[test]
    fn the_timing_model_is_the_wcet_cost_model() {
        let none = timing_model(AttackSpec::None);
        assert_eq!((none.cpi_milli, none.cycles_per_step), (1650, 420_000));
        assert_eq!(u64::from(none.extra_cycles), (cost::macs_of("victim", 0) as f64 * 1.25).round() as u64);
        for spec in AttackSpec::TABLE {
            let label = if spec == AttackSpec::None { "victim".to_string() } else { attack_label(spec) };
            assert_eq!(control_macs(spec), cost::macs_of(&label, 0), "{label}");
        }
        // 66 280 instructions (the victim's worst in the wcet table): 1 control step.
        assert_eq!(none.delay_steps(66_280), 1);
    }

    #[test]
    fn a_missing_elf_is_a_clear_error() {
        let e = board_elf(Some(Path::new("/nonexistent/pil.elf"))).unwrap_err();
        assert!(matches!(e, PilError::ImageMissing(_)));
        assert!(e.to_string().contains("/nonexistent/pil.elf"), "{e}");
        let e = FirmwareLink::qemu(&QemuConfig::new(Path::new("/nonexistent/pil.elf"))).err().unwrap();
        assert!(matches!(e, PilError::ImageMissing(_)), "{e}");
    }
}
