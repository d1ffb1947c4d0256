//! Recordings (ROS 2 MCAP / SQLite3, ROS 1 and RealSense bags): `truss info`, `truss import`, and the
//! recording half of `truss count`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use truss_count::CountConfig;
use truss_pipeline::CountOutcome;
use truss_ros::{Recording, RecordingSource, SourceOptions, TopicFlags};

use crate::detector::DetectorSpec;

/// Which topics of a recording to read (found by type and name when not given).
#[derive(Args, Clone, Debug, Default)]
pub struct TopicArgs {
    /// Recordings: the colour image topic (sensor_msgs/Image or CompressedImage).
    #[arg(long)]
    pub color_topic: Option<String>,
    /// Recordings: the depth image topic (`none`: no depth).
    #[arg(long)]
    pub depth_topic: Option<String>,
    /// Recordings: the colour camera's sensor_msgs/CameraInfo topic.
    #[arg(long)]
    pub camera_info_topic: Option<String>,
    /// Recordings: the odometry topic (nav_msgs/Odometry or geometry_msgs/PoseStamped; `none`: no odometry).
    #[arg(long)]
    pub odom_topic: Option<String>,
    /// Recordings: the colour camera's TF frame; odometry is moved from the base to it along the TF tree.
    #[arg(long)]
    pub camera_frame: Option<String>,
    /// Recordings: colour–depth pairing tolerance in seconds (default: half the colour period).
    #[arg(long)]
    pub pair_tolerance_s: Option<f64>,
}

impl TopicArgs {
    fn options(&self) -> SourceOptions {
        SourceOptions {
            topics: TopicFlags {
                color: self.color_topic.clone(),
                depth: self.depth_topic.clone(),
                camera_info: self.camera_info_topic.clone(),
                odom: self.odom_topic.clone(),
                camera_frame: self.camera_frame.clone(),
            },
            pair_tolerance_s: self.pair_tolerance_s,
        }
    }
}

pub use truss_ros::is_recording;

/// The frames of a run directory or a recording (with the topics the flags name).
pub fn open_frames(path: &Path, topics: &TopicArgs) -> Result<Box<dyn truss_io::FrameSource>> {
    Ok(truss_ros::open_frames(path, &topics.options())?)
}

fn byte_bar(verb: &str) -> ProgressBar {
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template(&format!(
            "{{bar:30}} {verb} {{bytes}}/{{total_bytes}} {{bytes_per_sec}}"
        ))
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

/// Opens a recording's frames with the topics the flags name (or the ones truss picks).
pub fn open_source(rec: &Path, topics: &TopicArgs) -> Result<RecordingSource> {
    Ok(RecordingSource::open(rec, &topics.options())?)
}

/// Prints on stderr what pairing frames skipped or filled in, when anything.
pub fn report_stats(source: &RecordingSource) {
    let s = source.stats();
    if s.color_unpaired + s.depth_unpaired + s.out_of_order + s.odometry_clamped + s.frame_gaps > 0 {
        eprintln!(
            "recording: {} frames; {} colour without depth, {} depth unpaired, {} colour out of order (skipped), \
             {} outside the odometry's span, {} frame gaps",
            s.frames, s.color_unpaired, s.depth_unpaired, s.out_of_order, s.odometry_clamped, s.frame_gaps
        );
    }
}

/// `truss count` on a recording: like a run directory's count, the detector's files (`file:PATH`) named
/// explicitly.
pub fn count(
    rec: &Path,
    out: &Path,
    spec: &DetectorSpec,
    config: &CountConfig,
    progress: bool,
    force: bool,
    topics: &TopicArgs,
) -> Result<CountOutcome> {
    refuse_oracle(spec)?;
    let mut source = open_source(rec, topics)?;
    let outcome = crate::count::count_source(rec, &mut source, out, spec, config, progress, force)?;
    report_stats(&source);
    Ok(outcome)
}

/// The oracle detector reads a simulated run's ground truth, which a recording has not.
pub fn refuse_oracle(spec: &DetectorSpec) -> Result<()> {
    if matches!(spec, DetectorSpec::Oracle(_)) {
        anyhow::bail!(
            "--detector {spec}: the oracle degrades a simulated run's ground truth, and a recording has none;              use yolo[:MODEL.onnx] or color"
        );
    }
    Ok(())
}

/// Flags of `truss info`.
#[derive(Args)]
pub struct InfoArgs {
    /// The recording: .mcap, .db3 or .bag file, or a rosbag2 folder.
    pub recording: PathBuf,
    #[command(flatten)]
    pub topics: TopicArgs,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// `truss info`.
pub fn info(args: &InfoArgs) -> Result<()> {
    let mut rec = Recording::open(&args.recording)?;
    let bar = if args.json {
        ProgressBar::hidden()
    } else {
        byte_bar("reading")
    };
    let survey = truss_ros::survey(&mut rec, &mut |read, total| {
        bar.set_length(total);
        bar.set_position(read);
    })?;
    bar.finish_and_clear();
    let rec = Recording::open(&args.recording)?;
    let selection = truss_ros::select::select(&rec, &args.topics.options().topics);
    // A stereo camera's pair, for `truss stereo REC` (absent when the recording has none).
    let stereo = truss_ros::stereo_selection(&rec, &truss_ros::StereoTopics::default()).ok();
    if args.json {
        let mut v = serde_json::to_value(&survey)?;
        v["uses"] = match &selection {
            Ok(s) => serde_json::json!(s.reasons),
            Err(e) => serde_json::json!([e.to_string()]),
        };
        if let Some(lines) = &stereo {
            v["stereo_uses"] = serde_json::json!(lines);
        }
        println!("{v}");
        return Ok(());
    }
    println!(
        "{} ({}): {} messages over {:.2} s",
        args.recording.display(),
        survey.format,
        survey.messages,
        survey.duration_s
    );
    print!("{}", survey.topic_table());
    println!("truss would use:");
    match selection {
        Ok(s) => s.reasons.iter().for_each(|r| println!("- {r}")),
        Err(e) => println!("- nothing: {e}"),
    }
    if let Some(lines) = stereo {
        println!("truss stereo would use:");
        lines.iter().for_each(|r| println!("- {r}"));
    }
    Ok(())
}

/// Flags of `truss import`.
#[derive(Args)]
pub struct ImportArgs {
    /// The recording: .mcap, .db3 or .bag file, or a rosbag2 folder.
    pub recording: PathBuf,
    /// The run directory to write (docs/design.md §3).
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub topics: TopicArgs,
}

/// `truss import`.
pub fn import(args: &ImportArgs) -> Result<()> {
    let mut source = open_source(&args.recording, &args.topics)?;
    let bar = crate::count::frame_spinner("importing");
    let stats = truss_ros::import(&mut source, &args.out, &mut || bar.inc(1))?;
    bar.finish_and_clear();
    report_stats(&source);
    println!("imported {} frames into {}", stats.frames, args.out.display());
    Ok(())
}

/// Flags of `truss export`.
#[derive(Args)]
pub struct ExportArgs {
    /// A run directory, or a count folder (`truss count --out`): its run's frames with the count's tracks
    /// and fruit drawn.
    pub input: PathBuf,
    /// The MCAP file to write (ROS 2 CDR frames in realsense-ros's layout, Foxglove annotations).
    #[arg(long)]
    pub mcap: PathBuf,
    /// The stamp of the run's time 0, seconds since 1970-01-01 UTC (0: none, as a simulated run has no
    /// clock).
    #[arg(long, default_value_t = 0)]
    pub start_unix_s: i64,
}

/// `truss export`.
pub fn export(args: &ExportArgs) -> Result<()> {
    let count_summary = args.input.join(truss_io::count_files::SUMMARY);
    let (run, overlay) = if count_summary.is_file() {
        let summary = truss_io::check_count(&args.input, None)?;
        let read = |f: &str| args.input.join(f);
        let overlay = truss_ros::CountOverlay {
            tuples: truss_io::read_tuples(&read(truss_io::count_files::TUPLES))?,
            tracks: truss_io::read_mot(&read(truss_io::count_files::TRACKS))?,
            fruits: truss_io::read_counted_fruits(&read(truss_io::count_files::FRUITS))?,
        };
        (PathBuf::from(summary.source.path), Some(overlay))
    } else {
        (args.input.clone(), None)
    };
    let mut reader = truss_io::RunReader::open(&run)?;
    let bar = crate::count::frame_spinner("exporting");
    let epoch_ns = args
        .start_unix_s
        .checked_mul(1_000_000_000)
        .context("--start-unix-s is too far from 1970")?;
    let stats = truss_ros::export_mcap(
        &mut ProgressFrames(&mut reader, &bar),
        &args.mcap,
        epoch_ns,
        overlay.as_ref(),
    )?;
    bar.finish_and_clear();
    println!(
        "exported {} frames ({} messages{}) into {}",
        stats.frames,
        stats.messages,
        if overlay.is_some() {
            ", with the count's tracks and fruit"
        } else {
            ""
        },
        args.mcap.display()
    );
    Ok(())
}

/// A frame source that ticks a progress bar per frame.
struct ProgressFrames<'a>(&'a mut dyn truss_io::FrameSource, &'a ProgressBar);

impl truss_io::FrameSource for ProgressFrames<'_> {
    fn camera(&self) -> &truss_core::Camera {
        self.0.camera()
    }

    fn next_frame(&mut self) -> Option<Result<truss_core::Frame, truss_io::IoError>> {
        self.1.inc(1);
        self.0.next_frame()
    }
}
