//! docs/methods.md matches the code: every section the code cites exists,
//! every code path it names exists in the source, and its defaults are the
//! code's.
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn methods() -> String {
    std::fs::read_to_string(root().join("docs/methods.md")).expect("docs/methods.md")
}

/// The section numbers of docs/methods.md ("1.2" for "### 1.2 …").
fn sections(page: &str) -> BTreeSet<String> {
    page.lines()
        .filter(|l| l.starts_with("## ") || l.starts_with("### "))
        .filter_map(|l| l.split_whitespace().nth(1))
        .map(|n| n.trim_end_matches('.').to_string())
        .filter(|n| n.chars().next().is_some_and(|c| c.is_ascii_digit()))
        .collect()
}

/// Source and documentation files of the repository (git's list).
fn tracked(exts: &[&str]) -> Vec<PathBuf> {
    let out = std::process::Command::new("git").arg("-C").arg(root()).arg("ls-files").output().expect("git ls-files");
    String::from_utf8_lossy(&out.stdout).lines().filter(|f| exts.iter().any(|e| f.ends_with(e))).map(|f| root().join(f)).collect()
}

#[test]
fn every_cited_section_exists() {
    let have = sections(&methods());
    assert!(have.contains("1.2") && have.contains("4.3") && have.contains("8"), "{have:?}");
    let mut missing = Vec::new();
    for f in tracked(&[".rs", ".py", ".md"]) {
        let text = std::fs::read_to_string(&f).unwrap_or_default();
        // "methods.md §4.3", also across a comment line break ("methods.md\n//! §4").
        let flat: String = text.split_whitespace().collect::<Vec<_>>().join(" ").replace("//! ", "").replace("/// ", "").replace("// ", "");
        for (i, _) in flat.match_indices("methods.md §") {
            let n: String = flat[i + "methods.md §".len()..].chars().take_while(|c| c.is_ascii_digit() || *c == '.').collect();
            let n = n.trim_end_matches('.').to_string();
            // (This file's own "methods.md §" patterns cite nothing.)
            if !n.is_empty() && !have.contains(&n) {
                missing.push(format!("{}: §{n}", f.display()));
            }
        }
    }
    assert!(missing.is_empty(), "cited sections that docs/methods.md does not have: {missing:#?}");
}

/// The source of a crate's module path (`dem::contact::jkr` → dem/src/contact/jkr.rs).
fn module_file(krate: &str, modules: &[&str]) -> Option<PathBuf> {
    let dir = root().join(krate.replace('_', "-")).join("src");
    let mut base = dir.clone();
    for m in modules {
        base = base.join(m);
    }
    if modules.is_empty() {
        return Some(dir.join("lib.rs"));
    }
    [base.with_extension("rs"), base.join("mod.rs")].into_iter().find(|p| p.exists())
}

fn defines(text: &str, item: &str) -> bool {
    ["fn ", "struct ", "enum ", "const ", "mod ", "trait ", "type ", "static "].iter().any(|k| {
        let word = format!("{k}{item}");
        text.match_indices(&word).any(|(at, _)| !text[at + word.len()..].starts_with(|c: char| c.is_alphanumeric() || c == '_'))
    })
}

#[test]
fn every_code_path_it_names_exists() {
    let page = methods();
    let crates = ["dem", "data_schema", "shear_collide", "turb_agglom", "postproc", "pipeline"];
    let mut checked = 0;
    let mut missing = Vec::new();
    for path in named_paths(&page) {
        let path = path.as_str();
        let parts: Vec<&str> = path.split("::").collect();
        if parts.len() < 2 || !crates.contains(&parts[0]) {
            continue;
        }
        // `a::b::{c, d}` names several items of one module.
        let (head, items): (Vec<&str>, Vec<String>) = match path.find("::{") {
            Some(i) => (path[..i].split("::").collect(), path[i + 3..].trim_end_matches('}').split(',').map(|s| s.trim().to_string()).collect()),
            None => (parts[..parts.len() - 1].to_vec(), vec![parts[parts.len() - 1].to_string()]),
        };
        let krate = head[0];
        let all = root().join(krate.replace('_', "-")).join("src");
        for item in items {
            checked += 1;
            // The longest prefix that is a module file; the rest are items
            // (a type and its method: `FlowSolver::advance`).
            let mods = &head[1..];
            let (file, rest) = (0..=mods.len()).rev().find_map(|k| module_file(krate, &mods[..k]).map(|f| (f, mods[k..].to_vec()))).unwrap();
            let text = std::fs::read_to_string(&file).unwrap_or_default();
            let names: Vec<&str> = rest.iter().copied().chain([item.as_str()]).collect();
            let found = if names.len() == 1 && module_file(krate, &[mods, &[item.as_str()]].concat()).is_some() {
                true // a module
            } else {
                // Re-exports (`data_schema::Material`) are defined somewhere in the crate.
                names.iter().all(|n| defines(&text, n) || walk(&all).iter().any(|f| defines(&std::fs::read_to_string(f).unwrap_or_default(), n)))
            };
            if !found {
                missing.push(format!("{path} ({item})"));
            }
        }
    }
    assert!(checked > 40, "only {checked} code paths found in docs/methods.md");
    assert!(missing.is_empty(), "docs/methods.md names code that does not exist: {missing:#?}");
}

/// The code paths the page names: every backticked `crate::…` path, and
/// the items listed in parentheses right after one (`` `dem::contact::sliding`
/// (`Tangential::force`, `shear_modulus`) `` names `dem::contact::sliding::shear_modulus`).
fn named_paths(page: &str) -> Vec<String> {
    let flat = page.split_whitespace().collect::<Vec<_>>().join(" ");
    let spans: Vec<(usize, &str)> = flat.match_indices('`').map(|(i, _)| i).collect::<Vec<_>>().chunks(2).filter(|c| c.len() == 2).map(|c| (c[1] + 1, &flat[c[0] + 1..c[1]])).collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < spans.len() {
        let (end, span) = spans[i];
        let path = span.split(['(', ' ']).next().unwrap_or("").to_string();
        i += 1;
        if !path.contains("::") {
            continue;
        }
        out.push(path.clone());
        // "(`a`, `b`)" right after it: items of that module (or type).
        if flat[end..].starts_with(" (`") {
            let close = flat[end..].find(')').map_or(flat.len(), |c| end + c);
            while i < spans.len() && spans[i].0 <= close {
                let item = spans[i].1;
                if item.chars().all(|c| c.is_alphanumeric() || c == '_' || c == ':') && !item.is_empty() {
                    out.push(format!("{}::{item}", path.trim_end_matches("::")));
                }
                i += 1;
            }
        }
    }
    out
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
    out
}

#[test]
fn the_material_table_gives_the_codes_defaults() {
    let page = methods();
    let m = data_schema::Material::default();
    let row = |field: &str| -> String { page.lines().find(|l| l.starts_with('|') && l.contains(&format!("`{field}`"))).unwrap_or_else(|| panic!("no row for {field}")).to_string() };
    let first_number = |cell: &str| -> f64 {
        let s: String = cell.trim().chars().take_while(|c| c.is_ascii_digit() || matches!(c, '.' | 'e' | '-')).collect();
        s.parse().unwrap_or_else(|_| panic!("no number in {cell:?}"))
    };
    let default_cell = |field: &str| row(field).split('|').nth(3).unwrap().to_string();
    for (field, value) in [("diameter", m.diameter), ("young", m.young), ("poisson", m.poisson), ("friction", m.friction), ("theta_crit", m.theta_crit), ("damping", m.damping)] {
        assert_eq!(first_number(&default_cell(field)), value, "{field}");
    }
    assert_eq!(turb_agglom::config::TurbConfig::default().theta_crit, 0.01, "the grown agglomerates' θ_crit the table names");
    assert!(row("density_particle").contains(&format!("{}, {}", m.density_particle / m.density_fluid, m.density_fluid)));
}

#[test]
fn every_relative_link_of_the_documentation_resolves() {
    let mut broken = Vec::new();
    let mut links = 0;
    for page in tracked(&[".md"]) {
        let text = std::fs::read_to_string(&page).unwrap_or_default();
        for (i, _) in text.match_indices("](") {
            let target: String = text[i + 2..].chars().take_while(|c| *c != ')' && *c != '#' && !c.is_whitespace()).collect();
            if target.is_empty() || target.contains("://") || target.starts_with("mailto:") {
                continue;
            }
            links += 1;
            if !page.parent().unwrap().join(&target).exists() {
                broken.push(format!("{}: {target}", page.display()));
            }
        }
    }
    assert!(links > 10, "only {links} links found");
    assert!(broken.is_empty(), "links to nothing: {broken:#?}");
}
