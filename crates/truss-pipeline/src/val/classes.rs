//! `truss val`'s class map: the detector's classes onto the label classes, by `--map` or by name.

use crate::PipelineError;

/// How detector classes map onto label classes.
pub(super) struct ClassMap {
    /// Detector class id → label class index.
    pub(super) table: Vec<Option<usize>>,
    /// `(detector class, label class)` pairs in use.
    pub(super) pairs: Vec<(String, String)>,
    /// Detector classes mapped onto nothing.
    pub(super) ignored: Vec<String>,
}

/// The detector classes `model` mapped onto the label classes `labels` by `map` (empty: by name).
///
/// # Errors
/// A map entry naming a class the detector or the labels lack; no class mapped at all.
pub(super) fn class_map(
    model: &[String],
    labels: &[String],
    map: &[(String, String)],
) -> Result<ClassMap, PipelineError> {
    let mut table = vec![None; model.len()];
    if map.is_empty() {
        for (i, m) in model.iter().enumerate() {
            table[i] = labels.iter().position(|l| l == m);
        }
    }
    for (m, l) in map {
        let Some(i) = model.iter().position(|n| n == m) else {
            return Err(PipelineError::Setting(format!(
                "--map {m}={l}: the detector has no class {m:?} (its classes: {})",
                model.join(", ")
            )));
        };
        let Some(j) = labels.iter().position(|n| n == l) else {
            return Err(PipelineError::Setting(format!(
                "--map {m}={l}: the labels have no class {l:?} (their classes: {})",
                labels.join(", ")
            )));
        };
        table[i] = Some(j);
    }
    let pairs: Vec<(String, String)> = table
        .iter()
        .enumerate()
        .filter_map(|(i, j)| j.map(|j| (model[i].clone(), labels[j].clone())))
        .collect();
    if pairs.is_empty() {
        return Err(PipelineError::Setting(format!(
            "no class of the detector ({}) is a label class ({}): map them with --map DETECTOR=LABEL,...",
            model.join(", "),
            labels.join(", ")
        )));
    }
    let ignored = model
        .iter()
        .zip(&table)
        .filter(|(_, j)| j.is_none())
        .map(|(m, _)| m.clone())
        .collect();
    Ok(ClassMap {
        table,
        pairs,
        ignored,
    })
}

/// The label indices of the mapped pairs' label classes, sorted, each once.
pub(super) fn mapped_indices(label_names: &[String], mapped: &[(String, String)]) -> Vec<usize> {
    let mut v: Vec<usize> = mapped
        .iter()
        .filter_map(|(_, l)| label_names.iter().position(|n| n == l))
        .collect();
    v.sort_unstable();
    v.dedup();
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| (*s).to_owned()).collect()
    }

    fn pair(m: &str, l: &str) -> (String, String) {
        (m.to_owned(), l.to_owned())
    }

    #[test]
    fn same_names_map_without_a_map_and_a_map_replaces_them() {
        let model = names(&["truss", "fruit_mature", "fruit_immature"]);
        let m = class_map(&model, &names(&["fruit_immature", "fruit_mature"]), &[])
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(m.table, [None, Some(1), Some(0)]);
        assert_eq!(m.ignored, ["truss"]);
        let labels = names(&["green", "red"]);
        let map = [pair("fruit_immature", "green"), pair("fruit_mature", "red")];
        let m = class_map(&model, &labels, &map).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(m.table, [None, Some(1), Some(0)]);
        assert_eq!(
            m.pairs,
            [pair("fruit_mature", "red"), pair("fruit_immature", "green")]
        );
        assert_eq!(mapped_indices(&labels, &m.pairs), [0, 1]);
        // Two detector classes onto one label class: both count as it.
        let m = class_map(
            &model,
            &labels,
            &[pair("fruit_immature", "red"), pair("fruit_mature", "red")],
        );
        assert!(m.is_ok_and(|m| m.table == [None, Some(1), Some(1)]));
    }

    #[test]
    fn unknown_names_and_nothing_mapped_are_refused() {
        let model = names(&["truss", "fruit_mature"]);
        let labels = names(&["green", "red"]);
        for (map, says) in [
            (vec![pair("ripe", "red")], "the detector has no class \"ripe\""),
            (
                vec![pair("fruit_mature", "blue")],
                "the labels have no class \"blue\"",
            ),
            (
                vec![],
                "no class of the detector (truss, fruit_mature) is a label class (green, red)",
            ),
        ] {
            let e = class_map(&model, &labels, &map)
                .err()
                .map(|e| e.to_string())
                .unwrap_or_default();
            assert!(e.contains(says), "{map:?}: {e}");
        }
    }
}
