//! docs/config.md is what the config types generate, and every field of
//! every config type is documented.
use std::path::Path;

#[test]
fn the_config_reference_is_what_the_config_types_generate() {
    let page = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/config.md");
    let committed = std::fs::read_to_string(&page).unwrap_or_else(|e| panic!("{}: {e}", page.display()));
    let generated = pipeline::config_doc::markdown();
    if committed != generated {
        let line = committed.lines().zip(generated.lines()).position(|(a, b)| a != b).map_or(committed.lines().count().min(generated.lines().count()), |i| i) + 1;
        panic!("{} differs from what the config types generate (first at line {line}); regenerate it with `cargo run -p pipeline -- config --markdown > docs/config.md`", page.display());
    }
}

#[test]
fn every_config_field_has_a_meaning() {
    assert_eq!(pipeline::config_doc::undocumented(), Vec::<String>::new(), "fields without a doc comment");
}

#[test]
fn the_schema_accepts_what_the_parser_accepts() {
    // Every field of the shipped study configs is a property of the schema
    // (the configs parse, so the schema must know their fields).
    let schema = pipeline::config_doc::study_schema();
    let props = |s: &serde_json::Value| s["properties"].as_object().unwrap().keys().cloned().collect::<Vec<_>>();
    let stage2 = schema["$defs"]["Stage2"].clone();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs");
    for name in ["paper.json", "calibration64.json", "smoke.json", "demo.json"] {
        let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(root.join(name)).unwrap()).unwrap();
        for k in v.as_object().unwrap().keys() {
            assert!(props(&schema).contains(k), "{name}: {k} is not in the schema");
        }
        for k in v["stage2"].as_object().unwrap().keys() {
            assert!(props(&stage2).contains(k), "{name}: stage2.{k} is not in the schema");
        }
    }
}
