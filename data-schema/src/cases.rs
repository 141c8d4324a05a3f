//! The study's case table (`configs/cases.json`, docs/methods.md §4): the
//! agglomerates with their sizes, the single-agglomerate cases A.* and the
//! pair cases B.*. One serde type, read by `shear-collide case` and by the
//! pipeline.
//!
//! ```json
//! { "about": "...",
//!   "agglomerates": { "G1": {"N0": 328, "Rg0_over_d": 4.81}, ... },
//!   "single": [ {"case": "A.1", "agglomerate": "G1", "Ad": 133}, ... ],
//!   "pair":   [ {"case": "B.1", "agglomerate": "G1", "Ad": 333, "Da_over_Rg0": 0.52}, ... ] }
//! ```
use crate::run::RunKind;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// Size of one agglomerate: `N0` particles, `Rg0/d`.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct AgglomerateSpec {
    /// Number of particles N0.
    #[serde(rename = "N0")]
    #[schemars(extend("x-range" = "≥ 2"))]
    pub n0: usize,
    /// Radius of gyration over the particle diameter, Rg0/d.
    #[serde(rename = "Rg0_over_d")]
    #[schemars(extend("x-range" = "> 0"))]
    pub rg0_over_d: f64,
}

/// One row of the `single` list.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SingleEntry {
    pub case: String,
    pub agglomerate: String,
    #[serde(rename = "Ad")]
    pub ad: f64,
}

/// One row of the `pair` list.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PairEntry {
    pub case: String,
    pub agglomerate: String,
    #[serde(rename = "Ad")]
    pub ad: f64,
    /// Vertical offset of each copy, D_a/Rg0 (with `agglomerate_b`: over
    /// the two agglomerates' mean Rg0).
    #[serde(rename = "Da_over_Rg0")]
    pub da_over_rg0: f64,
    /// A second, different agglomerate for the pair's second place (absent:
    /// two copies of `agglomerate`, as the study).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub agglomerate_b: Option<String>,
}

/// The whole table as stored.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CaseTable {
    #[serde(default)]
    pub about: String,
    pub agglomerates: BTreeMap<String, AgglomerateSpec>,
    pub single: Vec<SingleEntry>,
    pub pair: Vec<PairEntry>,
}

/// One case of the table, either kind.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Case {
    pub id: String,
    pub kind: RunKind,
    pub agglomerate: String,
    pub ad: f64,
    /// D_a/Rg0 (0 for single cases).
    pub da_over_rg0: f64,
    /// The D_a/Rg0 at which stage 2's default X0 is computed: the middle
    /// offset of this agglomerate's pair cases ([`CaseTable::middle_offset`];
    /// 0 for single cases).
    pub x0_offset: f64,
    /// Pairs of two different agglomerates: the second one (None: copies).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub agglomerate_b: Option<String>,
    /// The random orientation of an ensemble member (None: the principal
    /// axes; set when a study expands a case into orientations).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub orientation: Option<crate::Orientation>,
}

impl CaseTable {
    /// Read and validate the table; errors name the file and the field.
    pub fn read(path: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: cannot read the case table ({e})", path.display()))?;
        Self::parse(path, &text)
    }

    /// Parse table text (`path` names it in errors).
    pub fn parse(path: &Path, text: &str) -> Result<Self, String> {
        let t: CaseTable = serde_json::from_str(text).map_err(|e| format!("{}: {e}", path.display()))?;
        let lists = t.single.iter().map(|c| ("single", &c.case, &c.agglomerate, c.ad)).chain(t.pair.iter().map(|c| ("pair", &c.case, &c.agglomerate, c.ad)));
        let mut seen = std::collections::BTreeSet::new();
        for (k, (list, id, agg, ad)) in lists.enumerate() {
            let k = if list == "single" { k } else { k - t.single.len() };
            if !t.agglomerates.contains_key(agg) {
                return Err(format!("{}: {list}[{k}].agglomerate: \"{agg}\" is not among the agglomerates", path.display()));
            }
            if !(ad > 0.0 && ad.is_finite()) {
                return Err(format!("{}: {list}[{k}].Ad: expected a positive number, found {ad}", path.display()));
            }
            if !seen.insert(id.clone()) {
                return Err(format!("{}: {list}[{k}].case: \"{id}\" appears twice", path.display()));
            }
        }
        if let Some((k, b)) = t.pair.iter().enumerate().find_map(|(k, c)| c.agglomerate_b.as_ref().filter(|b| !t.agglomerates.contains_key(*b)).map(|b| (k, b))) {
            return Err(format!("{}: pair[{k}].agglomerate_b: \"{b}\" is not among the agglomerates", path.display()));
        }
        if let Some((k, c)) = t.pair.iter().enumerate().find(|(_, c)| !(c.da_over_rg0 > 0.0 && c.da_over_rg0.is_finite())) {
            return Err(format!("{}: pair[{k}].Da_over_Rg0: expected a positive number, found {}", path.display(), c.da_over_rg0));
        }
        for (g, s) in &t.agglomerates {
            if s.n0 < 2 || !(s.rg0_over_d > 0.0 && s.rg0_over_d.is_finite()) {
                return Err(format!("{}: agglomerates.{g}: expected N0 ≥ 2 and Rg0_over_d > 0", path.display()));
            }
        }
        Ok(t)
    }

    /// All cases in table order: singles, then pairs.
    pub fn cases(&self) -> Vec<Case> {
        let single = self.single.iter().map(|c| Case { id: c.case.clone(), kind: RunKind::Single, agglomerate: c.agglomerate.clone(), ad: c.ad, da_over_rg0: 0.0, x0_offset: 0.0, agglomerate_b: None, orientation: None });
        let pair = self.pair.iter().map(|c| Case {
            id: c.case.clone(),
            kind: RunKind::Pair,
            agglomerate: c.agglomerate.clone(),
            ad: c.ad,
            da_over_rg0: c.da_over_rg0,
            x0_offset: self.middle_offset(&c.agglomerate).unwrap_or(c.da_over_rg0),
            agglomerate_b: c.agglomerate_b.clone(),
            orientation: None,
        });
        single.chain(pair).collect()
    }

    /// The middle of the distinct D_a/Rg0 of an agglomerate's pair cases
    /// (the lower of the two middle ones for an even count; None without
    /// pair cases). docs/methods.md §4: stage 2's default X0 is one value per
    /// agglomerate, the one at which this offset first touches at t = 5.
    pub fn middle_offset(&self, agglomerate: &str) -> Option<f64> {
        let mut da: Vec<f64> = self.pair.iter().filter(|c| c.agglomerate == agglomerate).map(|c| c.da_over_rg0).collect();
        da.sort_by(f64::total_cmp);
        da.dedup();
        da.get(da.len().saturating_sub(1) / 2).copied()
    }

    /// The case with this id.
    pub fn case(&self, id: &str) -> Option<Case> {
        self.cases().into_iter().find(|c| c.id == id)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_studys_table_reads_and_bad_tables_name_the_field() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/cases.json");
        let t = CaseTable::read(&path).unwrap();
        let cases = t.cases();
        assert_eq!((t.single.len(), t.pair.len()), (12, 30));
        assert_eq!(cases[0].kind, RunKind::Single);
        let b1 = t.case("B.1").unwrap();
        assert_eq!((b1.kind, b1.agglomerate.as_str(), b1.ad, b1.da_over_rg0), (RunKind::Pair, "G1", 333.0, 0.52));
        // One X0 offset per agglomerate: the middle of its offsets.
        assert_eq!(b1.x0_offset, 0.78);
        assert_eq!([t.middle_offset("G1"), t.middle_offset("G2"), t.middle_offset("G3")], [Some(0.78), Some(0.85), Some(0.61)]);
        assert!(cases.iter().filter(|c| c.agglomerate == "G3" && c.kind == RunKind::Pair).all(|c| c.x0_offset == 0.61));
        assert_eq!(cases[0].x0_offset, 0.0);
        let p = Path::new("t.json");
        let aggs = r#""agglomerates": {"G1": {"N0": 3, "Rg0_over_d": 1.0}}"#;
        for (text, expect) in [
            (format!(r#"{{{aggs}, "single": [{{"case": "A", "agglomerate": "G9", "Ad": 1}}], "pair": []}}"#), "single[0].agglomerate"),
            (format!(r#"{{{aggs}, "single": [], "pair": [{{"case": "B", "agglomerate": "G1", "Ad": 1}}]}}"#), "Da_over_Rg0"),
            (format!(r#"{{{aggs}, "single": [], "pair": [{{"case": "B", "agglomerate": "G1", "Ad": -1, "Da_over_Rg0": 1}}]}}"#), "pair[0].Ad"),
            (format!(r#"{{{aggs}, "single": [{{"case": "A", "agglomerate": "G1", "Ad": 1, "extra": 2}}], "pair": []}}"#), "extra"),
            (format!(r#"{{{aggs}, "single": [{{"case": "A", "agglomerate": "G1", "Ad": 1}}, {{"case": "A", "agglomerate": "G1", "Ad": 2}}], "pair": []}}"#), "appears twice"),
        ] {
            let e = CaseTable::parse(p, &text).unwrap_err();
            assert!(e.contains("t.json") && e.contains(expect), "{e}");
        }
    }
}
