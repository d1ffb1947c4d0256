//! Per-class precision and recall of the colour detector on a simulated run, against `gt/boxes.csv`, and its
//! speed (detection alone, one thread).
//!
//! `cargo run --release -p truss-cli --example detect_eval -- RUN [color-params] [--frames N]`
//!
//! Matching: per frame and class, detections in score order take the unmatched ground-truth box of the
//! same class with the highest IoU >= 0.5. Counted ground truth: target-ridge (ridge 0) objects at least
//! half visible and not cut by the border. A detection that matches no counted box but overlaps (IoU >=
//! 0.5) any other ground-truth box of its class (another ridge, mostly hidden, cut) is ignored, not a false
//! positive. "fruit (any class)" matches fruit regardless of maturity; "mature"/"immature" need the class.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use truss_core::{Class, Detection};
use truss_detect::{ColorConfig, ColorDetector, Detector};
use truss_io::{BoxesReader, FrameSource, GtBox, RunReader, gt_files, paths};

/// IoU at which a detection matches a ground-truth box.
const IOU: f32 = 0.5;
/// Least visibility of a counted ground-truth box.
const MIN_VISIBILITY: f32 = 0.5;

#[derive(Default, Clone, Copy)]
struct Tally {
    tp: u64,
    fp: u64,
    fn_: u64,
}

fn tally(dets: &[Detection], gts: &[GtBox], is: impl Fn(Class) -> bool) -> Tally {
    let mut d: Vec<&Detection> = dets.iter().filter(|d| is(d.class)).collect();
    d.sort_by(|a, b| b.score.total_cmp(&a.score));
    let all: Vec<&GtBox> = gts.iter().filter(|g| is(g.class)).collect();
    let counted = |g: &GtBox| g.ridge == 0 && g.visibility >= MIN_VISIBILITY && !g.cut;
    let mut used = vec![false; all.len()];
    let mut t = Tally::default();
    for det in d {
        let best = all
            .iter()
            .enumerate()
            .filter(|(i, g)| !used[*i] && counted(g))
            .map(|(i, g)| (i, det.bbox.iou(&g.bbox)))
            .filter(|(_, iou)| *iou >= IOU)
            .max_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((i, _)) = best {
            used[i] = true;
            t.tp += 1;
        } else if !all.iter().any(|g| det.bbox.iou(&g.bbox) >= IOU) {
            t.fp += 1;
        }
    }
    t.fn_ = all.iter().zip(&used).filter(|(g, u)| counted(g) && !**u).count() as u64;
    t
}

fn main() -> Result<()> {
    let mut args = std::env::args().skip(1);
    let Some(run) = args.next().map(PathBuf::from) else {
        bail!("usage: detect_eval RUN [color-params] [--frames N]");
    };
    let mut params = String::new();
    let mut max_frames = u64::MAX;
    let mut dump: Option<u64> = None;
    while let Some(a) = args.next() {
        if a == "--dump" {
            dump = Some(args.next().context("--dump FRAME")?.parse::<u64>()?);
        } else if a == "--frames" {
            max_frames = args.next().context("--frames N")?.parse()?;
        } else {
            params = a;
        }
    }
    let mut reader = RunReader::open(&run)?;
    let k = reader.camera().intrinsics;
    let gate = truss_count::CountConfig::default().max_depth_m;
    let mut detector = ColorDetector::new(ColorConfig::parse(&params)?, k, gate);
    let mut boxes = BoxesReader::open(&run.join(paths::GT_DIR).join(gt_files::BOXES))?;
    let names = ["truss", "fruit (any class)", "mature", "immature"];
    let mut totals = [Tally::default(); 4];
    let (mut frames, mut busy) = (0u64, Duration::ZERO);
    let (mut out, mut gts) = (Vec::new(), Vec::new());
    let mut diag = [0u64; 6];
    while let Some(frame) = reader.next_frame() {
        let frame = frame?;
        if frames >= max_frames {
            break;
        }
        out.clear();
        let t = Instant::now();
        detector.detect(&frame, &mut out)?;
        busy += t.elapsed();
        frames += 1;
        boxes.boxes_for(frame.index, &mut gts)?;
        if dump == Some(frame.index) {
            write_dump(&detector, &frame, &out)?;
            for d in &out {
                let best = gts
                    .iter()
                    .filter(|g| g.class.is_fruit() == d.class.is_fruit())
                    .map(|g| (d.bbox.iou(&g.bbox), g.id, g.ridge, g.visibility))
                    .max_by(|a, b| a.0.total_cmp(&b.0));
                println!("{:?} {:.2} {:?} best {:?}", d.class, d.score, d.bbox, best);
            }
            for g in gts
                .iter()
                .filter(|g| g.class.is_fruit() && g.ridge == 0 && g.visibility >= 0.5 && !g.cut)
            {
                let best = out
                    .iter()
                    .filter(|d| d.class.is_fruit())
                    .map(|d| (d.bbox.iou(&g.bbox), d.bbox))
                    .max_by(|a, b| a.0.total_cmp(&b.0));
                println!(
                    "GT {} {:?} vis {:.2} {:?} best {:?}",
                    g.id, g.class, g.visibility, g.bbox, best
                );
            }
        }
        let classes: [&dyn Fn(Class) -> bool; 4] = [
            &|c| c == Class::Truss,
            &Class::is_fruit,
            &|c| c == Class::FruitMature,
            &|c| c == Class::FruitImmature,
        ];
        if std::env::var_os("DETECT_EVAL_TRUSS_DIAG").is_some() {
            diagnose_trusses(&out, &gts, &mut diag);
        }
        for (total, is) in totals.iter_mut().zip(classes) {
            let t = tally(&out, &gts, is);
            total.tp += t.tp;
            total.fp += t.fp;
            total.fn_ += t.fn_;
        }
    }
    println!("run {} ({frames} frames), color:{params}", run.display());
    println!("| class | TP | FP | FN | precision | recall |");
    println!("|---|---|---|---|---|---|");
    for (name, t) in names.iter().zip(totals) {
        let (p, r) = (
            t.tp as f64 / (t.tp + t.fp).max(1) as f64,
            t.tp as f64 / (t.tp + t.fn_).max(1) as f64,
        );
        println!("| {name} | {} | {} | {} | {p:.3} | {r:.3} |", t.tp, t.fp, t.fn_);
    }
    if std::env::var_os("DETECT_EVAL_TRUSS_DIAG").is_some() {
        println!(
            "truss misses: {} merged into a larger box, {} split / too small, {} not found; truss false boxes: {} merges, {} parts, {} elsewhere",
            diag[0], diag[1], diag[2], diag[3], diag[4], diag[5]
        );
    }
    let fps = frames as f64 / busy.as_secs_f64().max(1e-9);
    println!(
        "detector alone: {fps:.1} frames/s ({}x{}, one thread)",
        k.width, k.height
    );
    Ok(())
}

/// Writes `/tmp/detect_eval_mask.png` (the block mask over a dimmed frame) and prints the detections.
fn write_dump(detector: &ColorDetector, frame: &truss_core::Frame, out: &[Detection]) -> Result<()> {
    let (mask, gw) = detector.last_mask();
    let step = detector.config().step as usize;
    let mut img = frame.rgb.clone();
    let w = img.width() as usize;
    let h = img.height() as usize;
    let bytes = img.as_bytes_mut();
    for y in 0..h {
        for x in 0..w {
            let (gx, gy) = (x / step, y / step);
            let m = if gx < gw {
                mask.get(gy * gw + gx).copied().unwrap_or(0)
            } else {
                0
            };
            let p = 3 * (y * w + x);
            match m {
                1 => bytes[p..p + 3].copy_from_slice(&[0, 255, 255]),
                2 => bytes[p..p + 3].copy_from_slice(&[255, 0, 255]),
                _ => {
                    for c in &mut bytes[p..p + 3] {
                        *c /= 3;
                    }
                }
            }
        }
    }
    for d in out {
        let colour = match d.class {
            Class::Truss => [255, 255, 255],
            Class::FruitMature => [255, 0, 0],
            Class::FruitImmature => [0, 255, 0],
        };
        let b = d.bbox;
        let clampx = |v: f32| (v.max(0.0) as usize).min(w - 1);
        let clampy = |v: f32| (v.max(0.0) as usize).min(h - 1);
        let (x0, x1, y0, y1) = (clampx(b.x1), clampx(b.x2), clampy(b.y1), clampy(b.y2));
        for x in x0..=x1 {
            for y in [y0, y1] {
                bytes[3 * (y * w + x)..3 * (y * w + x) + 3].copy_from_slice(&colour);
            }
        }
        for y in y0..=y1 {
            for x in [x0, x1] {
                bytes[3 * (y * w + x)..3 * (y * w + x) + 3].copy_from_slice(&colour);
            }
        }
    }
    truss_io::write_rgb_png(std::path::Path::new("/tmp/detect_eval_mask.png"), &img)?;
    Ok(())
}

/// Why truss boxes fail (`DETECT_EVAL_TRUSS_DIAG=1`): for counted true trusses without a match and for
/// detected trusses without one, whether a box spans several trusses (merge), covers part of one (split)
/// or neither.
fn diagnose_trusses(out: &[Detection], gts: &[GtBox], diag: &mut [u64; 6]) {
    let dets: Vec<_> = out.iter().filter(|d| d.class == Class::Truss).collect();
    let truth: Vec<_> = gts
        .iter()
        .filter(|g| g.class == Class::Truss && g.ridge == 0 && g.visibility >= MIN_VISIBILITY && !g.cut)
        .collect();
    let covered = |inner: &truss_core::BBox, outer: &truss_core::BBox| {
        inner.intersection(outer).map_or(0.0, |i| i.area()) / inner.area().max(1.0)
    };
    for g in &truth {
        if dets.iter().any(|d| d.bbox.iou(&g.bbox) >= IOU) {
            continue;
        }
        let merged = dets
            .iter()
            .any(|d| covered(&g.bbox, &d.bbox) > 0.7 && d.bbox.area() > g.bbox.area());
        let part = dets.iter().any(|d| covered(&d.bbox, &g.bbox) > 0.7);
        diag[if merged {
            0
        } else if part {
            1
        } else {
            2
        }] += 1;
    }
    for d in &dets {
        if gts
            .iter()
            .any(|g| g.class == Class::Truss && d.bbox.iou(&g.bbox) >= IOU)
        {
            continue;
        }
        let spans = truth.iter().filter(|g| covered(&g.bbox, &d.bbox) > 0.5).count();
        let part = truth.iter().any(|g| covered(&d.bbox, &g.bbox) > 0.7);
        diag[if spans >= 2 {
            3
        } else if part {
            4
        } else {
            5
        }] += 1;
    }
}
