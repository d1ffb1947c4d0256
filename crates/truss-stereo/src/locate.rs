//! Fruit centres in 3D from detections in both views of a rectified pair (seed 002 §3.4: detect the tomato in
//! the left and in the right image, match the two regions, triangulate the fruit's centre).
//!
//! A fruit is a sphere, and a detection box is the bounding box of the sphere's silhouette: each of its four
//! edges back-projects to a plane through the camera centre that touches the sphere. Two views give eight
//! such planes, and the sphere's centre and radius follow from them by linear least squares
//! ([`sphere_from_boxes`]). Triangulating the two box centres instead, as the seed does, is biased: a sphere's
//! silhouette is not centred on its projected centre, which puts the point 2.5 mm off (median) at 0.3 m even
//! with exact boxes, where the tangent planes are exact.
//!
//! A detector's box edges are a few pixels off (the bundled model sees a 1280-pixel image at 480), and a
//! pixel of disparity is 1.8 mm of depth at 0.3 m with a 60 mm baseline: [`refine_box`] moves each edge onto
//! the strongest colour edge near it first.

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use truss_core::{BBox, Intrinsics, RgbImage};

use crate::rim::strongest_change;
use crate::{
    Cone, Disparity, RimFitParams, RimParams, box_disparity, fit_ellipsoid_to_rims, fit_sphere_to_rims,
    point_from_disparity, rim_cone, sphere_from_cones,
};

/// Share of the matcher's disparity range that a pair may lie beyond it: a fruit nearer than the range
/// allows is still seen in both views, and its pair then measures it (the matcher saturates at the range's
/// end there).
pub const RANGE_MARGIN_SHARE: f32 = 0.25;

/// Largest plausible fruit diameter, metres (beefsteak tomatoes reach about 12 cm): a location implying a
/// larger fruit comes from a wrong disparity (e.g. the matcher's invalid range edge) and is dropped.
pub const MAX_FRUIT_DIAMETER_M: f64 = 0.15;

/// A box edge this close to the image border is taken to be cut by it, pixels.
pub const BORDER_MARGIN_PX: f32 = 1.0;

/// How [`refine_box`] searches for a fruit's silhouette near a box edge.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgeRefine {
    /// Half-width of the search window around each edge, pixels: about twice the scatter of the bundled
    /// model's box edges at 1280 pixels; a wider window reaches the neighbouring fruit's rim (on simulated
    /// pairs at 0.3 m the median centre error grew again from ±8 px on).
    pub search_px: f32,
    /// Half-height of the band of rows (for the left and right edges; columns for the top and bottom) that
    /// is averaged, as a share of the box's height (width): the silhouette's extreme point lies on the box's
    /// middle row, and within ±10% of the box the rim stays within half a pixel of it on average.
    pub band_share: f32,
}

impl Default for EdgeRefine {
    fn default() -> Self {
        Self {
            search_px: 6.0,
            band_share: 0.1,
        }
    }
}

/// `bbox` with each edge moved onto the strongest colour edge within `search_px` of it.
///
/// Steps, per edge:
/// 1. average the image over the band across the edge's middle (rows for the left and right edges);
/// 2. take the colour change between neighbouring samples along the search window (RGB distance);
/// 3. place the edge at the largest change, with a parabola fit between samples.
///
/// An edge whose window leaves the image is kept as it is.
#[must_use]
pub fn refine_box(rgb: &RgbImage, bbox: &BBox, params: &EdgeRefine) -> BBox {
    let (cx, cy) = bbox.center();
    let refine = |edge: f32, vertical_edge: bool| -> Option<f32> {
        // 1. The window along the edge's normal and the band across it, in whole pixels.
        let (along_size, across_size, across_centre, across_half) = if vertical_edge {
            (rgb.width(), rgb.height(), cy, params.band_share * bbox.height())
        } else {
            (rgb.height(), rgb.width(), cx, params.band_share * bbox.width())
        };
        let (lo, hi) = (
            (edge - params.search_px).floor() as i64,
            (edge + params.search_px).ceil() as i64,
        );
        let (a0, a1) = (
            ((across_centre - across_half).round() as i64).max(0),
            ((across_centre + across_half).round() as i64).min(i64::from(across_size) - 1),
        );
        if lo < 0 || hi >= i64::from(along_size) || a0 > a1 {
            return None;
        }
        let mut profile: Vec<[f32; 3]> = Vec::new();
        for t in lo..=hi {
            let mut sum = [0.0f32; 3];
            for a in a0..=a1 {
                let (x, y) = if vertical_edge { (t, a) } else { (a, t) };
                let px = rgb.get(u32::try_from(x).ok()?, u32::try_from(y).ok()?)?;
                for (s, v) in sum.iter_mut().zip(px) {
                    *s += f32::from(v);
                }
            }
            profile.push(sum);
        }
        // 2–3. The largest colour change (the band's sum: the scale does not matter), between pixels t and
        // t + 1, i.e. at t + 0.5.
        Some(lo as f32 + strongest_change(&profile)?.0)
    };
    BBox::new(
        refine(bbox.x1, true).unwrap_or(bbox.x1),
        refine(bbox.y1, false).unwrap_or(bbox.y1),
        refine(bbox.x2, true).unwrap_or(bbox.x2),
        refine(bbox.y2, false).unwrap_or(bbox.y2),
    )
}

/// How left and right detections are paired ([`pair_boxes`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairParams {
    /// Largest vertical offset of the two box centres, as a share of the left box's height: on a rectified
    /// pair the same fruit lies on the same rows, up to box jitter.
    pub max_row_share: f32,
    /// Largest relative difference of the two boxes' widths and of their heights (the two views of one fruit
    /// differ by the baseline's change of viewpoint only).
    pub max_size_share: f32,
    /// Largest distance of a pair's disparity from the matcher's disparity inside the left box, as a share of
    /// the left box's width. The matcher measures the fruit's front surface, which is nearer than the centre
    /// that the boxes give (at 0.3 m a 60 mm fruit's front is 10–20 px of disparity ahead of its rim), while a
    /// wrong partner in the same rows is a whole fruit (one box width) away.
    pub max_prior_share: f32,
    /// Allowed disparities `[min, max)` of a pair, pixels: the matcher's range, widened above by
    /// [`RANGE_MARGIN_SHARE`].
    pub disparity_range: (f32, f32),
}

impl PairParams {
    /// Defaults for a matcher searching `[min_disparity, min_disparity + num_disparities)`.
    #[must_use]
    pub fn for_range(min_disparity: i32, num_disparities: usize) -> Self {
        let (lo, n) = (min_disparity as f32, num_disparities as f32);
        Self {
            max_row_share: 0.15,
            max_size_share: 0.25,
            max_prior_share: 0.4,
            disparity_range: (lo.max(0.0), lo + n * (1.0 + RANGE_MARGIN_SHARE)),
        }
    }
}

/// A sphere in the left rectified camera frame (x right, y down, z forward), metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sphere {
    /// Centre.
    pub centre_m: [f64; 3],
    /// Radius.
    pub radius_m: f64,
}

/// How a fruit's centre was found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LocateMethod {
    /// From its rim in both views ([`crate::rim_cone`], [`crate::sphere_from_cones`]).
    Rim,
    /// From its rim in one view and its box in the other ([`sphere_from_cone_and_box`]).
    RimAndBox,
    /// From its boxes in both views ([`sphere_from_boxes`]), where neither rim fits.
    Pair,
    /// From the visible stretches of its rim in both views ([`crate::fit_sphere_to_rims`], then
    /// [`crate::fit_ellipsoid_to_rims`] where that fit is not refused), fitted around the sphere that one of
    /// the other methods gave.
    RimFit,
    /// From the matcher's disparity inside its left box (no partner in the right view): the front surface at
    /// the box centre, pushed back by the radius that the box's size gives at that depth.
    Disparity,
}

impl LocateMethod {
    /// `rim`, `rim_box`, `pair`, `rim_fit` or `disparity`, as written in CSV files.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Rim => "rim",
            Self::RimAndBox => "rim_box",
            Self::Pair => "pair",
            Self::RimFit => "rim_fit",
            Self::Disparity => "disparity",
        }
    }
}

/// One located fruit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Located {
    /// Index of its partner among the right boxes, when paired.
    pub right: Option<usize>,
    /// The pair's box-centre disparity, or the matcher's, pixels.
    pub disparity_px: f32,
    /// Centre and radius.
    pub sphere: Sphere,
    /// How it was found.
    pub method: LocateMethod,
}

/// The sphere whose silhouettes in the two rectified views have the bounding boxes `left` and `right`
/// (rectified pixels, pixel-centre frame; the right camera sits `baseline_m` along +x and shares `k`).
///
/// Steps:
/// 1. each box edge is a plane through its camera centre, e.g. `x − a·z = 0` with `a = (x1 − cx) / fx` for the
///    left edge, and the sphere touches it: `X − a·Z − R·√(1 + a²) = 0` (the centre lies on the inner side);
/// 2. the eight planes give eight equations linear in `(X, Y, Z, R)`: solve them by least squares (SVD);
/// 3. reject solutions behind the cameras or with a non-positive radius.
///
/// An edge that lies on the image border (within [`BORDER_MARGIN_PX`]) is where the image ends, not the
/// fruit, and gives no equation; each view must keep a left or right edge, and five edges in all.
///
/// Returns `None` for degenerate boxes or solutions.
#[must_use]
pub fn sphere_from_boxes(k: &Intrinsics, baseline_m: f64, left: &BBox, right: &BBox) -> Option<Sphere> {
    // 1. One row per edge.
    let mut rows = edge_planes(k, left, 0.0)?;
    rows.extend(edge_planes(k, right, baseline_m)?);
    if rows.len() < 5 {
        return None;
    }
    // 2. Least squares.
    let a = DMatrix::from_fn(rows.len(), 4, |i, j| rows[i].0[j]);
    let y = DVector::from_iterator(rows.len(), rows.iter().map(|r| r.1));
    let x = a.svd(true, true).solve(&y, 1e-12).ok()?;
    // 3. In front of the cameras, with a radius.
    let (centre, radius) = ([x[0], x[1], x[2]], x[3]);
    (centre[2] > 0.0 && radius > 0.0 && centre.iter().all(|v| v.is_finite())).then_some(Sphere {
        centre_m: centre,
        radius_m: radius,
    })
}

/// A tangent plane of a box edge: coefficients of `(X, Y, Z, R)` and the right-hand side.
type EdgePlane = ([f64; 4], f64);

/// The tangent planes of the edges of `b`, seen by a camera at `cam_x` along +x, that do not lie on the image
/// border; `None` for an empty box or one cut by the border on both sides.
fn edge_planes(k: &Intrinsics, b: &BBox, cam_x: f64) -> Option<Vec<EdgePlane>> {
    if b.width() <= 0.0 || b.height() <= 0.0 {
        return None;
    }
    let (w, h) = (k.width as f32, k.height as f32);
    // Pixel-centre frame: the image spans [-0.5, size - 0.5].
    let inside =
        |edge: f32, size: f32| edge > -0.5 + BORDER_MARGIN_PX && edge < size - 0.5 - BORDER_MARGIN_PX;
    let ax = |u: f32| (f64::from(u) - k.cx) / k.fx;
    let ay = |v: f32| (f64::from(v) - k.cy) / k.fy;
    let (a1, a2, b1, b2) = (ax(b.x1), ax(b.x2), ay(b.y1), ay(b.y2));
    let s = |a: f64| (1.0 + a * a).sqrt();
    let (left_in, right_in) = (inside(b.x1, w), inside(b.x2, w));
    if !left_in && !right_in {
        return None;
    }
    let mut rows = Vec::with_capacity(4);
    // Left edge: (X − cam_x) − a1·Z = R·s(a1); right edge: a2·Z − (X − cam_x) = R·s(a2).
    if left_in {
        rows.push(([1.0, 0.0, -a1, -s(a1)], cam_x));
    }
    if right_in {
        rows.push(([-1.0, 0.0, a2, -s(a2)], -cam_x));
    }
    // Top and bottom edges (both cameras sit at y = 0).
    if inside(b.y1, h) {
        rows.push(([0.0, 1.0, -b1, -s(b1)], 0.0));
    }
    if inside(b.y2, h) {
        rows.push(([0.0, -1.0, b2, -s(b2)], 0.0));
    }
    Some(rows)
}

/// The sphere whose cone `cone` is seen from a camera at `cone_x` (along +x) and whose box `b` is seen from
/// one at `box_x`: the centre lies on the cone's axis at a distance `t` with radius `t·sin(half-angle)`, and
/// the tangent planes of the box's left and right edges each give `t` (their mean is kept). The top and bottom
/// edges say nothing about `t`: their planes contain the baseline, so every sphere inscribed in the cone
/// touches them. For a fruit whose rim fits in one view only.
#[must_use]
pub fn sphere_from_cone_and_box(
    k: &Intrinsics,
    cone: &Cone,
    cone_x: f64,
    b: &BBox,
    box_x: f64,
) -> Option<Sphere> {
    let u = cone.axis;
    let sin = cone.half_angle.sin();
    let ts: Vec<f64> = edge_planes(k, b, box_x)?
        .iter()
        .filter(|(c, _)| c[0] != 0.0)
        .filter_map(|(c, rhs)| {
            // c · (o + t·u) + c_R · t·sin = rhs, with o = (cone_x, 0, 0).
            let slope = c[0] * u[0] + c[1] * u[1] + c[2] * u[2] + c[3] * sin;
            (slope.abs() > 1e-9).then(|| (rhs - c[0] * cone_x) / slope)
        })
        .filter(|t| t.is_finite() && *t > 0.0)
        .collect();
    if ts.is_empty() {
        return None;
    }
    let t = ts.iter().sum::<f64>() / ts.len() as f64;
    Some(Sphere {
        centre_m: [cone_x + t * u[0], t * u[1], t * u[2]],
        radius_m: t * sin,
    })
}

/// Pairs each left box with at most one right box of the same fruit: the candidates lie in the same rows
/// (`max_row_share`), have the same size (`max_size_share`) and a disparity in range that is near the
/// matcher's inside the left box (`max_prior_share`, when `disparity` is given and valid there); pairs are
/// then taken greedily by increasing cost (row, size and prior offsets, each relative to its tolerance).
/// Returns, per left box, the index of its right box.
#[must_use]
pub fn pair_boxes(
    left: &[BBox],
    right: &[BBox],
    disparity: Option<&Disparity>,
    params: &PairParams,
) -> Vec<Option<usize>> {
    let mut candidates: Vec<(f32, usize, usize)> = Vec::new();
    for (i, l) in left.iter().enumerate() {
        let (lx, ly) = l.center();
        let prior = disparity.and_then(|d| box_disparity(d, l));
        for (j, r) in right.iter().enumerate() {
            let (rx, ry) = r.center();
            let d = lx - rx;
            if d < params.disparity_range.0 || d >= params.disparity_range.1 {
                continue;
            }
            let row = (ly - ry).abs() / (l.height() * params.max_row_share);
            let size = ((r.width() / l.width() - 1.0).abs()).max((r.height() / l.height() - 1.0).abs())
                / params.max_size_share;
            let off = prior.map_or(0.0, |p| (d - p).abs() / (l.width() * params.max_prior_share));
            if row > 1.0 || size > 1.0 || off > 1.0 {
                continue;
            }
            candidates.push((row + size + off, i, j));
        }
    }
    candidates.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut out = vec![None; left.len()];
    let mut used = vec![false; right.len()];
    for (_, i, j) in candidates {
        if out[i].is_none() && !used[j] {
            out[i] = Some(j);
            used[j] = true;
        }
    }
    out
}

/// The two rectified images a pair's rims are found on ([`crate::rim_cone`]) and its boxes refined on
/// ([`refine_box`]).
#[derive(Debug, Clone, Copy)]
pub struct RefineImages<'a> {
    /// Left rectified image.
    pub left: &'a RgbImage,
    /// Right rectified image.
    pub right: &'a RgbImage,
    /// The rim search.
    pub rim: RimParams,
    /// The box edge search.
    pub edges: EdgeRefine,
    /// The fit of a sphere to both views' rims around a first estimate.
    pub fit: RimFitParams,
}

/// Locates every left box. With a partner in `pairs` (from [`pair_boxes`]): see [`locate_pair`]. Without one:
/// from the matcher's disparity ([`LocateMethod::Disparity`]). `None` where nothing works, or where the result
/// implies a fruit wider than [`MAX_FRUIT_DIAMETER_M`]. The boxes are located in parallel.
#[must_use]
pub fn locate_fruits(
    k: &Intrinsics,
    baseline_m: f64,
    (left, right): (&[BBox], &[BBox]),
    pairs: &[Option<usize>],
    disparity: Option<&Disparity>,
    images: Option<RefineImages<'_>>,
) -> Vec<Option<Located>> {
    left.par_iter()
        .zip(pairs)
        .map(|(l, &pair)| {
            if let Some(j) = pair
                && let Some((sphere, method, disparity_px)) = locate_pair(k, baseline_m, l, &right[j], images)
            {
                return Some(Located {
                    right: Some(j),
                    disparity_px,
                    sphere,
                    method,
                });
            }
            let d = box_disparity(disparity?, l)?;
            Some(Located {
                right: None,
                disparity_px: d,
                sphere: sphere_behind_surface(k, baseline_m, l, d)?,
                method: LocateMethod::Disparity,
            })
        })
        .map(|found| found.filter(|f| 2.0 * f.sphere.radius_m <= MAX_FRUIT_DIAMETER_M))
        .collect()
}

/// A paired fruit's sphere, how it was found and its box-centre disparity. Without `images`: the boxes'
/// tangent planes ([`LocateMethod::Pair`]). With them, steps:
/// 1. a first estimate ([`first_estimate`]);
/// 2. both views' rims fitted by a sphere around it ([`LocateMethod::RimFit`]), or, where the fit is
///    refused, the first estimate;
/// 3. both views' rims fitted by an ellipsoid around that sphere ([`crate::fit_ellipsoid_to_rims`]; the
///    fruit are oblate), where that fit is not refused.
fn locate_pair(
    k: &Intrinsics,
    baseline_m: f64,
    l: &BBox,
    r: &BBox,
    images: Option<RefineImages<'_>>,
) -> Option<(Sphere, LocateMethod, f32)> {
    let Some(im) = images else {
        let raw_disparity = l.center().0 - r.center().0;
        return sphere_from_boxes(k, baseline_m, l, r).map(|s| (s, LocateMethod::Pair, raw_disparity));
    };
    // 1. The first estimate.
    let (first, method, d) = first_estimate(k, baseline_m, l, r, &im)?;
    // 2. Both views' rims, fitted by a sphere around it.
    if let Some(s) = fit_sphere_to_rims((im.left, im.right), k, baseline_m, &first, &im.fit) {
        // 3. By an ellipsoid around that sphere.
        let fitted = fit_ellipsoid_to_rims((im.left, im.right), k, baseline_m, &s, &im.fit);
        return Some((fitted.unwrap_or(s), LocateMethod::RimFit, d));
    }
    Some((first, method, d))
}

/// The first estimate of a paired fruit's sphere from its boxes and images, how it was found and its
/// box-centre disparity:
/// 1. from both rims, when both fit ([`LocateMethod::Rim`]);
/// 2. else from one rim and the other view's refined box ([`LocateMethod::RimAndBox`]);
/// 3. else from both refined boxes' tangent planes ([`LocateMethod::Pair`]).
fn first_estimate(
    k: &Intrinsics,
    baseline_m: f64,
    l: &BBox,
    r: &BBox,
    im: &RefineImages<'_>,
) -> Option<(Sphere, LocateMethod, f32)> {
    let raw_disparity = l.center().0 - r.center().0;
    // 1. Both rims.
    let cones = (
        rim_cone(im.left, k, l, &im.rim),
        rim_cone(im.right, k, r, &im.rim),
    );
    if let (Some(a), Some(b)) = &cones
        && let Some(s) = sphere_from_cones(a, b, baseline_m)
    {
        return Some((s, LocateMethod::Rim, raw_disparity));
    }
    // 2. One rim and the other view's refined box (the refined boxes are computed once, for steps 2 and 3).
    let (lb, rb) = (
        refine_box(im.left, l, &im.edges),
        refine_box(im.right, r, &im.edges),
    );
    let one_rim = match &cones {
        (Some(a), None) => sphere_from_cone_and_box(k, a, 0.0, &rb, baseline_m),
        (None, Some(b)) => sphere_from_cone_and_box(k, b, baseline_m, &lb, 0.0),
        _ => None,
    };
    if let Some(s) = one_rim {
        return Some((s, LocateMethod::RimAndBox, raw_disparity));
    }
    // 3. Both refined boxes' tangent planes.
    sphere_from_boxes(k, baseline_m, &lb, &rb).map(|s| (s, LocateMethod::Pair, lb.center().0 - rb.center().0))
}

/// The sphere behind the front-surface point at the centre of `bbox` with disparity `d`: its radius is half
/// the box's mean side at that depth, and its centre one radius further along the depth.
#[must_use]
pub fn sphere_behind_surface(k: &Intrinsics, baseline_m: f64, bbox: &BBox, d: f32) -> Option<Sphere> {
    let (u, v) = bbox.center();
    let front = point_from_disparity(k, baseline_m, f64::from(u), f64::from(v), f64::from(d))?;
    let radius = f64::from(bbox.width() + bbox.height()) / 4.0 * front[2] / k.fx;
    let z = front[2] + radius;
    Some(Sphere {
        centre_m: k.deproject(f64::from(u), f64::from(v), z),
        radius_m: radius,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The exact bounding box of a sphere's silhouette seen from a camera at `cam_x` (tangent rays).
    fn silhouette_box(k: &Intrinsics, c: [f64; 3], r: f64, cam_x: f64) -> BBox {
        let extent = |x: f64, z: f64, f: f64, p: f64| {
            let (angle, half) = (x.atan2(z), (r / x.hypot(z)).asin());
            (p + f * (angle - half).tan(), p + f * (angle + half).tan())
        };
        let (x1, x2) = extent(c[0] - cam_x, c[2], k.fx, k.cx);
        let (y1, y2) = extent(c[1], c[2], k.fy, k.cy);
        BBox::new(x1 as f32, y1 as f32, x2 as f32, y2 as f32)
    }

    fn camera() -> Intrinsics {
        Intrinsics::new(1280, 720, 823.88, 823.88, 639.5, 359.5)
    }

    #[test]
    fn exact_boxes_give_the_exact_sphere_where_box_centres_do_not() {
        let k = camera();
        let b = 0.06;
        let mut worst_centre_error = 0.0f64;
        for c in [
            [0.0, 0.0, 0.3],
            [0.12, -0.08, 0.29],
            [-0.15, 0.1, 0.32],
            [0.2, 0.15, 0.27],
        ] {
            let r = 0.03;
            let (l, rb) = (silhouette_box(&k, c, r, 0.0), silhouette_box(&k, c, r, b));
            let s = sphere_from_boxes(&k, b, &l, &rb).unwrap();
            for i in 0..3 {
                // f32 box corners limit the precision to about 1e-4 px, i.e. well under a micrometre.
                assert!((s.centre_m[i] - c[i]).abs() < 2e-6, "{c:?}: {:?}", s.centre_m);
            }
            assert!((s.radius_m - r).abs() < 2e-6);
            // The seed's rule: triangulate the two box centres.
            let d = l.center().0 - rb.center().0;
            let p = point_from_disparity(
                &k,
                b,
                f64::from(l.center().0),
                f64::from(l.center().1),
                f64::from(d),
            )
            .unwrap();
            let e = (0..3).map(|i| (p[i] - c[i]).powi(2)).sum::<f64>().sqrt();
            worst_centre_error = worst_centre_error.max(e);
        }
        // Off the optical axis, the silhouette's centre is millimetres off the sphere's.
        assert!(worst_centre_error > 1e-3, "{worst_centre_error}");
    }

    #[test]
    fn one_rim_and_the_other_box_give_the_sphere() {
        let k = camera();
        let (b, c, r): (f64, [f64; 3], f64) = (0.06, [0.07, -0.03, 0.29], 0.03);
        let d = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
        let cone = Cone {
            axis: [c[0] / d, c[1] / d, c[2] / d],
            half_angle: (r / d).asin(),
        };
        let s = sphere_from_cone_and_box(&k, &cone, 0.0, &silhouette_box(&k, c, r, b), b).unwrap();
        for (got, want) in s.centre_m.iter().zip(c) {
            assert!((got - want).abs() < 2e-6, "{:?}", s.centre_m);
        }
        assert!((s.radius_m - r).abs() < 2e-6);
        // The same from the right camera's cone and the left box.
        let d = ((c[0] - b).powi(2) + c[1] * c[1] + c[2] * c[2]).sqrt();
        let cone = Cone {
            axis: [(c[0] - b) / d, c[1] / d, c[2] / d],
            half_angle: (r / d).asin(),
        };
        let s = sphere_from_cone_and_box(&k, &cone, b, &silhouette_box(&k, c, r, 0.0), 0.0).unwrap();
        for (got, want) in s.centre_m.iter().zip(c) {
            assert!((got - want).abs() < 2e-6, "{:?}", s.centre_m);
        }
    }

    #[test]
    fn pairs_follow_rows_sizes_and_the_prior() {
        let k = camera();
        let b = 0.06;
        // Two fruit on the same rows, 0.2 m apart: without a prior either right box fits either left box by
        // rows and size; the disparity range and the cost keep each with its own.
        let fruit = [[-0.05, 0.0, 0.3], [0.06, 0.002, 0.31]];
        let left: Vec<BBox> = fruit.iter().map(|&c| silhouette_box(&k, c, 0.03, 0.0)).collect();
        let mut right: Vec<BBox> = fruit.iter().map(|&c| silhouette_box(&k, c, 0.03, b)).collect();
        right.reverse();
        let params = PairParams::for_range(0, 192);
        assert_eq!(pair_boxes(&left, &right, None, &params), vec![Some(1), Some(0)]);
        // A right box on other rows, or of another size, is no partner.
        let moved = [right[1].translated(0.0, 40.0)];
        assert_eq!(pair_boxes(&left[..1], &moved, None, &params), vec![None]);
        let r = right[1];
        let grown = [BBox::from_cxcywh(
            r.center().0,
            r.center().1,
            r.width() * 1.5,
            r.height() * 1.5,
        )];
        assert_eq!(pair_boxes(&left[..1], &grown, None, &params), vec![None]);
        // Located from the pair, within a micrometre.
        let pairs = pair_boxes(&left, &right, None, &params);
        let located = locate_fruits(&k, b, (&left, &right), &pairs, None, None);
        let first = located[0].unwrap();
        assert_eq!(first.method, LocateMethod::Pair);
        for (got, want) in first.sphere.centre_m.iter().zip(fruit[0]) {
            assert!((got - want).abs() < 2e-6);
        }
        // Without a partner or a disparity map, nothing.
        assert_eq!(
            locate_fruits(&k, b, (&left, &[]), &[None, None], None, None),
            vec![None, None]
        );
    }
}
