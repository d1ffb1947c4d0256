//! The workspace's dependency directions as ARCHITECTURE.md's crate table states them: every crate has a
//! row, and no crate depends on a truss crate its row does not allow, so the picture cannot rot.

#![allow(clippy::unwrap_used, clippy::panic)] // a broken manifest or table fails the test loudly

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::process::Command;

/// The truss crates each crate may depend on, from ARCHITECTURE.md's table: the backticked `truss-*`
/// names of its third column ("everything above" allows every crate of the rows above).
fn allowed() -> BTreeMap<String, BTreeSet<String>> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let text = std::fs::read_to_string(root.join("ARCHITECTURE.md")).unwrap();
    let mut rows: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let mut above: BTreeSet<String> = BTreeSet::new();
    for line in text.lines().filter(|l| l.starts_with("| `truss")) {
        let cells: Vec<&str> = line.split(" | ").collect();
        assert!(
            cells.len() >= 3,
            "ARCHITECTURE.md row without three columns: {line}"
        );
        let name = cells[0].trim_start_matches("| ").trim_matches('`').to_owned();
        let deps = cells[cells.len() - 1];
        let mut may: BTreeSet<String> = deps
            .split('`')
            .skip(1)
            .step_by(2)
            .filter(|d| d.starts_with("truss-"))
            .map(str::to_owned)
            .collect();
        if deps.contains("everything above") {
            may.extend(above.iter().cloned());
        }
        above.insert(name.clone());
        rows.insert(name, may);
    }
    rows
}

/// Each workspace crate's normal and build dependencies on other truss crates, from `cargo metadata`.
fn actual() -> BTreeMap<String, BTreeSet<String>> {
    let out = Command::new(env!("CARGO"))
        .args(["metadata", "--format-version", "1", "--no-deps", "--offline"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let meta: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let mut deps = BTreeMap::new();
    for p in meta["packages"].as_array().unwrap() {
        let name = p["name"].as_str().unwrap().to_owned();
        let truss: BTreeSet<String> = p["dependencies"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|d| d["kind"].as_str() != Some("dev"))
            .filter_map(|d| d["name"].as_str())
            .filter(|d| d.starts_with("truss-"))
            .map(str::to_owned)
            .collect();
        deps.insert(name, truss);
    }
    deps
}

#[test]
fn crates_depend_only_as_architecture_md_allows() {
    let allowed = allowed();
    let actual = actual();
    // The workspace has nine crates; fewer means cargo metadata read the wrong manifest, and the checks
    // below would pass on nothing.
    assert!(actual.len() >= 9, "cargo metadata listed {actual:?}");
    for (name, deps) in &actual {
        let Some(may) = allowed.get(name) else {
            panic!("{name} has no row in ARCHITECTURE.md's crate table");
        };
        let extra: Vec<&String> = deps.difference(may).collect();
        assert!(
            extra.is_empty(),
            "{name} depends on {extra:?}, which ARCHITECTURE.md does not allow it ({may:?})"
        );
    }
    for name in allowed.keys() {
        assert!(
            actual.contains_key(name),
            "ARCHITECTURE.md lists {name}, which is not a workspace crate"
        );
    }
}
