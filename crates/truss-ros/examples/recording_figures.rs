//! The bar for recordings on a row larger than the committed fixtures: a simulated run and its
//! recordings by `tools/golden/ros_recordings.py` (not truss's writers), each counted with the oracle
//! detector (its boxes from the run's truth, its frames from the recording) and scored against the run's
//! truth beside the run directory's own count; and the RealSense bag's registered depth against the run's
//! aligned depth, per pixel.
//!
//!     truss sim --seed 5 --length-m 3 --width 640 --height 360 --out /tmp/rr/run
//!     python3 tools/golden/ros_recordings.py /tmp/rr/run /tmp/rr/rec
//!     cargo run --example recording_figures -- /tmp/rr/run /tmp/rr/rec

use std::path::{Path, PathBuf};

use truss_io::{FrameSource, RunReader};
use truss_ros::{RecordingSource, SourceOptions, TopicFlags};

fn count(run: &Path, source: &mut dyn FrameSource, out: &Path) -> Result<String, Box<dyn std::error::Error>> {
    let spec: truss_detect::DetectorSpec = "oracle".parse()?;
    let config = truss_count::CountConfig::default();
    let k = source.camera().intrinsics;
    let mut detector = truss_pipeline::build_detector(&spec, run, &k, config.max_depth_m)?;
    truss_pipeline::count_run(run, source, detector.as_mut(), "oracle", &config, out, &mut || {})?;
    Ok(truss_pipeline::score(run, out, None)?.json())
}

/// The registered depth of `rec` against the run's aligned depth, per pixel over every frame: the share of
/// the pixels with true depth that have registered depth, and the |error| distribution on those.
fn registration_error(run: &Path, rec: &mut dyn FrameSource) -> Result<String, Box<dyn std::error::Error>> {
    let mut truth = RunReader::open(run)?;
    let (mut with_truth, mut errors) = (0u64, Vec::new());
    while let (Some(t), Some(r)) = (truth.next_frame(), rec.next_frame()) {
        let (t, r) = (t?, r?);
        let (Some(td), Some(rd)) = (t.depth, r.depth) else {
            return Err(format!("frame {}: no depth", t.index).into());
        };
        for (&a, &b) in td.as_raw().iter().zip(rd.as_raw()) {
            if a > 0 {
                with_truth += 1;
                if b > 0 {
                    errors.push(a.abs_diff(b));
                }
            }
        }
    }
    errors.sort_unstable();
    let n = errors.len().max(1) as f64;
    let within = |mm: u16| errors.iter().filter(|&&e| e <= mm).count() as f64 / n;
    Ok(format!(
        "coverage {:.3}, median |error| {} mm, mean {:.1} mm, {:.3} within 10 mm, {:.4} beyond 100 mm",
        errors.len() as f64 / with_truth.max(1) as f64,
        errors.get(errors.len() / 2).copied().unwrap_or(0),
        errors.iter().map(|&e| f64::from(e)).sum::<f64>() / n,
        within(10),
        1.0 - within(100)
    ))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<PathBuf> = std::env::args().skip(1).map(PathBuf::from).collect();
    let [run, rec] = &args[..] else {
        return Err("usage: recording_figures RUN RECORDINGS_DIR".into());
    };
    let scratch = std::env::temp_dir().join(format!("truss-recording-figures-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&scratch);
    println!(
        "run directory: {}",
        count(run, &mut RunReader::open(run)?, &scratch.join("run"))?
    );
    let jpeg = TopicFlags {
        color: Some("/camera/color/image_raw/compressed".to_owned()),
        ..TopicFlags::default()
    };
    for (name, topics) in [
        ("row_zstd.mcap", TopicFlags::default()),
        ("row_zstd.mcap", jpeg),
        ("row_lz4.mcap", TopicFlags::default()),
        ("row_db3", TopicFlags::default()),
        ("row_wrapper.bag", TopicFlags::default()),
        ("row_realsense.bag", TopicFlags::default()),
    ] {
        let label = format!(
            "{name}{}",
            topics
                .color
                .as_deref()
                .map_or(String::new(), |t| format!(" ({t})"))
        );
        let options = SourceOptions {
            topics,
            pair_tolerance_s: None,
        };
        let mut source = RecordingSource::open(rec.join(name), &options)?;
        let out = scratch.join(label.replace(['/', ' ', '(', ')'], "_"));
        println!("{label}: {}", count(run, &mut source, &out)?);
    }
    let options = SourceOptions {
        topics: TopicFlags::default(),
        pair_tolerance_s: None,
    };
    let mut source = RecordingSource::open(rec.join("row_realsense.bag"), &options)?;
    println!(
        "row_realsense.bag registered depth vs the run's aligned depth: {}",
        registration_error(run, &mut source)?
    );
    let _ = std::fs::remove_dir_all(&scratch);
    Ok(())
}
