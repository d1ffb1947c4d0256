//! `truss bench read`'s measurements: every frame of a source read and timed, the process's peak memory
//! early and late in the stream, and a run read several times over as one longer row (a long recording
//! made from a short simulated run).

use std::path::{Path, PathBuf};
use std::time::Instant;

use truss_core::{Camera, Frame};
use truss_io::{FrameSource, IoError, RunReader};

use crate::PipelineError;

/// This process's peak resident memory so far, MB (Linux `VmHWM`; `None` elsewhere).
#[must_use]
pub fn peak_rss_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

/// What [`read_all`] measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReadFigures {
    /// Frames read.
    pub frames: u64,
    /// Seconds for all of them.
    pub seconds: f64,
    /// Peak RSS after the first third of the expected frames, MB.
    pub rss_after_a_third_mb: Option<f64>,
    /// Peak RSS at the end, MB.
    pub peak_rss_mb: Option<f64>,
}

/// Reads every frame of `source` (about `expected` of them, for the early memory figure).
///
/// # Errors
/// A frame that cannot be read.
pub fn read_all(source: &mut dyn FrameSource, expected: u64) -> Result<ReadFigures, PipelineError> {
    let t = Instant::now();
    let (mut n, mut early) = (0u64, None);
    while let Some(frame) = source.next_frame() {
        std::hint::black_box(frame?);
        n += 1;
        if n == expected.div_ceil(3) {
            early = peak_rss_mb();
        }
    }
    Ok(ReadFigures {
        frames: n,
        seconds: t.elapsed().as_secs_f64(),
        rss_after_a_third_mb: early,
        peak_rss_mb: peak_rss_mb(),
    })
}

/// A run read `passes` times over, as one longer row: frame indices, times and odometry continue.
pub struct Passes {
    run: PathBuf,
    reader: RunReader,
    left: u64,
    pass: u64,
    frames: u64,
    duration_s: f64,
    length_m: f64,
}

impl Passes {
    /// The run at `run` (`frames` frames over `length_m` metres of travel) read `passes` times (at least
    /// once); a pass lasts its frames times the period of the run's first two frames.
    ///
    /// # Errors
    /// The run cannot be opened, or has fewer than two frames.
    pub fn open(run: &Path, frames: u64, length_m: f64, passes: u64) -> Result<Self, PipelineError> {
        let mut r = RunReader::open(run)?;
        let mut time = || -> Result<f64, PipelineError> {
            match r.next_frame() {
                Some(f) => Ok(f?.timestamp_s),
                None => Err(PipelineError::Setting(format!(
                    "{} has fewer than two frames",
                    run.display()
                ))),
            }
        };
        let period = (time()? - time()?).abs().max(1e-6);
        #[allow(clippy::cast_precision_loss)] // frame counts
        let duration_s = frames as f64 * period;
        Ok(Self {
            run: run.to_owned(),
            reader: RunReader::open(run)?,
            left: passes.max(1),
            pass: 0,
            frames,
            duration_s,
            length_m,
        })
    }
}

impl FrameSource for Passes {
    fn camera(&self) -> &Camera {
        self.reader.camera()
    }

    fn next_frame(&mut self) -> Option<Result<Frame, IoError>> {
        loop {
            match self.reader.next_frame() {
                Some(Ok(mut f)) => {
                    #[allow(clippy::cast_precision_loss)] // a few passes
                    let pass = self.pass as f64;
                    f.index += self.pass * self.frames;
                    f.timestamp_s += pass * self.duration_s;
                    if let Some(o) = &mut f.odometry {
                        o.x_m += pass * self.length_m;
                    }
                    return Some(Ok(f));
                }
                Some(Err(e)) => return Some(Err(e)),
                None if self.left > 1 => {
                    self.left -= 1;
                    self.pass += 1;
                    match RunReader::open(&self.run) {
                        Ok(r) => self.reader = r,
                        Err(e) => return Some(Err(e)),
                    }
                }
                None => return None,
            }
        }
    }
}
