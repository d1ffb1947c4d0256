//! YOLO label files: one box per line, `class cx cy w h`, the centre and size normalised by the image's
//! width and height (so one file serves every scale of its image), blank lines ignored. truss converts them
//! to pixel boxes in its own convention (the centre of the top-left pixel is `(0, 0)`, so the whole image
//! spans `-0.5..width - 0.5`), and lists image folders with their label folders.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use truss_core::BBox;

use crate::IoError;

/// Image file extensions a labelled image folder is searched for (compared case-insensitively).
const IMAGE_EXTENSIONS: [&str; 3] = ["jpg", "jpeg", "png"];

/// One labelled box of a YOLO label file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct YoloLabel {
    /// The dataset's class index (its meaning is the dataset's, e.g. 0 = green, 1 = red).
    pub class: u32,
    /// The box in pixels of the image the label was read for.
    pub bbox: BBox,
    /// The 1-based line of the label file it was read from (0 for labels made in code), for messages.
    pub line: usize,
}

/// Parses the text of a YOLO label file for an image of `width` x `height` pixels; `path` only names the
/// file in errors.
///
/// # Errors
/// [`IoError::Malformed`] (with the file and 1-based line) for a line without exactly five fields, a class
/// that is not a non-negative integer, a number that does not parse or is not finite, a centre outside
/// `[0, 1]` or a size outside `(0, 1]`.
pub fn parse_yolo_labels(
    text: &str,
    path: &Path,
    width: u32,
    height: u32,
) -> Result<Vec<YoloLabel>, IoError> {
    let mut labels = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let err = |message: String| IoError::Malformed {
            path: path.to_owned(),
            line: i + 1,
            message,
        };
        let fields: Vec<&str> = line.split_whitespace().collect();
        if fields.is_empty() {
            continue;
        }
        let [class, cx, cy, w, h] = fields[..] else {
            return Err(err(format!(
                "expected 5 fields `class cx cy w h`, found {} in {line:?}",
                fields.len()
            )));
        };
        let class: u32 = class
            .parse()
            .map_err(|_| err(format!("class {class:?} is not a non-negative integer")))?;
        let number = |name: &str, text: &str| -> Result<f64, IoError> {
            let v: f64 = text
                .parse()
                .map_err(|_| err(format!("{name} {text:?} is not a number")))?;
            if v.is_finite() {
                Ok(v)
            } else {
                Err(err(format!("{name} {text:?} is not finite")))
            }
        };
        let (cx, cy, w, h) = (
            number("cx", cx)?,
            number("cy", cy)?,
            number("w", w)?,
            number("h", h)?,
        );
        for (name, v) in [("cx", cx), ("cy", cy)] {
            if !(0.0..=1.0).contains(&v) {
                return Err(err(format!("{name} {v} is outside [0, 1]")));
            }
        }
        for (name, v) in [("w", w), ("h", h)] {
            if !(v > 0.0 && v <= 1.0) {
                return Err(err(format!("{name} {v} is outside (0, 1]")));
            }
        }
        let (fw, fh) = (f64::from(width), f64::from(height));
        let bbox = BBox::from_cxcywh(
            (cx * fw - 0.5) as f32,
            (cy * fh - 0.5) as f32,
            (w * fw) as f32,
            (h * fh) as f32,
        );
        labels.push(YoloLabel {
            class,
            bbox,
            line: i + 1,
        });
    }
    Ok(labels)
}

/// Reads a YOLO label file for an image of `width` x `height` pixels.
///
/// # Errors
/// A missing or unreadable file, or any error of [`parse_yolo_labels`].
pub fn read_yolo_labels(path: &Path, width: u32, height: u32) -> Result<Vec<YoloLabel>, IoError> {
    let text = std::fs::read_to_string(path).map_err(|e| IoError::os(path, e))?;
    parse_yolo_labels(&text, path, width, height)
}

/// The text of a YOLO label file for `labels` on an image of `width` x `height` pixels (six decimals, as
/// YOLO tools write; the inverse of [`parse_yolo_labels`] to within 1e-6 of the image size).
#[must_use]
pub fn format_yolo_labels(labels: &[YoloLabel], width: u32, height: u32) -> String {
    let (fw, fh) = (f64::from(width), f64::from(height));
    let mut text = String::new();
    for l in labels {
        let (cx, cy) = l.bbox.center();
        let _ = writeln!(
            text,
            "{} {:.6} {:.6} {:.6} {:.6}",
            l.class,
            (f64::from(cx) + 0.5) / fw,
            (f64::from(cy) + 0.5) / fh,
            f64::from(l.bbox.width()) / fw,
            f64::from(l.bbox.height()) / fh
        );
    }
    text
}

/// Writes a YOLO label file (see [`format_yolo_labels`]).
///
/// # Errors
/// The file cannot be written.
pub fn write_yolo_labels(path: &Path, labels: &[YoloLabel], width: u32, height: u32) -> Result<(), IoError> {
    crate::write_atomic(path, format_yolo_labels(labels, width, height).as_bytes())
}

/// The images of `images_dir` (`.jpg`, `.jpeg`, `.png`, any case), sorted by name, each with its label file
/// `labels_dir/STEM.txt`.
///
/// # Errors
/// A folder that cannot be listed, or an image without a label file ([`IoError::MissingFile`] naming the
/// label and the image).
pub fn list_labelled_images(
    images_dir: &Path,
    labels_dir: &Path,
) -> Result<Vec<(PathBuf, PathBuf)>, IoError> {
    for dir in [images_dir, labels_dir] {
        if !dir.is_dir() {
            return Err(IoError::MissingFile {
                path: dir.to_owned(),
                referenced_by: "a folder argument".to_owned(),
            });
        }
    }
    let entries = std::fs::read_dir(images_dir).map_err(|e| IoError::os(images_dir, e))?;
    let mut images = Vec::new();
    for entry in entries {
        let path = entry.map_err(|e| IoError::os(images_dir, e))?.path();
        let is_image = path
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| IMAGE_EXTENSIONS.iter().any(|known| e.eq_ignore_ascii_case(known)));
        if is_image && path.is_file() {
            images.push(path);
        }
    }
    images.sort();
    images
        .into_iter()
        .map(|image| {
            let stem = image.file_stem().unwrap_or_default();
            let label = labels_dir.join(stem).with_extension("txt");
            if label.is_file() {
                Ok((image, label))
            } else {
                Err(IoError::MissingFile {
                    path: label,
                    referenced_by: format!("label of {}", image.display()),
                })
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const W: u32 = 1008;
    const H: u32 = 756;

    fn parse(text: &str) -> Result<Vec<YoloLabel>, IoError> {
        parse_yolo_labels(text, Path::new("labels/0001.txt"), W, H)
    }

    #[test]
    fn full_image_box_spans_the_pixel_edges() {
        let l = parse("1 0.5 0.5 1.0 1.0\n").unwrap_or_default();
        assert_eq!(l.len(), 1);
        assert_eq!(l[0].class, 1);
        assert_eq!(l[0].bbox, BBox::new(-0.5, -0.5, 1007.5, 755.5));
    }

    #[test]
    fn round_trip_through_text_and_file() {
        let labels = vec![
            YoloLabel {
                class: 0,
                bbox: BBox::new(10.25, 20.5, 110.75, 90.0),
                line: 0,
            },
            YoloLabel {
                class: 1,
                bbox: BBox::new(-0.5, 300.0, 40.0, 755.5),
                line: 0,
            },
            YoloLabel {
                class: 7,
                bbox: BBox::new(500.0, 0.0, 501.0, 1.0),
                line: 0,
            },
        ];
        let dir = std::env::temp_dir().join(format!("truss-yolo-labels-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap_or_default();
        let path = dir.join("a.txt");
        assert!(write_yolo_labels(&path, &labels, W, H).is_ok());
        let back = read_yolo_labels(&path, W, H).unwrap_or_default();
        let _ = std::fs::remove_dir_all(&dir);
        assert_eq!(back.len(), labels.len());
        for (i, (a, b)) in labels.iter().zip(&back).enumerate() {
            assert_eq!(a.class, b.class);
            assert_eq!(b.line, i + 1);
            for (p, q) in [
                (a.bbox.x1, b.bbox.x1),
                (a.bbox.y1, b.bbox.y1),
                (a.bbox.x2, b.bbox.x2),
                (a.bbox.y2, b.bbox.y2),
            ] {
                // six decimals of a normalised coordinate: 1e-6 of 1008 px, plus f32 rounding
                assert!((p - q).abs() < 2e-3, "{a:?} -> {b:?}");
            }
        }
    }

    #[test]
    fn blank_lines_and_spacing_are_accepted() {
        let l = parse("\n0  0.1 0.2\t0.05 0.05\r\n\n   \n1 0.9 0.9 0.1 0.1").unwrap_or_default();
        assert_eq!(
            l.iter().map(|l| (l.class, l.line)).collect::<Vec<_>>(),
            [(0, 2), (1, 5)]
        );
        assert!(parse("").is_ok_and(|l| l.is_empty()));
    }

    #[test]
    fn malformed_lines_name_file_and_line() {
        let cases = [
            ("0 0.5 0.5 0.1\n", "expected 5 fields"),
            ("0 0.5 0.5 0.1 0.1 0.9\n", "expected 5 fields"),
            ("red 0.5 0.5 0.1 0.1\n", "class \"red\""),
            ("-1 0.5 0.5 0.1 0.1\n", "class \"-1\""),
            ("1.5 0.5 0.5 0.1 0.1\n", "class \"1.5\""),
            ("0 x 0.5 0.1 0.1\n", "cx \"x\" is not a number"),
            ("0 0.5 NaN 0.1 0.1\n", "cy \"NaN\" is not finite"),
            ("0 0.5 0.5 inf 0.1\n", "w \"inf\" is not finite"),
            ("0 1.2 0.5 0.1 0.1\n", "cx 1.2 is outside [0, 1]"),
            ("0 0.5 0.5 0 0.1\n", "w 0 is outside (0, 1]"),
            ("0 0.5 0.5 0.1 -0.2\n", "h -0.2 is outside (0, 1]"),
        ];
        for (line, expected) in cases {
            let text = format!("1 0.5 0.5 0.1 0.1\n\n{line}");
            let Err(e) = parse(&text) else {
                panic!("{line:?} was accepted");
            };
            let msg = e.to_string();
            assert!(msg.starts_with("labels/0001.txt:3: "), "{line:?}: {msg}");
            assert!(msg.contains(expected), "{line:?}: {msg}");
        }
    }

    #[test]
    fn listing_pairs_images_with_labels_and_reports_a_missing_label() {
        let dir = std::env::temp_dir().join(format!("truss-yolo-list-{}", std::process::id()));
        let (images, labels) = (dir.join("images"), dir.join("labels"));
        std::fs::create_dir_all(&images).unwrap_or_default();
        std::fs::create_dir_all(&labels).unwrap_or_default();
        for f in ["b.JPG", "a.png", "notes.txt"] {
            std::fs::write(images.join(f), b"").unwrap_or_default();
        }
        std::fs::write(labels.join("a.txt"), b"").unwrap_or_default();
        let missing = list_labelled_images(&images, &labels).map_err(|e| e.to_string());
        std::fs::write(labels.join("b.txt"), b"").unwrap_or_default();
        let listed = list_labelled_images(&images, &labels).unwrap_or_default();
        let absent = list_labelled_images(&dir.join("nope"), &labels).is_err();
        let _ = std::fs::remove_dir_all(&dir);
        assert!(
            missing
                .as_ref()
                .is_err_and(|e| e.contains("b.txt: missing (referenced by label of") && e.contains("b.JPG")),
            "{missing:?}"
        );
        assert_eq!(
            listed,
            vec![
                (images.join("a.png"), labels.join("a.txt")),
                (images.join("b.JPG"), labels.join("b.txt"))
            ]
        );
        assert!(absent);
    }
}
