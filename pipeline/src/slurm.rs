//! Cluster runs: sbatch scripts for stage 1, a job array over the stage-2
//! cases (task k runs case k of `pipeline list`), and the postprocessing,
//! chained with `--dependency=afterok`.
use crate::config::Study;
use std::path::{Path, PathBuf};

/// Slurm resources.
pub struct SlurmOptions {
    pub partition: Option<String>,
    pub time: String,
    pub cpus: u32,
    pub mem: String,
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
    s += "set -euo pipefail\nexport RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-1}\n";
    s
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
    write("stage1.sbatch", format!("{}{} stage1 {common}\n", header("agglo-stage1", o, &logs, None), quote(&exe)))?;
    let mut cases = header("agglo-cases", o, &logs, Some(n));
    cases += "# Task k runs case k of `pipeline list`:\n";
    for (k, c) in study.cases.iter().enumerate() {
        cases += &format!("#   {k}: {}\n", c.id);
    }
    cases += &format!("{} case {common} --index \"$SLURM_ARRAY_TASK_ID\"\n", quote(&exe));
    write("cases.sbatch", cases)?;
    write("postproc.sbatch", format!("{}{} postproc {common}\n", header("agglo-postproc", o, &logs, None), quote(&exe)))?;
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
