//! Pictures of a run for people: one frame with its ground-truth boxes, a count's tracks and fruit, and
//! false-colour depth (`truss show`, `truss demo`'s report), and the drawing primitives behind them.

use std::collections::BTreeMap;
use std::path::Path;

use truss_core::{DepthImage, Frame, Intrinsics, RgbImage};
use truss_io::{FrameSource, RunReader, count_files, gt_files, paths};

use crate::PipelineError;

/// Colour of scored ground-truth boxes.
const SCORED: [u8; 3] = [40, 220, 255];
/// Colour of ignored (`consider = 0`) ground-truth boxes.
const IGNORED: [u8; 3] = [255, 120, 0];
/// Depth range of the false-colour map, metres: the target ridge near, the next ridge far.
const DEPTH_RANGE_M: (f64, f64) = (0.25, 1.6);

/// The picture `truss show` draws of frame `index` of the run at `run`: its colour image with the ground
/// truth's truss boxes (cyan scored, orange ignored) and, given a count folder, the count's tracks and
/// fruit, above its false-colour depth; both shrunk by `shrink`.
///
/// # Errors
/// A `shrink` of 0, a frame the run does not have, a count that is incomplete or made from another run,
/// or a file that cannot be read.
pub fn frame_picture(
    run: &Path,
    index: u64,
    shrink_by: u32,
    count: Option<&Path>,
) -> Result<RgbImage, PipelineError> {
    check_request(run, shrink_by, count)?;
    let mut reader = RunReader::open(run)?;
    let frame = loop {
        let Some(record) = reader.next_record()? else {
            return Err(PipelineError::Setting(format!(
                "{} has no frame {index}",
                run.display()
            )));
        };
        if record.frame == index {
            break reader.load(&record)?;
        }
    };
    let mot_path = run.join(paths::GT_DIR).join(gt_files::TRUSSES_MOT);
    let truth = if mot_path.is_file() {
        truss_io::read_mot(&mot_path)?
    } else {
        Vec::new()
    };
    compose(&frame, &truth, count, reader.camera().intrinsics, shrink_by)
}

/// [`frame_picture`] of frame `index` of any source (a recording, named `name`: a count of it must be
/// of that source), without ground truth.
///
/// # Errors
/// As [`frame_picture`].
pub fn source_frame_picture(
    name: &Path,
    source: &mut dyn FrameSource,
    index: u64,
    shrink_by: u32,
    count: Option<&Path>,
) -> Result<RgbImage, PipelineError> {
    check_request(name, shrink_by, count)?;
    let frame = loop {
        match source.next_frame() {
            Some(f) => {
                let f = f?;
                if f.index == index {
                    break f;
                }
            }
            None => {
                return Err(PipelineError::Setting(format!(
                    "{} has no frame {index}",
                    name.display()
                )));
            }
        }
    };
    compose(&frame, &[], count, source.camera().intrinsics, shrink_by)
}

/// A shrink of at least 1, and a count (if any) whole and made from `source`.
fn check_request(source: &Path, shrink_by: u32, count: Option<&Path>) -> Result<(), PipelineError> {
    if shrink_by == 0 {
        return Err(PipelineError::Setting("--shrink must be at least 1".into()));
    }
    if let Some(count) = count {
        truss_io::check_count(count, Some(source))?;
    }
    Ok(())
}

/// The picture of `frame`: its truth boxes of this frame, the count's tracks and fruit, then depth below.
fn compose(
    frame: &Frame,
    truth: &[truss_io::MotRecord],
    count: Option<&Path>,
    k: Intrinsics,
    shrink_by: u32,
) -> Result<RgbImage, PipelineError> {
    let mut rgb = frame.rgb.clone();
    for b in truth.iter().filter(|b| b.frame == frame.index + 1) {
        draw_box(&mut rgb, b.bbox, if b.mark > 0.0 { SCORED } else { IGNORED });
    }
    if let Some(count) = count {
        draw_count(&mut rgb, count, frame, k)?;
    }
    let mut panels = vec![shrink(&rgb, shrink_by)];
    if let Some(depth) = &frame.depth {
        panels.push(shrink(&false_colour(depth), shrink_by));
    }
    let (w, h) = (panels[0].width(), panels.iter().map(RgbImage::height).sum());
    let bytes: Vec<u8> = panels.iter().flat_map(|p| p.as_bytes().iter().copied()).collect();
    RgbImage::new(w, h, bytes).map_err(|e| PipelineError::Setting(e.to_string()))
}

/// Draws a count's tracks, labels and fruit on `rgb`, the image of `frame`.
fn draw_count(rgb: &mut RgbImage, count: &Path, frame: &Frame, k: Intrinsics) -> Result<(), PipelineError> {
    let boxes = truss_io::read_mot(&count.join(count_files::TRACKS))?;
    let totals: BTreeMap<u64, (u32, u32)> = truss_io::read_tuples(&count.join(count_files::TUPLES))?
        .iter()
        .map(|t| (t.id, (t.mature, t.immature)))
        .collect();
    // 1. Counted fruit, projected from the track frame into this view.
    let fruits_path = count.join(count_files::FRUITS);
    if let (true, Some(odo)) = (fruits_path.is_file(), frame.odometry) {
        for f in truss_io::read_counted_fruits(&fruits_path)? {
            let Some((u, v)) = k.project([f.x_m - odo.x_m, f.y_m, f.z_m]) else {
                continue;
            };
            let (u, v) = (u as f32, v as f32);
            if (0.0..k.width as f32).contains(&u) && (0.0..k.height as f32).contains(&v) {
                draw_dot(rgb, u, v, if f.mature { MATURE } else { IMMATURE });
            }
        }
    }
    // 2. Track boxes with their id and final fruit counts.
    for b in boxes.iter().filter(|b| b.frame == frame.index + 1) {
        let colour = track_colour(b.id);
        draw_box(rgb, b.bbox.translated(4.0, 4.0), colour);
        let label = match totals.get(&b.id) {
            Some(&(m, i)) => format!("#{} {m}M {i}I", b.id),
            None => format!("#{}", b.id),
        };
        draw_text(rgb, b.bbox.x1 + 8.0, b.bbox.y1 + 8.0, &label, colour);
    }
    Ok(())
}

/// Colour of a counted mature fruit.
const MATURE: [u8; 3] = [255, 40, 40];
/// Colour of a counted immature fruit.
const IMMATURE: [u8; 3] = [60, 255, 60];
/// Radius of a fruit marker, pixels.
const DOT_RADIUS: f32 = 9.0;
/// Glyph scale of labels: 5x7 glyphs drawn 3 pixels per dot.
const TEXT_SCALE: u32 = 3;

/// A filled dot with a white rim.
pub fn draw_dot(img: &mut RgbImage, u: f32, v: f32, colour: [u8; 3]) {
    let r = DOT_RADIUS;
    let (x0, y0) = ((u - r - 2.0).max(0.0) as u32, (v - r - 2.0).max(0.0) as u32);
    let (x1, y1) = ((u + r + 2.0) as u32, (v + r + 2.0) as u32);
    for y in y0..=y1.min(img.height() - 1) {
        for x in x0..=x1.min(img.width() - 1) {
            let d = (x as f32 - u).hypot(y as f32 - v);
            if d <= r {
                put(img, x, y, colour);
            } else if d <= r + 2.0 {
                put(img, x, y, [255, 255, 255]);
            }
        }
    }
}

fn put(img: &mut RgbImage, x: u32, y: u32, colour: [u8; 3]) {
    let w = img.width() as usize;
    let i = (y as usize * w + x as usize) * 3;
    if let Some(p) = img.as_bytes_mut().get_mut(i..i + 3) {
        p.copy_from_slice(&colour);
    }
}

/// 5x7 glyphs, one row of 5 bits per byte (most significant of the 5 on the left).
fn glyph(c: char) -> [u8; 7] {
    match c {
        '0' => [0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E],
        '1' => [0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E],
        '2' => [0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F],
        '3' => [0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E],
        '4' => [0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02],
        '5' => [0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E],
        '6' => [0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E],
        '7' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08],
        '8' => [0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E],
        '9' => [0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C],
        '#' => [0x0A, 0x0A, 0x1F, 0x0A, 0x1F, 0x0A, 0x0A],
        'M' => [0x11, 0x1B, 0x15, 0x15, 0x11, 0x11, 0x11],
        'I' => [0x0E, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E],
        _ => [0; 7],
    }
}

/// Draws `text` (digits, `#`, `M`, `I`, spaces) in white with its top-left at (x, y), on a darkened
/// `colour` backing.
fn draw_text(img: &mut RgbImage, x: f32, y: f32, text: &str, colour: [u8; 3]) {
    let backing = colour.map(|c| c / 2);
    let (x0, y0) = (x.max(0.0) as u32, y.max(0.0) as u32);
    let n = u32::try_from(text.chars().count()).unwrap_or(u32::MAX);
    let (w, h) = (n.saturating_mul(6 * TEXT_SCALE) + TEXT_SCALE, 9 * TEXT_SCALE);
    for yy in y0..(y0 + h).min(img.height()) {
        for xx in x0..x0.saturating_add(w).min(img.width()) {
            put(img, xx, yy, backing);
        }
    }
    for (i, c) in (0u32..).zip(text.chars()) {
        for (row, bits) in (0u32..).zip(glyph(c)) {
            for col in 0..5u32 {
                if bits & (0x10 >> col) == 0 {
                    continue;
                }
                for dy in 0..TEXT_SCALE {
                    for dx in 0..TEXT_SCALE {
                        let px = x0 + TEXT_SCALE + (i * 6 + col) * TEXT_SCALE + dx;
                        let py = y0 + TEXT_SCALE + row * TEXT_SCALE + dy;
                        if px < img.width() && py < img.height() {
                            put(img, px, py, [255, 255, 255]);
                        }
                    }
                }
            }
        }
    }
}

/// A bright colour per track id (golden-angle hues).
pub fn track_colour(id: u64) -> [u8; 3] {
    let h = (id as f64 * 137.508) % 360.0 / 60.0;
    let c = |x: f64| (x.clamp(0.0, 1.0) * 255.0) as u8;
    let (r, g, b) = match h {
        h if h < 1.0 => (1.0, h, 0.0),
        h if h < 2.0 => (2.0 - h, 1.0, 0.0),
        h if h < 3.0 => (0.0, 1.0, h - 2.0),
        h if h < 4.0 => (0.0, 4.0 - h, 1.0),
        h if h < 5.0 => (h - 4.0, 0.0, 1.0),
        h => (1.0, 0.0, 6.0 - h),
    };
    [c(r), c(g), c(b)]
}

/// A rectangle outline, 3 pixels wide inward, clipped to the image.
pub fn draw_box(img: &mut RgbImage, b: truss_core::BBox, colour: [u8; 3]) {
    let (w, h) = (img.width(), img.height());
    let clamp = |v: f32, hi: u32| (v.round().max(0.0) as u32).min(hi - 1);
    let (x0, x1, y0, y1) = (
        clamp(b.x1 + 0.5, w),
        clamp(b.x2 - 0.5, w),
        clamp(b.y1 + 0.5, h),
        clamp(b.y2 - 0.5, h),
    );
    let data = img.as_bytes_mut();
    let mut put = |x: u32, y: u32| {
        let i = (y as usize * w as usize + x as usize) * 3;
        data[i..i + 3].copy_from_slice(&colour);
    };
    for t in 0..3 {
        for x in x0..=x1 {
            put(x, (y0 + t).min(h - 1));
            put(x, y1.saturating_sub(t));
        }
        for y in y0..=y1 {
            put((x0 + t).min(w - 1), y);
            put(x1.saturating_sub(t), y);
        }
    }
}

/// Depth as colour: near red through yellow and green to far blue; black where there is no depth.
fn false_colour(depth: &DepthImage) -> RgbImage {
    let bytes = depth
        .as_raw()
        .iter()
        .flat_map(|&d| {
            if d == 0 {
                return [0, 0, 0];
            }
            let t = ((f64::from(d) * depth.scale_m() - DEPTH_RANGE_M.0)
                / (DEPTH_RANGE_M.1 - DEPTH_RANGE_M.0))
                .clamp(0.0, 1.0);
            let c = |x: f64| (x.clamp(0.0, 1.0) * 255.0) as u8;
            [
                c(1.5 - 2.0 * t),
                c(1.0 - (2.0 * t - 1.0).abs() * 1.2),
                c(2.0 * t - 0.5),
            ]
        })
        .collect();
    RgbImage::new(depth.width(), depth.height(), bytes)
        .unwrap_or_else(|_| RgbImage::black(depth.width(), depth.height()))
}

/// Box-filter downscaling by an integer factor.
fn shrink(img: &RgbImage, f: u32) -> RgbImage {
    let (w, h) = (img.width() / f, img.height() / f);
    let mut out = Vec::with_capacity((w * h * 3) as usize);
    for y in 0..h {
        for x in 0..w {
            let mut acc = [0u32; 3];
            for dy in 0..f {
                for dx in 0..f {
                    let p = img.get(x * f + dx, y * f + dy).unwrap_or([0; 3]);
                    for c in 0..3 {
                        acc[c] += u32::from(p[c]);
                    }
                }
            }
            out.extend(acc.map(|a| (a / (f * f)) as u8));
        }
    }
    RgbImage::new(w, h, out).unwrap_or_else(|_| RgbImage::black(w, h))
}
