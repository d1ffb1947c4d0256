//! Settings of the counting pipeline: every threshold of seed 000 as a named field, and each improvement
//! beyond the paper as a switch.

/// How detections are paired with predicted tracks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Assignment {
    /// Highest IoU first (seed 000 §2.3.2).
    Greedy,
    /// Globally optimal (Hungarian, maximum total IoU).
    Hungarian,
}

/// Which maturity a fruit is counted with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RipenessSource {
    /// The detector's class (mature / immature).
    Detector,
    /// The colour index k of seed 000 eqs. 5–6.
    KIndex,
}

/// How a truss's fruit are counted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FruitCount {
    /// The fruit of the single view with the most fruit (seed 000 Figs. 6–7).
    BestView,
    /// Distinct fruit over all views of the truss, each followed with its own depth and the odometry.
    Distinct3d,
}

/// The counting pipeline's settings. [`CountConfig::paper`] is seed 000 as published; `Default` keeps the
/// changes that measurably help on the synthetic benchmark (`tools/ablate.sh`): IoU 0.5 instead of 0.7,
/// Hungarian assignment with confirmed tracks first, five matches before a truss counts, its boxes reported
/// while their mean detection score is 0.6 or more, one frame of coasting over a missed detection,
/// depth-consistent fruit, a fruit-size check on which fruit decide a truss's depth, fruit counted once
/// over all views (seen at least five times, paired most recently seen first, predicted at the depth of
/// their centre) with a motion-parallax gate, a fruit two truss boxes cover alike counted in the smaller,
/// no truss counted with fewer than two fruit, and wheel slips corrected from the fruit.
#[derive(Debug, Clone, PartialEq)]
pub struct CountConfig {
    /// Fruit farther than this are background (seed 000 §2.3.1: 70 cm).
    pub fruit_max_depth_m: f64,
    /// Trusses whose mean fruit depth D exceeds this are background (seed 000 §2.3.1: 70 cm).
    pub truss_max_depth_m: f64,
    /// Trusses whose box centre x is below this, at width 1280, are cut by the left edge (seed 000 §2.3.1:
    /// 100); scaled with the image width.
    pub edge_min_x_px: f64,
    /// Trusses whose box centre x is above this, at width 1280, are cut by the right edge (seed 000: 1180).
    pub edge_max_x_px: f64,
    /// Half-size of the window whose valid depths' median is a fruit's depth, pixels (7x7 at 3: robust to
    /// the sensor's holes).
    pub depth_window_px: u32,
    /// When set, a fruit's depth counts only if most of five samples over its box agree with it within this
    /// many metres (beyond the paper: a box straddling two surfaces has no single depth).
    pub depth_consistency_m: Option<f64>,
    /// When set, only fruit whose box size (larger side) over the truss box's larger side lies in this
    /// range vote on a truss's depth (beyond the paper). Measured on the simulator's ground-truth boxes
    /// (`truss sim --seed 21 --lighting morning --length-m 15`, every 5th frame): a truss's own fruit
    /// 0.16–0.37 (2nd–98th percentile), background fruit seen through a near truss 0.05–0.16, near fruit
    /// in front of a background truss 0.23–0.67. The default's lower end sits at the gap between the first
    /// two; its upper end, above the own fruit's 0.37, leaves room for truss boxes cut by the image edge or
    /// partly hidden, which make their fruit look larger, and still rejects most near fruit in front.
    pub fruit_size_ratio: Option<(f32, f32)>,
    /// A truss that owns no fruit (an overlapping neighbour took them all) but holds near fruit of a
    /// plausible size, and no far ones, takes its depth from them instead of being dropped (beyond the
    /// paper: a truss nested in a larger one's box is otherwise lost for as long as it is nested).
    pub nested_truss_depth: bool,
    /// A fruit that two truss boxes cover about equally is counted in the smaller one (beyond the paper,
    /// which gives it, like its depth, to the larger): trusses hang into one another, and the larger box
    /// holds the smaller one's fruit too, which then counted none. The truss depth still takes such a fruit
    /// from the larger box. On the simulator's true boxes (tuning rows 8, 10, 11), of the fruit inside two
    /// or more trusses' boxes 56% go to their own truss with ties to the larger, 67% to the smaller.
    pub count_ties_to_smaller: bool,
    /// Detections below this score are ignored.
    pub min_score: f32,
    /// Same truss when the predicted and detected boxes overlap by more than this (seed 000 §2.3.2: 0.7).
    pub iou_threshold: f32,
    /// Tracks are compared over the last `t` frames and final after (seed 000 §2.3.2: t = 70).
    pub max_track_frames: u64,
    /// Pairing method.
    pub assignment: Assignment,
    /// Match confirmed tracks before tentative ones (a cascade, as DeepSORT's), so a track started by a
    /// duplicate or background box cannot take an established truss's detection.
    pub confirmed_first: bool,
    /// Correct the odometry where a wheel slipped (beyond the paper): the fruit seen in the previous frame
    /// vote, from where this frame's fruit boxes lie against their predictions, for the error of the last
    /// step; a window of agreeing votes (at least three, more than twice those around zero, beyond
    /// `min_correction_m`) is added to the odometry from then on. Needs [`FruitCount::Distinct3d`] (the
    /// fruit are its evidence).
    pub odometry_correction: bool,
    /// Largest odometry error per frame that is looked for, metres (a slip of up to 3 steps at 2 cm per
    /// frame); a larger one is not corrected.
    pub max_correction_m: f64,
    /// Smallest odometry correction, metres: a smaller error moves a fruit at 0.45 m less than 19 px, under
    /// half its box, which fruit matching tolerates. On the 60 m row of seed 1 (oracle; 9 slips of
    /// 5.9-29.7 mm, 0.190 m in all) the corrections summed 0.162 m at this floor and 0.220 m at 3 mm, where
    /// false ones of a few millimetres join in; the counts moved by one fruit. (Before boxes cut by the
    /// border were kept out of the vote, a 3 mm floor called 61 false slips of 3.0-7.4 mm, all negative.)
    pub min_correction_m: f64,
    /// Pair fruit seen in the latest frames before those missed for longer (DeepSORT's matching cascade,
    /// beyond the paper): a fruit track started by a stray box on a fruit must not take that fruit over
    /// from its own track, which then ends and is counted again.
    pub fruit_recent_first: bool,
    /// Frames a track keeps reporting its predicted box while its detections are missed (0 = never).
    pub coast_frames: u64,
    /// Coast only predicted boxes that lie inside the image (beyond the paper): odometry moves a box, but
    /// cannot tell how much of a truss crossing the image border stays visible, and the scoring ignores
    /// trusses cut by the border, so a coasted box there is never a hit.
    pub coast_inside_only: bool,
    /// Frames a truss must be matched in before it is counted and reported (1 = every tuple counts, as in
    /// the paper); once confirmed, its earlier boxes are reported too (those scoring `backfill_score`).
    pub min_hits: u32,
    /// A box from before the track's confirmation is reported (once it is confirmed) only when its
    /// detection scored at least this.
    pub backfill_score: f32,
    /// A confirmed track's boxes are reported (the tracker output that MOTA scores) only while the mean
    /// detection score of its matches is at least this (0 = always, as in the paper); the truss is counted
    /// either way. A box drawn around parts of two neighbouring trusses follows them for as long as they are
    /// in view, matched every frame, but scores lower than a box around one truss — and it often stands for
    /// the truss of the two that has no box of its own, so dropping it from the count under-counts.
    pub min_track_score: f32,
    /// A confirmed track is counted only if it ends with at least this many counted fruit, and its boxes
    /// are reported only once a view of it held that many of its own (0 = every confirmed track, as in
    /// the paper). A truss carries 4-14 fruit; a box that holds at most one of its own is a background
    /// truss seen through a gap in the near ridge (its own fruit too small or dim to detect, the near
    /// fruit around it someone else's), a box around part of a truss whose fruit a neighbour counts, or a
    /// box around a single fruit.
    pub min_truss_fruits: u32,
    /// Where a fruit's maturity comes from.
    pub ripeness_source: RipenessSource,
    /// Normalisation range of k = (R + a*) / G (seed 000 eq. 6; the seed min–max normalises over its data
    /// set, a stream cannot, so the range is fixed): see [`DEFAULT_K_RANGE`]; measure it for real data.
    pub k_range: (f64, f64),
    /// Normalised k at and above which a fruit is mature (seed 000 §2.3.3: 0.74).
    pub k_mature: f64,
    /// How fruit are counted.
    pub fruit_count: FruitCount,
    /// A fruit's predicted and detected box centres closer than this share of the fruit's size are the
    /// same fruit.
    pub fruit_match_radius: f32,
    /// A fruit must be seen in at least this many frames to count (spurious detections do not repeat).
    pub fruit_min_views: u32,
    /// Drop fruit tracks whose motion parallax puts them beyond the fruit depth gate: a background fruit
    /// whose depth pixel fell on a leaf in front still moves across the image as slowly as its true depth.
    pub parallax_gate: bool,
    /// Compensate trusses cut by the top or bottom image edge (seed 000 Fig. 8).
    pub edge_compensation: bool,
    /// Compensate trusses hidden behind a neighbour from the neighbour's fruit density (seed 000 Fig. 8).
    pub occlusion_compensation: bool,
    /// Boxes of two trusses overlapping by more than this IoU are an occlusion (seed 000's IoU filter).
    pub occlusion_min_iou: f32,
    /// A box within this many pixels of the top or bottom edge touches it.
    pub edge_touch_px: f32,
    /// Odometry that goes back by more than this between frames is an error, metres.
    pub max_backward_m: f64,
}

/// Width the seed's edge gate is given for (x in [100, 1180] at 1280 pixels).
const SEED_WIDTH_PX: f64 = 1280.0;

impl CountConfig {
    /// The edge gate's band of box-centre x, in pixels, for images `width` wide.
    #[must_use]
    pub fn edge_band_px(&self, width: u32) -> (f64, f64) {
        let scale = f64::from(width) / SEED_WIDTH_PX;
        (self.edge_min_x_px * scale, self.edge_max_x_px * scale)
    }

    /// Seed 000 §2.3 as published.
    #[must_use]
    pub fn paper() -> Self {
        Self {
            fruit_max_depth_m: 0.70,
            truss_max_depth_m: 0.70,
            edge_min_x_px: 100.0,
            edge_max_x_px: 1180.0,
            depth_window_px: 3,
            depth_consistency_m: None,
            fruit_size_ratio: None,
            nested_truss_depth: false,
            count_ties_to_smaller: false,
            min_score: 0.25,
            iou_threshold: 0.7,
            max_track_frames: 70,
            assignment: Assignment::Greedy,
            confirmed_first: false,
            odometry_correction: false,
            max_correction_m: 0.06,
            min_correction_m: 0.01,
            fruit_recent_first: false,
            coast_frames: 0,
            coast_inside_only: false,
            min_hits: 1,
            backfill_score: 0.0,
            min_track_score: 0.0,
            min_truss_fruits: 0,
            ripeness_source: RipenessSource::Detector,
            k_range: DEFAULT_K_RANGE,
            k_mature: 0.74,
            fruit_count: FruitCount::BestView,
            fruit_match_radius: 0.5,
            fruit_min_views: 2,
            parallax_gate: false,
            edge_compensation: true,
            occlusion_compensation: true,
            occlusion_min_iou: 0.1,
            edge_touch_px: 2.0,
            max_backward_m: 0.05,
        }
    }
}

/// Normalisation range of k on the simulator's fruit. Measured by `tools/calibrate_k.py` on 413 fully
/// visible fruit under the three lighting presets: immature k 0.42–0.91, mature 1.05–3.75 (1st–99th
/// percentiles), best separating k about 0.96–1.0. The range starts at the greenest fruit (0.40) and is
/// scaled so that seed 000's normalised threshold 0.74 falls at k = 0.98: `0.40 + (0.98 - 0.40) / 0.74`.
pub const DEFAULT_K_RANGE: (f64, f64) = (0.40, 1.184);

impl Default for CountConfig {
    fn default() -> Self {
        Self {
            iou_threshold: 0.5,
            assignment: Assignment::Hungarian,
            confirmed_first: true,
            min_hits: 5,
            coast_frames: 1,
            // Measured on the 60 m rows of seeds 4-6 (truss bench compare): with the bundled model's
            // detections the coasted boxes that touch the border were 250 false positives against 3 hits.
            coast_inside_only: true,
            // ByteTrack's score for starting a track (MOT17 settings); the oracle's true boxes score 0.67 or
            // more, its spurious ones 0.3-0.6. With the bundled model on the demo row (seed 7) MOTA 0.743 at
            // 0.0 and 0.771 at 0.6, every count unchanged.
            backfill_score: 0.6,
            // The bundled model draws boxes around parts of two neighbouring trusses that follow them through
            // the view, scoring 0.45-0.56 where its boxes around one truss score 0.65-0.85; the oracle's true
            // boxes score 0.67 or more. On nine tuning rows of the previous simulator (row-short, seeds 7-15, 2% odometry noise,
            // `--detector yolo`) mean MOTA 0.824 at 0.0, 0.835 at 0.55, 0.843 at 0.6, 0.846 at 0.62, 0.847 at
            // 0.65; on nine more (seeds 16-24) 0.784 at 0.0 and 0.801 at 0.6; counts unchanged (docs/detect.md).
            min_track_score: 0.6,
            // On eight tuning rows (row-short, seeds 7-9 and 11-15, bundled model, plain NMS), 16 of the 17
            // counted tracks that matched no true truss ended with no fruit, against 3 of 186 that did
            // match one; the summed truss count error fell from 14 to 7 at 1. Once fruit stopped being
            // counted twice, spurious tracks kept one: on the 60 m tuning rows 1-3 (bundled model) every
            // counted track with a single fruit (4 / 1 / 1) matched no true truss or duplicated one, and
            // the summed truss count error fell from 9 at 1 to 2 at 2; the short rows did not change
            // (docs/benchmarks.md).
            min_truss_fruits: 2,
            // Counting each fruit once over all views already recovers fruit hidden in single views; the
            // paper's compensation on top over-counts (tools/ablate.sh).
            edge_compensation: false,
            occlusion_compensation: false,
            fruit_count: FruitCount::Distinct3d,
            // A fruit track seen in only a few frames is mostly a duplicate of a longer one (its box
            // jumped while a leaf crossed it, a new track took the views, the old one took them back) or
            // a spurious box; on the demo row (oracle, 3 views) 214 of the 222 counted fruit that alone matched
            // a true fruit had 12 views or more. On eight tuning rows (row-short, seeds 7-9 and 11-15, no two
            // trusses sharing space), summed |counted - true| over the rows at 3 / 4 / 5 / 6 / 8 views: oracle
            // mature 44 / 25 / 24 / 26 / 29 of 496, immature 131 / 74 / 51 / 42 / 60 of 1343 (net +125 / +52 /
            // +15 / -14 / -44); bundled model (decoded with the since-removed confident truss NMS) mature
            // 63 / 33 / 23 / 28 / 34, immature 164 / 86 / 50 / 48 / 66. These net figures are confounded: the
            // fruit of trusses a 6 m row misses at its ends offset fruit counted twice (docs/benchmarks.md).
            // Once the cascade, the slip correction and the centre depth stopped most doubles, the 60 m row
            // of seed 1 (oracle; before the border rule and min_truss_fruits 2) counted mature / immature
            // 701 / 1640 at 3 views, 662 / 1536 at 4 and 647 / 1491 at 5, of 628 / 1462.
            fruit_min_views: 5,
            parallax_gate: true,
            depth_consistency_m: Some(0.03),
            fruit_size_ratio: Some((0.14, 0.5)),
            // Off since the simulator stopped hanging trusses inside one another: a box that owns no fruit
            // is now mostly a background truss seen through the near ridge, or part of a truss. On the
            // eight tuning rows (min_truss_fruits 1) the bundled model's MOTA rose on seed 13 from 0.952 to
            // 0.985 and the oracle's (miss 5%, fp 3%) on seed 11 from 0.975 to 0.992, no row fell by more
            // than 0.002 and the summed truss count error went from 7 to 6.
            nested_truss_depth: false,
            // The previous simulator's 60 m rows 4-6, oracle detector: per-truss fruit R² -3.76 / -3.44 / -3.10 at false,
            // -0.22 / -0.73 / -0.87 at true (the bundled model: -5.68 / -5.34 / -5.15 and -4.35 / -4.30 /
            // -4.20), MOTA and truss counts unchanged (docs/benchmarks.md).
            count_ties_to_smaller: true,
            // The 60 m row of seed 1 (oracle, miss 5%, fp 3%; 2% odometry noise, 9 slips): mature / immature
            // counted 647 / 1491 of 628 / 1462 with both, 670 / 1537 without the cascade, 650 / 1502 without
            // the correction, and 688 / 1563 before either and the centre depth. Seeds 2 and 3 went from
            // 557 / 1627 and 649 / 1499 to 531 / 1567 and 622 / 1449, of 537 / 1578 and 628 / 1458
            // (docs/benchmarks.md).
            odometry_correction: true,
            fruit_recent_first: true,
            ..Self::paper()
        }
    }
}
