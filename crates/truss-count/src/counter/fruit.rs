//! The 3D fruit tracks (beyond the paper): every fruit of every tuple followed across frames, its box
//! predicted from the robot's displacement at the depth of its centre, so that each fruit is counted once,
//! for the truss it was inside most often, however many views and overlapping truss boxes saw it.

use std::time::Instant;

use truss_core::{BBox, FrameIndex};

use super::TrussCounter;
use super::assoc::{PAIRED, Scratch, greedy};
use super::track::shifted;
use crate::FruitRecord;
use crate::tuple::{FruitObs, Tuple};

/// A fruit of a track, followed over views like the truss itself: its latest box, where the robot was, and
/// its depth.
#[derive(Debug, Clone)]
pub(super) struct FruitTrack {
    pub(super) bbox: BBox,
    odometry_m: f64,
    depth_m: f64,
    views: u32,
    mature_votes: i32,
    pub(super) last_frame: FrameIndex,
    /// Robot travel and image motion between consecutive matches, summed: their ratio is the fruit's depth
    /// by motion parallax.
    parallax_travel_m: f64,
    parallax_shift_px: f64,
    /// (truss id, frames the fruit was inside that truss's box).
    owners: Vec<(u64, u32)>,
    /// Sum over views of its surface point in the track frame (x along the travel, y down, z forward).
    position_sum_m: [f64; 3],
}

impl FruitTrack {
    /// Depth by motion parallax, once the fruit has moved enough across the image to measure it.
    fn parallax_depth_m(&self, fx: f64) -> Option<f64> {
        (self.parallax_shift_px > MIN_PARALLAX_PX)
            .then(|| fx * self.parallax_travel_m / self.parallax_shift_px)
    }

    /// Depth of the fruit's centre, which its box follows across the image: the measured front surface
    /// plus the radius its box spans there. At the surface depth a 6 cm fruit seen at 0.42 m (110 px) is
    /// predicted 7% too far, 2.6 px a frame: lost, against its 55 px matching radius, after about 20
    /// frames missed.
    pub(super) fn centre_depth_m(&self, fx: f64) -> f64 {
        let size_px = f64::from(self.bbox.width().max(self.bbox.height()));
        self.depth_m * (1.0 + size_px / (2.0 * fx))
    }

    /// The truss the fruit was assigned to most often.
    fn owner(&self) -> Option<u64> {
        self.owners
            .iter()
            .max_by_key(|o| (o.1, std::cmp::Reverse(o.0)))
            .map(|o| o.0)
    }
}

/// Image motion a fruit needs before its parallax depth is trusted, pixels (box centres jitter by a few;
/// one frame moves a fruit at 0.45 m by 37 px and one at 0.8 m by 20 px).
const MIN_PARALLAX_PX: f64 = 15.0;

/// Every fruit of the tuples as (tuple, fruit) indices, into `out`.
fn collect_fruit(tuples: &[Tuple], out: &mut Vec<(usize, usize)>) {
    out.clear();
    for (t, tuple) in tuples.iter().enumerate() {
        out.extend((0..tuple.fruits.len()).map(|f| (t, f)));
    }
}

/// A fruit's surface point in the track frame: camera x is along the travel (objects move left as the
/// robot moves on), so the track x is the robot's position plus the camera x.
fn track_point(s: f64, f: &FruitObs) -> [f64; 3] {
    [s + f.point_m[0], f.point_m[1], f.point_m[2]]
}

/// A key ordering by `u` (IEEE total order), then by the index `i` (its low 32 bits).
fn x_key(u: f32, i: usize) -> u64 {
    let bits = u.to_bits();
    let ordered = if bits >> 31 == 1 { !bits } else { bits | 1 << 31 };
    u64::from(ordered) << 32 | (i as u64 & u64::from(u32::MAX))
}

/// The index of an [`x_key`].
fn key_index(key: u64) -> usize {
    key as u32 as usize
}

impl TrussCounter {
    /// Step 4: every fruit of this frame's tuples into `sc.obs`, and the fruit tracks' boxes predicted for
    /// the robot at `s` ([`Self::predict_fruit_boxes`]).
    pub(super) fn predict_fruits(&self, frame: FrameIndex, s: f64, tuples: &[Tuple], sc: &mut Scratch) {
        collect_fruit(tuples, &mut sc.obs);
        self.predict_fruit_boxes(frame, s, sc);
    }

    /// The fruit tracks seen in the last t frames whose box, predicted for the robot at `s`, is still in
    /// the image (one that has left it cannot match), into `sc.fruit_live` and `sc.fruit_predicted`.
    pub(super) fn predict_fruit_boxes(&self, frame: FrameIndex, s: f64, sc: &mut Scratch) {
        let width = self.k.width as f32;
        sc.fruit_live.clear();
        sc.fruit_predicted.clear();
        for (i, f) in self.fruits.iter().enumerate() {
            if frame - f.last_frame > self.config.max_track_frames {
                continue;
            }
            let p = shifted(f.bbox, f.odometry_m, s, f.centre_depth_m(self.k.fx), self.k.fx);
            if p.x2 > 0.0 && p.x1 < width {
                sc.fruit_live.push(i);
                sc.fruit_predicted.push(p);
            }
        }
    }

    /// Step 8: follows every fruit of this frame's tuples across frames: each fruit track's box is predicted
    /// from the robot's displacement at the depth of the fruit's centre and paired with this frame's nearest
    /// fruit boxes. Each fruit is then counted once, for the truss it was inside most often, however many
    /// views and however many overlapping truss boxes saw it — and a fruit hidden in one view counts from
    /// another. Reads this frame's fruit and the predictions for the robot at `s` from `sc`
    /// ([`Self::predict_fruit_boxes`]).
    pub(super) fn follow_fruits(&mut self, frame: FrameIndex, s: f64, tuples: &[Tuple], sc: &mut Scratch) {
        let start = Instant::now();
        let c = &self.config;
        let fruit = |(t, f): (usize, usize)| &tuples[t].fruits[f];
        // Closeness of centres relative to the fruit's size: visible fruit boxes change shape as leaves
        // move across them, so centres pair more reliably than overlaps.
        // Only predictions whose centre x lies within reach of a fruit's can be close to it: the
        // predictions sorted by centre x, each fruit scans its window.
        let size_of = |b: &BBox| b.width().max(b.height());
        let predicted = &sc.fruit_predicted;
        sc.by_x.clear();
        sc.by_x
            .extend(predicted.iter().enumerate().map(|(i, p)| x_key(p.center().0, i)));
        sc.by_x.sort_unstable();
        let largest = predicted.iter().map(size_of).fold(1.0_f32, f32::max);
        sc.candidates.clear();
        for (j, &o) in sc.obs.iter().enumerate() {
            let f = fruit(o);
            let (fu, fv) = f.bbox.center();
            let reach = c.fruit_match_radius * largest.max(size_of(&f.bbox));
            let from = sc.by_x.partition_point(|&k| k < x_key(fu - reach, 0));
            let to = x_key(fu + reach, usize::MAX);
            for &k in sc.by_x[from..].iter().take_while(|&&k| k <= to) {
                let i = key_index(k);
                let p = &predicted[i];
                let size = size_of(p).max(size_of(&f.bbox)).max(1.0);
                let (pu, pv) = p.center();
                let distance = ((pu - fu) * (pu - fu) + (pv - fv) * (pv - fv)).sqrt();
                let closeness = 1.0 - distance / (c.fruit_match_radius * size);
                if closeness > 0.0 {
                    // With the cascade, fewer frames since its last view come first and closeness (in 0..1)
                    // orders within the same count.
                    let missed = if c.fruit_recent_first {
                        (frame - self.fruits[sc.fruit_live[i]].last_frame) as f32
                    } else {
                        0.0
                    };
                    sc.candidates.push((closeness - missed, i, j));
                }
            }
        }
        let rows = predicted.len();
        sc.fruit_pairs.clear();
        greedy(
            &mut sc.candidates,
            rows,
            sc.obs.len(),
            &mut sc.marks,
            &mut sc.fruit_pairs,
        );
        let vote = |f: &FruitObs| if f.mature { 1 } else { -1 };
        for &(i, j) in &sc.fruit_pairs {
            let (owner, f) = (tuples[sc.obs[j].0].id, fruit(sc.obs[j]));
            let t = &mut self.fruits[sc.fruit_live[i]];
            t.parallax_travel_m += (s - t.odometry_m).abs();
            t.parallax_shift_px += f64::from((f.bbox.center().0 - t.bbox.center().0).abs());
            t.bbox = f.bbox;
            t.odometry_m = s;
            t.depth_m = f.depth_m;
            t.views += 1;
            for (sum, v) in t.position_sum_m.iter_mut().zip(track_point(s, f)) {
                *sum += v;
            }
            t.mature_votes += vote(f);
            t.last_frame = frame;
            match t.owners.iter_mut().find(|o| o.0 == owner) {
                Some(o) => o.1 += 1,
                None => t.owners.push((owner, 1)),
            }
        }
        for (j, &o) in sc.obs.iter().enumerate() {
            if sc.marks[rows + j] != PAIRED {
                let f = fruit(o);
                self.fruits.push(FruitTrack {
                    bbox: f.bbox,
                    odometry_m: s,
                    depth_m: f.depth_m,
                    views: 1,
                    mature_votes: vote(f),
                    last_frame: frame,
                    parallax_travel_m: 0.0,
                    parallax_shift_px: 0.0,
                    owners: vec![(tuples[o.0].id, 1)],
                    position_sum_m: track_point(s, f),
                });
            }
        }
        self.fruit_time += start.elapsed();
    }

    /// Takes the fruit tracks owned by truss `id` out of the pool: those seen often enough to count, each
    /// at its mean position over its views.
    pub(super) fn take_fruits(&mut self, id: u64) -> Vec<FruitRecord> {
        let (min_views, fx) = (self.config.fruit_min_views, self.k.fx);
        let gate = self.config.parallax_gate.then_some(self.config.max_depth_m);
        let mut out = Vec::new();
        self.fruits.retain(|f| {
            if f.owner() != Some(id) {
                return true;
            }
            let behind = gate.is_some_and(|g| f.parallax_depth_m(fx).is_some_and(|z| z > g));
            if f.views >= min_views && !behind {
                let n = f64::from(f.views);
                let [x, y, z] = f.position_sum_m.map(|v| v / n);
                out.push(FruitRecord {
                    truss_id: id,
                    x_m: x,
                    y_m: y,
                    z_m: z,
                    mature: f.mature_votes > 0,
                    views: f.views,
                });
            }
            false
        });
        out
    }

    /// Takes the fruit of a track that is never counted away from it: each goes to the truss it was
    /// assigned to next most often, if that one is still tracked (a fruit also seen inside a spurious box
    /// is still the real truss's fruit), and is dropped otherwise.
    pub(super) fn disown_fruits(&mut self, id: u64) {
        let tracks = &self.tracks;
        self.fruits.retain_mut(|f| {
            if f.owner() != Some(id) {
                return true;
            }
            f.owners.retain(|o| o.0 != id);
            f.owner().is_some_and(|o| tracks.iter().any(|t| t.id == o))
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fruit_is_predicted_at_the_depth_of_its_centre() {
        // A sphere of radius 3 cm centred 45 cm away: the depth camera sees its front at 42 cm, its box
        // spans the silhouette, fx·r/√(z² − r²) either side of the centre.
        let (fx, r, z) = (823.88, 0.03_f64, 0.45_f64);
        let half = (fx * r / (z * z - r * r).sqrt()) as f32;
        let f = FruitTrack {
            bbox: BBox::from_cxcywh(640.0, 360.0, 2.0 * half, 2.0 * half),
            odometry_m: 0.0,
            depth_m: z - r,
            views: 1,
            mature_votes: 0,
            last_frame: 0,
            parallax_travel_m: 0.0,
            parallax_shift_px: 0.0,
            owners: Vec::new(),
            position_sum_m: [0.0; 3],
        };
        let centre = f.centre_depth_m(fx);
        assert!((centre - z).abs() < 0.003, "centre depth {centre} m for {z} m");
    }
}
