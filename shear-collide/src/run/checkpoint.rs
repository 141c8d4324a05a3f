//! Checkpoints, resume and the run file.
use data_schema::{Checkpoint, RunConfigRecord, RunFile};
use std::path::PathBuf;
use super::{RunConfig, RunError, Simulation};

impl Simulation {
    /// Path of the checkpoint in the output folder.
    pub fn checkpoint_path(&self) -> PathBuf {
        self.cfg.out.join("checkpoint.h5")
    }

    /// Write the complete state (and the run file so far, `finished = 0`).
    /// The previous checkpoint is replaced atomically.
    pub fn write_checkpoint(&self) -> Result<(), RunError> {
        let mut c = Checkpoint::new("shear-collide");
        for k in 0..3 {
            c.f64s.insert(format!("u{k}"), self.flow.u[k].clone());
        }
        c.f64s.insert("p".into(), self.flow.p.clone());
        if self.fluid_model.forces.need_acceleration() {
            for k in 0..3 {
                c.f64s.insert(format!("u_prev{k}"), self.u_prev[k].clone());
            }
        }
        dem::io::save_state(&self.dem, &mut c);
        if let Some(edges) = &self.contacts_at_last_row {
            c.u32s.insert("contacts_at_last_row".into(), edges.iter().flatten().copied().collect());
        }
        for (k, v) in [
            ("time", self.flow.time),
            ("step", self.flow.step as f64),
            ("next_diag", self.callbacks.diagnostics.next_time().expect("a time interval")),
            ("next_snapshot", self.callbacks.snapshots.next_time().expect("a time interval")),
        ] {
            c.scalars.insert(k.into(), v);
        }
        self.write_run_file()?;
        c.write(&self.checkpoint_path()).map_err(|e| RunError::Io(e.to_string()))
    }

    /// Continue from the checkpoint in the output folder. The configuration
    /// must be the one that wrote it.
    pub fn resume(cfg: RunConfig) -> Result<Self, RunError> {
        let mut sim = Self::new(cfg)?;
        let path = sim.checkpoint_path();
        if !path.exists() {
            return Err(RunError::Input(format!("{}: no checkpoint to resume from", path.display())));
        }
        let run = RunFile::read(&sim.cfg.out.join("run.h5")).map_err(|e| RunError::Input(e.to_string()))?;
        let run_path = sim.cfg.out.join("run.h5");
        let recorded = RunConfigRecord::parse(&run_path, &run.info.config).map_err(|e| RunError::Input(e.to_string()))?;
        let this = RunConfigRecord::parse(&run_path, &sim.record.info.config).expect("written by this build");
        // A checkpoint written before θ_crit or μ_f was recorded ran at the
        // agglomerate file's, which is this run's when it sets none.
        let of_file = |recorded: Option<f64>, set: Option<f64>, this: Option<f64>| recorded.or(this.filter(|_| set.is_none()));
        let recorded = RunConfigRecord {
            theta_crit: of_file(recorded.theta_crit, sim.cfg.theta_crit, this.theta_crit),
            friction: of_file(recorded.friction, sim.cfg.friction, this.friction),
            ..recorded
        };
        if recorded != this || run.info.case != sim.record.info.case || run.info.kind != sim.record.info.kind {
            return Err(RunError::Input(format!(
                "{}: the checkpoint was written by another configuration ({} {} {:?}) than this one ({} {} {:?})",
                path.display(),
                run.info.case,
                run.info.kind,
                recorded,
                sim.record.info.case,
                sim.record.info.kind,
                this
            )));
        }
        let c = Checkpoint::read(&path).map_err(|e| RunError::Input(e.to_string()))?;
        let bad = |e: data_schema::SchemaError| RunError::Input(e.to_string());
        let ng = sim.flow.g.len();
        for k in 0..3 {
            sim.flow.u[k].copy_from_slice(c.f64s(&path, &format!("u{k}"), Some(ng)).map_err(bad)?);
        }
        sim.flow.p.copy_from_slice(c.f64s(&path, "p", Some(ng)).map_err(bad)?);
        if sim.fluid_model.forces.need_acceleration() {
            for k in 0..3 {
                sim.u_prev[k].copy_from_slice(c.f64s(&path, &format!("u_prev{k}"), Some(ng)).map_err(bad)?);
            }
        }
        dem::io::restore_state(&mut sim.dem, &c, &path).map_err(RunError::Input)?;
        let sc = |k: &str| c.scalar(&path, k).map_err(bad);
        sim.flow.time = sc("time")?;
        sim.flow.step = sc("step")? as u64;
        sim.callbacks.diagnostics.resume_at(sc("next_diag")?);
        sim.callbacks.snapshots.resume_at(sc("next_snapshot")?);
        // Checkpoints of builds before it was kept: the contacts broken and
        // formed count from the restored state.
        sim.contacts_at_last_row = match c.u32s.get("contacts_at_last_row") {
            Some(flat) if flat.len() % 2 == 0 => Some(flat.chunks_exact(2).map(|p| [p[0], p[1]]).collect()),
            Some(_) => return Err(RunError::Input(format!("{}: /u32/contacts_at_last_row: an odd number of particle indices", path.display()))),
            None => Some(sim.dem.contact_edges()),
        };
        sim.record = RunFile { finished: false, ..run };
        Ok(sim)
    }

    /// Write the run file into the output folder.
    pub fn write_run_file(&self) -> Result<PathBuf, RunError> {
        let path = self.cfg.out.join("run.h5");
        self.record.write(&path).map_err(|e| RunError::Io(e.to_string()))?;
        Ok(path)
    }
}
