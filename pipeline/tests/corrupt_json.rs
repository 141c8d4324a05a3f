//! Issue #20 item 4: mutated JSON inputs — the study config, the case
//! table, the study's reference and the stage-1 config — never panic the
//! readers: each either still parses into a valid configuration or is
//! refused with the damaged file named (the binaries exit with status 2 on
//! these errors, tested in cli.rs). Readers write nothing.
use std::path::PathBuf;

fn configs() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../configs"))
}

/// Seeded damage of a JSON text, on char boundaries: truncation, a deleted
/// or replaced character, or a number replaced by another value.
fn mutate(text: &str, k: u64) -> String {
    let mut rng = dem::rng::Rng::new(7000 + k);
    let chars: Vec<char> = text.chars().collect();
    let at = rng.below(chars.len());
    match k % 4 {
        0 => chars[..at].iter().collect(),
        1 => chars.iter().enumerate().filter(|&(i, _)| i != at).map(|(_, c)| *c).collect(),
        2 => {
            let subs = ['-', 'e', '9', '.', 'x', '"', '{', ']', ',', ' '];
            chars.iter().enumerate().map(|(i, c)| if i == at { subs[rng.below(subs.len())] } else { *c }).collect()
        }
        _ => {
            // The number nearest after `at`, replaced.
            let vals = ["-1", "0", "1e400", "null", "\"x\"", "[]", "1.5", "-0.0", "99999999999999999999"];
            let v = vals[rng.below(vals.len())];
            let s: String = chars.iter().collect();
            let byte = s.char_indices().nth(at).map_or(s.len(), |(b, _)| b);
            match s[byte..].find(|c: char| c.is_ascii_digit()) {
                Some(off) => {
                    let start = byte + off;
                    let end = s[start..].find(|c: char| !(c.is_ascii_digit() || c == '.' || c == 'e' || c == '-')).map_or(s.len(), |e| start + e);
                    format!("{}{v}{}", &s[..start], &s[end..])
                }
                None => s,
            }
        }
    }
}

/// A copy of the repository's layout the configs refer to: `configs/`
/// (returned, empty) beside `data/agglomerates/` (the shipped agglomerate
/// files `paper.json` names as `../data/agglomerates/…`).
fn tmp() -> PathBuf {
    let root = std::env::temp_dir().join(format!("agglo-corrupt-json-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let (d, data) = (root.join("configs"), root.join("data/agglomerates"));
    std::fs::create_dir_all(&d).unwrap();
    std::fs::create_dir_all(&data).unwrap();
    for e in std::fs::read_dir(configs().join("../data/agglomerates")).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), data.join(e.file_name())).unwrap();
    }
    d
}

#[test]
fn mutated_study_configs_case_tables_references_and_stage1_configs_never_panic() {
    let dir = tmp();
    let files = ["paper.json", "cases.json", "study_reference.json"];
    let good: Vec<String> = files.iter().map(|f| std::fs::read_to_string(configs().join(f)).unwrap()).collect();
    let restore = || {
        for (f, t) in files.iter().zip(&good) {
            std::fs::write(dir.join(f), t).unwrap();
        }
    };
    restore();
    let study = dir.join("paper.json");
    assert!(pipeline::config::Study::load(&study, None).is_ok(), "the undamaged study loads");
    // AGGLO_FUZZ_MUTATIONS per file (default 150; `make fuzz`: 5,000).
    let n = std::env::var("AGGLO_FUZZ_MUTATIONS").ok().and_then(|s| s.parse().ok()).unwrap_or(150u64);
    for (f, text) in files.iter().zip(&good) {
        let (mut ok, mut refused) = (0, 0);
        for k in 0..n {
            restore();
            let target = dir.join(f);
            std::fs::write(&target, mutate(text, k)).unwrap();
            let r = std::panic::catch_unwind(|| pipeline::config::Study::load(&study, None).map(|_| ()).map_err(|e| e.to_string()));
            match r {
                Err(_) => panic!("{f}, mutation {k}: the reader panicked"),
                Ok(Ok(())) => ok += 1,
                Ok(Err(e)) => {
                    assert!(e.contains(f), "{f}, mutation {k}: the error does not name the file: {e}");
                    refused += 1;
                }
            }
        }
        println!("{f}: {n} mutated copies: {ok} still valid, {refused} refused naming the file");
        assert!(refused >= n / 4, "{f}: every truncation at least is refused ({refused})");
    }
    // Stage 1's config.
    let text = serde_json::to_string_pretty(&turb_agglom::config::TurbConfig::default()).unwrap();
    let path = dir.join("turb.json");
    let (mut ok, mut refused) = (0, 0);
    for k in 0..n {
        std::fs::write(&path, mutate(&text, k)).unwrap();
        match std::panic::catch_unwind(|| turb_agglom::config::TurbConfig::load(&path)) {
            Err(_) => panic!("turb.json, mutation {k}: the reader panicked"),
            Ok(Ok(_)) => ok += 1,
            Ok(Err(e)) => {
                assert!(e.contains("turb.json"), "mutation {k}: {e}");
                refused += 1;
            }
        }
    }
    println!("stage-1 config: {n} mutated copies: {ok} still valid, {refused} refused naming the file");
    assert!(refused >= n / 4);
    let left: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(left.len(), 4, "readers wrote nothing: {left:?}");
}
