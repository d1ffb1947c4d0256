//! `truss calib`: a camera, or a stereo pair, calibrated from chessboard images.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use truss_io::{CameraFormat, PairRectification};
use truss_stereo::{
    BoardSize, BoardViews, CalibParams, CameraCalibration, CornerParams, StereoRig, calibrate_pair,
};

/// Flags of `truss calib`.
#[derive(Args)]
pub struct CalibArgs {
    /// Inner corners per row x rows (OpenCV's patternSize), e.g. 9x6.
    #[arg(long)]
    board: String,
    /// Side of one square in metres (sets the unit of the stereo translation).
    #[arg(long, default_value_t = 0.025)]
    square_m: f64,
    /// Left (or only) camera's images: a path whose file name may hold `*` and `?`, e.g. 'DIR/left*.jpg'.
    #[arg(long)]
    left: String,
    /// Right camera's images, paired with the left ones in sorted order.
    #[arg(long)]
    right: Option<String>,
    /// Output camera file (truss camera.yaml; with --right it holds the stereo block).
    #[arg(long)]
    out: PathBuf,
    /// Camera file format: truss (camera.yaml), opencv (FileStorage YAML, as calibrateCamera / stereo_calib
    /// write it) or ros (camera_info YAML; with --right also `<out>_right.yaml`, both rectified as
    /// stereoRectify does).
    #[arg(long, default_value = "truss")]
    format: CameraFormat,
    /// `cornerSubPix` half window, pixels (OpenCV's winSize; its stereo sample uses 11).
    #[arg(long, default_value_t = 11)]
    subpix_win: usize,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
}

/// The corners of every view; a view without the board is reported on stderr and skipped.
fn detect(files: &[PathBuf], board: BoardSize, params: CornerParams) -> Result<BoardViews> {
    let mut views = BoardViews::new(board, params);
    for f in files {
        let skipped = views
            .add(&truss_io::read_gray_image(f)?)
            .with_context(|| f.display().to_string())?;
        if let Some(e) = skipped {
            eprintln!("warning: {}: {e}; view skipped", f.display());
        }
    }
    Ok(views)
}

/// `truss calib`.
pub fn calib(args: &CalibArgs) -> Result<()> {
    let board = BoardSize::parse(&args.board)?;
    if !(args.square_m > 0.0 && args.square_m.is_finite()) {
        bail!("--square-m must be a positive length, got {}", args.square_m);
    }
    let params = CornerParams {
        subpix_half_window: args.subpix_win,
        ..CornerParams::default()
    };
    let object = board.object_points(args.square_m);
    let cp = CalibParams::default();
    let left_files = truss_io::expand_glob(&args.left)?;
    let left = detect(&left_files, board, params)?;
    let Some(right_pattern) = &args.right else {
        let cal = left
            .calibrate(&object, &cp)
            .with_context(|| format!("calibrating from {}", args.left))?;
        let written = truss_io::write_camera_as(&args.out, args.format, &cal.camera(), None)?;
        let views = left.found().len();
        if args.json {
            println!("{}", cal.summary_json(views));
        } else {
            print_camera("camera", &cal, views, left_files.len());
            print_written(&written);
        }
        return Ok(());
    };
    let right_files = truss_io::expand_glob(right_pattern)?;
    if right_files.len() != left_files.len() {
        bail!(
            "{} left images but {} right images",
            left_files.len(),
            right_files.len()
        );
    }
    let right = detect(&right_files, board, params)?;
    let pair = calibrate_pair(&left, &right, &object, &cp)?;
    let camera = pair.camera();
    // ROS camera_info files of a pair carry its rectification.
    let rect = match args.format {
        CameraFormat::Ros => StereoRig::from_camera(&camera)?.map(|rig| {
            let r = rig.rectification;
            PairRectification {
                r1: r.r1,
                p1: r.p1,
                r2: r.r2,
                p2: r.p2,
            }
        }),
        _ => None,
    };
    let written = truss_io::write_camera_as(&args.out, args.format, &camera, rect.as_ref())?;
    if args.json {
        println!("{}", pair.summary_json());
    } else {
        print_camera("left", &pair.left, pair.views, left_files.len());
        print_camera("right", &pair.right, pair.views, right_files.len());
        let t = pair.stereo.translation;
        println!(
            "stereo: RMS {:.4} px, T = [{:.5}, {:.5}, {:.5}] m",
            pair.stereo.rms_px, t[0], t[1], t[2]
        );
        print_written(&written);
    }
    Ok(())
}

fn print_written(files: &[PathBuf]) {
    let names: Vec<String> = files.iter().map(|f| f.display().to_string()).collect();
    println!("wrote {}", names.join(", "));
}

fn print_camera(name: &str, c: &CameraCalibration, used: usize, total: usize) {
    let k = c.intrinsics;
    let d = c.distortion.coefficients;
    println!(
        "{name}: {used}/{total} views, RMS {:.4} px, fx {:.3} fy {:.3} cx {:.3} cy {:.3}, k1 {:.4} k2 {:.4} p1 {:.5} p2 {:.5} k3 {:.4}",
        c.rms_px, k.fx, k.fy, k.cx, k.cy, d[0], d[1], d[2], d[3], d[4]
    );
}
