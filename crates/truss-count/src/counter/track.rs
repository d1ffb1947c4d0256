//! The truss tracks: a track's prediction from the robot's displacement (seed 000 eqs. 3–4), its matches,
//! the boxes it reports (coasted over a missed detection, and held until the track ends: only a counted
//! truss's boxes are the tracker's output), and the tracks that tuples nobody matched start.

use truss_core::{BBox, FrameIndex};

use super::TrussCounter;
use super::assoc::Scratch;
use crate::tuple::Tuple;
use crate::{CountConfig, TrackBox};

/// One truss being tracked.
#[derive(Debug, Clone)]
pub(super) struct Track {
    pub(super) id: u64,
    /// The latest observation: the base of the prediction.
    pub(super) last: Tuple,
    /// The observation with the most fruit (seed 000 Figs. 6–7).
    pub(super) best: Tuple,
    pub(super) first_frame: FrameIndex,
    pub(super) hits: u32,
    /// Sum of the detection scores of its matches.
    score_sum: f64,
    /// Boxes of the frames before the track was confirmed, reported once it is trusted (so confirmation
    /// costs no missed frames in the tracker output).
    pending: Vec<TrackBox>,
    /// The boxes it reported, in frame order: the tracker's output once the track ends counted (a
    /// confirmed track that ends with too few fruit is not a truss, and neither are its boxes).
    pub(super) reported: Vec<TrackBox>,
}

/// A box seen with the robot at `from_m`, predicted with the robot at `to_m` for an object at `depth_m`
/// (seed 000 eqs. 3–4: constant depth, shifted by the displacement).
pub(super) fn shifted(bbox: BBox, from_m: f64, to_m: f64, depth_m: f64, fx: f64) -> BBox {
    let du = (-(to_m - from_m) * fx / depth_m) as f32;
    bbox.translated(du, 0.0)
}

impl Track {
    /// A track started by `tuple`, its first match.
    fn new(tuple: Tuple) -> Self {
        Self {
            id: tuple.id,
            first_frame: tuple.frame,
            score_sum: f64::from(tuple.score),
            last: tuple.clone(),
            best: tuple,
            hits: 1,
            pending: Vec::new(),
            reported: Vec::new(),
        }
    }

    /// Counts a match with a detection of `score`.
    fn hit(&mut self, score: f32) {
        self.hits += 1;
        self.score_sum += f64::from(score);
    }

    /// Matched `min_hits` times: counted, and matched before the tentative tracks.
    pub(super) fn confirmed(&self, c: &CountConfig) -> bool {
        self.hits >= c.min_hits
    }

    /// Whether the track's boxes are reported: confirmed, with a mean score of its matches of at least
    /// `c.min_track_score`, and a view that held `c.min_truss_fruits` of its own fruit.
    fn trusted(&self, c: &CountConfig) -> bool {
        self.confirmed(c)
            && self.score_sum >= f64::from(c.min_track_score) * f64::from(self.hits)
            && self.best.mature + self.best.immature >= c.min_truss_fruits
    }

    /// Reports a box of this track while it is trusted. Boxes from before its confirmation are held back
    /// and reported with the first reported one, kept only if their detection `score` reaches
    /// `c.backfill_score`.
    fn report(&mut self, b: TrackBox, score: f32, c: &CountConfig) {
        if self.trusted(c) {
            self.reported.append(&mut self.pending);
            self.reported.push(b);
        } else if !self.confirmed(c) && score >= c.backfill_score {
            self.pending.push(b);
        }
    }

    /// Takes the tuple matched in `frame`: one more hit, its box reported, the view kept if it holds more
    /// fruit.
    fn take(&mut self, frame: FrameIndex, tuple: Tuple, c: &CountConfig) {
        self.hit(tuple.score);
        let b = TrackBox {
            id: self.id,
            frame,
            bbox: tuple.bbox,
            predicted: false,
        };
        self.report(b, tuple.score, c);
        if tuple.fruit() > self.best.fruit() {
            self.best = tuple.clone();
        }
        self.last = tuple;
    }
}

impl TrussCounter {
    /// A track's box predicted at robot position `s`.
    pub(super) fn predict(&self, t: &Track, s: f64) -> BBox {
        shifted(t.last.bbox, t.last.odometry_m, s, t.last.depth_m, self.k.fx)
    }

    /// The boxes of the tracks `sc.live` predicted at robot position `s`, into `sc.predicted`.
    pub(super) fn predict_live(&self, sc: &mut Scratch, s: f64) {
        sc.predicted.clear();
        sc.predicted
            .extend(sc.live.iter().map(|&i| self.predict(&self.tracks[i], s)));
    }

    /// Step 3: the tracks seen within the last t frames into `sc.live`, their boxes predicted at `s` into
    /// `sc.predicted`, and the boxes of this frame's tuples they may match into `sc.detected` (neither
    /// the slip correction nor post-processing moves those).
    pub(super) fn predict_candidates(&self, frame: FrameIndex, s: f64, tuples: &[Tuple], sc: &mut Scratch) {
        sc.live.clear();
        sc.live.extend(
            (0..self.tracks.len())
                .filter(|&i| frame - self.tracks[i].last.frame <= self.config.max_track_frames),
        );
        self.predict_live(sc, s);
        sc.detected.clear();
        sc.detected.extend(tuples.iter().map(|t| t.bbox));
    }

    /// Step 7: the tuples paired with a track (`sc.pairs`) take its id, marked in `sc.matched`; the others
    /// new ids, in order.
    pub(super) fn label_tuples(&mut self, tuples: &mut [Tuple], sc: &mut Scratch) {
        sc.matched.clear();
        sc.matched.resize(sc.live.len(), false);
        for &(i, j) in &sc.pairs {
            sc.matched[i] = true;
            tuples[j].id = self.tracks[sc.live[i]].id;
        }
        for t in tuples.iter_mut().filter(|t| t.id == 0) {
            t.id = self.next_id;
            self.next_id += 1;
        }
    }

    /// Step 9: this frame's boxes, into their tracks: the matched tracks take their tuples, trusted tracks
    /// missed in this frame coast on their predicted box for up to `coast_frames` (only inside the image
    /// with `coast_inside_only`), and every tuple left starts a track.
    pub(super) fn update_tracks(&mut self, frame: FrameIndex, tuples: Vec<Tuple>, sc: &Scratch) {
        let c = &self.config;
        // Matched.
        let mut tuples: Vec<Option<Tuple>> = tuples.into_iter().map(Some).collect();
        for &(i, j) in &sc.pairs {
            let Some(tuple) = tuples[j].take() else { continue };
            self.tracks[sc.live[i]].take(frame, tuple, c);
        }
        // Missed.
        for (i, &m) in sc.matched.iter().enumerate() {
            let t = &self.tracks[sc.live[i]];
            if !m && t.trusted(c) && frame - t.last.frame <= c.coast_frames {
                let b = sc.predicted[i];
                let (u, _) = b.center();
                let in_view = u >= 0.0 && u < self.k.width as f32;
                if in_view && (!c.coast_inside_only || self.inside_image(&b)) {
                    let id = t.id;
                    self.tracks[sc.live[i]].reported.push(TrackBox {
                        id,
                        frame,
                        bbox: b,
                        predicted: true,
                    });
                }
            }
        }
        // New.
        for tuple in tuples.into_iter().flatten() {
            let (id, score) = (tuple.id, tuple.score);
            let b = TrackBox {
                id,
                frame,
                bbox: tuple.bbox,
                predicted: false,
            };
            let mut track = Track::new(tuple);
            track.report(b, score, c);
            self.tracks.push(track);
        }
    }
}
