//! Settings files: a YAML mapping of a parameter table's keys, applied on top of a base (the defaults or
//! a preset). The table's own serde definition gives the keys, their types and the unknown-key error, so
//! a settings file can set exactly what the table holds.

use std::path::Path;

use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::IoError;

/// How many keys of the base a file may replace through another spelling (a serde alias, which makes the
/// base's spelling and the file's a duplicate); a table has far fewer aliases than this.
const MAX_ALIASED_KEYS: usize = 64;

/// Reads the settings file at `path` on top of `base`: every key the file names replaces the base's value,
/// every other keeps it. Unknown keys, wrong types and malformed YAML are errors naming the file.
///
/// # Errors
/// A missing file, YAML that does not parse (or exceeds the parser's alias and depth budgets), a document
/// that is not a mapping, or a key or value the table refuses.
pub fn read_settings<T: Serialize + DeserializeOwned>(path: &Path, base: &T) -> Result<T, IoError> {
    let text = std::fs::read_to_string(path).map_err(|e| IoError::os(path, e))?;
    parse_settings(&text, base).map_err(|message| IoError::Settings {
        path: path.to_owned(),
        message,
    })
}

/// [`read_settings`] on text: the message of what is wrong, without the file.
///
/// # Errors
/// See [`read_settings`].
pub fn parse_settings<T: Serialize + DeserializeOwned>(text: &str, base: &T) -> Result<T, String> {
    let file: serde_json::Value = if text.trim().is_empty() {
        serde_json::Value::Object(serde_json::Map::new())
    } else {
        serde_saphyr::from_str(text).map_err(|e| format!("invalid YAML: {e}"))?
    };
    let file = match file {
        serde_json::Value::Object(m) => m,
        serde_json::Value::Null => serde_json::Map::new(),
        other => return Err(format!("expected a mapping of settings, found {other}")),
    };
    let serde_json::Value::Object(mut base_map) = serde_json::to_value(base).map_err(|e| e.to_string())?
    else {
        return Err("the settings table does not serialise as a mapping".into());
    };
    for _ in 0..MAX_ALIASED_KEYS {
        let mut merged = file.clone();
        for (k, v) in &base_map {
            merged.entry(k.clone()).or_insert_with(|| v.clone());
        }
        match serde_json::from_value::<T>(serde_json::Value::Object(merged)) {
            Ok(t) => return Ok(t),
            Err(e) => {
                let message = e.to_string();
                // The file set a key through an alias: the base's spelling of it gives way.
                match duplicate_field(&message) {
                    Some(key) if base_map.remove(key).is_some() && !file.contains_key(key) => {}
                    _ => return Err(message),
                }
            }
        }
    }
    Err("too many aliased keys".into())
}

/// The key of serde's "duplicate field `KEY`" message.
fn duplicate_field(message: &str) -> Option<&str> {
    let rest = message.strip_prefix("duplicate field `")?;
    rest.split('`').next()
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Table {
        #[serde(alias = "old_gate")]
        gate: f64,
        steps: u32,
        mode: Option<(f32, f32)>,
    }

    const BASE: Table = Table {
        gate: 0.7,
        steps: 3,
        mode: None,
    };

    #[test]
    fn a_file_overrides_only_what_it_names() {
        let t: Table = parse_settings("steps: 5\nmode: [0.5, 2]\n", &BASE).unwrap();
        assert_eq!(
            t,
            Table {
                gate: 0.7,
                steps: 5,
                mode: Some((0.5, 2.0))
            }
        );
        assert_eq!(parse_settings::<Table>("", &BASE).unwrap(), BASE);
        assert_eq!(parse_settings::<Table>("old_gate: 0.5", &BASE).unwrap().gate, 0.5);
    }

    #[test]
    fn unknown_keys_wrong_types_and_non_mappings_are_refused() {
        let e = parse_settings::<Table>("stepz: 5", &BASE).unwrap_err();
        assert!(e.contains("unknown field `stepz`"), "{e}");
        let e = parse_settings::<Table>("steps: many", &BASE).unwrap_err();
        assert!(e.contains("invalid type"), "{e}");
        assert!(
            parse_settings::<Table>("- 1\n- 2\n", &BASE)
                .unwrap_err()
                .contains("mapping")
        );
        assert!(parse_settings::<Table>("gate: 0.5\nold_gate: 0.6\n", &BASE).is_err());
    }
}
