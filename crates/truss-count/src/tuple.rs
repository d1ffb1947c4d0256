//! Per-frame information extraction (seed 000 §2.3.1): fruit depth, the depth and edge gates, fruit-to-truss
//! assignment, ripeness, and the spatiotemporal tuple of eq. 1.

use truss_core::{BBox, Class, DepthImage, Detection, FrameIndex, Intrinsics, RgbImage, box_ripeness_k};

use crate::CountConfig;
use crate::config::RipenessSource;

/// Two trusses covering a fruit box's area within this share of each other cover it equally.
const SHARE_TIE: f32 = 0.05;

/// One fruit as seen in one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FruitObs {
    /// Its box.
    pub bbox: BBox,
    /// Depth at its box centre, metres.
    pub depth_m: f64,
    /// Its centre in the camera frame, metres.
    pub point_m: [f64; 3],
    /// Its maturity as counted (by [`CountConfig::ripeness_source`]).
    pub mature: bool,
    /// The normalised colour index k of seed 000 eqs. 5–6.
    pub k: f64,
}

/// The spatiotemporal tuple of seed 000 eq. 1 for one truss in one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Tuple {
    /// Frame index n.
    pub frame: FrameIndex,
    /// Truss id (0 until associated).
    pub id: u64,
    /// Box centre x, pixels (X).
    pub x_px: f64,
    /// Box centre y, pixels (Y).
    pub y_px: f64,
    /// Box centre in the camera frame, metres (x, eq. 2).
    pub x_m: f64,
    /// Box centre in the camera frame, metres (y, eq. 2).
    pub y_m: f64,
    /// Box width, pixels (W).
    pub w_px: f64,
    /// Box height, pixels (H).
    pub h_px: f64,
    /// Box width at depth D, metres (w).
    pub w_m: f64,
    /// Box height at depth D, metres (h).
    pub h_m: f64,
    /// Mature fruit in the box (a).
    pub mature: u32,
    /// Immature fruit in the box (b).
    pub immature: u32,
    /// Mean depth of its fruit, metres (D).
    pub depth_m: f64,
    /// Robot position along the track, metres (S; odometry, corrected when enabled).
    pub odometry_m: f64,
    /// The truss box.
    pub bbox: BBox,
    /// The truss detection's score.
    pub score: f32,
    /// Its fruit.
    pub fruits: Vec<FruitObs>,
    /// Whether the box touches the top or bottom image edge.
    pub touches_edge: bool,
    /// Fruit estimated from an unoccluded neighbour's density when this truss is hidden behind it.
    pub occlusion_estimate: Option<u32>,
}

impl Tuple {
    /// Fruit in the tuple.
    #[must_use]
    pub fn fruit(&self) -> u32 {
        self.mature + self.immature
    }
}

/// What was dropped on the way from detections to tuples, for the run's summary.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FrameStats {
    /// Fruit detections considered.
    pub fruits: u64,
    /// Fruit with no valid depth around their centre.
    pub fruits_without_depth: u64,
    /// Fruit whose box does not sit on one surface (depth samples disagree).
    pub fruits_ambiguous_depth: u64,
    /// Fruit beyond the depth gate.
    pub fruits_beyond_gate: u64,
    /// Near fruit inside no accepted truss.
    pub fruits_unassigned: u64,
    /// Truss detections considered.
    pub trusses: u64,
    /// Trusses whose fruit are beyond the depth gate (background ridges).
    pub trusses_beyond_gate: u64,
    /// Trusses with no near fruit.
    pub trusses_without_fruit: u64,
    /// Trusses dropped by the left/right edge gate.
    pub trusses_at_edge: u64,
    /// Fruit whose detector class and k-index maturity disagree.
    pub ripeness_disagreements: u64,
}

impl FrameStats {
    /// Adds another frame's figures.
    pub fn add(&mut self, o: &Self) {
        self.fruits += o.fruits;
        self.fruits_without_depth += o.fruits_without_depth;
        self.fruits_ambiguous_depth += o.fruits_ambiguous_depth;
        self.fruits_beyond_gate += o.fruits_beyond_gate;
        self.fruits_unassigned += o.fruits_unassigned;
        self.trusses += o.trusses;
        self.trusses_beyond_gate += o.trusses_beyond_gate;
        self.trusses_without_fruit += o.trusses_without_fruit;
        self.trusses_at_edge += o.trusses_at_edge;
        self.ripeness_disagreements += o.ripeness_disagreements;
    }
}

/// Whether at least 3 of 5 depth samples of a fruit box — its centre and the midpoints between centre and
/// edges — lie within `tol_m` of the centre depth `z`.
fn depth_consistent(img: &DepthImage, b: &BBox, z: f64, tol_m: f64) -> bool {
    /// Half-size of the window of each side sample, pixels.
    const SAMPLE_RADIUS: u32 = 1;
    let (cx, cy) = b.center();
    let (dx, dy) = (b.width() / 4.0, b.height() / 4.0);
    let agree = [(0.0, 0.0), (-dx, 0.0), (dx, 0.0), (0.0, -dy), (0.0, dy)]
        .iter()
        .filter(|(ox, oy)| {
            let (x, y) = (cx + ox, cy + oy);
            if x < 0.0 || y < 0.0 || x > (img.width() - 1) as f32 || y > (img.height() - 1) as f32 {
                return false;
            }
            let d = img.median_depth_m(x.round() as u32, y.round() as u32, SAMPLE_RADIUS);
            d.is_some_and(|d| (d - z).abs() <= tol_m)
        })
        .count();
    agree >= 3
}

/// Seed 000 eq. 5 on a fruit's mean colour, normalised by eq. 6 against `range`: `(k - lo) / (hi - lo)`
/// clamped to `[0, 1]`. The colour is the mean of the central half of the box (every second pixel), where
/// the fruit's own skin dominates over background and neighbours.
#[must_use]
pub fn k_index(rgb: &RgbImage, bbox: &BBox, range: (f64, f64)) -> Option<f64> {
    let k = box_ripeness_k(rgb, bbox)?;
    Some(((k - range.0) / (range.1 - range.0)).clamp(0.0, 1.0))
}

/// The mean of `values`, `None` when empty.
fn mean(values: impl Iterator<Item = f64>) -> Option<f64> {
    let (sum, n) = values.fold((0.0, 0u32), |(s, n), v| (s + v, n + 1));
    (n > 0).then(|| sum / f64::from(n))
}

pub(crate) use truss_core::stats::median_in_place as median;

/// The inputs of one frame.
pub struct FrameInput<'a> {
    /// Frame index.
    pub frame: FrameIndex,
    /// Colour image.
    pub rgb: &'a RgbImage,
    /// Aligned depth, if any.
    pub depth: Option<&'a DepthImage>,
    /// The detector's output.
    pub detections: &'a [Detection],
}

/// One fruit detection of the frame, with its depth (step 1).
struct FruitSeen {
    bbox: BBox,
    /// The detector's class is mature.
    detector_mature: bool,
    /// Its depth, metres (`None`: no valid depth, or no single surface under its box).
    depth_m: Option<f64>,
}

/// A near fruit placed in a truss for the truss's depth (step 3a).
struct Placed {
    bbox: BBox,
    detector_mature: bool,
    depth_m: f64,
    /// The truss (index into the candidates) whose depth it votes on.
    depth_owner: usize,
}

/// A truss detection that passed the background check (step 2), as the later steps fill it in.
struct Candidate<'a> {
    truss: &'a Detection,
    /// Depths of the fitting fruit inside its box, near or far.
    inside: Vec<f64>,
    /// Depths of the near fruit assigned to it for its depth (step 3a).
    own: Vec<f64>,
    /// D (step 4; `None`: no tuple).
    depth_m: Option<f64>,
    /// The fruit counted for it (steps 3b and 5).
    fruits: Vec<FruitObs>,
}

/// Builds the tuples of one frame. Steps: 1. fruit depth (median of the valid depths in a window at the box
/// centre, checked for consistency over the box); 2. each truss's provisional depth from all fruit inside
/// it, dropping background trusses; 3. near fruit assigned to the remaining truss that covers most of their
/// box, (a) for the truss depth, ties to the larger truss; 4. D = mean depth of the fruit assigned for
/// depth (or, with [`CountConfig::nested_truss_depth`], of the near fruit inside it when neighbours took
/// them all); (3b) for the count, ties to the smallest truss that has a D with
/// [`CountConfig::count_ties_to_smaller`]; 5. ripeness; then depth and edge gates, and 6. the tuple of
/// eq. 1 with eq. 2's camera coordinates.
#[must_use]
pub fn build_tuples(
    c: &CountConfig,
    k: &Intrinsics,
    input: &FrameInput<'_>,
    odometry_m: f64,
) -> (Vec<Tuple>, FrameStats) {
    let mut stats = FrameStats::default();
    let dets = input.detections.iter().filter(|d| d.score >= c.min_score);
    let trusses: Vec<&Detection> = dets.clone().filter(|d| d.class == Class::Truss).collect();
    // 1. Fruit and their depth.
    let fruits = fruit_depths(c, input, dets.filter(|d| d.class.is_fruit()), &mut stats);
    // 2. Background trusses out.
    let mut candidates = near_trusses(c, trusses, &fruits, &mut stats);
    // 3a. Near fruit to a truss, for its depth.
    let placed = place_for_depth(c, &mut candidates, &fruits, &mut stats);
    // 4. D.
    truss_depths(c, &mut candidates);
    // 3b and 5. Near fruit to a truss, for its count, with their ripeness.
    place_for_count(c, k, input.rgb, &mut candidates, placed, &mut stats);
    // Gates and 6. Tuples.
    let tuples = gated_tuples(c, k, input.frame, odometry_m, candidates, &mut stats);
    (tuples, stats)
}

/// Step 1: each fruit detection with its depth, the median of the valid depths in a window at its box
/// centre; `None` where there is none, or where the box does not sit on one surface (a background fruit
/// seen through a gap, a box straddling a leaf: no trustworthy depth in this view; other views will give
/// one).
fn fruit_depths<'a>(
    c: &CountConfig,
    input: &FrameInput<'_>,
    fruit_detections: impl Iterator<Item = &'a Detection>,
    stats: &mut FrameStats,
) -> Vec<FruitSeen> {
    let mut fruits = Vec::new();
    for d in fruit_detections {
        stats.fruits += 1;
        let (u, v) = d.bbox.center();
        let depth = input.depth.and_then(|img| {
            let (x, y) = (
                u.round().clamp(0.0, (img.width() - 1) as f32) as u32,
                v.round().clamp(0.0, (img.height() - 1) as f32) as u32,
            );
            img.median_depth_m(x, y, c.depth_window_px)
        });
        if depth.is_none() {
            stats.fruits_without_depth += 1;
        }
        let depth = match (depth, input.depth, c.depth_consistency_m) {
            (Some(z), Some(img), Some(tol)) if !depth_consistent(img, &d.bbox, z, tol) => {
                stats.fruits_ambiguous_depth += 1;
                None
            }
            _ => depth,
        };
        fruits.push(FruitSeen {
            bbox: d.bbox,
            detector_mature: d.class == Class::FruitMature,
            depth_m: depth,
        });
    }
    fruits
}

/// Step 2: the trusses that are not background: those where most of the fruit inside them that are of a
/// plausible size for them are within the gate (a near truss's gaps show small background fruit; a near
/// fruit in front of a background truss looks large against it). Each keeps the depths of the fitting
/// fruit inside it, for step 4; a truss with none is decided there (no near fruit).
fn near_trusses<'a>(
    c: &CountConfig,
    trusses: Vec<&'a Detection>,
    fruits: &[FruitSeen],
    stats: &mut FrameStats,
) -> Vec<Candidate<'a>> {
    stats.trusses = trusses.len() as u64;
    let fits = |t: &BBox, f: &BBox| {
        let (u, v) = f.center();
        t.contains(u, v)
            && c.fruit_size_ratio.is_none_or(|(lo, hi)| {
                let r = f.width().max(f.height()) / t.width().max(t.height()).max(1.0);
                (lo..=hi).contains(&r)
            })
    };
    trusses
        .into_iter()
        .filter_map(|t| {
            let mut inside: Vec<f64> = fruits
                .iter()
                .filter(|f| fits(&t.bbox, &f.bbox))
                .filter_map(|f| f.depth_m)
                .collect();
            let near = inside.is_empty() || {
                let near = median(&mut inside).is_some_and(|m| m <= c.max_depth_m);
                stats.trusses_beyond_gate += u64::from(!near);
                near
            };
            near.then_some(Candidate {
                truss: t,
                inside,
                own: Vec::new(),
                depth_m: None,
                fruits: Vec::new(),
            })
        })
        .collect()
}

/// The share of `bbox`'s area that truss `t`'s box covers.
fn share(t: &Detection, bbox: &BBox) -> f32 {
    t.bbox
        .intersection(bbox)
        .map_or(0.0, |i| i.area() / bbox.area().max(1e-6))
}

/// The candidate whose box contains `bbox`'s centre and covers most of it, among those `allowed`. Among
/// trusses covering it about equally, the largest with `larger` (a far truss seen through the crop, small
/// in the image, must not take the near truss's fruit depth), the smallest otherwise.
fn pick(
    candidates: &[Candidate<'_>],
    bbox: &BBox,
    larger: bool,
    allowed: &dyn Fn(usize) -> bool,
) -> Option<usize> {
    let (u, v) = bbox.center();
    candidates
        .iter()
        .enumerate()
        .filter(|&(i, t)| t.truss.bbox.contains(u, v) && allowed(i))
        .max_by(|(_, a), (_, b)| {
            let (sa, sb) = (share(a.truss, bbox), share(b.truss, bbox));
            if (sa - sb).abs() > SHARE_TIE {
                sa.total_cmp(&sb)
            } else if larger {
                a.truss.bbox.area().total_cmp(&b.truss.bbox.area())
            } else {
                b.truss.bbox.area().total_cmp(&a.truss.bbox.area())
            }
        })
        .map(|(i, _)| i)
}

/// Step 3a: each near fruit to the candidate covering most of its box, ties to the larger, for that
/// truss's depth (into its `own`). Returns the fruit placed, for the count.
fn place_for_depth(
    c: &CountConfig,
    candidates: &mut [Candidate<'_>],
    fruits: &[FruitSeen],
    stats: &mut FrameStats,
) -> Vec<Placed> {
    let mut placed = Vec::new();
    for f in fruits {
        let Some(depth_m) = f.depth_m else { continue };
        if depth_m > c.max_depth_m {
            stats.fruits_beyond_gate += 1;
            continue;
        }
        let Some(depth_owner) = pick(candidates, &f.bbox, true, &|_| true) else {
            stats.fruits_unassigned += 1;
            continue;
        };
        candidates[depth_owner].own.push(depth_m);
        placed.push(Placed {
            bbox: f.bbox,
            detector_mature: f.detector_mature,
            depth_m,
            depth_owner,
        });
    }
    placed
}

/// Step 4: each candidate's D, the mean depth of its own fruit (seed 000). A truss that owns none but
/// holds near fruit only is nested in a neighbour that took them, and takes D from them with
/// `nested_truss_depth`; one that also holds far fruit is a background truss seen through the near
/// ridge's fruit. No D: no tuple.
fn truss_depths(c: &CountConfig, candidates: &mut [Candidate<'_>]) {
    for t in candidates {
        let far = t.inside.iter().any(|&z| z > c.max_depth_m);
        t.depth_m = mean(t.own.iter().copied())
            .or_else(|| mean(t.inside.iter().copied()).filter(|_| c.nested_truss_depth && !far));
    }
}

/// Steps 3b and 5: each placed fruit counted for the truss that took it for its depth or, with
/// `count_ties_to_smaller`, for the smallest of the trusses covering it about equally that have a D; its
/// ripeness from the colour index always, compared with the detector's class.
fn place_for_count(
    c: &CountConfig,
    k: &Intrinsics,
    rgb: &RgbImage,
    candidates: &mut [Candidate<'_>],
    placed: Vec<Placed>,
    stats: &mut FrameStats,
) {
    for p in placed {
        let owner = if c.count_ties_to_smaller {
            pick(candidates, &p.bbox, false, &|i| candidates[i].depth_m.is_some()).unwrap_or(p.depth_owner)
        } else {
            p.depth_owner
        };
        let kn = k_index(rgb, &p.bbox, c.k_range).unwrap_or(0.0);
        let k_mature = kn >= c.k_mature;
        stats.ripeness_disagreements += u64::from(k_mature != p.detector_mature);
        let mature = match c.ripeness_source {
            RipenessSource::Detector => p.detector_mature,
            RipenessSource::KIndex => k_mature,
        };
        let (u, v) = p.bbox.center();
        let point_m = k.deproject(f64::from(u), f64::from(v), p.depth_m);
        candidates[owner].fruits.push(FruitObs {
            bbox: p.bbox,
            depth_m: p.depth_m,
            point_m,
            mature,
            k: kn,
        });
    }
}

/// The depth and edge gates, and step 6: the tuple of eq. 1, with eq. 2's camera coordinates, of every
/// candidate with a D within the gate and its box centre within the edge band.
fn gated_tuples(
    c: &CountConfig,
    k: &Intrinsics,
    frame: FrameIndex,
    odometry_m: f64,
    candidates: Vec<Candidate<'_>>,
    stats: &mut FrameStats,
) -> Vec<Tuple> {
    let (edge_lo, edge_hi) = c.edge_band_px(k.width);
    let mut out = Vec::new();
    for Candidate {
        truss: t,
        depth_m,
        fruits: fruit,
        ..
    } in candidates
    {
        let Some(depth_m) = depth_m else {
            stats.trusses_without_fruit += 1;
            continue;
        };
        if depth_m > c.max_depth_m {
            stats.trusses_beyond_gate += 1;
            continue;
        }
        let (x, y) = t.bbox.center();
        let (x_px, y_px) = (f64::from(x), f64::from(y));
        if x_px < edge_lo || x_px > edge_hi {
            stats.trusses_at_edge += 1;
            continue;
        }
        let [x_m, y_m, _] = k.deproject(x_px, y_px, depth_m);
        let (w_px, h_px) = (f64::from(t.bbox.width()), f64::from(t.bbox.height()));
        let mature = u32::try_from(fruit.iter().filter(|f| f.mature).count()).unwrap_or(u32::MAX);
        let immature = u32::try_from(fruit.len()).unwrap_or(u32::MAX) - mature;
        let touches_edge =
            t.bbox.y1 <= c.edge_touch_px - 0.5 || t.bbox.y2 >= k.height as f32 - 0.5 - c.edge_touch_px;
        out.push(Tuple {
            frame,
            id: 0,
            x_px,
            y_px,
            x_m,
            y_m,
            w_px,
            h_px,
            w_m: w_px * depth_m / k.fx,
            h_m: h_px * depth_m / k.fy,
            mature,
            immature,
            depth_m,
            odometry_m,
            bbox: t.bbox,
            score: t.score,
            fruits: fruit,
            touches_edge,
            occlusion_estimate: None,
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn patch(rgb: [u8; 3]) -> RgbImage {
        let data = (0..40 * 40).flat_map(|_| rgb).collect();
        RgbImage::new(40, 40, data).unwrap_or_else(|_| RgbImage::black(40, 40))
    }

    /// A 1280x720 frame whose depth is `far_m` everywhere but inside `near` boxes (`near_m`).
    fn depth_with(near: &[BBox], near_m: f64, far_m: f64) -> DepthImage {
        let (w, h) = (1280u32, 720u32);
        let data = (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f32, (i / w) as f32);
                let z = if near.iter().any(|b| b.contains(x, y)) {
                    near_m
                } else {
                    far_m
                };
                (z * 1000.0) as u16
            })
            .collect();
        DepthImage::new(w, h, data, 0.001).unwrap_or_else(|_| unreachable!())
    }

    /// The intrinsics of the simulator's 1280x720 camera.
    fn camera() -> Intrinsics {
        Intrinsics::centered(1280, 720, 823.88, 823.88)
    }

    /// A detection scoring 0.9.
    fn det(class: Class, bbox: BBox) -> Detection {
        Detection {
            class,
            score: 0.9,
            bbox,
        }
    }

    #[test]
    fn fruit_of_a_plausible_size_decide_a_truss_depth() {
        let k = camera();
        // A near truss (400 px) with two of its own fruit (120 px, at 0.35 m) and five small background
        // fruit (40 px, 0.95 m) seen through its gaps: by number most fruit inside are far.
        let own = [
            BBox::new(450.0, 250.0, 570.0, 370.0),
            BBox::new(600.0, 300.0, 720.0, 420.0),
        ];
        let mut dets = vec![det(Class::Truss, BBox::new(400.0, 200.0, 800.0, 600.0))];
        dets.extend(own.iter().map(|&b| det(Class::FruitImmature, b)));
        for i in 0..5u8 {
            let x = 420.0 + 70.0 * f32::from(i);
            dets.push(det(Class::FruitImmature, BBox::new(x, 480.0, x + 40.0, 520.0)));
        }
        let depth = depth_with(&own, 0.35, 0.95);
        let rgb = RgbImage::black(1280, 720);
        let input = FrameInput {
            frame: 0,
            rgb: &rgb,
            depth: Some(&depth),
            detections: &dets,
        };
        let (paper, _) = build_tuples(&CountConfig::paper(), &k, &input, 0.0);
        assert!(paper.is_empty(), "the paper's rule drops it as background");
        let (ours, stats) = build_tuples(&CountConfig::default(), &k, &input, 0.0);
        assert_eq!(ours.len(), 1, "{stats:?}");
        assert!((ours[0].depth_m - 0.35).abs() < 0.01 && ours[0].fruits.len() == 2);

        // A background truss (150 px, at 0.95 m) with three of its own fruit (40 px) and a large near
        // fruit (110 px) in front of it, whose centre falls inside: rejected.
        let front = BBox::new(1000.0, 100.0, 1110.0, 210.0);
        let mut dets = vec![det(Class::Truss, BBox::new(1000.0, 100.0, 1150.0, 250.0))];
        dets.push(det(Class::FruitMature, front));
        for i in 0..3u8 {
            let x = 1010.0 + 45.0 * f32::from(i);
            dets.push(det(Class::FruitImmature, BBox::new(x, 205.0, x + 40.0, 245.0)));
        }
        let depth = depth_with(&[front], 0.45, 0.95);
        let input = FrameInput {
            detections: &dets,
            depth: Some(&depth),
            ..input
        };
        let (ours, stats) = build_tuples(&CountConfig::default(), &k, &input, 0.0);
        assert!(ours.is_empty(), "background truss kept: {ours:?}");
        assert_eq!(stats.trusses_beyond_gate, 1);
    }

    #[test]
    fn a_fruit_two_trusses_cover_alike_counts_in_the_smaller_and_gives_its_depth_to_the_larger() {
        let k = camera();
        // A large truss box holding a small one: two fruit inside both (at 0.40 m), two inside the large
        // one only (at 0.50 m).
        let (large, small) = (
            BBox::new(400.0, 200.0, 800.0, 600.0),
            BBox::new(420.0, 220.0, 620.0, 420.0),
        );
        let both = [
            BBox::new(430.0, 230.0, 520.0, 320.0),
            BBox::new(520.0, 320.0, 610.0, 410.0),
        ];
        let large_only = [
            BBox::new(650.0, 450.0, 740.0, 540.0),
            BBox::new(700.0, 300.0, 790.0, 390.0),
        ];
        let mut dets = vec![det(Class::Truss, large), det(Class::Truss, small)];
        dets.extend(
            both.iter()
                .chain(&large_only)
                .map(|&b| det(Class::FruitImmature, b)),
        );
        let mm = |x: f32, y: f32| {
            if both.iter().any(|b| b.contains(x, y)) {
                400
            } else if large_only.iter().any(|b| b.contains(x, y)) {
                500
            } else {
                950
            }
        };
        let data = (0..1280u32 * 720)
            .map(|i| mm((i % 1280) as f32, (i / 1280) as f32))
            .collect();
        let depth = DepthImage::new(1280, 720, data, 0.001).unwrap_or_else(|_| unreachable!());
        let rgb = RgbImage::black(1280, 720);
        let input = FrameInput {
            frame: 0,
            rgb: &rgb,
            depth: Some(&depth),
            detections: &dets,
        };
        // (the large truss's fruit, the small one's or `None` without a tuple).
        let count = |c: &CountConfig| {
            let (tuples, stats) = build_tuples(c, &k, &input, 0.0);
            let of = |b: BBox| tuples.iter().find(|t| t.bbox == b);
            let l = of(large).unwrap_or_else(|| unreachable!("{stats:?}"));
            // The depths do not depend on the tie rule: the large truss's from all four fruit, the small
            // one's (only with `nested_truss_depth`: it owns none for its depth) from the two inside it.
            assert!((l.depth_m - 0.45).abs() < 0.005, "{l:?}");
            let s = of(small);
            if let Some(s) = s {
                assert!((s.depth_m - 0.40).abs() < 0.005, "{s:?}");
            }
            (l.fruits.len(), s.map(|s| s.fruits.len()))
        };
        let nested = CountConfig {
            nested_truss_depth: true,
            ..CountConfig::default()
        };
        assert_eq!(count(&nested), (2, Some(2)));
        let larger = CountConfig {
            count_ties_to_smaller: false,
            ..nested
        };
        assert_eq!(count(&larger), (4, Some(0)));
        // Without a depth the small truss gives no tuple, and the fruit it would count go to the large.
        assert_eq!(count(&CountConfig::default()), (4, None));
    }

    #[test]
    fn k_index_separates_green_from_red() {
        let b = BBox::new(0.0, 0.0, 40.0, 40.0);
        let r = crate::DEFAULT_K_RANGE;
        // Green: (R + a*) / G is small; red: large; both clamp into [0, 1].
        let green = k_index(&patch([70, 140, 30]), &b, r).unwrap_or(f64::NAN);
        let red = k_index(&patch([190, 40, 25]), &b, r).unwrap_or(f64::NAN);
        assert!(green < 0.74 && red >= 0.74, "green {green} red {red}");
        assert_eq!(red, 1.0);
        // Exactly eq. 5 for an orange fruit: k = (R + a*) / G, normalised by eq. 6.
        let orange = [220, 120, 40];
        let k = (220.0 + truss_core::lab_from_srgb(orange).a) / 120.0;
        let expected = ((k - r.0) / (r.1 - r.0)).clamp(0.0, 1.0);
        assert!((k_index(&patch(orange), &b, r).unwrap_or(f64::NAN) - expected).abs() < 1e-12);
        assert_eq!(
            k_index(&patch(orange), &BBox::new(100.0, 100.0, 120.0, 120.0), r),
            None
        );
    }
}
