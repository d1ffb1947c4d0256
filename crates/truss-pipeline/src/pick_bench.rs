//! `truss bench pick`: the picking pipeline's speed on a run — `pick_frame` alone on frames and detections
//! held in memory, and the whole of `truss pick` (read, models, pick, annotate, write) per frame.

use std::path::Path;
use std::time::Instant;

use truss_core::Frame;
use truss_io::{FrameSource, RunReader};
use truss_pick::{FruitDetection, PedicelMask};

use crate::PipelineError;
use crate::pick::{FruitFinder, PedicelFinder, PickOptions, PickTimes, pick_one, pick_source};
use crate::pick_finders::Finders;

/// What [`pick_bench`] measured.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PickBench {
    /// Frames of the run.
    pub frames: u64,
    /// Fruit the finders gave over them.
    pub fruits: usize,
    /// `pick_frame` frames per second, best of the passes, one thread.
    pub pick_frame_fps: f64,
    /// The whole `truss pick` per frame, frames per second.
    pub whole_fps: f64,
    /// The whole run's time per stage.
    pub times: PickTimes,
    /// Passes of `pick_frame` over the frames.
    pub repeat: usize,
}

impl PickBench {
    /// The figures as `truss bench pick --json` prints them, with the finders' sources, the runtime's name
    /// and the threads.
    #[must_use]
    pub fn to_json(&self, finders: &Finders, runtime: &str, threads: usize) -> serde_json::Value {
        serde_json::json!({
            "frames": self.frames,
            "fruits": self.fruits,
            "fruit_source": finders.fruit_name(),
            "keypoint_refiner": finders.refiner_name(),
            "pedicel_source": finders.pedicel_name(),
            "runtime": runtime,
            "threads": threads,
            "pick_frame_fps": self.pick_frame_fps,
            "whole_fps": self.whole_fps,
            "ms_per_frame": self.times.ms_per_frame_json(self.frames),
        })
    }
}

/// Measures the picking pipeline on the run at `run` with `fruits` and `pedicels`, writing the whole
/// run's output into a scratch folder removed afterwards.
///
/// Steps: 1. the whole pipeline once ([`pick_source`], every frame annotated as `truss pick` does);
/// 2. the frames and the finders' output loaded into memory; 3. `pick_frame` over them `repeat` times, the
/// best pass kept.
///
/// # Errors
/// As [`pick_source`]; `repeat` of zero; finders that do not give the same fruit twice.
pub fn pick_bench(
    run: &Path,
    fruits: &mut dyn FruitFinder,
    pedicels: &mut dyn PedicelFinder,
    options: &PickOptions,
    repeat: usize,
) -> Result<PickBench, PipelineError> {
    if repeat == 0 {
        return Err(PipelineError::Setting("--repeat must be at least 1".into()));
    }
    // 1. The whole pipeline, into a scratch folder.
    let scratch = std::env::temp_dir().join(format!("truss-bench-pick-{}", std::process::id()));
    truss_io::prepare_output(&scratch, &truss_io::PICK_OUTPUT, false)?;
    let outcome = pick_source(&mut RunReader::open(run)?, fruits, pedicels, &scratch, options);
    let _ = std::fs::remove_dir_all(&scratch);
    let outcome = outcome?;
    // 2. Frames and detections in memory (the finders run again: the oracle's jitter is a function of the
    //    frame, so they give the same).
    let mut reader = RunReader::open(run)?;
    let k = reader.camera().intrinsics;
    let mut held: Vec<(Frame, Vec<FruitDetection>, Vec<PedicelMask>)> = Vec::new();
    while let Some(frame) = reader.next_frame() {
        let frame = frame?;
        let (mut f, mut p) = (Vec::new(), Vec::new());
        crate::pick::find_in_frame(&mut *fruits, &mut *pedicels, &frame, &mut f, &mut p)?;
        held.push((frame, f, p));
    }
    let again: usize = held.iter().map(|h| h.1.len()).sum();
    if again != outcome.fruits {
        return Err(PipelineError::Setting(format!(
            "the fruit finder gave {} fruit on the first pass and {again} on the second: pick_frame would be \
             timed on other input than truss pick ran",
            outcome.fruits
        )));
    }
    // 3. pick_frame alone, best of `repeat`.
    let mut best = f64::INFINITY;
    for _ in 0..repeat {
        let t = Instant::now();
        for (frame, f, p) in &held {
            std::hint::black_box(pick_one(frame, k, f, p, &options.settings)?);
        }
        best = best.min(t.elapsed().as_secs_f64());
    }
    let rate = |n: u64, s: f64| if s > 0.0 { n as f64 / s } else { 0.0 };
    Ok(PickBench {
        frames: outcome.frames,
        fruits: outcome.fruits,
        pick_frame_fps: rate(held.len() as u64, best),
        whole_fps: rate(outcome.frames, outcome.times.wall_s),
        times: outcome.times,
        repeat,
    })
}
