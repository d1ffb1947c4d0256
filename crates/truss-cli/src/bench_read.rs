//! `truss bench read`: frames per second read and decoded from an MCAP recording with raw images,
//! against the same frames from a run directory and against Python `rosbags` reading the same file, in
//! one run; and the reader's peak memory early and late in the recording, to show it does not grow.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use truss_io::RunReader;
use truss_pipeline::read_bench::{Passes, ReadFigures, read_all};
use truss_sim::{Preset, SimConfig, Simulation};

/// Metres the demo row's robot moves per frame (6 m in 300 frames).
const METRES_PER_FRAME: f64 = 0.02;

/// Flags of `truss bench read`.
#[derive(Args)]
pub struct BenchReadArgs {
    /// A recording to read; without one, a simulated row is written as a run directory and exported to
    /// MCAP (`truss export`), and both are read.
    recording: Option<PathBuf>,
    /// Frames of the simulated row (with a recording: its frames, for the memory figure after the first
    /// third).
    #[arg(long, default_value_t = 300)]
    frames: u64,
    /// Image size of the simulated row.
    #[arg(long, default_value_t = 1280)]
    width: u32,
    /// Image size of the simulated row.
    #[arg(long, default_value_t = 720)]
    height: u32,
    /// Passes over the simulated row written into the MCAP one after another (a longer recording for
    /// the memory figure: 10 x 300 frames is 3,000).
    #[arg(long, default_value_t = 1)]
    passes: u64,
    /// A Python with `rosbags` and numpy (tools/bench_read_rosbags.py) to time in the same run.
    #[arg(long)]
    rosbags_python: Option<PathBuf>,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
    /// Keep the simulated run and MCAP in this folder instead of a temporary one.
    #[arg(long)]
    keep: Option<PathBuf>,
}

/// The figures of one reader.
struct Rate {
    name: String,
    frames: u64,
    seconds: f64,
    early_rss_mb: Option<f64>,
    peak_rss_mb: Option<f64>,
}

impl Rate {
    #[allow(clippy::cast_precision_loss)] // frame counts
    fn per_s(&self) -> f64 {
        self.frames as f64 / self.seconds.max(1e-9)
    }

    fn json(&self) -> serde_json::Value {
        serde_json::json!({"frames": self.frames, "seconds": truss_io::round_to(self.seconds, 3),
            "frames_per_s": truss_io::round_to(self.per_s(), 1),
            "rss_mb_after_a_third": self.early_rss_mb.map(|v| truss_io::round_to(v, 1)),
            "peak_rss_mb": self.peak_rss_mb.map(|v| truss_io::round_to(v, 1))})
    }
}

/// Reads `rec` in a child `truss bench read REC --json`, so its memory is the reader's alone.
fn child_read(rec: &Path, frames: u64) -> Result<Rate> {
    let exe = std::env::current_exe().context("finding the truss binary")?;
    let out = std::process::Command::new(exe)
        .args([
            "bench",
            "read",
            &rec.display().to_string(),
            "--json",
            "--frames",
            &frames.to_string(),
        ])
        .output()?;
    if !out.status.success() {
        bail!(
            "reading {}: {}",
            rec.display(),
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    let v: serde_json::Value = serde_json::from_slice(&out.stdout)?;
    let r = &v["mcap"];
    Ok(Rate {
        name: "truss, MCAP".into(),
        frames: r["frames"].as_u64().unwrap_or(0),
        seconds: r["seconds"].as_f64().unwrap_or(0.0),
        early_rss_mb: r["rss_mb_after_a_third"].as_f64(),
        peak_rss_mb: r["peak_rss_mb"].as_f64(),
    })
}

fn rosbags(python: &Path, rec: &Path) -> Result<Rate> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tools/bench_read_rosbags.py");
    let out = std::process::Command::new(python)
        .arg(&script)
        .arg(rec)
        .output()?;
    if !out.status.success() {
        bail!(
            "{}: {}",
            script.display(),
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    let v: serde_json::Value = serde_json::from_slice(&out.stdout)?;
    Ok(Rate {
        name: "Python rosbags, MCAP".into(),
        frames: v["frames"].as_u64().unwrap_or(0),
        seconds: v["seconds"].as_f64().unwrap_or(0.0),
        early_rss_mb: None,
        peak_rss_mb: v["peak_rss_mb"].as_f64(),
    })
}

/// `truss bench read`. Steps: 1. a recording (given, or a simulated row exported); 2. the run directory
/// read (simulated rows); 3. the MCAP read in a child process; 4. rosbags on the same file.
pub fn bench_read(args: &BenchReadArgs) -> Result<()> {
    if let Some(rec) = &args.recording
        && args.json
        && args.rosbags_python.is_none()
    {
        // The child of step 3: read, report, nothing else.
        let mut source = truss_ros::RecordingSource::open(rec, &truss_ros::SourceOptions::default())?;
        let ReadFigures {
            frames,
            seconds,
            rss_after_a_third_mb,
            peak_rss_mb,
        } = read_all(&mut source, args.frames)?;
        let r = Rate {
            name: String::new(),
            frames,
            seconds,
            early_rss_mb: rss_after_a_third_mb,
            peak_rss_mb,
        };
        println!("{}", serde_json::json!({"mcap": r.json()}));
        return Ok(());
    }

    // 1. The recording.
    let scratch = args
        .keep
        .clone()
        .unwrap_or_else(|| std::env::temp_dir().join(format!("truss-bench-read-{}", std::process::id())));
    let mut rates = Vec::new();
    let rec = match &args.recording {
        Some(rec) => rec.clone(),
        None => {
            let _ = std::fs::remove_dir_all(&scratch);
            let run = scratch.join("run");
            let mut config = SimConfig::preset(Preset::RowShort, 7).with_size(args.width, args.height);
            #[allow(clippy::cast_precision_loss)] // frame counts
            let length = args.frames as f64 * METRES_PER_FRAME;
            config.length_m = length;
            let summary = Simulation::new(config)?.write_run(&run, |_| {})?;
            let rec = scratch.join("row.mcap");
            let mut passes = Passes::open(&run, summary.frames, length, args.passes)?;
            truss_ros::export_mcap(&mut passes, &rec, 0, None)?;
            // 2. The run directory, in this process.
            let mut reader = RunReader::open(&run)?;
            let f = read_all(&mut reader, summary.frames)?;
            rates.push(Rate {
                name: "truss, run directory (PNG)".into(),
                frames: f.frames,
                seconds: f.seconds,
                early_rss_mb: None,
                peak_rss_mb: None,
            });
            rec
        }
    };
    // 3. The MCAP, in a child process.
    let expected = if args.recording.is_some() {
        args.frames
    } else {
        args.frames * args.passes.max(1)
    };
    rates.push(child_read(&rec, expected)?);
    // 4. rosbags.
    if let Some(py) = &args.rosbags_python {
        rates.push(rosbags(py, &rec)?);
    }
    if args.recording.is_none() && args.keep.is_none() {
        let _ = std::fs::remove_dir_all(&scratch);
    }
    let mcap = rates
        .iter()
        .find(|r| r.name == "truss, MCAP")
        .map_or(0.0, Rate::per_s);
    if args.json {
        let by: serde_json::Map<String, serde_json::Value> =
            rates.iter().map(|r| (r.name.clone(), r.json())).collect();
        println!(
            "{}",
            serde_json::json!({"width": args.width, "height": args.height, "readers": by})
        );
        return Ok(());
    }
    println!(
        "| reader | frames | seconds | frames/s | vs truss MCAP | peak RSS after a third (MB) | peak RSS (MB) |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|");
    for r in &rates {
        let mb = |v: Option<f64>| v.map_or_else(|| "–".to_owned(), |v| format!("{v:.1}"));
        println!(
            "| {} | {} | {:.2} | {:.1} | {:.2}x | {} | {} |",
            r.name,
            r.frames,
            r.seconds,
            r.per_s(),
            r.per_s() / mcap.max(1e-9),
            mb(r.early_rss_mb),
            mb(r.peak_rss_mb)
        );
    }
    Ok(())
}
