//! File patterns as users type them for image sets: a literal directory and a file name with `*` and `?`.

use std::path::{Path, PathBuf};

use crate::IoError;

/// The files matching `pattern`, sorted: its directory part is literal, its file name may hold `*` (any run
/// of bytes) and `?` (any one byte), e.g. `DIR/left*.jpg`. A pattern without a directory looks in `.`.
///
/// # Errors
/// [`IoError::Os`] when the directory cannot be read, [`IoError::NoMatch`] when no file matches (or the
/// pattern has no file name).
pub fn expand_glob(pattern: &str) -> Result<Vec<PathBuf>, IoError> {
    let path = Path::new(pattern);
    let no_match = || IoError::NoMatch {
        pattern: pattern.to_owned(),
    };
    let name = path.file_name().and_then(|n| n.to_str()).ok_or_else(no_match)?;
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let mut out: Vec<PathBuf> = std::fs::read_dir(&dir)
        .map_err(|e| IoError::os(&dir, e))?
        .filter_map(Result::ok)
        .filter(|e| {
            e.file_name()
                .to_str()
                .is_some_and(|n| wildcard(name.as_bytes(), n.as_bytes()))
        })
        .map(|e| e.path())
        .collect();
    out.sort();
    if out.is_empty() {
        return Err(no_match());
    }
    Ok(out)
}

/// Whether `s` matches `p`, where `*` matches any run of bytes and `?` any one byte.
fn wildcard(p: &[u8], s: &[u8]) -> bool {
    match (p.first(), s.first()) {
        (None, None) => true,
        (Some(b'*'), _) => wildcard(&p[1..], s) || (!s.is_empty() && wildcard(p, &s[1..])),
        (Some(b'?'), Some(_)) => wildcard(&p[1..], &s[1..]),
        (Some(a), Some(b)) if a == b => wildcard(&p[1..], &s[1..]),
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wildcards_match_runs_and_single_bytes() {
        let m = |p: &str, s: &str| wildcard(p.as_bytes(), s.as_bytes());
        assert!(m("left*.jpg", "left01.jpg"));
        assert!(m("left*.jpg", "left.jpg"));
        assert!(!m("left*.jpg", "right01.jpg"));
        assert!(!m("left*.jpg", "left01.jpeg"));
        assert!(m("l?ft0?.jpg", "left01.jpg"));
        assert!(!m("l?ft.jpg", "lft.jpg"));
        assert!(m("*", ""));
        assert!(m("a*b*c", "aXbYbZc"));
        assert!(!m("a*b*c", "aXbYbZ"));
        assert!(m("exact.png", "exact.png"));
        assert!(!m("exact.png", "exact.pngx"));
    }

    #[test]
    fn patterns_list_sorted_matches_or_say_none_match() -> Result<(), IoError> {
        let dir = std::env::temp_dir().join(format!("truss-glob-{}", std::process::id()));
        std::fs::create_dir_all(&dir).map_err(|e| IoError::os(&dir, e))?;
        for name in ["right01.jpg", "left02.jpg", "left01.jpg", "left01.png"] {
            let p = dir.join(name);
            std::fs::write(&p, b"").map_err(|e| IoError::os(&p, e))?;
        }
        let pattern = dir.join("left*.jpg");
        let found = expand_glob(pattern.to_str().unwrap_or_default())?;
        assert_eq!(found, vec![dir.join("left01.jpg"), dir.join("left02.jpg")]);
        let none = dir.join("middle*.jpg");
        assert!(matches!(
            expand_glob(none.to_str().unwrap_or_default()),
            Err(IoError::NoMatch { .. })
        ));
        assert!(matches!(
            expand_glob("/nonexistent-truss-dir/x*.jpg"),
            Err(IoError::Os { .. })
        ));
        let _ = std::fs::remove_dir_all(&dir);
        Ok(())
    }
}
