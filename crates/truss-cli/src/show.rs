//! `truss show`: one frame of a run as a picture — colour with its ground-truth (and optionally a tracker's)
//! boxes above false-colour depth.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use truss_core::{DepthImage, RgbImage};
use truss_io::{RunReader, gt_files, paths};

/// Flags of `truss show`.
#[derive(Args)]
pub struct ShowArgs {
    /// Run directory.
    pub run: PathBuf,
    /// Frame index to show.
    #[arg(long, default_value_t = 0)]
    pub frame: u64,
    /// Output PNG.
    #[arg(long)]
    pub out: PathBuf,
    /// Shrink factor (2 = half size).
    #[arg(long, default_value_t = 2)]
    pub shrink: u32,
    /// Also draw a tracker's boxes from this MOTChallenge file (e.g. a count's tracks_mot.txt), each track
    /// in its own colour.
    #[arg(long)]
    pub tracks: Option<PathBuf>,
}

/// Colour of scored ground-truth boxes.
const SCORED: [u8; 3] = [40, 220, 255];
/// Colour of ignored (`consider = 0`) ground-truth boxes.
const IGNORED: [u8; 3] = [255, 120, 0];
/// Depth range of the false-colour map, metres: the target ridge near, the next ridge far.
const DEPTH_RANGE_M: (f64, f64) = (0.25, 1.6);

/// `truss show`.
pub fn show(args: &ShowArgs) -> Result<()> {
    if args.shrink == 0 {
        bail!("--shrink must be at least 1");
    }
    let mut run = RunReader::open(&args.run)?;
    let frame = loop {
        let Some(record) = run.next_record()? else {
            bail!("{} has no frame {}", args.run.display(), args.frame);
        };
        if record.frame == args.frame {
            break run.load(&record)?;
        }
    };
    let mut rgb = frame.rgb.clone();
    let mot_path = args.run.join(paths::GT_DIR).join(gt_files::TRUSSES_MOT);
    if mot_path.is_file() {
        for b in truss_io::read_mot(&mot_path)?
            .iter()
            .filter(|b| b.frame == frame.index + 1)
        {
            draw_box(&mut rgb, b.bbox, if b.mark > 0.0 { SCORED } else { IGNORED });
        }
    }
    if let Some(tracks) = &args.tracks {
        for b in truss_io::read_mot(tracks)?
            .iter()
            .filter(|b| b.frame == frame.index + 1)
        {
            draw_box(&mut rgb, b.bbox.translated(4.0, 4.0), track_colour(b.id));
        }
    }
    let mut panels = vec![shrink(&rgb, args.shrink)];
    if let Some(depth) = &frame.depth {
        panels.push(shrink(&false_colour(depth), args.shrink));
    }
    let (w, h) = (panels[0].width(), panels.iter().map(RgbImage::height).sum());
    let bytes: Vec<u8> = panels.iter().flat_map(|p| p.as_bytes().iter().copied()).collect();
    let out = RgbImage::new(w, h, bytes)?;
    truss_io::write_rgb_png(&args.out, &out).with_context(|| format!("writing {}", args.out.display()))?;
    println!("wrote {}", args.out.display());
    Ok(())
}

/// A bright colour per track id (golden-angle hues).
fn track_colour(id: u64) -> [u8; 3] {
    #[allow(clippy::cast_precision_loss)]
    let h = (id as f64 * 137.508) % 360.0 / 60.0;
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)] // in [0, 255]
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

fn draw_box(img: &mut RgbImage, b: truss_core::BBox, colour: [u8; 3]) {
    let (w, h) = (img.width(), img.height());
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)] // clamped to the image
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
            #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)] // in [0, 255]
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
            #[allow(clippy::cast_possible_truncation)] // an average of u8 values
            out.extend(acc.map(|a| (a / (f * f)) as u8));
        }
    }
    RgbImage::new(w, h, out).unwrap_or_else(|_| RgbImage::black(w, h))
}
