//! Density estimation (seed 000 §3.3, eqs. 10–11): no tracking; frames sampled one image width of ridge
//! apart by odometry, their trusses and fruit counted, and the counts extrapolated to the row's length.

use truss_core::{Camera, Detection, Frame, Intrinsics};

use super::FrameGuard;
use crate::tuple::{FrameInput, build_tuples};
use crate::{CountConfig, CountError, CountSummary, Counter, TrackBox, TrussRecord};

/// The density estimator's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DensityConfig {
    /// Camera-to-ridge depth of eq. 10, metres: the seed's measured mean, 0.5 m. Frames are sampled
    /// `l = W d / fx` apart (0.78 m at 1280 px and fx 823.88), so no truss is counted in two samples.
    pub sample_depth_m: f64,
}

impl Default for DensityConfig {
    fn default() -> Self {
        Self { sample_depth_m: 0.5 }
    }
}

/// Density estimation as a [`Counter`]. It reports no tracks and no per-truss records; its totals are the
/// estimate of eq. 11.
pub struct DensityCounter {
    config: DensityConfig,
    tuples_config: CountConfig,
    k: Intrinsics,
    guard: FrameGuard,
    summary: CountSummary,
    first_m: Option<f64>,
    last_m: f64,
    last_sample_m: Option<f64>,
    /// Sums over the sampled frames: trusses, mature, immature, and the ridge length each frame covers.
    samples: u64,
    sums: [f64; 3],
    covered_m: f64,
}

impl DensityCounter {
    /// An estimator on the tuples of `tuples` (its gates), for frames of `camera`.
    #[must_use]
    pub fn new(config: DensityConfig, tuples: CountConfig, camera: &Camera) -> Self {
        Self {
            config,
            tuples_config: tuples,
            k: camera.intrinsics,
            guard: FrameGuard::new(camera),
            summary: CountSummary::default(),
            first_m: None,
            last_m: 0.0,
            last_sample_m: None,
            samples: 0,
            sums: [0.0; 3],
            covered_m: 0.0,
        }
    }

    /// Eq. 10: the ridge length of one image width at the sampling depth, metres.
    #[must_use]
    pub fn sample_interval_m(&self) -> f64 {
        f64::from(self.k.width) * self.config.sample_depth_m / self.k.fx
    }

    /// The ridge length whose trusses a frame counts at truss depth `depth_m`: the edge gate's band (the
    /// tuples keep only trusses centred in it), metres.
    fn band_m(&self, depth_m: f64) -> f64 {
        let (lo, hi) = self.tuples_config.edge_band_px(self.k.width);
        (hi - lo).max(0.0) * depth_m / self.k.fx
    }

    /// Eq. 11 generalised to the covered length: `count / covered × row length`, the row length being the
    /// travel plus one band (the stretch whose trusses pass through the band). `[trusses, mature,
    /// immature]`.
    #[must_use]
    pub fn estimate(&self) -> [f64; 3] {
        if self.samples == 0 || self.covered_m <= 0.0 {
            return [0.0; 3];
        }
        let mean_band = self.covered_m / self.samples as f64;
        let row_m = (self.last_m - self.first_m.unwrap_or(self.last_m)).max(0.0) + mean_band;
        self.sums.map(|v| v / self.covered_m * row_m)
    }
}

impl Counter for DensityCounter {
    /// Steps: 1. check the frame and odometry; 2. skip frames less than one image width past the last
    /// sample; 3. count the sample's tuples (same gates as truss) and the ridge length it covers at their
    /// mean depth.
    fn push(&mut self, frame: &Frame, detections: &[Detection]) -> Result<(), CountError> {
        // 1. Inputs.
        self.guard.check(frame)?;
        let odo = frame
            .odometry
            .ok_or(CountError::NoOdometry { frame: frame.index })?;
        self.summary.frames += 1;
        if frame.depth.is_none() {
            self.summary.frames_without_depth += 1;
        }
        self.first_m.get_or_insert(odo.x_m);
        self.last_m = odo.x_m;
        // 2. Sampling.
        if self
            .last_sample_m
            .is_some_and(|s| odo.x_m - s < self.sample_interval_m())
        {
            return Ok(());
        }
        self.last_sample_m = Some(odo.x_m);
        // 3. Count.
        let input = FrameInput {
            frame: frame.index,
            rgb: &frame.rgb,
            depth: frame.depth.as_ref(),
            detections,
        };
        let (tuples, stats) = build_tuples(&self.tuples_config, &self.k, &input, odo.x_m);
        self.summary.stats.add(&stats);
        let depth_m = if tuples.is_empty() {
            self.config.sample_depth_m
        } else {
            tuples.iter().map(|t| t.depth_m).sum::<f64>() / tuples.len() as f64
        };
        self.samples += 1;
        self.covered_m += self.band_m(depth_m);
        self.sums[0] += tuples.len() as f64;
        for t in &tuples {
            self.sums[1] += f64::from(t.mature);
            self.sums[2] += f64::from(t.immature);
        }
        Ok(())
    }

    fn frame_tracks(&self) -> &[TrackBox] {
        &[]
    }

    fn drain_final(&mut self, _out: &mut Vec<TrussRecord>) {}

    fn finish(&mut self, _out: &mut Vec<TrussRecord>) -> CountSummary {
        let [t, m, i] = self.estimate();
        let round = |v: f64| v.round().max(0.0) as u64;
        CountSummary {
            trusses: round(t),
            mature: round(m),
            immature: round(i),
            ..self.summary
        }
    }

    /// None: no association; its cost is its whole push.
    fn assoc_time(&self) -> Option<std::time::Duration> {
        None
    }

    /// The frames sampled, one image width of ridge apart.
    fn sampled_frames(&self) -> Option<u64> {
        Some(self.samples)
    }
}
