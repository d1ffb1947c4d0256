//! `picks.csv`: one row per fruit and frame, with a header of named columns.
//!
//! Columns, in order: `frame, fruit, class_id, class, score`; per keypoint (`p1, p2,
//! bottom, left, right`) `<name>_x, <name>_y, <name>_conf` (pixels, confidence); `p3_u, p3_v,
//! p4_u, p4_v, p_u, p_v` (pixels) and `pedicel` (the instance's index); then for the camera frame (`cam_`)
//! and the track frame (`track_`): `q1_{x,y,z}` (truss's, unit), `q1_seed_{x,y,z}` (the seed's, unit),
//! `centre_{x,y,z}_m` (the fruit's centre), `p3_{x,y,z}_m`, `p4_{x,y,z}_m`,
//! `p_seed_{x,y,z}_m` (the seed's P), `cut_{x,y,z}_m` (truss's cut point), `pedicel_d{x,y,z}` and
//! `approach_{x,y,z}` (unit); last `status`. An empty field is a value a step could not give. Numbers are
//! written in their shortest form that reads back to the same value.

use std::io::{BufRead, Write};

use truss_core::{TOMATO_KEYPOINT_NAMES, TOMATO_KEYPOINTS};

use crate::{FruitPick, Geometry, Keypoint, PickError, PickStatus};

/// The vectors of a [`Geometry`] with their column stems and axis suffixes, in column order.
const VECTORS: [(&str, [&str; 3]); 9] = [
    ("q1", ["_x", "_y", "_z"]),
    ("q1_seed", ["_x", "_y", "_z"]),
    ("centre", ["_x_m", "_y_m", "_z_m"]),
    ("p3", ["_x_m", "_y_m", "_z_m"]),
    ("p4", ["_x_m", "_y_m", "_z_m"]),
    ("p_seed", ["_x_m", "_y_m", "_z_m"]),
    ("cut", ["_x_m", "_y_m", "_z_m"]),
    ("pedicel", ["_dx", "_dy", "_dz"]),
    ("approach", ["_x", "_y", "_z"]),
];

/// The frames of reference, as column prefixes.
const FRAMES: [&str; 2] = ["cam", "track"];

/// The header's column names, in order.
#[must_use]
pub fn picks_header() -> Vec<String> {
    let mut h: Vec<String> = ["frame", "fruit", "class_id", "class", "score"]
        .map(String::from)
        .to_vec();
    for n in TOMATO_KEYPOINT_NAMES {
        h.extend(["_x", "_y", "_conf"].map(|s| format!("{n}{s}")));
    }
    h.extend(["p3_u", "p3_v", "p4_u", "p4_v", "p_u", "p_v", "pedicel"].map(String::from));
    for f in FRAMES {
        for (stem, axes) in VECTORS {
            h.extend(axes.map(|a| format!("{f}_{stem}{a}")));
        }
    }
    h.push("status".into());
    h
}

fn vectors(g: &Geometry) -> [Option<[f64; 3]>; 9] {
    [
        g.q1,
        g.q1_seed,
        g.centre_m,
        g.p3_m,
        g.p4_m,
        g.p_seed_m,
        g.cut_m,
        g.pedicel_dir,
        g.approach,
    ]
}

fn opt<T: ToString>(v: Option<T>) -> String {
    v.map(|v| v.to_string()).unwrap_or_default()
}

/// Writes `picks` as `picks.csv` (header first) to `w`.
///
/// # Errors
/// [`PickError::Csv`] for a class name that holds a comma, quote or line break (the file has no quoting);
/// [`PickError::Io`] when writing fails.
pub fn write_picks(mut w: impl Write, picks: &[FruitPick]) -> Result<(), PickError> {
    writeln!(w, "{}", picks_header().join(","))?;
    for (row, p) in picks.iter().enumerate() {
        if p.class.contains([',', '"', '\n', '\r']) {
            return Err(PickError::Csv {
                line: row + 2,
                message: format!("class {:?} holds a comma, quote or line break", p.class),
            });
        }
        let mut f: Vec<String> = vec![
            p.frame.to_string(),
            p.fruit.to_string(),
            p.class_id.to_string(),
            p.class.clone(),
            p.score.to_string(),
        ];
        for k in &p.keypoints {
            f.extend([k.x.to_string(), k.y.to_string(), k.confidence.to_string()]);
        }
        for v in [Some(p.p3_px), p.p4_px, p.p_px] {
            f.extend([opt(v.map(|v| v[0])), opt(v.map(|v| v[1]))]);
        }
        f.push(opt(p.pedicel));
        for g in [&p.camera, &p.track] {
            for v in vectors(g) {
                f.extend([0, 1, 2].map(|i| opt(v.map(|v| v[i]))));
            }
        }
        f.push(p.status.name().into());
        writeln!(w, "{}", f.join(","))?;
    }
    Ok(())
}

/// One row's fields, with the line for errors.
struct Row<'a> {
    line: usize,
    names: &'a [String],
    fields: Vec<&'a str>,
    at: usize,
}

impl Row<'_> {
    fn err(&self, message: String) -> PickError {
        PickError::Csv {
            line: self.line,
            message,
        }
    }

    fn next(&mut self) -> &str {
        let f = self.fields.get(self.at).copied().unwrap_or("");
        self.at += 1;
        f
    }

    fn parse<T: std::str::FromStr>(&mut self) -> Result<Option<T>, PickError> {
        let at = self.at;
        let f = self.next().trim().to_owned();
        if f.is_empty() {
            return Ok(None);
        }
        f.parse().map(Some).map_err(|_| {
            let col = self.names.get(at).map_or("?", String::as_str);
            self.err(format!("column {col}: cannot read {f:?}"))
        })
    }

    fn need<T: std::str::FromStr>(&mut self) -> Result<T, PickError> {
        let at = self.at;
        self.parse()?.ok_or_else(|| {
            let col = self.names.get(at).map_or("?", String::as_str);
            self.err(format!("column {col} is empty"))
        })
    }

    fn vec3(&mut self) -> Result<Option<[f64; 3]>, PickError> {
        let v = [self.parse()?, self.parse()?, self.parse()?];
        Ok(match v {
            [Some(x), Some(y), Some(z)] => Some([x, y, z]),
            _ => None,
        })
    }

    fn vec2(&mut self) -> Result<Option<[f64; 2]>, PickError> {
        Ok(match [self.parse()?, self.parse()?] {
            [Some(x), Some(y)] => Some([x, y]),
            _ => None,
        })
    }

    fn geometry(&mut self) -> Result<Geometry, PickError> {
        Ok(Geometry {
            q1: self.vec3()?,
            q1_seed: self.vec3()?,
            centre_m: self.vec3()?,
            p3_m: self.vec3()?,
            p4_m: self.vec3()?,
            p_seed_m: self.vec3()?,
            cut_m: self.vec3()?,
            pedicel_dir: self.vec3()?,
            approach: self.vec3()?,
        })
    }
}

/// Reads a `picks.csv` written by [`write_picks`].
///
/// # Errors
/// [`PickError::Csv`] naming the line and column for a header that is not [`picks_header`], a row of the
/// wrong width, a value that does not parse or an unknown status; [`PickError::Io`] when reading fails.
pub fn read_picks(r: impl BufRead) -> Result<Vec<FruitPick>, PickError> {
    let names = picks_header();
    let mut lines = r.lines();
    let header = lines.next().transpose()?.unwrap_or_default();
    if header.trim_end() != names.join(",") {
        return Err(PickError::Csv {
            line: 1,
            message: format!("header is not picks.csv's: {header:?}"),
        });
    }
    let mut out = Vec::new();
    for (i, line) in lines.enumerate() {
        let line = line?;
        if line.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.trim_end_matches('\r').split(',').collect();
        let mut row = Row {
            line: i + 2,
            names: &names,
            fields,
            at: 0,
        };
        if row.fields.len() != names.len() {
            return Err(row.err(format!(
                "{} fields, the header has {}",
                row.fields.len(),
                names.len()
            )));
        }
        let (frame, fruit, class_id) = (row.need()?, row.need()?, row.need()?);
        let class = row.next().to_owned();
        let score = row.need()?;
        let mut keypoints = [Keypoint::default(); TOMATO_KEYPOINTS];
        for k in &mut keypoints {
            *k = Keypoint {
                x: row.need()?,
                y: row.need()?,
                confidence: row.need()?,
            };
        }
        let p3_px = row
            .vec2()?
            .ok_or_else(|| row.err("p3_u / p3_v are empty".into()))?;
        let (p4_px, p_px, pedicel) = (row.vec2()?, row.vec2()?, row.parse()?);
        let (camera, track) = (row.geometry()?, row.geometry()?);
        let name = row.next().trim().to_owned();
        let status =
            PickStatus::from_name(&name).ok_or_else(|| row.err(format!("unknown status {name:?}")))?;
        out.push(FruitPick {
            frame,
            fruit,
            class_id,
            class,
            score,
            keypoints,
            p3_px,
            p4_px,
            p_px,
            pedicel,
            camera,
            track,
            status,
        });
    }
    Ok(out)
}
