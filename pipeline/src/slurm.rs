//! Cluster runs: sbatch scripts for stage 1, a job array over the stage-2
//! cases (task k runs case k of `pipeline list`), and the postprocessing,
//! chained with `--dependency=afterok`.
//!
//! A study longer than one job's time limit finishes by itself: each job
//! asks Slurm for SIGUSR1 `warn_seconds` before its limit
//! (`--signal=B:USR1@…`, to the batch shell), the script passes it on to
//! the run as SIGTERM, the run finishes its step, writes its checkpoint and
//! exits 75 ([`run_control::stop::INTERRUPTED`]), and the script requeues
//! its own job (`scontrol requeue $SLURM_JOB_ID`, at most `max_requeues`
//! times, counted by `SLURM_RESTART_COUNT`); the requeued job resumes from
//! the checkpoint. A requeued job keeps its id, so the `afterok`
//! dependencies wait for it. Where requeueing is refused the script says
//! so and exits 75 (the dependency then fails): resubmit the task.
use crate::config::Study;
use std::path::{Path, PathBuf};

/// Slurm resources.
pub struct SlurmOptions {
    pub partition: Option<String>,
    pub time: String,
    pub cpus: u32,
    pub mem: String,
    /// Seconds before the time limit at which the run is told to stop
    /// (enough for one step and a checkpoint: the README's Slurm section
    /// gives the measured times).
    pub warn_seconds: u32,
    /// Requeues per job before the script gives up.
    pub max_requeues: u32,
}

fn header(name: &str, o: &SlurmOptions, log: &Path, array: Option<usize>) -> String {
    let mut s = format!("#!/bin/bash\n#SBATCH --job-name={name}\n#SBATCH --cpus-per-task={}\n#SBATCH --mem={}\n#SBATCH --time={}\n", o.cpus, o.mem, o.time);
    if let Some(p) = &o.partition {
        s += &format!("#SBATCH --partition={p}\n");
    }
    match array {
        Some(n) => s += &format!("#SBATCH --array=0-{}\n#SBATCH --output={}/{name}-%a.log\n", n - 1, log.display()),
        None => s += &format!("#SBATCH --output={}/{name}.log\n", log.display()),
    }
    s += &format!("#SBATCH --signal=B:USR1@{}\n#SBATCH --requeue\n#SBATCH --open-mode=append\n", o.warn_seconds);
    s += "set -euo pipefail\nexport RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-1}\n";
    s += &runner(o.max_requeues);
    s
}

/// The shell function that runs a step of the study so that it survives
/// the time limit (module docs): `agglo_run CMD ARGS…`.
fn runner(max_requeues: u32) -> String {
    format!(
        r#"# Slurm sends USR1 to this script before the time limit; the run gets
# SIGTERM, writes its checkpoint and exits 75, and the job is requeued to
# continue from it. (SIGTERM from Slurm itself reaches the run directly.)
agglo_run() {{
    "$@" &
    local child=$! status
    trap 'echo "agglo: time limit near, stopping the run (pid '"$child"')" >&2; kill -TERM '"$child"' 2>/dev/null || true' USR1
    trap 'echo "agglo: SIGTERM" >&2' TERM
    set +e
    wait "$child"; status=$?
    # A trapped signal interrupts `wait`: wait again until the run exits.
    while [ "$status" -gt 128 ] && kill -0 "$child" 2>/dev/null; do wait "$child"; status=$?; done
    set -e
    trap - USR1 TERM
    if [ "$status" -eq 75 ]; then
        if [ -n "${{SLURM_JOB_ID:-}}" ] && [ "${{SLURM_RESTART_COUNT:-0}}" -lt {max_requeues} ] && scontrol requeue "$SLURM_JOB_ID"; then
            echo "agglo: checkpoint written; job $SLURM_JOB_ID requeued (restart ${{SLURM_RESTART_COUNT:-0}} of at most {max_requeues}) to continue" >&2
            exit 0
        fi
        echo "agglo: checkpoint written but the job was not requeued (no Slurm job, {max_requeues} restarts reached, or requeue refused): submit this script again to continue" >&2
    fi
    exit "$status"
}}
"#
    )
}

fn quote(p: &Path) -> String {
    format!("'{}'", p.display().to_string().replace('\'', "'\\''"))
}

/// Write stage1.sbatch, cases.sbatch, postproc.sbatch and submit.sh into
/// `dir`; returns their paths. `exe` is the pipeline binary the jobs run.
pub fn write_scripts(study: &Study, dir: &Path, exe: &Path, o: &SlurmOptions) -> Result<Vec<PathBuf>, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: cannot create ({e})", dir.display()))?;
    let abs = |p: &Path| std::fs::canonicalize(p).unwrap_or_else(|_| std::env::current_dir().map(|d| d.join(p)).unwrap_or(p.to_path_buf()));
    let (cfg, out, exe) = (abs(&study.path), abs(&study.out), abs(exe));
    let logs = abs(dir);
    let common = format!("--config {} --out {}", quote(&cfg), quote(&out));
    let n = study.cases.len();
    let mut files = Vec::new();
    let mut write = |name: &str, text: String| -> Result<(), String> {
        let p = dir.join(name);
        data_schema::atomic::write_text_atomic(&p, &text).map_err(|e| format!("{}: {e}", p.display()))?;
        files.push(p);
        Ok(())
    };
    write("stage1.sbatch", format!("{}agglo_run {} stage1 {common}\n", header("agglo-stage1", o, &logs, None), quote(&exe)))?;
    let mut cases = header("agglo-cases", o, &logs, Some(n));
    cases += "# Task k runs case k of `pipeline list`:\n";
    for (k, c) in study.cases.iter().enumerate() {
        cases += &format!("#   {k}: {}\n", c.id);
    }
    cases += &format!("agglo_run {} case {common} --index \"$SLURM_ARRAY_TASK_ID\"\n", quote(&exe));
    write("cases.sbatch", cases)?;
    write("postproc.sbatch", format!("{}agglo_run {} postproc {common}\n", header("agglo-postproc", o, &logs, None), quote(&exe)))?;
    let d = quote(&logs);
    write(
        "submit.sh",
        format!(
            "#!/bin/bash\n# Submit the study: stage 1, then the {n}-task case array, then the postprocessing.\nset -euo pipefail\ncd {d}\ns1=$(sbatch --parsable stage1.sbatch)\narr=$(sbatch --parsable --dependency=afterok:$s1 cases.sbatch)\npp=$(sbatch --parsable --dependency=afterok:$arr postproc.sbatch)\necho \"submitted: stage 1 $s1, cases $arr (array 0-{}), postproc $pp\"\n",
            n - 1
        ),
    )?;
    Ok(files)
}
