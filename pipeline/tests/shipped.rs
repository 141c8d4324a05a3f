//! Issue #17 item 3: the study runs on the grown agglomerates shipped in
//! `data/agglomerates/`, and `stage1.mode = "turbulence"` regrows them.
//! Checked here without running anything: the study configs name the
//! shipped files, each file is the export of a 128³ growth with 46,656
//! particles for its own target, its geometry is the one recorded at the
//! export, and that growth's configuration is stage 1's default one (so
//! switching the mode to "turbulence" with no other field grows them again;
//! a growth continued from a stop gives the files of one run to the later
//! stop, as `scripts/stage1_scan.py` documents).
use data_schema::AgglomerateFile;
use pipeline::config::{Stage1Mode, Study};
use std::path::PathBuf;

fn configs() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../configs"))
}

#[test]
fn the_study_configs_run_on_the_shipped_grown_agglomerates_of_the_default_stage1() {
    let defaults = serde_json::to_value(turb_agglom::config::TurbConfig::default()).unwrap();
    for config in ["paper.json", "validation64.json", "resolution128.json"] {
        let study = Study::load(&configs().join(config), None).unwrap_or_else(|e| panic!("{config}: {e}"));
        assert_eq!(study.config.stage1.mode, Stage1Mode::Files, "{config}");
        for (name, spec) in &study.agglomerates {
            let path = study.agglomerate_source(name).unwrap();
            assert!(path.starts_with(configs().join("../data/agglomerates")), "{config}: {name} is {}", path.display());
            let f = AgglomerateFile::read(&path).unwrap();
            assert_eq!(f.provenance.tool, "turb-agglom", "{name}");
            let rec: serde_json::Value = serde_json::from_str(&f.provenance.config).unwrap();
            // Exported for this agglomerate's target (N0, Rg0/d) of the case table.
            assert_eq!(rec["target_size"].as_u64(), Some(spec.n0 as u64), "{name}");
            assert_eq!(rec["target_rg_over_d"].as_f64(), Some(spec.rg0_over_d), "{name}");
            // The geometry is the exported one.
            let d = f.material.diameter;
            let pos: Vec<dem::Vec3> = f.position.iter().map(|p| dem::Vec3::from(*p)).collect();
            let rg = dem::agglomerate::radius_of_gyration(&pos) / d;
            let recorded = rec["Rg_over_d"].as_f64().unwrap();
            assert!((rg - recorded).abs() < 1e-12 * recorded, "{name}: Rg/d {rg} against {recorded} at export");
            assert!(f.contacts.len() + 1 >= f.len(), "{name}: connected");
            // Grown by stage 1's defaults: grid 128, 46,656 particles, the
            // calibrated material, growth time and export list.
            assert_eq!(rec["stage1"], defaults, "{name}: grown with a configuration other than stage 1's default");
        }
    }
}
