//! `truss ripeness` as a user runs it: on the real Tomato Plant Factory photos (skipped when
//! `../shared/data` or `$TRUSS_DATA` lacks them) and on broken inputs made here.

#![allow(clippy::unwrap_used, clippy::panic)] // test helpers fail loudly on broken fixtures

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use crate::common::json_number;

/// The photos of seed 000's issue 4 item 6, 841 boxes.
const BOXES: usize = 841;
/// Accuracy truss's classifier must reach on them (issue 4 item 6).
const MIN_ACCURACY: f64 = 0.90;
/// The k-index figure of the issue ("about 0.39") and the tolerance around it: seed 000's rule calls
/// nearly every fruit immature there (min–max over the boxes, one near-black-green box at k ≈ 277 sets the
/// maximum), so its accuracy is the green share 299 / 841 = 0.356 plus the few red fruit above 0.74 of the
/// range; which per-fruit colour statistic is used (mean colour of the central half, of the whole box, or
/// mean of per-pixel k) moves it between 0.357 and 0.391 (docs/ripeness.md), hence ± 0.05.
const K_INDEX_ISSUE: f64 = 0.39;
/// See [`K_INDEX_ISSUE`].
const K_INDEX_TOLERANCE: f64 = 0.05;

fn truss(args: &[&std::ffi::OsStr]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_truss"))
        .arg("ripeness")
        .args(args)
        .output()
        .unwrap()
}

fn data() -> Option<PathBuf> {
    let d = crate::common::data("tomato-plant-factory")?;
    if d.join("images").is_dir() && d.join("labels_yolo").is_dir() {
        Some(d)
    } else {
        eprintln!("skipping: {} lacks images/ or labels_yolo/", d.display());
        None
    }
}

#[test]
fn tomato_plant_factory_accuracy_and_k_index_baseline() {
    let Some(d) = data() else {
        return;
    };
    let o = truss(&[
        d.join("images").as_os_str(),
        "--labels".as_ref(),
        d.join("labels_yolo").as_os_str(),
        "--json".as_ref(),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // exactly the three keys, in order, on one line
    let prefix = format!("{{\"boxes\": {BOXES}, \"accuracy\": ");
    assert!(stdout.starts_with(&prefix), "{stdout}");
    assert!(
        stdout.contains(", \"k_index_accuracy\": ") && stdout.ends_with("}\n"),
        "{stdout}"
    );
    assert_eq!(stdout.lines().count(), 1, "{stdout}");
    let accuracy = json_number(&stdout, "accuracy");
    let k = json_number(&stdout, "k_index_accuracy");
    assert!(accuracy >= MIN_ACCURACY, "accuracy {accuracy} < {MIN_ACCURACY}");
    assert!(
        (k - K_INDEX_ISSUE).abs() <= K_INDEX_TOLERANCE,
        "k-index accuracy {k}, the issue measured about {K_INDEX_ISSUE}"
    );

    // the table shows the same figures and the best single threshold on raw k
    let o = truss(&[
        d.join("images").as_os_str(),
        "--labels".as_ref(),
        d.join("labels_yolo").as_os_str(),
    ]);
    let table = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success());
    assert!(
        table.contains(&format!("{accuracy:.4}")) && table.contains(&format!("{k:.4}")),
        "{table}"
    );
    assert!(table.contains("best threshold"), "{table}");
}

/// A scratch folder with `images/` and `labels/`.
fn fixture(name: &str) -> (PathBuf, PathBuf) {
    let d =
        Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("truss-ripeness-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    let (images, labels) = (d.join("images"), d.join("labels"));
    std::fs::create_dir_all(&images).unwrap();
    std::fs::create_dir_all(&labels).unwrap();
    (images, labels)
}

/// A 60 x 30 PNG: a red fruit (disc of radius 10 at (15, 15)) and a pale green one (at (45, 15)) on gray.
fn write_photo(path: &Path) {
    let img = image::RgbImage::from_fn(60, 30, |x, y| {
        let d = |cx: i64| (i64::from(x) - cx).pow(2) + (i64::from(y) - 15).pow(2) <= 100;
        if d(15) {
            image::Rgb([190, 60, 50])
        } else if d(45) {
            image::Rgb([150, 165, 110])
        } else {
            image::Rgb([100, 100, 100])
        }
    });
    img.save(path).unwrap();
}

/// The two fruit of [`write_photo`] as YOLO lines (red, then green).
const PHOTO_LABELS: &str = "1 0.258333 0.516667 0.35 0.7\n0 0.758333 0.516667 0.35 0.7\n";

fn run_err(images: &Path, labels: &Path) -> String {
    let o = truss(&[
        images.as_os_str(),
        "--labels".as_ref(),
        labels.as_os_str(),
        "--json".as_ref(),
    ]);
    assert!(!o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));
    let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(stderr.lines().count(), 1, "not one line: {stderr}");
    stderr
}

#[test]
fn a_small_labelled_folder_is_scored() {
    let (images, labels) = fixture("ok");
    write_photo(&images.join("a.png"));
    std::fs::write(labels.join("a.txt"), PHOTO_LABELS).unwrap();
    let o = truss(&[
        images.as_os_str(),
        "--labels".as_ref(),
        labels.as_os_str(),
        "--json".as_ref(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // the classifier gets both; the k-index's min-max over two fruit puts the red one at 1, the green at 0
    assert_eq!(
        String::from_utf8_lossy(&o.stdout),
        "{\"boxes\": 2, \"accuracy\": 1.0000, \"k_index_accuracy\": 1.0000}\n"
    );
}

#[test]
fn bad_inputs_are_one_line_errors() {
    let (images, labels) = fixture("bad");
    // a missing folder
    let e = run_err(&images.join("nope"), &labels);
    assert!(e.contains("nope: missing"), "{e}");
    // no images at all
    let e = run_err(&images, &labels);
    assert!(e.contains("no .jpg, .jpeg or .png images"), "{e}");
    // an image without a label file
    write_photo(&images.join("a.png"));
    let e = run_err(&images, &labels);
    assert!(e.contains("a.txt: missing") && e.contains("a.png"), "{e}");
    // a malformed label line names the file and line
    std::fs::write(labels.join("a.txt"), "1 0.25 0.5 0.4 0.8\n0 0.75 0.5 0.4\n").unwrap();
    let e = run_err(&images, &labels);
    assert!(e.contains("a.txt:2: expected 5 fields"), "{e}");
    // a class other than 0 and 1
    std::fs::write(labels.join("a.txt"), "2 0.25 0.5 0.4 0.8\n").unwrap();
    let e = run_err(&images, &labels);
    assert!(
        e.contains("a.txt:1: class 2 is neither 0 (green) nor 1 (red)"),
        "{e}"
    );
    // an image that does not decode
    std::fs::write(labels.join("a.txt"), "1 0.25 0.5 0.4 0.8\n").unwrap();
    std::fs::write(labels.join("b.txt"), "1 0.25 0.5 0.4 0.8\n").unwrap();
    std::fs::write(images.join("b.jpg"), b"not a jpeg").unwrap();
    let e = run_err(&images, &labels);
    assert!(e.contains("b.jpg"), "{e}");
}
