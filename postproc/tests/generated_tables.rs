//! The result tables of the documentation are generated from the committed
//! case summaries (`results/<campaign>/*.json`, postproc::summary): every
//! generated block of README.md and docs/*.md must equal what the
//! summaries give now, so a hand edit of a table, or a summary committed
//! without regenerating the page (`postproc summary-table --update PAGE`),
//! fails here.
use postproc::summary::{update_generated_blocks, BEGIN, END};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn pages() -> Vec<PathBuf> {
    let mut v = vec![root().join("README.md")];
    for e in std::fs::read_dir(root().join("docs")).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "md") {
            v.push(p);
        }
    }
    v.sort();
    v
}

#[test]
fn every_generated_table_of_the_documentation_is_current() {
    let mut blocks = 0;
    for page in pages() {
        let text = std::fs::read_to_string(&page).unwrap();
        blocks += text.matches(BEGIN).count();
        let now = update_generated_blocks(&text, &root()).unwrap_or_else(|e| panic!("{}: {e}", page.display()));
        assert!(now == text, "{}: a generated table differs from its summaries; run `postproc summary-table --update {}` from the repository root", page.display(), page.display());
    }
    println!("{blocks} generated blocks current");
}

#[test]
fn a_hand_edit_inside_a_generated_block_is_found() {
    // A block over a folder of two summaries written here.
    let dir = std::env::temp_dir().join(format!("agglo-generated-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("results/x")).unwrap();
    let reference = r#"{"pair_outcomes": {"B.1": ["F", [213, 392, 51]]}, "single_runs": {"A.1": "breaks up"}}"#;
    std::fs::write(dir.join("reference.json"), reference).unwrap();
    let summary = |case: &str, kind: &str, outcome: Option<&str>, sizes: &[usize]| {
        serde_json::json!({
            "schema": "agglo-case-summary", "schema_version": 1, "case": case, "kind": kind, "agglomerate": "G1",
            "ad": 333.0, "da_over_rg0": 0.52, "gamma": 0.0096, "grid": 64, "t_end": 30.0,
            "outcome": outcome, "sizes": sizes, "lone": 2, "captured": [], "first_encounter": null,
            "diagnostics": null, "revision": "test", "config": {"initial_state": "relaxed_at_growth"},
            "config_digest": "0", "agglomerate_digest": null, "initial_state": null
        })
        .to_string()
    };
    std::fs::write(dir.join("results/x/B.1.json"), summary("B.1", "pair", Some("fragmentation"), &[365, 217, 81])).unwrap();
    std::fs::write(dir.join("results/x/A.1.json"), summary("A.1", "single", None, &[134, 80, 37])).unwrap();
    let page = format!("# Page\n\n{BEGIN}results/x --reference reference.json -->\nstale\n{END}\n\nafter\n");
    let fresh = update_generated_blocks(&page, &dir).unwrap();
    assert!(fresh.contains("| B.1 | G1 | 333 | 0.52 | fragmentation | 365 + 217 + 81 | 2 |"), "{fresh}");
    assert!(fresh.contains("| fragmentation | 1 | 1 | 0 |"), "{fresh}");
    assert!(fresh.contains("| A.1 | G1 | 333 | 3 | 134 + 80 + 37 | 2 |"), "{fresh}");
    assert!(fresh.ends_with("\n\nafter\n") && fresh.starts_with("# Page\n\n"), "{fresh}");
    assert_eq!(update_generated_blocks(&fresh, &dir).unwrap(), fresh, "regenerating a current page changes nothing");
    let edited = fresh.replace("| fragmentation | 365 + 217 + 81 |", "| merger | 365 + 217 + 81 |");
    assert_ne!(update_generated_blocks(&edited, &dir).unwrap(), edited, "the hand edit is found");
    // A damaged summary is refused naming its file.
    std::fs::write(dir.join("results/x/B.2.json"), "{\"schema\": \"agglo-case-summary\"").unwrap();
    let e = update_generated_blocks(&fresh, &dir).unwrap_err().to_string();
    assert!(e.contains("B.2.json"), "{e}");
}
