//! Camera files as YAML, read within bounds: a size cap, no anchors or aliases (whose expansion can turn
//! a few hundred bytes into gigabytes: "billion laughs"), a cap on the number of nodes, and values shown
//! as YAML in messages.

use std::path::Path;

use yaml_rust2::parser::{Event, Parser};
use yaml_rust2::{Yaml, YamlLoader};

use crate::IoError;

/// The largest camera file truss reads: real ones (truss, ROS camera_info, OpenCV FileStorage) are a
/// few kilobytes.
const MAX_CAMERA_FILE_BYTES: u64 = 1 << 20;

/// The most YAML events (scalars, sequence and mapping starts and ends) a camera file may hold: a stereo
/// OpenCV file has about 200.
const MAX_EVENTS: usize = 100_000;

/// Reads a camera file's text, refusing files over [`MAX_CAMERA_FILE_BYTES`].
///
/// # Errors
/// [`IoError::MissingFile`] (naming `referenced_by`), [`IoError::Camera`] for a file too large or not
/// UTF-8, [`IoError::Os`].
pub(crate) fn read_text(path: &Path, referenced_by: &str) -> Result<String, IoError> {
    let meta = std::fs::metadata(path).map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => IoError::MissingFile {
            path: path.to_owned(),
            referenced_by: referenced_by.to_owned(),
        },
        _ => IoError::os(path, e),
    })?;
    if meta.len() > MAX_CAMERA_FILE_BYTES {
        return Err(IoError::Camera {
            path: path.to_owned(),
            message: format!(
                "{} bytes is too large for a camera file (at most {MAX_CAMERA_FILE_BYTES})",
                meta.len()
            ),
        });
    }
    let bytes = std::fs::read(path).map_err(|e| IoError::os(path, e))?;
    String::from_utf8(bytes).map_err(|_| IoError::Camera {
        path: path.to_owned(),
        message: "is not UTF-8 text".to_owned(),
    })
}

/// Parses YAML text into documents after checking that it holds no alias and at most [`MAX_EVENTS`]
/// events.
///
/// # Errors
/// [`IoError::Camera`] for invalid YAML, an alias, or too many nodes.
pub(crate) fn load(text: &str, path: &Path) -> Result<Vec<Yaml>, IoError> {
    let err = |message: String| IoError::Camera {
        path: path.to_owned(),
        message,
    };
    let mut parser = Parser::new_from_str(text);
    let mut events = 0;
    loop {
        let (event, mark) = parser
            .next_token()
            .map_err(|e| err(format!("invalid YAML: {e}")))?;
        events += 1;
        match event {
            Event::StreamEnd => break,
            Event::Alias(_) => {
                return Err(err(format!(
                    "line {}: YAML aliases (*name) are not allowed in camera files",
                    mark.line()
                )));
            }
            _ if events > MAX_EVENTS => {
                return Err(err(format!(
                    "more than {MAX_EVENTS} YAML nodes: not a camera file"
                )));
            }
            _ => {}
        }
    }
    YamlLoader::load_from_str(text).map_err(|e| err(format!("invalid YAML: {e}")))
}

/// A YAML value as a person would write it, for messages (`.nan`, `[1, 2]`, `"text"`), cut short when
/// long.
pub(crate) fn show(v: &Yaml) -> String {
    /// Characters of a value shown before it is cut.
    const SHOWN: usize = 60;
    let text = match v {
        Yaml::Real(s) => s.clone(),
        Yaml::Integer(i) => i.to_string(),
        Yaml::String(s) => format!("{s:?}"),
        Yaml::Boolean(b) => b.to_string(),
        Yaml::Array(items) => format!("[{}]", items.iter().map(show).collect::<Vec<_>>().join(", ")),
        Yaml::Hash(h) => format!(
            "{{{}}}",
            h.iter()
                .map(|(k, v)| format!("{}: {}", show(k), show(v)))
                .collect::<Vec<_>>()
                .join(", ")
        ),
        Yaml::Null => "null".to_owned(),
        Yaml::Alias(_) => "an alias".to_owned(),
        Yaml::BadValue => "nothing".to_owned(),
    };
    if text.chars().count() > SHOWN {
        format!("{}...", text.chars().take(SHOWN).collect::<String>())
    } else {
        text
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn aliases_are_refused_before_they_expand() {
        // Nine levels of ten aliases each: 10^9 nodes if expanded.
        let mut text = String::from("a0: &a0 [x, x, x, x, x, x, x, x, x, x]\n");
        for i in 1..10 {
            let p = i - 1;
            text.push_str(&format!(
                "a{i}: &a{i} [*a{p}, *a{p}, *a{p}, *a{p}, *a{p}, *a{p}, *a{p}, *a{p}, *a{p}, *a{p}]\n"
            ));
        }
        let e = load(&text, Path::new("cam.yaml"))
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(e.contains("cam.yaml") && e.contains("aliases"), "{e}");
    }

    #[test]
    fn too_many_nodes_are_refused() {
        let text = format!("k: [{}]\n", vec!["1"; MAX_EVENTS + 10].join(", "));
        assert!(load(&text, Path::new("c.yaml")).is_err());
        assert!(load("k: [1, 2]\n", Path::new("c.yaml")).is_ok());
    }

    #[test]
    fn values_are_shown_as_yaml_not_as_rust_debug_text() {
        let docs = YamlLoader::load_from_str("a: .nan\nb: [1, 2.5]\nc: hi\n").unwrap_or_default();
        let doc = &docs[0];
        assert_eq!(show(&doc["a"]), ".nan");
        assert_eq!(show(&doc["b"]), "[1, 2.5]");
        assert_eq!(show(&doc["c"]), "\"hi\"");
    }
}
