//! `truss bench count`'s measurement: the counter's speed after detection on a run's first frames, with
//! truss's defaults and with seed 000's settings, on one core (the counter is a sequential state machine).

use std::path::Path;
use std::time::Instant;

use truss_core::Camera;
use truss_count::{CountConfig, Counter, TrussCounter};
use truss_detect::DetectorSpec;
use truss_io::{FrameSource, RunReader};

use crate::{PipelineError, build_detector, default_max_depth_m};

/// What [`count_rates`] measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CountRates {
    /// Frames counted per setting (the frames read times the repeats).
    pub frames: usize,
    /// Frames/s with truss's defaults.
    pub truss_fps: f64,
    /// Frames/s with seed 000's settings (`CountConfig::paper`).
    pub paper_fps: f64,
    /// The run's camera.
    pub camera: Camera,
}

/// Detects the first `frames` frames of the run at `run` with `spec` once, then counts them `repeat`
/// times with each setting, timing the counter only.
///
/// # Errors
/// A frame that cannot be read, or a detector or counter failure.
pub fn count_rates(
    run: &Path,
    spec: &DetectorSpec,
    frames: usize,
    repeat: usize,
) -> Result<CountRates, PipelineError> {
    count_rates_of(run, &mut RunReader::open(run)?, spec, frames, repeat)
}

/// [`count_rates`] over the frames of any source (a recording), named `run` in errors.
///
/// # Errors
/// As [`count_rates`].
pub fn count_rates_of(
    run: &Path,
    reader: &mut dyn FrameSource,
    spec: &DetectorSpec,
    frames: usize,
    repeat: usize,
) -> Result<CountRates, PipelineError> {
    let camera = *reader.camera();
    let mut detector = build_detector(spec, run, &camera.intrinsics, default_max_depth_m())?;
    let mut detected = Vec::new();
    while detected.len() < frames.max(1) {
        let Some(frame) = reader.next_frame() else { break };
        let frame = frame?;
        let mut d = Vec::new();
        detector.detect(&frame, &mut d)?;
        detected.push((frame, d));
    }
    let n = detected.len() * repeat.max(1);
    let measure = |config: &CountConfig| -> Result<f64, PipelineError> {
        let start = Instant::now();
        for _ in 0..repeat.max(1) {
            let mut c = TrussCounter::new(config.clone(), &camera);
            for (f, d) in &detected {
                c.push(f, d).map_err(|source| PipelineError::Count {
                    run: run.to_owned(),
                    source,
                })?;
            }
            std::hint::black_box(c.finish(&mut Vec::new()));
        }
        Ok(n as f64 / start.elapsed().as_secs_f64())
    };
    let paper_fps = measure(&CountConfig::paper())?;
    let truss_fps = measure(&CountConfig::default())?;
    Ok(CountRates {
        frames: n,
        truss_fps,
        paper_fps,
        camera,
    })
}

/// What [`sim_rates`] measured: the simulator's frames/s on frames spread along a row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimRates {
    /// Frames rendered per measurement.
    pub frames: usize,
    /// Rayon's threads for the parallel measurements.
    pub threads: usize,
    /// Rendering on one thread.
    pub render_fps_1_thread: f64,
    /// Rendering on every thread.
    pub render_fps: f64,
    /// Rendering and writing the PNGs, on every thread.
    pub render_and_write_fps: f64,
}

/// Renders `frames` frames spread along `sim`'s row (so the measurement sees the whole scene's variety)
/// on one thread, on all, and with the PNG writes, into a scratch folder that is removed.
///
/// # Errors
/// The scratch run folder or the thread pool cannot be made.
pub fn sim_rates(sim: &truss_sim::Simulation, frames: usize) -> Result<SimRates, PipelineError> {
    use rayon::prelude::*;
    let stride = (sim.plan().len() / frames.max(1)).max(1);
    let plans: Vec<_> = sim
        .plan()
        .iter()
        .step_by(stride)
        .take(frames.max(1))
        .copied()
        .collect();
    let dir = std::env::temp_dir().join(format!("truss-bench-sim-{}", std::process::id()));
    let writer = truss_io::RunWriter::create(&dir, sim.camera())?;
    let n = plans.len();
    let time = |f: &dyn Fn()| {
        let t = Instant::now();
        f();
        n as f64 / t.elapsed().as_secs_f64()
    };
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .map_err(|e| PipelineError::Setting(e.to_string()))?;
    let render_fps_1_thread = one.install(|| time(&|| plans.iter().for_each(|p| drop(sim.render(p)))));
    let render_fps = time(&|| plans.par_iter().for_each(|p| drop(sim.render(p))));
    let render_and_write_fps = time(&|| {
        plans.par_iter().for_each(|p| {
            let _ = writer.write_images(&sim.render(p).frame);
        });
    });
    let _ = std::fs::remove_dir_all(&dir);
    Ok(SimRates {
        frames: n,
        threads: rayon::current_num_threads(),
        render_fps_1_thread,
        render_fps,
        render_and_write_fps,
    })
}
