//! PLY point clouds (Turk 1994), as SfM / MVS / NeRF tools write them: ASCII, binary little and big endian;
//! the `vertex` element's `x y z`, optional `nx ny nz` and `red green blue`, and every other vertex property
//! (labels, classes, confidences) kept by name. Other elements (faces, say) are skipped.
//!
//! Errors name the file and what is wrong: no vertices, a non-finite coordinate, a file that ends early,
//! an unknown type or format.

use std::fmt::Write as _;
use std::path::Path;

use crate::IoError;

/// A PLY file's encoding.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlyFormat {
    /// `format ascii 1.0`.
    Ascii,
    /// `format binary_little_endian 1.0`.
    BinaryLittleEndian,
    /// `format binary_big_endian 1.0`.
    BinaryBigEndian,
}

/// A PLY scalar type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlyType {
    /// `char` / `int8`.
    I8,
    /// `uchar` / `uint8`.
    U8,
    /// `short` / `int16`.
    I16,
    /// `ushort` / `uint16`.
    U16,
    /// `int` / `int32`.
    I32,
    /// `uint` / `uint32`.
    U32,
    /// `float` / `float32`.
    F32,
    /// `double` / `float64`.
    F64,
}

impl PlyType {
    fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "char" | "int8" => Self::I8,
            "uchar" | "uint8" => Self::U8,
            "short" | "int16" => Self::I16,
            "ushort" | "uint16" => Self::U16,
            "int" | "int32" => Self::I32,
            "uint" | "uint32" => Self::U32,
            "float" | "float32" => Self::F32,
            "double" | "float64" => Self::F64,
            _ => return None,
        })
    }

    /// The name written in headers.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::I8 => "char",
            Self::U8 => "uchar",
            Self::I16 => "short",
            Self::U16 => "ushort",
            Self::I32 => "int",
            Self::U32 => "uint",
            Self::F32 => "float",
            Self::F64 => "double",
        }
    }

    fn size(self) -> usize {
        match self {
            Self::I8 | Self::U8 => 1,
            Self::I16 | Self::U16 => 2,
            Self::I32 | Self::U32 | Self::F32 => 4,
            Self::F64 => 8,
        }
    }

    fn decode(self, b: &[u8], big: bool) -> f64 {
        macro_rules! num {
            ($t:ty, $n:expr) => {{
                let mut a = [0u8; $n];
                a.copy_from_slice(&b[..$n]);
                f64::from(if big {
                    <$t>::from_be_bytes(a)
                } else {
                    <$t>::from_le_bytes(a)
                })
            }};
        }
        match self {
            Self::I8 => f64::from(b[0] as i8),
            Self::U8 => f64::from(b[0]),
            Self::I16 => num!(i16, 2),
            Self::U16 => num!(u16, 2),
            Self::I32 => num!(i32, 4),
            Self::U32 => num!(u32, 4),
            Self::F32 => num!(f32, 4),
            Self::F64 => num!(f64, 8),
        }
    }

    fn encode(self, v: f64, out: &mut Vec<u8>, big: bool) {
        macro_rules! put {
            ($x:expr) => {{
                let x = $x;
                out.extend_from_slice(&if big {
                    x.to_be_bytes()
                } else {
                    x.to_le_bytes()
                });
            }};
        }
        match self {
            Self::I8 => put!(v as i8),
            Self::U8 => put!(v as u8),
            Self::I16 => put!(v as i16),
            Self::U16 => put!(v as u16),
            Self::I32 => put!(v as i32),
            Self::U32 => put!(v as u32),
            Self::F32 => put!(v as f32),
            Self::F64 => put!(v),
        }
    }
}

/// One extra vertex property: its name, type and a value per vertex.
#[derive(Debug, Clone, PartialEq)]
pub struct PlyProperty {
    /// Property name, e.g. `label`.
    pub name: String,
    /// Its type in the file.
    pub kind: PlyType,
    /// One value per vertex.
    pub values: Vec<f64>,
}

/// A point cloud: positions, optional normals and colours, and any other vertex properties.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PlyCloud {
    /// `x y z` per vertex.
    pub points: Vec<[f64; 3]>,
    /// `nx ny nz` per vertex, where the file has them.
    pub normals: Option<Vec<[f32; 3]>>,
    /// `red green blue` (8-bit) per vertex, where the file has them.
    pub colours: Option<Vec<[u8; 3]>>,
    /// Every other vertex property, in file order.
    pub extra: Vec<PlyProperty>,
}

impl PlyCloud {
    /// The values of extra property `name`, if present.
    #[must_use]
    pub fn property(&self, name: &str) -> Option<&[f64]> {
        self.extra
            .iter()
            .find(|p| p.name == name)
            .map(|p| p.values.as_slice())
    }
}

enum Prop {
    Scalar(String, PlyType),
    List(PlyType, PlyType),
}

struct Element {
    name: String,
    count: usize,
    props: Vec<Prop>,
}

impl Element {
    /// The fewest bytes one record takes in `format`: binary, each scalar's size and each list's count
    /// (an element without properties takes none); ASCII, a character per value and the line's end.
    fn min_record_bytes(&self, format: PlyFormat) -> usize {
        match format {
            PlyFormat::Ascii => self.props.len().max(1),
            PlyFormat::BinaryLittleEndian | PlyFormat::BinaryBigEndian => self
                .props
                .iter()
                .map(|p| match p {
                    Prop::Scalar(_, t) | Prop::List(t, _) => t.size(),
                })
                .sum(),
        }
    }
}

fn malformed(path: &Path, line: usize, message: impl Into<String>) -> IoError {
    IoError::Malformed {
        path: path.to_path_buf(),
        line,
        message: message.into(),
    }
}

/// Reads a PLY file.
///
/// # Errors
/// The file cannot be read, or [`parse_ply`] refuses it.
pub fn read_ply(path: &Path) -> Result<PlyCloud, IoError> {
    let bytes = std::fs::read(path).map_err(|e| IoError::os(path, e))?;
    parse_ply(&bytes, path)
}

/// Parses PLY bytes (`path` names them in errors).
///
/// # Errors
/// No `ply` magic, an unknown format or type, no `vertex` element or none with `x y z`, zero vertices, a
/// non-finite coordinate, or data that ends before the header's counts.
pub fn parse_ply(bytes: &[u8], path: &Path) -> Result<PlyCloud, IoError> {
    // 1. Header, line by line up to `end_header`.
    let mut pos = 0;
    let mut line_no = 0;
    let next_line = |pos: &mut usize| -> Option<String> {
        let rest = bytes.get(*pos..)?;
        let end = rest.iter().position(|&b| b == b'\n')?;
        *pos += end + 1;
        Some(
            String::from_utf8_lossy(&rest[..end])
                .trim_end_matches('\r')
                .trim()
                .to_string(),
        )
    };
    if next_line(&mut pos).as_deref() != Some("ply") {
        return Err(malformed(path, 1, "not a PLY file (no `ply` magic line)"));
    }
    line_no += 1;
    let mut format = None;
    let mut elements: Vec<Element> = Vec::new();
    loop {
        let Some(line) = next_line(&mut pos) else {
            return Err(malformed(path, line_no, "header has no end_header"));
        };
        line_no += 1;
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.as_slice() {
            ["end_header"] => break,
            ["format", f, _] => {
                format = Some(match *f {
                    "ascii" => PlyFormat::Ascii,
                    "binary_little_endian" => PlyFormat::BinaryLittleEndian,
                    "binary_big_endian" => PlyFormat::BinaryBigEndian,
                    other => return Err(malformed(path, line_no, format!("unknown format {other:?}"))),
                });
            }
            ["element", name, count] => {
                let count = count
                    .parse()
                    .map_err(|_| malformed(path, line_no, format!("element {name}: bad count {count:?}")))?;
                elements.push(Element {
                    name: (*name).to_string(),
                    count,
                    props: Vec::new(),
                });
            }
            ["property", "list", c, t, _] => {
                let (Some(c), Some(t)) = (PlyType::parse(c), PlyType::parse(t)) else {
                    return Err(malformed(
                        path,
                        line_no,
                        format!("unknown list types in {line:?}"),
                    ));
                };
                let Some(e) = elements.last_mut() else {
                    return Err(malformed(path, line_no, "property before any element"));
                };
                e.props.push(Prop::List(c, t));
            }
            ["property", t, name] => {
                let Some(t) = PlyType::parse(t) else {
                    return Err(malformed(path, line_no, format!("unknown property type {t:?}")));
                };
                let Some(e) = elements.last_mut() else {
                    return Err(malformed(path, line_no, "property before any element"));
                };
                e.props.push(Prop::Scalar((*name).to_string(), t));
            }
            ["comment" | "obj_info", ..] | [] => {}
            _ => {
                return Err(malformed(
                    path,
                    line_no,
                    format!("unexpected header line {line:?}"),
                ));
            }
        }
    }
    let Some(format) = format else {
        return Err(malformed(path, line_no, "header has no format line"));
    };
    let Some(vi) = elements.iter().position(|e| e.name == "vertex") else {
        return Err(malformed(path, line_no, "no vertex element"));
    };
    if elements[vi].count == 0 {
        return Err(malformed(path, line_no, "no vertices (element vertex 0)"));
    }
    // Counts the body cannot hold are refused before anything is allocated or looped over.
    let need = elements[..=vi].iter().fold(0usize, |n, e| {
        n.saturating_add(e.count.saturating_mul(e.min_record_bytes(format)))
    });
    let have = bytes.len().saturating_sub(pos);
    if need > have {
        return Err(malformed(
            path,
            line_no,
            format!(
                "the header's element counts need at least {need} bytes of data, the file holds {have} (truncated, or a wrong count)"
            ),
        ));
    }
    // 2. The body: elements before the vertices are skipped, the vertices read.
    let mut body = Body {
        bytes,
        pos,
        format,
        line: line_no,
    };
    // A binary element without properties takes no bytes: nothing to skip, whatever its count.
    for e in elements[..vi].iter().filter(|e| e.min_record_bytes(format) > 0) {
        for k in 0..e.count {
            body.record(&e.props, &mut |_, _| {})
                .map_err(|m| malformed(path, body.line, format!("{} {k}: {m}", e.name)))?;
        }
    }
    let vertex = &elements[vi];
    let names: Vec<Option<(&str, PlyType)>> = vertex
        .props
        .iter()
        .map(|p| match p {
            Prop::Scalar(n, t) => Some((n.as_str(), *t)),
            Prop::List(..) => None,
        })
        .collect();
    let mut columns: Vec<Vec<f64>> = vec![Vec::with_capacity(vertex.count); names.len()];
    for k in 0..vertex.count {
        body.record(&vertex.props, &mut |i, v| columns[i].push(v))
            .map_err(|m| malformed(path, body.line, format!("vertex {k} of {}: {m}", vertex.count)))?;
    }
    // 3. Columns to the cloud's fields.
    let find = |n: &str| names.iter().position(|p| p.is_some_and(|(name, _)| name == n));
    let (Some(x), Some(y), Some(z)) = (find("x"), find("y"), find("z")) else {
        return Err(malformed(path, line_no, "vertex element has no x, y and z"));
    };
    let mut points = Vec::with_capacity(vertex.count);
    for (k, ((&px, &py), &pz)) in columns[x].iter().zip(&columns[y]).zip(&columns[z]).enumerate() {
        let p = [px, py, pz];
        if p.iter().any(|c| !c.is_finite()) {
            return Err(malformed(
                path,
                line_no,
                format!("vertex {k}: coordinate {p:?} is not finite"),
            ));
        }
        points.push(p);
    }
    let triple = |a: &str, b: &str, c: &str| Some([find(a)?, find(b)?, find(c)?]);
    let normals = triple("nx", "ny", "nz").map(|[a, b, c]| {
        (0..vertex.count)
            .map(|k| [columns[a][k] as f32, columns[b][k] as f32, columns[c][k] as f32])
            .collect()
    });
    let rgb =
        triple("red", "green", "blue").or_else(|| triple("diffuse_red", "diffuse_green", "diffuse_blue"));
    let colours = rgb.map(|idx| {
        // Float colours (0–1) scale to 8 bits.
        let scale = if names[idx[0]].is_some_and(|(_, t)| matches!(t, PlyType::F32 | PlyType::F64)) {
            255.0
        } else {
            1.0
        };
        (0..vertex.count)
            .map(|k| idx.map(|i| (columns[i][k] * scale).round().clamp(0.0, 255.0) as u8))
            .collect()
    });
    let used: Vec<usize> = [Some(x), Some(y), Some(z)]
        .into_iter()
        .chain(triple("nx", "ny", "nz").into_iter().flatten().map(Some))
        .chain(rgb.into_iter().flatten().map(Some))
        .flatten()
        .collect();
    let extra = names
        .iter()
        .enumerate()
        .filter(|(i, n)| n.is_some() && !used.contains(i))
        .filter_map(|(i, n)| {
            n.map(|(name, kind)| PlyProperty {
                name: name.to_string(),
                kind,
                values: std::mem::take(&mut columns[i]),
            })
        })
        .collect();
    Ok(PlyCloud {
        points,
        normals,
        colours,
        extra,
    })
}

/// The body reader: one record (element instance) at a time.
struct Body<'a> {
    bytes: &'a [u8],
    pos: usize,
    format: PlyFormat,
    line: usize,
}

impl Body<'_> {
    /// Reads one record, calling `out(scalar index, value)` for each scalar property (lists are skipped).
    fn record(&mut self, props: &[Prop], out: &mut dyn FnMut(usize, f64)) -> Result<(), String> {
        match self.format {
            PlyFormat::Ascii => {
                let rest = self.bytes.get(self.pos..).unwrap_or_default();
                if rest.is_empty() {
                    return Err("file ends early (truncated)".into());
                }
                let end = rest.iter().position(|&b| b == b'\n').unwrap_or(rest.len());
                self.pos += (end + 1).min(rest.len());
                self.line += 1;
                let text = String::from_utf8_lossy(&rest[..end]);
                let mut words = text.split_whitespace();
                let mut word = || -> Result<f64, String> {
                    let w = words.next().ok_or("too few values on the line (truncated?)")?;
                    w.parse::<f64>().map_err(|_| format!("bad number {w:?}"))
                };
                for (i, p) in props.iter().enumerate() {
                    match p {
                        // A `float` property holds an f32, whatever digits the text carries.
                        Prop::Scalar(_, PlyType::F32) => out(i, f64::from(word()? as f32)),
                        Prop::Scalar(..) => out(i, word()?),
                        Prop::List(..) => {
                            let n = word()?;
                            for _ in 0..n as usize {
                                word()?;
                            }
                        }
                    }
                }
            }
            PlyFormat::BinaryLittleEndian | PlyFormat::BinaryBigEndian => {
                let big = self.format == PlyFormat::BinaryBigEndian;
                for (i, p) in props.iter().enumerate() {
                    match p {
                        Prop::Scalar(_, t) => out(i, self.take(*t, big)?),
                        Prop::List(c, t) => {
                            let n = self.take(*c, big)?;
                            for _ in 0..n as usize {
                                self.take(*t, big)?;
                            }
                        }
                    }
                }
            }
        }
        Ok(())
    }

    fn take(&mut self, t: PlyType, big: bool) -> Result<f64, String> {
        let b = self
            .bytes
            .get(self.pos..self.pos + t.size())
            .ok_or_else(|| format!("file ends early at byte {} (truncated)", self.bytes.len()))?;
        self.pos += t.size();
        Ok(t.decode(b, big))
    }
}

/// Writes `cloud` as PLY: `x y z` as float (double where `doubles`), then normals, colours and the extra
/// properties in their own types.
///
/// # Errors
/// A field whose length differs from the points', or the file cannot be written.
pub fn write_ply(path: &Path, cloud: &PlyCloud, format: PlyFormat, doubles: bool) -> Result<(), IoError> {
    let n = cloud.points.len();
    let bad = |what: &str| malformed(path, 0, format!("{what} has a length other than the {n} points"));
    if cloud.normals.as_ref().is_some_and(|v| v.len() != n) {
        return Err(bad("normals"));
    }
    if cloud.colours.as_ref().is_some_and(|v| v.len() != n) {
        return Err(bad("colours"));
    }
    if let Some(p) = cloud.extra.iter().find(|p| p.values.len() != n) {
        return Err(bad(&p.name));
    }
    let fmt = match format {
        PlyFormat::Ascii => "ascii",
        PlyFormat::BinaryLittleEndian => "binary_little_endian",
        PlyFormat::BinaryBigEndian => "binary_big_endian",
    };
    let xyz = if doubles { PlyType::F64 } else { PlyType::F32 };
    let mut header = format!("ply\nformat {fmt} 1.0\ncomment truss\nelement vertex {n}\n");
    for c in ["x", "y", "z"] {
        let _ = writeln!(header, "property {} {c}", xyz.name());
    }
    if cloud.normals.is_some() {
        header.push_str("property float nx\nproperty float ny\nproperty float nz\n");
    }
    if cloud.colours.is_some() {
        header.push_str("property uchar red\nproperty uchar green\nproperty uchar blue\n");
    }
    for p in &cloud.extra {
        let _ = writeln!(header, "property {} {}", p.kind.name(), p.name);
    }
    header.push_str("end_header\n");
    let mut out = header.into_bytes();
    let big = format == PlyFormat::BinaryBigEndian;
    let mut row: Vec<(PlyType, f64)> = Vec::new();
    for k in 0..n {
        row.clear();
        row.extend(cloud.points[k].iter().map(|&c| (xyz, c)));
        if let Some(nv) = &cloud.normals {
            row.extend(nv[k].iter().map(|&c| (PlyType::F32, f64::from(c))));
        }
        if let Some(cv) = &cloud.colours {
            row.extend(cv[k].iter().map(|&c| (PlyType::U8, f64::from(c))));
        }
        row.extend(cloud.extra.iter().map(|p| (p.kind, p.values[k])));
        if format == PlyFormat::Ascii {
            let text: Vec<String> = row
                .iter()
                .map(|&(t, v)| match t {
                    PlyType::F32 => format!("{}", v as f32),
                    PlyType::F64 => format!("{v}"),
                    _ => format!("{}", v as i64),
                })
                .collect();
            out.extend_from_slice(text.join(" ").as_bytes());
            out.push(b'\n');
        } else {
            for &(t, v) in &row {
                t.encode(v, &mut out, big);
            }
        }
    }
    std::fs::write(path, out).map_err(|e| IoError::os(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cloud() -> PlyCloud {
        PlyCloud {
            points: vec![[0.5, -1.25, 3.0], [1e-3, 2.0, -7.5]],
            normals: Some(vec![[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]),
            colours: Some(vec![[255, 0, 10], [1, 2, 3]]),
            extra: vec![PlyProperty {
                name: "label".into(),
                kind: PlyType::I32,
                values: vec![-1.0, 7.0],
            }],
        }
    }

    #[test]
    fn round_trips_every_format() {
        let dir = std::env::temp_dir().join(format!("truss-ply-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for format in [
            PlyFormat::Ascii,
            PlyFormat::BinaryLittleEndian,
            PlyFormat::BinaryBigEndian,
        ] {
            let path = dir.join(format!("{format:?}.ply"));
            write_ply(&path, &cloud(), format, true).unwrap();
            assert_eq!(read_ply(&path).unwrap(), cloud(), "{format:?}");
        }
    }

    #[test]
    fn clear_errors() {
        let p = Path::new("x.ply");
        let head = "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
        let e = parse_ply(format!("{head}1 2 3\n").as_bytes(), p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("vertex 1 of 2") && e.contains("truncated"), "{e}");
        let e = parse_ply(format!("{head}1 2 3\n1 nan 3\n").as_bytes(), p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("not finite"), "{e}");
        let e = parse_ply(head.replace("vertex 2", "vertex 0").as_bytes(), p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("no vertices"), "{e}");
        let bin = head.replace("ascii", "binary_little_endian");
        let mut bytes = bin.into_bytes();
        bytes.extend_from_slice(&[0u8; 20]);
        let e = parse_ply(&bytes, p).unwrap_err().to_string();
        assert!(
            e.contains("at least 24 bytes") && e.contains("holds 20 (truncated"),
            "{e}"
        );
        assert!(parse_ply(b"PLY?\n", p).is_err());
    }

    /// Found by the `ply` fuzz target (a timeout): an element of no properties declaring 10^12 records
    /// looped 10^12 times over nothing, and a huge vertex count reserved memory for it before reading.
    #[test]
    fn counts_the_data_cannot_hold_cost_nothing() {
        let p = Path::new("x.ply");
        let body = [0u8; 12];
        let with = |elements: &str| {
            let mut b = format!("ply\nformat binary_big_endian 1.0\n{elements}end_header\n").into_bytes();
            b.extend_from_slice(&body);
            b
        };
        let xyz = "property float x\nproperty float y\nproperty float z\n";
        let empty_first = with(&format!("element marker 1000000000000\nelement vertex 1\n{xyz}"));
        let cloud = parse_ply(&empty_first, p).unwrap();
        assert_eq!(cloud.points.len(), 1);
        let huge = with(&format!("element vertex 1000000000000\n{xyz}"));
        let e = parse_ply(&huge, p).unwrap_err().to_string();
        assert!(
            e.contains("need at least 12000000000000 bytes") && e.contains("holds 12"),
            "{e}"
        );
        let ascii = "ply\nformat ascii 1.0\nelement vertex 99999999999\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 3\n";
        let e = parse_ply(ascii.as_bytes(), p).unwrap_err().to_string();
        assert!(e.contains("wrong count"), "{e}");
    }

    #[test]
    fn skips_faces_and_lists() {
        let text = "ply\nformat ascii 1.0\nelement vertex 1\nproperty double x\nproperty double y\nproperty double z\n\
                    property list uchar int idx\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n\
                    1 2 3 2 5 6\n3 0 0 0\n";
        let c = parse_ply(text.as_bytes(), Path::new("f.ply")).unwrap();
        assert_eq!(c.points, vec![[1.0, 2.0, 3.0]]);
    }
}
