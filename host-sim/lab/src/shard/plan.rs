//! `host-sim plan`: the scripts that run a command's shards on a batch engine and merge them.
//!
//! - `--slurm`: `shards.sbatch` (a job array, one task per shard), `merge.sbatch` and
//!   `submit.sh`, which submits the array and then the merge with `--dependency=afterany`
//!   (so a failed shard is named by `merge` rather than silently blocking it).
//! - `--k8s`: `job.json`, an Indexed Job (`completionMode: Indexed`; the shard is
//!   `JOB_COMPLETION_INDEX`), and `Dockerfile`, which builds host-sim with the robots.
//! - `--local`: `run-local.sh`, the same shards on this machine, `--jobs` at a time, with
//!   `SLURM_ARRAY_TASK_ID` set as Slurm sets it: the fallback where no cluster is at hand.
//!
//! Every plan writes `plan.json` (what was planned); `plan --resume DIR` lists the shards
//! whose partial is missing and writes `resume.sbatch` / `resume-local.sh` for them only.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};

use super::read_partials;

/// `host-sim plan` options.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanOptions {
    /// Shards to split the command into.
    pub shards: Option<u32>,
    /// Folder for the scripts, `partials/` and `logs/`.
    pub dir: Option<PathBuf>,
    /// Write a Slurm job array and its merge job.
    pub slurm: bool,
    /// Write a Kubernetes Indexed Job and a Dockerfile.
    pub k8s: bool,
    /// Write a script that runs the shards on this machine (the fallback without a cluster).
    pub local: bool,
    /// Worker threads per shard (Slurm `--cpus-per-task`, the pods' CPU request), in
    /// 1..=256 as `--threads` of the sharded command.
    pub threads: usize,
    /// Shards running at once (`--local` processes, the Job's `parallelism`), in 1..=100000.
    pub jobs: u32,
    /// The host-sim binary the scripts run (default: this one).
    pub host_sim: Option<PathBuf>,
    /// List the missing shards of the plan in DIR and write scripts that rerun only them.
    pub resume: Option<PathBuf>,
    /// Submit to Slurm at once (`submit.sh`; with --resume, `submit.sh resume.sbatch`).
    pub submit: bool,
    /// The command to shard and its arguments: `eval ...` or `run ...`.
    pub command: Vec<String>,
}

/// What `plan.json` records.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PlanFile {
    /// The command and its arguments (without shard flags).
    pub command: Vec<String>,
    /// Shards.
    pub shards: u32,
    /// Threads per shard.
    pub threads: usize,
    /// The binary.
    pub host_sim: PathBuf,
    /// The working directory the shards run in (relative paths resolve there).
    pub workdir: PathBuf,
    /// Where the partials go.
    pub partials: PathBuf,
}

fn quote(s: &str) -> String {
    if !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || "-_./=:@,+".contains(c)) {
        return s.to_string();
    }
    format!("'{}'", s.replace('\'', r"'\''"))
}

fn shard_command(p: &PlanFile, index: &str) -> String {
    let args: Vec<String> = p.command.iter().filter(|a| *a != "--quiet").map(|a| quote(a)).collect();
    format!(
        "{} {} --shard \"{index}/{}\" --partials {} --threads {} --quiet",
        quote(&p.host_sim.display().to_string()),
        args.join(" "),
        p.shards,
        quote(&p.partials.display().to_string()),
        p.threads
    )
}

fn merge_command(p: &PlanFile) -> String {
    format!("{} merge {}", quote(&p.host_sim.display().to_string()), quote(&p.partials.display().to_string()))
}

/// The job-array script for `shards`.
pub fn sbatch_script(p: &PlanFile, dir: &Path, shards: &[u32]) -> String {
    format!(
        "#!/bin/bash\n#SBATCH --job-name=host-sim-{name}\n#SBATCH --array={array}\n#SBATCH --cpus-per-task={threads}\n\
         #SBATCH --chdir={workdir}\n#SBATCH --output={logs}/shard-%a.log\nset -euo pipefail\nexec {cmd}\n",
        name = p.command.first().map_or("run", String::as_str),
        array = super::ranges(shards, ","),
        threads = p.threads,
        workdir = quote(&p.workdir.display().to_string()),
        logs = quote(&dir.join("logs").display().to_string()),
        cmd = shard_command(p, "${SLURM_ARRAY_TASK_ID}"),
    )
}

fn merge_sbatch(p: &PlanFile, dir: &Path) -> String {
    format!(
        "#!/bin/bash\n#SBATCH --job-name=host-sim-merge\n#SBATCH --chdir={}\n#SBATCH --output={}/merge.log\nset -euo pipefail\nexec {}\n",
        quote(&p.workdir.display().to_string()),
        quote(&dir.join("logs").display().to_string()),
        merge_command(p)
    )
}

const SUBMIT: &str = "#!/bin/bash\n# Submits the shards, then the merge once every shard has ended (afterany: a failed shard\n\
# is named by the merge; rerun it with host-sim plan --resume).\nset -euo pipefail\ncd \"$(dirname \"$0\")\"\n\
jid=$(sbatch --parsable \"${1:-shards.sbatch}\")\nsbatch --parsable --dependency=afterany:${jid%%;*} merge.sbatch\n";

fn local_script(p: &PlanFile, dir: &Path, shards: &[u32], jobs: u32) -> String {
    format!(
        "#!/bin/bash\n# The shards on this machine, {jobs} at a time, as a Slurm array runs them, then the merge.\n\
         set -uo pipefail\ncd {workdir}\nmkdir -p {logs}\nrun_shard() {{ SLURM_ARRAY_TASK_ID=$1; {cmd} > {logs}/shard-$1.log 2>&1; }}\nstatus=0\nfor r in {list}; do\n  for i in $(seq \"${{r%-*}}\" \"${{r#*-}}\"); do\n    run_shard \"$i\" &\n    while [ \"$(jobs -rp | wc -l)\" -ge {jobs} ]; do wait -n || status=1; done\n  done\ndone\n\
         while [ \"$(jobs -rp | wc -l)\" -gt 0 ]; do wait -n || status=1; done\n\
         [ \"$status\" = 0 ] || echo \"some shards failed (logs in {logs}); the merge names them\" >&2\n{merge}\n",
        workdir = quote(&p.workdir.display().to_string()),
        logs = quote(&dir.join("logs").display().to_string()),
        cmd = shard_command(p, "$SLURM_ARRAY_TASK_ID"),
        list = super::ranges(shards, " "),
        merge = merge_command(p),
    )
}

/// The Indexed Job manifest (JSON, which kubectl reads as YAML's subset).
pub fn k8s_job(p: &PlanFile, jobs: u32) -> serde_json::Value {
    let name = format!("host-sim-{}", p.command.first().map_or("run", String::as_str));
    let mut plan = p.clone();
    plan.host_sim = PathBuf::from("host-sim");
    plan.partials = PathBuf::from("/results/partials");
    serde_json::json!({
        "apiVersion": "batch/v1",
        "kind": "Job",
        "metadata": { "name": name },
        "spec": {
            "completionMode": "Indexed",
            "completions": p.shards,
            "parallelism": jobs.min(p.shards),
            "backoffLimit": p.shards,
            "template": {
                "spec": {
                    "restartPolicy": "Never",
                    "containers": [{
                        "name": "shard",
                        "image": "host-sim:latest",
                        "command": ["sh", "-c", shard_command(&plan, "${JOB_COMPLETION_INDEX}")],
                        "resources": { "requests": { "cpu": p.threads.to_string() } },
                        "volumeMounts": [{ "name": "results", "mountPath": "/results" }]
                    }],
                    "volumes": [{ "name": "results", "persistentVolumeClaim": { "claimName": "host-sim-results" } }]
                }
            }
        }
    })
}

const DOCKERFILE: &str = "# host-sim and the robots, for the Indexed Job of job.json (see README, Scale-out).\n\
FROM rust:1.89-bookworm AS build\nWORKDIR /src\nCOPY . .\nRUN cargo build --release --locked -p host-sim\n\n\
FROM debian:bookworm-slim\n# host-sim finds robots/ beside the crate it was built from: /src.\nCOPY --from=build /src/target/release/host-sim /usr/local/bin/host-sim\n\
COPY --from=build /src/robots /src/robots\nWORKDIR /results\nENTRYPOINT [\"host-sim\"]\n";

fn write(path: &Path, text: &str, executable: bool) -> Result<()> {
    crate::image_io::write_atomic(path, text.as_bytes())
        .with_context(|| format!("writing {}", path.display()))?;
    if executable {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o755))?;
    }
    Ok(())
}

/// The check of the command to shard, typed in or stored in `plan.json` (which may have
/// been edited): the front end's parser and checks (`host-sim`'s `cli::merge::check_planned`),
/// so that a plan never runs a command the command line would refuse.
pub type CommandCheck = fn(&[String]) -> Result<()>;

impl PlanFile {
    /// Reads `DIR/plan.json` and checks what it claims before anything is sized by it: the
    /// shard count in `1..=MAX_SHARDS`, the threads in `--threads`' range, a command that
    /// can be sharded.
    pub fn read(dir: &Path, check: CommandCheck) -> Result<Self> {
        let path = dir.join("plan.json");
        let text =
            crate::image_io::read_text(&path).with_context(|| format!("reading {}", path.display()))?;
        Self::parse(&text, check).map_err(|e| anyhow::anyhow!("{}: {e:#}", path.display()))
    }

    /// A plan's text, checked as [`PlanFile::read`] checks `plan.json`.
    pub fn parse(text: &str, check: CommandCheck) -> Result<Self> {
        let plan: PlanFile = serde_json::from_str(text).context("not a plan")?;
        plan.validate(check).map_err(|e| anyhow::anyhow!("{e:#} (edited? plan again)"))?;
        Ok(plan)
    }

    fn validate(&self, check: CommandCheck) -> Result<()> {
        if !(1..=super::MAX_SHARDS).contains(&self.shards) {
            bail!("`shards` {} is not in 1..={}", self.shards, super::MAX_SHARDS);
        }
        let threads = crate::options::THREADS;
        if !threads.contains(&self.threads) {
            bail!("`threads` {} is not in {threads:?}", self.threads);
        }
        check(&self.command).with_context(|| format!("`command` {:?}", self.command))
    }
}

/// The commands `plan` shards.
pub const SHARDABLE: [&str; 6] = ["eval", "run", "defend-eval", "sweep", "star-study", "check"];

/// Runs `host-sim plan`; returns what it prints.
pub fn run(o: &PlanOptions, check: CommandCheck) -> Result<String> {
    if let Some(dir) = &o.resume {
        let (text, missing) = resume(dir, check)?;
        return match (o.submit, missing) {
            (true, true) => Ok(text + &submit(dir, "resume.sbatch")?),
            _ => Ok(text),
        };
    }
    let (Some(shards), Some(dir)) = (o.shards, o.dir.as_ref()) else {
        bail!("--shards and --dir are required")
    };
    if !(1..=super::MAX_SHARDS).contains(&shards) {
        bail!("--shards {shards}: 1..={}", super::MAX_SHARDS);
    }
    check(&o.command)?;
    if !(o.slurm || o.k8s || o.local) {
        bail!("say where the shards run: --slurm, --k8s or --local");
    }
    std::fs::create_dir_all(dir.join("logs")).with_context(|| format!("creating {}", dir.display()))?;
    let dir = dir.canonicalize()?;
    let host_sim = match &o.host_sim {
        Some(p) => p.clone(),
        None => std::env::current_exe().context("finding this host-sim binary")?,
    };
    let plan = PlanFile {
        command: o.command.clone(),
        shards,
        threads: o.threads,
        host_sim,
        workdir: std::env::current_dir()?,
        partials: dir.join("partials"),
    };
    write(&dir.join("plan.json"), &serde_json::to_string_pretty(&plan)?, false)?;
    let all: Vec<u32> = (0..shards).collect();
    let mut wrote = vec!["plan.json"];
    if o.slurm {
        write(&dir.join("shards.sbatch"), &sbatch_script(&plan, &dir, &all), true)?;
        write(&dir.join("merge.sbatch"), &merge_sbatch(&plan, &dir), true)?;
        write(&dir.join("submit.sh"), SUBMIT, true)?;
        wrote.extend(["shards.sbatch", "merge.sbatch", "submit.sh"]);
    }
    if o.k8s {
        write(&dir.join("job.json"), &serde_json::to_string_pretty(&k8s_job(&plan, o.jobs))?, false)?;
        write(&dir.join("Dockerfile"), DOCKERFILE, false)?;
        wrote.extend(["job.json", "Dockerfile"]);
    }
    if o.local {
        write(&dir.join("run-local.sh"), &local_script(&plan, &dir, &all, o.jobs), true)?;
        wrote.push("run-local.sh");
    }
    let text = format!(
        "planned {shards} shards of `host-sim {}` in {}: {}\n",
        o.command.join(" "),
        dir.display(),
        wrote.join(", ")
    );
    match (o.submit, o.slurm) {
        (true, true) => Ok(text + &submit(&dir, "shards.sbatch")?),
        (true, false) => bail!("--submit submits to Slurm: add --slurm"),
        _ => Ok(text),
    }
}

/// Runs `submit.sh ARRAY_SCRIPT` in `dir`; returns the merge job's id line.
fn submit(dir: &Path, array_script: &str) -> Result<String> {
    let out = std::process::Command::new("bash")
        .arg(dir.join("submit.sh"))
        .arg(array_script)
        .output()
        .context("running submit.sh (is Slurm's sbatch on PATH?)")?;
    if !out.status.success() {
        bail!("submit.sh {array_script} failed: {}", String::from_utf8_lossy(&out.stderr).trim());
    }
    Ok(format!("submitted; merge job {}", String::from_utf8_lossy(&out.stdout)))
}

/// What `--resume` prints, and whether shards are missing.
fn resume(dir: &Path, check: CommandCheck) -> Result<(String, bool)> {
    let plan = PlanFile::read(dir, check)?;
    let any = std::fs::read_dir(&plan.partials)
        .map(|d| d.flatten().any(|e| e.file_name().to_string_lossy().starts_with("shard-")))
        .unwrap_or(false);
    // A partial of another plan (other shard count or command) does not count as done.
    let command = plan.command.first().map(String::as_str).unwrap_or_default();
    let mut present = Vec::new();
    if any {
        for (path, p) in read_partials(std::slice::from_ref(&plan.partials))? {
            if p.shards == plan.shards && p.command == command {
                present.push(p.shard);
            } else {
                log::warn!(
                    "{}: a partial of another plan ({} shards of {}), not counted",
                    path.display(),
                    p.shards,
                    p.command
                );
            }
        }
    }
    let missing = super::missing(plan.shards, &present);
    if missing.is_empty() {
        return Ok((
            format!("all {} shards are there: host-sim merge {}\n", plan.shards, plan.partials.display()),
            false,
        ));
    }
    write(&dir.join("resume.sbatch"), &sbatch_script(&plan, dir, &missing), true)?;
    write(&dir.join("resume-local.sh"), &local_script(&plan, dir, &missing, 2), true)?;
    let text = format!(
        "{} of {} shards missing: {}\nrerun them: {}/submit.sh resume.sbatch (Slurm) or {}/resume-local.sh\n",
        missing.len(),
        plan.shards,
        super::ranges(&missing, ","),
        dir.display(),
        dir.display()
    );
    Ok((text, true))
}
