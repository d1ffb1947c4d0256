//! `truss show`: one frame of a run (or a recording) as a picture — colour with its ground-truth (and optionally a tracker's)
//! boxes above false-colour depth.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;

/// Flags of `truss show`.
#[derive(Args)]
pub struct ShowArgs {
    /// Run directory, or a recording (no ground truth to draw).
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
    /// Also draw a count of this run (the `--out` of `truss count`): each track's box in its own colour,
    /// labelled `#id  mature M  immature I` with its final counts, and each counted fruit where its 3D
    /// position projects into this frame (red mature, green immature).
    #[arg(long)]
    pub count: Option<PathBuf>,
    #[command(flatten)]
    pub topics: crate::recording::TopicArgs,
}

/// `truss show`.
pub fn show(args: &ShowArgs) -> Result<()> {
    let count = args.count.as_deref();
    let picture = if crate::recording::is_recording(&args.run) {
        let mut source = crate::recording::open_source(&args.run, &args.topics)?;
        truss_pipeline::picture::source_frame_picture(&args.run, &mut source, args.frame, args.shrink, count)?
    } else {
        truss_pipeline::picture::frame_picture(&args.run, args.frame, args.shrink, count)?
    };
    truss_io::write_rgb_png(&args.out, &picture)
        .with_context(|| format!("writing {}", args.out.display()))?;
    println!("wrote {}", args.out.display());
    Ok(())
}
