//! The counter on hand-made frames whose truth is known exactly: a truss moving across a static depth
//! scene as the robot drives, a background truss behind the depth gate, and bad inputs.

#![allow(clippy::unwrap_used, clippy::panic)]

use truss_core::{BBox, Camera, Class, DepthImage, Detection, Frame, Intrinsics, Odometry, RgbImage};
use truss_count::{CountConfig, CountError, Counter, FruitCount, TrussCounter, TrussRecord};

const W: u32 = 1280;
const H: u32 = 720;
const FX: f64 = 823.88;
/// 2 cm per frame (seed 000: 0.1 m/s at 5 frames/s).
const STEP_M: f64 = 0.02;

fn camera() -> Camera {
    Camera::pinhole(Intrinsics::centered(W, H, FX, FX))
}

/// A scene object at a fixed track-frame x, seen at `depth_m`, with a box of `size` pixels around
/// vertical centre `v`.
#[derive(Clone, Copy)]
struct Thing {
    class: Class,
    x_m: f64,
    v: f32,
    size: (f32, f32),
    depth_m: f64,
}

impl Thing {
    fn bbox_at(&self, s: f64) -> BBox {
        let k = camera().intrinsics;
        let u = (FX * (self.x_m - s) / self.depth_m + k.cx) as f32;
        BBox::from_cxcywh(u, self.v, self.size.0, self.size.1)
    }
}

/// A near truss of 2 mature and 3 immature fruit, and a background truss of 4 fruit at 1.2 m below it.
fn scene() -> Vec<Thing> {
    let truss = |x_m, v, depth_m, size| Thing {
        class: Class::Truss,
        x_m,
        v,
        size,
        depth_m,
    };
    let fruit = |class, x_m: f64, v: f32, depth_m| Thing {
        class,
        x_m,
        v,
        size: (60.0, 60.0),
        depth_m,
    };
    let mut s = vec![truss(0.8, 360.0, 0.45, (260.0, 300.0))];
    for (i, class) in [
        Class::FruitMature,
        Class::FruitMature,
        Class::FruitImmature,
        Class::FruitImmature,
        Class::FruitImmature,
    ]
    .into_iter()
    .enumerate()
    {
        let (dx, dv) = (
            [-0.03, 0.03, -0.03, 0.03, 0.0][i],
            [-90.0, -90.0, 0.0, 0.0, 90.0][i],
        );
        s.push(fruit(class, 0.8 + dx, 360.0 + dv, 0.45));
    }
    // Below the near truss in the image, so that it is never hidden behind it.
    s.push(truss(1.2, 600.0, 1.2, (100.0, 120.0)));
    for (dx, dv) in [(-0.02, -30.0), (0.02, -30.0), (-0.02, 30.0), (0.02, 30.0)] {
        s.push(fruit(Class::FruitImmature, 1.2 + dx, 600.0 + dv, 1.2));
    }
    s
}

/// The frame at robot position `s`: depth 0.45 m inside near boxes, 1.2 m elsewhere.
fn frame(index: u64, s: f64, things: &[Thing]) -> (Frame, Vec<Detection>) {
    let mut depth = vec![1200u16; (W * H) as usize];
    let mut dets = Vec::new();
    for t in things {
        let b = t.bbox_at(s);
        if b.clipped(W, H).is_none() {
            continue;
        }
        dets.push(Detection {
            class: t.class,
            score: 0.9,
            bbox: b,
        });
        if t.depth_m < 1.0 && t.class.is_fruit() {
            let c = b.clipped(W, H).unwrap();
            for y in (c.y1.ceil() as u32)..(c.y2.floor() as u32) {
                for x in (c.x1.ceil() as u32)..(c.x2.floor() as u32) {
                    depth[(y * W + x) as usize] = (t.depth_m * 1000.0) as u16;
                }
            }
        }
    }
    let frame = Frame {
        index,
        timestamp_s: index as f64 * 0.2,
        rgb: RgbImage::black(W, H),
        depth: Some(DepthImage::new(W, H, depth, 0.001).unwrap()),
        odometry: Some(Odometry {
            x_m: s,
            ..Odometry::default()
        }),
    };
    (frame, dets)
}

fn run(
    config: CountConfig,
    frames: u64,
    odometry_scale: f64,
) -> (Vec<TrussRecord>, truss_count::CountSummary) {
    run_edited(config, frames, |i, f, _| {
        f.odometry = Some(Odometry {
            x_m: i as f64 * STEP_M * odometry_scale,
            ..Odometry::default()
        });
    })
}

/// Counts the frames `make(index)` gives, for each index of `frames` (a gap is a dropped frame).
fn count_frames(
    config: CountConfig,
    frames: impl IntoIterator<Item = u64>,
    make: impl Fn(u64) -> (Frame, Vec<Detection>),
) -> (Vec<TrussRecord>, truss_count::CountSummary) {
    let mut counter = TrussCounter::new(config, &camera());
    let (mut records, mut reported) = (Vec::new(), std::collections::BTreeSet::new());
    for i in frames {
        let (f, d) = make(i);
        counter.push(&f, &d).unwrap();
        reported.extend(counter.frame_tracks().iter().map(|b| b.id));
        counter.drain_final(&mut records);
    }
    let summary = counter.finish(&mut records);
    reported.extend(counter.frame_tracks().iter().map(|b| b.id));
    // The tracker's output is the counted trusses' boxes: no box of a track that did not count.
    let counted: std::collections::BTreeSet<u64> = records.iter().map(|r| r.id).collect();
    assert!(
        reported.is_subset(&counted),
        "boxes reported for tracks {:?} that were not counted",
        reported.difference(&counted).collect::<Vec<_>>()
    );
    (records, summary)
}

/// Runs the scene for `frames` frames, `edit` changing each frame and its detections before they are
/// counted.
fn run_edited(
    config: CountConfig,
    frames: u64,
    edit: impl Fn(u64, &mut Frame, &mut Vec<Detection>),
) -> (Vec<TrussRecord>, truss_count::CountSummary) {
    let things = scene();
    count_frames(config, 0..frames, |i| {
        let (mut f, mut d) = frame(i, i as f64 * STEP_M, &things);
        edit(i, &mut f, &mut d);
        (f, d)
    })
}

#[test]
fn one_near_truss_is_counted_once_with_its_fruit() {
    for (name, config) in [
        ("paper", CountConfig::paper()),
        ("default", CountConfig::default()),
    ] {
        let (records, summary) = run(config, 120, 1.0);
        assert_eq!(summary.trusses, 1, "{name}: {records:?}");
        assert_eq!((summary.mature, summary.immature), (2, 3), "{name}: {records:?}");
        let r = &records[0];
        // The retained tuple: eq. 2's camera coordinates at D = 0.45 m, S from odometry.
        let t = &r.tuple;
        assert!((t.depth_m - 0.45).abs() < 1e-3, "{name}: D = {}", t.depth_m);
        assert!((t.x_m - t.depth_m * (t.x_px - 639.5) / FX).abs() < 1e-9);
        assert!((t.w_m - t.w_px * t.depth_m / FX).abs() < 1e-9);
        assert!((t.odometry_m - t.frame as f64 * STEP_M).abs() < 1e-9);
        // The background truss (D = 1.2 m) was seen and rejected every frame it was in view.
        assert!(
            summary.stats.trusses_beyond_gate > 10,
            "{name}: {:?}",
            summary.stats
        );
    }
}

#[test]
fn wrong_odometry_breaks_the_papers_tracks() {
    // Odometry reading 2.8 times the travel predicts boxes 66 px too far per frame: IoU (0.6) falls under the
    // paper's 0.7 and its tracker starts new tracks; truss's 0.5 still follows the truss.
    let (_, paper) = run(CountConfig::paper(), 120, 2.8);
    let (_, ours) = run(
        CountConfig {
            fruit_count: FruitCount::BestView,
            ..CountConfig::default()
        },
        120,
        2.8,
    );
    assert!(paper.trusses > 1, "paper counted {}", paper.trusses);
    assert_eq!(ours.trusses, 1);
}

/// A wheel slip: from frame 40 the odometry reads 3 cm short. Predictions land 55 px off at 0.45 m, beyond
/// the fruit matching radius (30 px for 60 px boxes), while the truss box (260 px) still overlaps its
/// prediction.
const SLIP_M: f64 = 0.03;

/// The odometry of frame `i` with the slip.
fn slipped_odometry(i: u64) -> Option<Odometry> {
    Some(Odometry {
        x_m: i as f64 * STEP_M - if i >= 40 { SLIP_M } else { 0.0 },
        ..Odometry::default()
    })
}

/// The scene counted right despite the slip, and the slip found within 3 mm.
fn assert_slip_corrected(summary: &truss_count::CountSummary) {
    assert_eq!(summary.trusses, 1);
    assert_eq!((summary.mature, summary.immature), (2, 3));
    assert!(
        (summary.odometry_correction_m - SLIP_M).abs() < 0.003,
        "corrected {} m",
        summary.odometry_correction_m
    );
}

#[test]
fn a_wheel_slip_is_corrected_from_the_fruit_and_no_fruit_counts_twice() {
    let slip = |i: u64, f: &mut Frame, _: &mut Vec<Detection>| f.odometry = slipped_odometry(i);
    let (_, corrected) = run_edited(CountConfig::default(), 120, slip);
    assert_slip_corrected(&corrected);
    let uncorrected = CountConfig {
        odometry_correction: false,
        ..CountConfig::default()
    };
    let (_, broken) = run_edited(uncorrected, 120, slip);
    assert_eq!(broken.trusses, 1);
    assert_eq!(
        (broken.mature, broken.immature),
        (4, 6),
        "each fruit counted before and after the slip"
    );
    // A steady odometry is never corrected.
    let (_, steady) = run(CountConfig::default(), 120, 1.0);
    assert!(steady.odometry_correction_m.abs() < 1e-12);
}

#[test]
fn a_wheel_slip_across_dropped_frames_is_corrected() {
    // Frames 39 and 40 never arrive: the slip shows between frames 38 and 41, the two frames pushed
    // either side of the gap, and must be voted there.
    let things = scene();
    let pushed = (0..120).filter(|i| !(39..=40).contains(i));
    let (_, summary) = count_frames(CountConfig::default(), pushed, |i| {
        let (mut f, d) = frame(i, i as f64 * STEP_M, &things);
        f.odometry = slipped_odometry(i);
        (f, d)
    });
    assert_slip_corrected(&summary);
}

#[test]
fn a_stray_box_on_a_fruit_does_not_take_it_from_its_own_track() {
    // The first fruit's box jitters ±6 px frame to frame; at frame 30 a stray second box sits on the fruit
    // unjittered. The fruit's track takes the closer box (the stray one) and the jittered box starts a
    // second track that is seen once, so its prediction, two frames later, lies on the fruit's next box:
    // it must not win the fruit from the track that saw it a frame ago, or the two tracks share the
    // fruit's views and both count.
    let jitter = |i: u64, _: &mut Frame, d: &mut Vec<Detection>| {
        let Some(first) = d.iter().position(|d| d.class.is_fruit()) else {
            return;
        };
        let exact = d[first].bbox;
        let dx = if i.is_multiple_of(2) { 6.0 } else { -6.0 };
        d[first].bbox = BBox::new(exact.x1 + dx, exact.y1, exact.x2 + dx, exact.y2);
        if i == 30 {
            d.push(Detection {
                bbox: exact,
                ..d[first]
            });
        }
    };
    let (_, recent_first) = run_edited(CountConfig::default(), 120, jitter);
    assert_eq!((recent_first.mature, recent_first.immature), (2, 3));
    let by_closeness = CountConfig {
        fruit_recent_first: false,
        ..CountConfig::default()
    };
    let (_, shared) = run_edited(by_closeness, 120, jitter);
    assert_eq!(
        shared.mature + shared.immature,
        6,
        "the first fruit counted twice"
    );
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let things = scene();
    let mut c = TrussCounter::new(CountConfig::default(), &camera());
    let (mut f, d) = frame(0, 0.0, &things);
    f.odometry = None;
    assert_eq!(c.push(&f, &d), Err(CountError::NoOdometry { frame: 0 }));

    let (f, d) = frame(1, 0.5, &things);
    c.push(&f, &d).unwrap();
    let (f, d) = frame(2, 0.3, &things);
    assert!(matches!(
        c.push(&f, &d),
        Err(CountError::OdometryBackwards { frame: 2, .. })
    ));
    let (f, d) = frame(1, 0.6, &things);
    assert!(matches!(
        c.push(&f, &d),
        Err(CountError::FrameOrder {
            frame: 1,
            previous: 1
        })
    ));

    let small = Frame {
        rgb: RgbImage::black(64, 48),
        depth: None,
        ..frame(5, 0.6, &things).0
    };
    assert!(matches!(
        c.push(&small, &[]),
        Err(CountError::FrameSize { width: 64, .. })
    ));

    // A frame without depth: its fruit are skipped and counted, nothing panics.
    let (mut f, d) = frame(6, 0.62, &things);
    f.depth = None;
    c.push(&f, &d).unwrap();
    let summary = c.finish(&mut Vec::new());
    assert_eq!(summary.frames_without_depth, 1);
    assert!(summary.stats.fruits_without_depth >= 5);
    // Empty frames are fine.
    let mut c = TrussCounter::new(CountConfig::paper(), &camera());
    let (f, _) = frame(0, 0.0, &[]);
    c.push(&f, &[]).unwrap();
    assert_eq!(c.finish(&mut Vec::new()).trusses, 0);
}

/// Which detections of a frame are visible: (frame, index of the scene object).
type Visible<'a> = dyn Fn(u64, usize) -> bool + 'a;

/// Runs `things` for `frames` frames, keeping only the detections `keep(frame, index in things)` allows.
fn run_filtered(
    config: CountConfig,
    things: &[Thing],
    frames: u64,
    keep: impl Fn(u64, usize) -> bool,
) -> (Vec<TrussRecord>, truss_count::CountSummary) {
    count_frames(config, 0..frames, |i| {
        let visible: Vec<Thing> = things
            .iter()
            .enumerate()
            .filter(|&(j, _)| keep(i, j))
            .map(|(_, t)| *t)
            .collect();
        frame(i, i as f64 * STEP_M, &visible)
    })
}

#[test]
fn counted_fruit_sit_where_they_are() {
    let things = scene();
    let (records, _) = run(CountConfig::default(), 120, 1.0);
    let fruits = &records[0].fruits;
    assert_eq!(fruits.len(), 5);
    for f in fruits {
        // Each counted fruit is one of the scene's near fruit, at its track-frame position and depth.
        let truth = things
            .iter()
            .filter(|t| t.class.is_fruit() && t.depth_m < 1.0)
            .map(|t| {
                let y = (f64::from(t.v) - camera().intrinsics.cy) * t.depth_m / FX;
                ((f.x_m - t.x_m).hypot(f.y_m - y), t)
            })
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .unwrap();
        assert!(truth.0 < 0.002, "fruit {f:?} is {} m from the nearest", truth.0);
        assert!((f.z_m - truth.1.depth_m).abs() < 0.002);
        assert_eq!(f.mature, truth.1.class == Class::FruitMature);
        assert!(f.views >= 3 && f.truss_id == records[0].id);
    }
}

#[test]
fn a_truss_nested_in_a_larger_one_keeps_its_track() {
    // A small truss whose box lies inside a large truss's box: its fruit are inside both, and the larger
    // takes them; with the switch the small one still has a depth from them.
    let mut things = scene();
    things.push(Thing {
        class: Class::Truss,
        x_m: 0.8,
        v: 330.0,
        size: (150.0, 180.0),
        depth_m: 0.45,
    });
    // It owns none of the fruit (each lies more inside the large box), so it is kept only with the
    // switch and counted only without a minimum of fruit.
    let on = CountConfig {
        nested_truss_depth: true,
        min_truss_fruits: 0,
        ..CountConfig::default()
    };
    let (_, summary) = run_filtered(on, &things, 120, |_, _| true);
    assert_eq!(summary.trusses, 2, "{summary:?}");
    assert_eq!(summary.mature + summary.immature, 5, "each fruit counted once");
    let (_, summary) = run_filtered(CountConfig::default(), &things, 120, |_, _| true);
    assert_eq!(
        summary.trusses, 1,
        "without the switch (the default) the nested truss is dropped"
    );
    assert_eq!(summary.mature + summary.immature, 5, "and its fruit count once");
}

#[test]
fn fruit_of_a_box_that_is_never_counted_go_to_the_truss_around_it() {
    // The two mature fruit (scene indices 1 and 2) are seen in frames 38-42 only; in 39-42 a spurious
    // small truss box (4 matches, never confirmed) also holds them, and takes them as the smaller of two
    // boxes covering them alike. When it is dropped they belong to the near truss, which held them in
    // frame 38.
    let mut things = scene();
    things.push(Thing {
        class: Class::Truss,
        x_m: 0.8,
        v: 270.0,
        size: (190.0, 90.0),
        depth_m: 0.45,
    });
    let spurious = things.len() - 1;
    let keep = |f: u64, j: usize| match j {
        1 | 2 => (38..43).contains(&f),
        j if j == spurious => (39..43).contains(&f),
        _ => true,
    };
    // The spurious box owns no fruit for its depth: it is tracked only with `nested_truss_depth`.
    let nested = CountConfig {
        nested_truss_depth: true,
        ..CountConfig::default()
    };
    let (records, summary) = run_filtered(nested.clone(), &things, 120, keep);
    assert_eq!(summary.trusses, 1, "{records:?}");
    assert!(summary.unconfirmed_tracks >= 1, "{summary:?}");
    assert_eq!((summary.mature, summary.immature), (2, 3), "{records:?}");
    // The run ends at frame 45, with both tracks still live: the same at the end of the run.
    let (records, summary) = run_filtered(nested, &things, 45, keep);
    assert_eq!(summary.trusses, 1, "{records:?}");
    assert_eq!((summary.mature, summary.immature), (2, 3), "{records:?}");
}

#[test]
fn a_truss_box_that_ends_with_fewer_than_two_counted_fruit_is_not_counted() {
    // A spurious truss box in frames 30-35, just left of the near truss, holding a fruit in frames 30-32
    // and another in 33-35: matched six times (confirmed), but each fruit is seen three times, fewer
    // than the five views a fruit needs to count.
    let mut things = scene();
    let extra = things.len();
    things.push(Thing {
        class: Class::Truss,
        x_m: 0.64,
        v: 360.0,
        size: (200.0, 200.0),
        depth_m: 0.45,
    });
    for x_m in [0.62, 0.66] {
        things.push(Thing {
            class: Class::FruitImmature,
            x_m,
            v: 360.0,
            size: (60.0, 60.0),
            depth_m: 0.45,
        });
    }
    let keep = |f: u64, j: usize| match j {
        j if j == extra => (30..36).contains(&f),
        j if j == extra + 1 => (30..33).contains(&f),
        j if j == extra + 2 => (33..36).contains(&f),
        _ => true,
    };
    // The same box holding its first fruit in all six frames: one counted fruit, still under the default
    // two, and counted with its fruit at a minimum of one.
    let one_fruit = |f: u64, j: usize| {
        if j == extra + 1 {
            (30..36).contains(&f)
        } else {
            keep(f, j)
        }
    };
    // Its first fruit in frames 30-33, the second in 32-35: the views of frames 32 and 33 held two, so
    // the box was trusted and reported while tracked, but neither fruit has the five views to count, and
    // neither do its boxes.
    let two_briefly = |f: u64, j: usize| match j {
        j if j == extra + 1 => (30..34).contains(&f),
        j if j == extra + 2 => (32..36).contains(&f),
        _ => keep(f, j),
    };
    // (minimum, which detections are visible, trusses, fruitless tracks, (mature, immature)).
    let cases = [
        (2, &keep as &Visible<'_>, 1, 1, (2, 3)),
        (2, &two_briefly, 1, 1, (2, 3)),
        (0, &keep, 2, 0, (2, 3)),
        (2, &one_fruit, 1, 1, (2, 3)),
        (1, &one_fruit, 2, 0, (2, 4)),
    ];
    for (minimum, visible, trusses, fruitless, fruit) in cases {
        let config = CountConfig {
            min_truss_fruits: minimum,
            ..CountConfig::default()
        };
        let (records, summary) = run_filtered(config, &things, 120, visible);
        let name = format!("min_truss_fruits {minimum}");
        assert_eq!(summary.trusses, trusses, "{name}: {records:?}");
        assert_eq!(summary.fruitless_tracks, fruitless, "{name}: {summary:?}");
        assert_eq!((summary.mature, summary.immature), fruit, "{name}: {records:?}");
    }
}

#[test]
fn a_duplicate_box_does_not_take_over_a_confirmed_truss() {
    // Frames 40-44: a second box 20 px off the near truss's; in frames 41-44 it is the only one.
    let mut things = scene();
    let mut dup = things[0];
    dup.x_m += 20.0 * dup.depth_m / FX;
    things.push(dup);
    let dup_index = things.len() - 1;
    let keep = |f: u64, j: usize| {
        if j == dup_index {
            (40..45).contains(&f)
        } else {
            j != 0 || !(41..45).contains(&f)
        }
    };
    // Both boxes cover the fruit alike, so the duplicate owns none for its depth: with
    // `nested_truss_depth` it still takes one and is tracked, and counted without a minimum of fruit,
    // which is where the cascade matters.
    let nested = CountConfig {
        nested_truss_depth: true,
        min_truss_fruits: 0,
        ..CountConfig::default()
    };
    let (_, cascade) = run_filtered(nested.clone(), &things, 120, keep);
    assert_eq!(cascade.trusses, 1, "the confirmed truss keeps the detections");
    let no_cascade = CountConfig {
        confirmed_first: false,
        ..nested
    };
    let (_, plain) = run_filtered(no_cascade, &things, 120, keep);
    assert_eq!(plain.trusses, 2, "without the cascade the duplicate is confirmed");
}

/// The frames of the reported boxes that `pick` selects, over 70 frames of the scene, with `edit` applied
/// to each frame's detections, and the run's summary.
fn reported_frames(
    config: CountConfig,
    edit: impl Fn(u64, &mut Vec<Detection>),
    pick: impl Fn(&truss_count::TrackBox) -> bool,
) -> (Vec<u64>, truss_count::CountSummary) {
    let things = scene();
    let mut counter = TrussCounter::new(config, &camera());
    let mut frames = Vec::new();
    for i in 0..70 {
        let (f, mut d) = frame(i, i as f64 * STEP_M, &things);
        edit(i, &mut d);
        counter.push(&f, &d).unwrap();
        frames.extend(counter.frame_tracks().iter().filter(|b| pick(b)).map(|b| b.frame));
    }
    let summary = counter.finish(&mut Vec::new());
    frames.extend(counter.frame_tracks().iter().filter(|b| pick(b)).map(|b| b.frame));
    frames.sort_unstable();
    (frames, summary)
}

#[test]
fn a_missed_truss_coasts_only_while_its_predicted_box_is_inside_the_image() {
    // The near truss moves 36.6 px left per frame; its detection is missed in frame 40 (box well inside
    // the image) and in frame 54 (predicted box x1 about -3 px: across the left border, centre 127 px
    // still in the edge gate's band).
    let coasted = |config: CountConfig| {
        let miss = |i: u64, d: &mut Vec<Detection>| {
            if i == 40 || i == 54 {
                // The near truss's box is 300 px tall, the background truss's 120.
                d.retain(|d| d.class != Class::Truss || d.bbox.height() < 200.0);
            }
        };
        reported_frames(config, miss, |b| b.predicted).0
    };
    assert_eq!(coasted(CountConfig::default()), vec![40]);
    let anywhere = CountConfig {
        coast_inside_only: false,
        ..CountConfig::default()
    };
    assert_eq!(coasted(anywhere), vec![40, 54]);
}

#[test]
fn boxes_from_before_confirmation_are_reported_only_when_they_scored_high() {
    // The near truss's first detections score 0.5; once confirmed, its earlier boxes are reported only
    // with the backfill score lowered below that.
    let reported = |config: CountConfig| {
        let low = |i: u64, d: &mut Vec<Detection>| {
            for d in d.iter_mut().filter(|d| d.class == Class::Truss && i < 30) {
                d.score = 0.5;
            }
        };
        reported_frames(config, low, |b| b.bbox.height() > 200.0).0 // the near truss's boxes
    };
    // Any mean score confirms, so that confirmation waits for the matches alone.
    let any_score = CountConfig {
        min_track_score: 0.0,
        ..CountConfig::default()
    };
    let strict = reported(any_score.clone());
    let all = reported(CountConfig {
        backfill_score: 0.0,
        ..any_score
    });
    // The truss enters the edge gate's band at frame 26 and is confirmed at its fifth match.
    assert_eq!(all.first(), Some(&26), "{all:?}");
    assert_eq!(strict.first(), Some(&30), "{strict:?}");
    assert_eq!(all.len() - strict.len(), 4);
}

#[test]
fn a_track_whose_boxes_score_low_on_average_is_counted_but_not_reported() {
    let near = |b: &truss_count::TrackBox| b.bbox.height() > 200.0;
    let low_from = |first: u64| {
        move |i: u64, d: &mut Vec<Detection>| {
            for d in d.iter_mut().filter(|d| d.class == Class::Truss && i >= first) {
                d.score = 0.5;
            }
        }
    };
    let default = CountConfig::default();
    assert!((default.min_track_score - 0.6).abs() < 1e-6);
    let (all_high, high) = reported_frames(default.clone(), |_, _| {}, near);
    assert_eq!(all_high.first(), Some(&26), "{all_high:?}");
    // Every box of the near truss scores 0.5: its track is confirmed and counted, but never reported.
    let (frames, low) = reported_frames(default.clone(), low_from(0), near);
    assert!(frames.is_empty(), "{frames:?}");
    assert_eq!(low.trusses, high.trusses);
    let any_score = CountConfig {
        min_track_score: 0.0,
        ..default.clone()
    };
    let (frames, _) = reported_frames(any_score, low_from(0), near);
    assert_eq!(frames.first(), Some(&30), "{frames:?}");
    // 0.9s, then 0.5s from frame 31: reported until the mean of its matches falls below 0.6.
    let (frames, fading) = reported_frames(default, low_from(31), near);
    assert_eq!(frames.first(), Some(&26), "{frames:?}");
    let last = frames.last().copied().unwrap_or(0);
    assert!(
        last > 31 && last < all_high.last().copied().unwrap_or(0),
        "{frames:?}"
    );
    assert_eq!(fading.trusses, high.trusses);
}
