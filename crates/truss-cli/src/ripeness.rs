//! `truss ripeness`: truss's ripeness classifier and seed 000's k-index scored on labelled photos.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use truss_detect::{GrayWorld, RipenessClassifier, best_threshold, k_index_mature, k_index_raw};
use truss_io::{list_labelled_images, read_rgb_image, read_yolo_labels};

/// YOLO class of an immature (green) fruit in the label files.
const CLASS_GREEN: u32 = 0;
/// YOLO class of a mature (red or turning) fruit in the label files.
const CLASS_RED: u32 = 1;

/// Flags of `truss ripeness`.
#[derive(Args)]
pub struct RipenessArgs {
    /// Folder of photos (.jpg, .jpeg, .png), e.g. ../shared/data/tomato-plant-factory/images.
    images: PathBuf,
    /// Folder of YOLO label files, one STEM.txt per photo: `class cx cy w h` normalised, class 0 = green
    /// (immature), 1 = red (mature).
    #[arg(long)]
    labels: PathBuf,
    /// Print one JSON object `{"boxes": N, "accuracy": A, "k_index_accuracy": B}` instead of a table.
    #[arg(long)]
    json: bool,
}

/// One labelled fruit: its label, truss's answer and its raw k.
struct Scored {
    mature: bool,
    classified_mature: bool,
    k: f64,
}

/// Runs `truss ripeness`.
pub fn ripeness(args: &RipenessArgs) -> Result<()> {
    let pairs = list_labelled_images(&args.images, &args.labels)?;
    if pairs.is_empty() {
        bail!("{}: no .jpg, .jpeg or .png images", args.images.display());
    }
    let classifier = RipenessClassifier::default();
    let mut scored = Vec::new();
    for (image_path, label_path) in &pairs {
        let image = read_rgb_image(image_path)?;
        let white = GrayWorld::of(&image);
        for label in read_yolo_labels(label_path, image.width(), image.height())? {
            let at = || format!("{}:{}", label_path.display(), label.line);
            let mature = match label.class {
                CLASS_GREEN => false,
                CLASS_RED => true,
                other => bail!(
                    "{}: class {other} is neither {CLASS_GREEN} (green) nor {CLASS_RED} (red)",
                    at()
                ),
            };
            let classified_mature = classifier
                .is_mature(&image, &white, &label.bbox)
                .with_context(|| format!("{}: the box has no pixel in the image", at()))?;
            let k = k_index_raw(&image, &label.bbox)
                .with_context(|| format!("{}: the box's central half has no pixel in the image", at()))?;
            scored.push(Scored {
                mature,
                classified_mature,
                k,
            });
        }
    }
    if scored.is_empty() {
        bail!("{}: the label files hold no boxes", args.labels.display());
    }
    let ks: Vec<f64> = scored.iter().map(|s| s.k).collect();
    let truth: Vec<bool> = scored.iter().map(|s| s.mature).collect();
    let k_mature = k_index_mature(&ks);
    let share = |n: usize| n as f64 / scored.len() as f64;
    let accuracy = share(scored.iter().filter(|s| s.classified_mature == s.mature).count());
    let k_accuracy = share(truth.iter().zip(&k_mature).filter(|(t, k)| t == k).count());
    if args.json {
        println!(
            "{{\"boxes\": {}, \"accuracy\": {accuracy:.4}, \"k_index_accuracy\": {k_accuracy:.4}}}",
            scored.len()
        );
        return Ok(());
    }
    let (best_k, best_accuracy) = best_threshold(&ks, &truth).unwrap_or((f64::NAN, f64::NAN));
    let count = |mature: bool, right: &dyn Fn(usize) -> bool| {
        let of: Vec<usize> = (0..scored.len())
            .filter(|&i| scored[i].mature == mature)
            .collect();
        format!("{}/{}", of.iter().filter(|&&i| right(i)).count(), of.len())
    };
    let mut out = String::new();
    let _ = writeln!(
        out,
        "ripeness of {} labelled fruit in {} photos ({})",
        scored.len(),
        pairs.len(),
        args.images.display()
    );
    let _ = writeln!(
        out,
        "{:<44} {:>9} {:>9} {:>9}",
        "method", "red ok", "green ok", "accuracy"
    );
    let truss_right = |i: usize| scored[i].classified_mature == scored[i].mature;
    let k_right = |i: usize| k_mature[i] == scored[i].mature;
    let _ = writeln!(
        out,
        "{:<44} {:>9} {:>9} {accuracy:>9.4}",
        "truss (gray world, chromaticity vote)",
        count(true, &truss_right),
        count(false, &truss_right)
    );
    let _ = writeln!(
        out,
        "{:<44} {:>9} {:>9} {k_accuracy:>9.4}",
        "seed 000 k-index (eq. 6 over all boxes, 0.74)",
        count(true, &k_right),
        count(false, &k_right)
    );
    let _ = writeln!(
        out,
        "{:<44} {:>9} {:>9} {best_accuracy:>9.4}",
        format!("k >= {best_k:.3} (best threshold on these labels)"),
        "",
        ""
    );
    print!("{out}");
    Ok(())
}
