//! Post-processing (seed 000 Fig. 8: fruit of trusses cut by the top or bottom edge, or hidden behind a
//! neighbour, estimated from the references of complete trusses) and finalisation: a track that can no
//! longer match becomes its final record, with its distinct fruit or its best view's.

use truss_core::FrameIndex;

use super::TrussCounter;
use super::track::Track;
use crate::TrussRecord;
use crate::config::FruitCount;
use crate::tuple::Tuple;

/// Running means of complete trusses' shape and fruit density, the references of post-processing.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Reference {
    aspect_sum: f64,
    density_sum: f64,
    n: u32,
}

/// Height / width of a truss box before any complete truss is seen: the mean over the 133 scored, at least
/// 95% visible truss boxes of the demo row (`truss sim --seed 7`).
const PRIOR_ASPECT: f64 = 1.06;
/// Fruit per square metre of truss box before any complete truss is seen: the mean over the same boxes.
const PRIOR_DENSITY_PER_M2: f64 = 213.0;

impl Reference {
    /// Height / width of the complete trusses' boxes so far (the prior before any).
    fn aspect(&self) -> f64 {
        if self.n == 0 {
            PRIOR_ASPECT
        } else {
            self.aspect_sum / f64::from(self.n)
        }
    }

    /// Fruit per square metre of the complete trusses' boxes so far (the prior before any).
    fn density(&self) -> f64 {
        if self.n == 0 {
            PRIOR_DENSITY_PER_M2
        } else {
            self.density_sum / f64::from(self.n)
        }
    }
}

impl TrussCounter {
    /// Step 5: marks tuples hidden behind an overlapping neighbour and updates the references from complete
    /// ones.
    pub(super) fn post_process_frame(&mut self, tuples: &mut [Tuple]) {
        let n = tuples.len();
        let mut occluded = vec![None; n];
        for i in 0..n {
            for j in 0..n {
                let (a, b) = (&tuples[i], &tuples[j]);
                if i != j && a.bbox.iou(&b.bbox) > self.config.occlusion_min_iou && a.depth_m > b.depth_m {
                    // a is behind b: estimate a's fruit from b's density over a's area.
                    let density = f64::from(b.fruit()) / (b.w_m * b.h_m).max(1e-6);
                    let estimate = (density * a.w_m * a.h_m).round() as u32;
                    occluded[i] = Some(estimate.max(occluded[i].unwrap_or(0)));
                }
            }
        }
        for (t, est) in tuples.iter_mut().zip(occluded) {
            t.occlusion_estimate = est;
            if est.is_none() && !t.touches_edge && t.fruit() > 0 {
                self.reference.aspect_sum += t.h_m / t.w_m.max(1e-6);
                self.reference.density_sum += f64::from(t.fruit()) / (t.w_m * t.h_m).max(1e-6);
                self.reference.n += 1;
            }
        }
    }

    /// The final record of a track, with post-processing; `None` for unconfirmed tracks.
    fn finalise(&mut self, t: Track) -> Option<TrussRecord> {
        if !t.confirmed(&self.config) {
            self.summary.unconfirmed_tracks += 1;
            self.disown_fruits(t.id);
            return None;
        }
        let (mut mature, mut immature) = (t.best.mature, t.best.immature);
        let mut fruits = Vec::new();
        if self.config.fruit_count == FruitCount::Distinct3d {
            fruits = self.take_fruits(t.id);
            let m = fruits.iter().filter(|f| f.mature).count();
            mature = u32::try_from(m).unwrap_or(u32::MAX);
            immature = u32::try_from(fruits.len() - m).unwrap_or(u32::MAX);
        }
        if mature + immature < self.config.min_truss_fruits {
            // Its counted fruit, fewer than demanded, go with it (with the default minimum of 2, at most one).
            self.summary.fruitless_tracks += 1;
            return None;
        }
        let c = &self.config;
        let best = &t.best;
        let counted = mature + immature;
        let mut edge = 0;
        if c.edge_compensation && best.touches_edge {
            // The part cut off by the edge, from the reference shape, filled at the reference density.
            let hidden_h = (self.reference.aspect() * best.w_m - best.h_m).max(0.0);
            let e = (self.reference.density() * best.w_m * hidden_h).round() as u32;
            edge = e;
        }
        let mut occlusion = 0;
        if c.occlusion_compensation
            && let Some(est) = best.occlusion_estimate
        {
            occlusion = est.saturating_sub(counted);
        }
        // Compensation splits like the counted fruit.
        let extra = edge + occlusion;
        let extra_mature = if counted > 0 {
            (f64::from(extra) * f64::from(mature) / f64::from(counted)).round()
        } else {
            0.0
        };
        let extra_mature = (extra_mature as u32).min(extra);
        Some(TrussRecord {
            id: t.id,
            tuple: t.best,
            mature: mature + extra_mature,
            immature: immature + extra - extra_mature,
            first_frame: t.first_frame,
            last_frame: t.last.frame,
            hits: t.hits,
            edge_compensated: edge,
            occlusion_compensated: occlusion,
            fruits,
        })
    }

    /// Finalises a track into the run's totals and the final records, and its boxes into the tracker's
    /// output, if it counts.
    fn emit(&mut self, mut t: Track) {
        let boxes = std::mem::take(&mut t.reported);
        if let Some(r) = self.finalise(t) {
            self.frame_boxes.extend(boxes);
            self.summary.trusses += 1;
            self.summary.mature += u64::from(r.mature);
            self.summary.immature += u64::from(r.immature);
            self.finals.push(r);
        }
    }

    /// Step 10: finalises the tracks that can no longer match: older than t frames, or predicted out of
    /// the image with the robot at `s`.
    pub(super) fn finalise_gone(&mut self, frame: FrameIndex, s: f64) {
        let mut i = 0;
        while i < self.tracks.len() {
            let t = &self.tracks[i];
            let gone = frame - t.last.frame > self.config.max_track_frames || self.predict(t, s).x2 < -0.5;
            if gone {
                let t = self.tracks.swap_remove(i);
                self.emit(t);
            } else {
                i += 1;
            }
        }
    }

    /// Finalises every track at the end of the run: the never-counted ones first, while the others are
    /// still tracked and can take their fruit.
    pub(super) fn finalise_all(&mut self) {
        let (unconfirmed, confirmed) = std::mem::take(&mut self.tracks)
            .into_iter()
            .partition::<Vec<_>, _>(|t| !t.confirmed(&self.config));
        self.tracks = confirmed;
        for t in unconfirmed {
            self.emit(t);
        }
        for t in std::mem::take(&mut self.tracks) {
            self.emit(t);
        }
    }
}
