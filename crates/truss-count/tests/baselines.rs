//! The baselines on hand-made inputs whose truth is known exactly: a uniform synthetic row (trusses at a
//! fixed spacing, each with the same fruit) that every method must count, and a box whose score drops for a
//! few frames, which ByteTrack follows and SORT loses.

#![allow(clippy::unwrap_used, clippy::panic)]

use truss_core::{BBox, Camera, Class, DepthImage, Detection, Frame, Intrinsics, Odometry, RgbImage};
use truss_count::baselines::{
    BoxTracker, ByteTrackConfig, ByteTrackCounter, ByteTracker, DeepSortConfig, DeepSortCounter,
    DensityConfig, DensityCounter, ScoredBox, SortConfig, SortCounter, SortTracker, TrackerStep,
};
use truss_count::{CountConfig, CountError, CountSummary, Counter, Method, TrussCounter, TrussRecord};

const W: u32 = 1280;
const H: u32 = 720;
const FX: f64 = 823.88;
/// 2 cm per frame (seed 000: 0.1 m/s at 5 frames/s).
const STEP_M: f64 = 0.02;
/// Depth of the ridge, metres.
const DEPTH_M: f64 = 0.45;
/// Truss spacing along the row, metres (458 px at 0.45 m: boxes never overlap).
const SPACING_M: f64 = 0.25;
/// Robot travel, metres.
const TRAVEL_M: f64 = 8.0;

fn camera() -> Camera {
    Camera::pinhole(Intrinsics::centered(W, H, FX, FX))
}

/// Track-frame x of every truss of the row (well beyond both ends of the travel).
fn trusses() -> Vec<f64> {
    (0..49).map(|k| -2.0 + SPACING_M * f64::from(k)).collect()
}

fn u_of(x_m: f64, s: f64) -> f32 {
    (FX * (x_m - s) / DEPTH_M + f64::from(W) / 2.0) as f32
}

/// The trusses whose centre passes through seed 000's edge band (x in [100, 1180]) during the travel:
/// what the evaluation counts as the truth.
fn true_trusses() -> usize {
    trusses()
        .into_iter()
        .filter(|&x| {
            let (lo, hi) = (u_of(x, TRAVEL_M), u_of(x, 0.0));
            hi >= 100.0 && lo <= 1180.0
        })
        .count()
}

/// Frame `i`: each truss a 150x200 box with two mature and one immature fruit inside, all at 0.45 m.
fn frame(i: u64, depth: &DepthImage) -> (Frame, Vec<Detection>) {
    let s = i as f64 * STEP_M;
    let mut dets = Vec::new();
    for x in trusses() {
        let u = u_of(x, s);
        let b = BBox::from_cxcywh(u, 360.0, 150.0, 200.0);
        if b.clipped(W, H).is_none() {
            continue;
        }
        dets.push(Detection {
            class: Class::Truss,
            score: 0.9,
            bbox: b,
        });
        for (k, class) in [Class::FruitMature, Class::FruitMature, Class::FruitImmature]
            .into_iter()
            .enumerate()
        {
            let fb = BBox::from_cxcywh(u - 40.0 + 40.0 * k as f32, 360.0, 40.0, 40.0);
            if fb.clipped(W, H).is_some() {
                dets.push(Detection {
                    class,
                    score: 0.9,
                    bbox: fb,
                });
            }
        }
    }
    let f = Frame {
        index: i,
        timestamp_s: i as f64 * 0.2,
        rgb: RgbImage::black(W, H),
        depth: Some(depth.clone()),
        odometry: Some(Odometry {
            x_m: s,
            ..Odometry::default()
        }),
    };
    (f, dets)
}

fn run<C: Counter>(mut counter: C) -> (Vec<TrussRecord>, CountSummary) {
    let depth = DepthImage::new(W, H, vec![(DEPTH_M * 1000.0) as u16; (W * H) as usize], 0.001).unwrap();
    let mut records = Vec::new();
    let frames = (TRAVEL_M / STEP_M).round() as u64 + 1;
    for i in 0..frames {
        let (f, d) = frame(i, &depth);
        counter.push(&f, &d).unwrap();
        counter.drain_final(&mut records);
    }
    let s = counter.finish(&mut records);
    (records, s)
}

#[test]
fn every_tracker_counts_the_uniform_row_with_its_best_view() {
    let truth = true_trusses();
    assert_eq!(truth, 35, "the scene itself changed");
    let c = CountConfig::default;
    let results = [
        (
            "sort",
            run(SortCounter::sort(SortConfig::default(), c(), &camera())),
        ),
        (
            "bytetrack",
            run(ByteTrackCounter::bytetrack(
                ByteTrackConfig::default(),
                c(),
                &camera(),
            )),
        ),
        (
            "deepsort",
            run(DeepSortCounter::deepsort(
                DeepSortConfig::default(),
                c(),
                &camera(),
            )),
        ),
    ];
    for (name, (records, summary)) in results {
        // Trusses at the ends of the travel pass through the band in too few frames to be confirmed.
        let n = records.len();
        assert!(n <= truth && n + 2 >= truth, "{name}: {n} trusses, truth {truth}");
        assert_eq!(summary.trusses as usize, n, "{name}");
        for r in &records {
            assert_eq!((r.mature, r.immature), (2, 1), "{name}: truss {}", r.id);
        }
        // One track per truss in the band: none split in two, none merged (tuples exist only there).
        assert_eq!(
            n + summary.unconfirmed_tracks as usize,
            truth,
            "{name}: tracks != trusses"
        );
    }
}

#[test]
fn the_registry_builds_each_method_as_its_constructor_does() {
    let (default, cam) = (CountConfig::default, camera());
    let direct: [(Method, Box<dyn Counter>); 6] = [
        (Method::Truss, Box::new(TrussCounter::new(default(), &cam))),
        (
            Method::TrussPaper,
            Box::new(TrussCounter::new(CountConfig::paper(), &cam)),
        ),
        (
            Method::Sort,
            Box::new(SortCounter::sort(SortConfig::default(), default(), &cam)),
        ),
        (
            Method::DeepSort,
            Box::new(DeepSortCounter::deepsort(
                DeepSortConfig::default(),
                default(),
                &cam,
            )),
        ),
        (
            Method::ByteTrack,
            Box::new(ByteTrackCounter::bytetrack(
                ByteTrackConfig::default(),
                default(),
                &cam,
            )),
        ),
        (
            Method::Density,
            Box::new(DensityCounter::new(DensityConfig::default(), default(), &cam)),
        ),
    ];
    for (method, counter) in direct {
        let from_registry = run(method.counter(&method.settings(), &cam));
        assert_eq!(from_registry, run(counter), "{method}");
        assert!(from_registry.1.trusses > 0, "{method} counted nothing");
    }
}

#[test]
fn density_estimate_of_a_uniform_row_is_the_true_count() {
    let counter = DensityCounter::new(DensityConfig::default(), CountConfig::default(), &camera());
    // Eq. 10: 1280 px x 0.5 m / 823.88.
    assert!((counter.sample_interval_m() - 0.7768).abs() < 1e-3);
    let (records, s) = run(counter);
    assert!(records.is_empty());
    let truth = true_trusses() as f64;
    let tolerance = 0.08 * truth;
    assert!(
        (s.trusses as f64 - truth).abs() <= tolerance,
        "{} vs {truth}",
        s.trusses
    );
    assert!(
        (s.mature as f64 - 2.0 * truth).abs() <= 2.0 * tolerance,
        "{}",
        s.mature
    );
    assert!((s.immature as f64 - truth).abs() <= tolerance, "{}", s.immature);
}

#[test]
fn density_needs_odometry() {
    let mut counter = DensityCounter::new(DensityConfig::default(), CountConfig::default(), &camera());
    let depth = DepthImage::new(W, H, vec![450; (W * H) as usize], 0.001).unwrap();
    let (mut f, d) = frame(0, &depth);
    f.odometry = None;
    assert_eq!(counter.push(&f, &d), Err(CountError::NoOdometry { frame: 0 }));
}

/// One box moving 12 px per frame, scored 0.9 except 0.3 in frames 10–12 (a leaf over the truss).
fn fading_box(frame: u32) -> ScoredBox {
    let x = 200.0 + 12.0 * frame as f32;
    ScoredBox {
        bbox: BBox::new(x, 200.0, x + 160.0, 400.0),
        score: if (10..13).contains(&frame) { 0.3 } else { 0.9 },
    }
}

/// Ids reported per frame by a tracker fed the fading box, keeping only boxes scoring at least
/// `min_score` (a detector threshold).
fn ids<T: BoxTracker>(mut t: T, min_score: f32) -> Vec<Vec<u64>> {
    let rgb = RgbImage::black(1, 1);
    let mut step = TrackerStep::default();
    (0..25)
        .map(|f| {
            step.clear();
            let b: Vec<ScoredBox> = [fading_box(f)]
                .into_iter()
                .filter(|b| b.score >= min_score)
                .collect();
            t.step(&rgb, &b, &mut step);
            step.reported.iter().map(|r| r.0).collect()
        })
        .collect()
}

#[test]
fn bytetrack_follows_a_truss_through_low_scores_that_sort_loses() {
    // ByteTrack sees every box; its second stage takes the low-score ones.
    let bt = ids(ByteTracker::new(ByteTrackConfig::default()), 0.0);
    assert!(bt.iter().all(|f| f.len() == 1), "{bt:?}");
    assert!(bt.iter().all(|f| f[0] == bt[0][0]), "{bt:?}");
    // SORT behind a detector threshold of ByteTrack's high score loses it for three frames, forgets it
    // after `max_age` = 1, and starts a new track that needs `min_hits` again.
    let sort = ids(SortTracker::new(SortConfig::default()), 0.5);
    assert!((10..13).all(|f| sort[f as usize].is_empty()), "{sort:?}");
    let before = sort[9][0];
    let after = sort.iter().skip(13).flatten().next().copied().unwrap();
    assert_ne!(before, after, "{sort:?}");
    // ...and the new track is not reported until it has three consecutive matches beyond its first.
    assert!(
        sort[13].is_empty() && sort[15].is_empty() && sort[16] == vec![after],
        "{sort:?}"
    );
}
