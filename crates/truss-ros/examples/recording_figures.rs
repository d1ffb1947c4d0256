//! The bar for recordings on a row larger than the committed fixtures: a simulated run and its
//! recordings by `tools/golden/ros_recordings.py` (not truss's writers), each counted with the oracle
//! detector (its boxes from the run's truth, its frames from the recording) and scored against the run's
//! truth beside the run directory's own count.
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
    let _ = std::fs::remove_dir_all(&scratch);
    Ok(())
}
