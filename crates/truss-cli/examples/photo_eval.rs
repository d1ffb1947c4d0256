//! The colour detector on real photos with YOLO labels (class 0 green / immature, 1 red / mature), RGB only:
//! per-class precision and recall at IoU 0.5, and one annotated image. A sanity check of the colour model
//! away from the simulator; the photos stay where they are (never copied into the repository).
//!
//! `cargo run --release -p truss-cli --example photo_eval -- IMAGES_DIR LABELS_DIR [color-params] [--hfov DEG]`
//!
//! Without depth or intrinsics the detector works on colour and shape; the focal length comes from an
//! assumed horizontal field of view (default 70°).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use truss_core::{BBox, Class, Detection, Frame, Intrinsics, RgbImage};
use truss_detect::{ColorConfig, ColorDetector, Detector};

/// IoU at which a detection matches a label.
const IOU: f32 = 0.5;

fn labels(path: &Path, w: f32, h: f32) -> Result<Vec<(Class, BBox)>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut out = Vec::new();
    for line in text.lines().filter(|l| !l.trim().is_empty()) {
        let v: Vec<f32> = line
            .split_whitespace()
            .map(str::parse)
            .collect::<Result<_, _>>()?;
        if v.len() < 5 {
            bail!("{}: bad line {line:?}", path.display());
        }
        let class = if v[0] == 1.0 {
            Class::FruitMature
        } else {
            Class::FruitImmature
        };
        out.push((class, BBox::from_cxcywh(v[1] * w, v[2] * h, v[3] * w, v[4] * h)));
    }
    Ok(out)
}

fn main() -> Result<()> {
    let mut args = std::env::args().skip(1);
    let (Some(images), Some(label_dir)) = (args.next().map(PathBuf::from), args.next().map(PathBuf::from))
    else {
        bail!("usage: photo_eval IMAGES_DIR LABELS_DIR [color-params] [--hfov DEG]");
    };
    let (mut params, mut hfov) = (String::new(), 70.0_f64);
    while let Some(a) = args.next() {
        if a == "--hfov" {
            hfov = args.next().context("--hfov DEG")?.parse()?;
        } else {
            params = a;
        }
    }
    let config = ColorConfig::parse(&params)?;
    let mut paths: Vec<PathBuf> = std::fs::read_dir(&images)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("jpg")))
        .collect();
    paths.sort();
    // [tp, fp, fn] for fruit (any class), mature, immature.
    let mut t = [[0u64; 3]; 3];
    let mut first = true;
    for p in &paths {
        let Some(stem) = p.file_stem() else { continue };
        let label_path = label_dir.join(stem).with_extension("txt");
        let img = image::open(p)
            .with_context(|| format!("decoding {}", p.display()))?
            .to_rgb8();
        let (w, h) = img.dimensions();
        let rgb = RgbImage::new(w, h, img.into_raw())?;
        let truth = labels(&label_path, w as f32, h as f32)?;
        let fx = f64::from(w) / 2.0 / (hfov / 2.0).to_radians().tan();
        let gate = truss_count::CountConfig::default().max_depth_m;
        let mut detector = ColorDetector::new(config, Intrinsics::centered(w, h, fx, fx), gate);
        let frame = Frame {
            index: 0,
            timestamp_s: 0.0,
            rgb,
            depth: None,
            odometry: None,
        };
        let mut out: Vec<Detection> = Vec::new();
        detector.detect(&frame, &mut out)?;
        let fruit: Vec<Detection> = out.iter().copied().filter(|d| d.class.is_fruit()).collect();
        for (k, is) in [
            &(|_: Class| true) as &dyn Fn(Class) -> bool,
            &|c| c == Class::FruitMature,
            &|c| c == Class::FruitImmature,
        ]
        .into_iter()
        .enumerate()
        {
            let mut d: Vec<&Detection> = fruit.iter().filter(|d| is(d.class)).collect();
            d.sort_by(|a, b| b.score.total_cmp(&a.score));
            let g: Vec<&(Class, BBox)> = truth.iter().filter(|g| is(g.0)).collect();
            let mut used = vec![false; g.len()];
            for det in d {
                let best = (0..g.len())
                    .filter(|&i| !used[i])
                    .map(|i| (i, det.bbox.iou(&g[i].1)))
                    .filter(|&(_, iou)| iou >= IOU)
                    .max_by(|a, b| a.1.total_cmp(&b.1));
                match best {
                    Some((i, _)) => {
                        used[i] = true;
                        t[k][0] += 1;
                    }
                    None => t[k][1] += 1,
                }
            }
            t[k][2] += used.iter().filter(|u| !**u).count() as u64;
        }
        if first {
            first = false;
            let mut img = frame.rgb.clone();
            let (wu, hu) = (w as usize, h as usize);
            let bytes = img.as_bytes_mut();
            let mut draw = |b: &BBox, c: [u8; 3]| {
                let cl = |v: f32, m: usize| (v.max(0.0) as usize).min(m - 1);
                let (x0, x1, y0, y1) = (cl(b.x1, wu), cl(b.x2, wu), cl(b.y1, hu), cl(b.y2, hu));
                for x in x0..=x1 {
                    for y in [y0, y1] {
                        bytes[3 * (y * wu + x)..3 * (y * wu + x) + 3].copy_from_slice(&c);
                    }
                }
                for y in y0..=y1 {
                    for x in [x0, x1] {
                        bytes[3 * (y * wu + x)..3 * (y * wu + x) + 3].copy_from_slice(&c);
                    }
                }
            };
            for (_, b) in &truth {
                draw(b, [255, 255, 255]);
            }
            for d in &fruit {
                draw(
                    &d.bbox,
                    if d.class == Class::FruitMature {
                        [255, 0, 0]
                    } else {
                        [0, 255, 0]
                    },
                );
            }
            truss_io::write_rgb_png(Path::new("/tmp/photo_eval.png"), &img)?;
        }
    }
    println!("{} photos, color:{params}, hfov {hfov}°", paths.len());
    println!("| class | TP | FP | FN | precision | recall |");
    println!("|---|---|---|---|---|---|");
    for (name, [tp, fp, fn_]) in ["fruit (any class)", "mature", "immature"].iter().zip(t) {
        let (p, r) = (
            tp as f64 / (tp + fp).max(1) as f64,
            tp as f64 / (tp + fn_).max(1) as f64,
        );
        println!("| {name} | {tp} | {fp} | {fn_} | {p:.3} | {r:.3} |");
    }
    Ok(())
}
