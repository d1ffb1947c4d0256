//! `truss cloud INPUT --out cloud.ply`: a run's or a recording's RGB-D frames fused into one metric point
//! cloud (seed 003's fused cloud); the work is truss-pipeline's `cloud`.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Result, bail};
use clap::Args;
use truss_grow::fuse::FuseSettings;

use crate::recording::TopicArgs;

/// Flags of `truss cloud`.
#[derive(Args)]
pub struct CloudArgs {
    /// A run directory or a recording (.mcap, .db3, .bag, a rosbag2 folder).
    pub input: PathBuf,
    /// The PLY file to write (binary: x y z in the track frame, metres; red green blue; samples, and the
    /// frame, u and v of the first pixel behind each point).
    #[arg(long)]
    pub out: PathBuf,
    /// Depths at or beyond this are left out, metres [default: seed 000's 0.7 m gate].
    #[arg(long)]
    pub max_depth_m: Option<f64>,
    /// Voxel edge, millimetres [default: 2].
    #[arg(long)]
    pub voxel_mm: Option<f64>,
    /// A detector's boxes for these frames (`truss detect`'s detections.csv, or any file of its columns):
    /// each fruit box labels the points it covers (PLY property `instance`), and `truss grow` splits its
    /// clusters between them.
    #[arg(long)]
    pub detections: Option<PathBuf>,
    /// Fuse every N-th frame (1: all).
    #[arg(long, default_value_t = 1)]
    pub every: u64,
    /// Print the figures as one JSON object.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub topics: TopicArgs,
}

/// `truss cloud`.
pub fn cloud(args: &CloudArgs) -> Result<()> {
    if args.out.is_dir() {
        bail!(
            "--out {}: a folder; give the .ply file to write",
            args.out.display()
        );
    }
    let mut settings = FuseSettings::default();
    if let Some(mm) = args.voxel_mm {
        settings = settings.with_voxel_m(mm / 1000.0);
    }
    if let Some(m) = args.max_depth_m {
        settings.max_depth_m = m;
    }
    let mut source = crate::recording::open_frames(&args.input, &args.topics)?;
    let bar = if args.json {
        indicatif::ProgressBar::hidden()
    } else {
        crate::count::frame_spinner("fusing")
    };
    let detections = args
        .detections
        .as_deref()
        .map(truss_io::read_detections)
        .transpose()?;
    let t = Instant::now();
    let c = truss_pipeline::cloud::fuse_source(
        &args.input,
        source.as_mut(),
        settings,
        args.every,
        detections.as_ref(),
        &mut || bar.inc(1),
    )?;
    bar.finish_and_clear();
    let seconds = t.elapsed().as_secs_f64();
    truss_pipeline::cloud::write_fused_ply(&args.out, &c)?;
    if args.json {
        println!(
            "{}",
            serde_json::json!({
                "frames": c.frames,
                "samples": c.samples_total,
                "points": c.points.len(),
                "outliers": c.outliers,
                "fruit_labelled": c.fruit_labelled(),
                "seconds": seconds,
            })
        );
    } else {
        println!(
            "fused {} frames ({} pixels) into {} points ({} outliers removed) in {seconds:.2} s: {}",
            c.frames,
            c.samples_total,
            c.points.len(),
            c.outliers,
            args.out.display()
        );
    }
    Ok(())
}
