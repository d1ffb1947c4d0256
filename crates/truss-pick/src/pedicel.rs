//! The pedicel steps: which instance belongs to which fruit, the seed's colour–depth fusion of its pixels,
//! and the 3D centre line truss cuts on.

use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use truss_core::{DepthImage, Intrinsics, RgbImage, lab_from_srgb};

use crate::depth::median;
use crate::{PedicelMask, PickSettings};

/// A fruit as pedicel matching sees it: P3 and the growth direction in the image, and how far (pixels)
/// a pedicel's nearest pixel may be from P3.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Seeker {
    /// P3, pixels.
    pub p3: [f64; 2],
    /// q1 in the image (the bottom keypoint, or the fruit's centre, to P3), not normalised.
    pub q1: [f64; 2],
    /// The search radius, pixels.
    pub radius_px: f64,
}

/// The distance in pixels from `p` to the nearest pixel of `pixels`, and their centroid.
fn nearest_and_centroid(pixels: &[(u32, u32)], p: [f64; 2]) -> Option<(f64, [f64; 2])> {
    if pixels.is_empty() {
        return None;
    }
    let (mut best, mut sx, mut sy) = (f64::INFINITY, 0.0, 0.0);
    for &(x, y) in pixels {
        let (fx, fy) = (f64::from(x), f64::from(y));
        best = best.min((fx - p[0]).hypot(fy - p[1]));
        sx += fx;
        sy += fy;
    }
    let n = pixels.len() as f64;
    Some((best, [sx / n, sy / n]))
}

/// Step 3: each fruit's pedicel. A pedicel is a candidate for a fruit when its nearest pixel lies within
/// the seeker's radius of P3 and its centroid lies on the calyx side of P3: the cosine between q1 in the
/// image and P3 → centroid above `min_side_cos` (a pedicel grows out of the calyx, upwards or sideways;
/// one that lies on the fruit's body side passes by rather than starts here; a centroid at P3 itself
/// counts as on the calyx side). Candidates are taken nearest first over all fruit, each pedicel and each
/// fruit at most once (ties: lower fruit index, then lower pedicel index).
pub(crate) fn assign(
    seekers: &[Option<Seeker>],
    pedicels: &[Vec<(u32, u32)>],
    min_side_cos: f64,
) -> Vec<Option<usize>> {
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (f, s) in seekers.iter().enumerate() {
        let Some(s) = s else { continue };
        for (p, pixels) in pedicels.iter().enumerate() {
            let Some((dist, c)) = nearest_and_centroid(pixels, s.p3) else {
                continue;
            };
            let along = (c[0] - s.p3[0]) * s.q1[0] + (c[1] - s.p3[1]) * s.q1[1];
            let lengths = (c[0] - s.p3[0]).hypot(c[1] - s.p3[1]) * s.q1[0].hypot(s.q1[1]);
            let side = if lengths > 0.0 { along / lengths } else { 1.0 };
            if dist <= s.radius_px && side > min_side_cos {
                pairs.push((dist, f, p));
            }
        }
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let mut out = vec![None; seekers.len()];
    let mut used = vec![false; pedicels.len()];
    for (_, f, p) in pairs {
        if out[f].is_none() && !used[p] {
            out[f] = Some(p);
            used[p] = true;
        }
    }
    out
}

/// Step 4, the seed's colour–depth fusion: of the pedicel's stem-green pixels (CIELAB a* ≤
/// `stem_max_a_star`, L* ≥ `stem_min_l_star`), those with a depth within `pedicel_depth_band_m` of the
/// median of their depths. With `fill_pedicel_depth`, when fewer than `min_pedicel_pixels` are kept, the
/// green pixels without depth join them at that median (the kept pixels lie within the band of it), or
/// at `p3_depth_m` where none is kept: a pedicel behind the fruit's front lies in the depth camera's
/// shadow (the infrared pair sees it from 5 cm to the side), and it leaves the calyx at P3's depth.
/// Returns `(x, y, depth_m)` per pixel.
pub(crate) fn fuse(
    mask: &PedicelMask,
    rgb: &RgbImage,
    depth: &DepthImage,
    s: &PickSettings,
    p3_depth_m: f64,
) -> Vec<(u32, u32, f64)> {
    // 1. The stem-green pixels, with their depth where the map has one.
    let green: Vec<(u32, u32, Option<f64>)> = mask
        .pixels(depth.width(), depth.height())
        .filter_map(|(x, y)| {
            let lab = lab_from_srgb(rgb.get(x, y)?);
            (lab.a <= s.stem_max_a_star && lab.l >= s.stem_min_l_star).then(|| (x, y, depth.depth_m(x, y)))
        })
        .collect();
    // 2. Those with a depth near the median of theirs (none without a median: no pixel has depth).
    let mut depths: Vec<f64> = green.iter().filter_map(|p| p.2).collect();
    let m = median(&mut depths);
    let near = |d: f64| m.is_some_and(|m| (d - m).abs() <= s.pedicel_depth_band_m);
    let mut kept: Vec<(u32, u32, f64)> = green
        .iter()
        .filter_map(|&(x, y, d)| d.filter(|&d| near(d)).map(|d| (x, y, d)))
        .collect();
    // 3. Too few: the ones in the depth camera's shadow filled.
    if s.fill_pedicel_depth && kept.len() < s.min_pedicel_pixels {
        let fill = m.filter(|_| !kept.is_empty()).unwrap_or(p3_depth_m);
        kept.extend(
            green
                .iter()
                .filter(|p| p.2.is_none())
                .map(|&(x, y, _)| (x, y, fill)),
        );
    }
    kept
}

/// The pedicel's fused pixels as a 3D line: P4 and the centre line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PedicelLine {
    /// P4 in the image: the fused pixels' centroid, pixels.
    pub p4_px: [f64; 2],
    /// P4 in 3D: that centroid lifted with the fused pixels' median depth (eq. 2), metres.
    pub p4_m: [f64; 3],
    /// The centroid of the fused pixels' 3D points, metres.
    pub centre_m: [f64; 3],
    /// The line's direction, unit, pointing away from P3.
    pub dir: [f64; 3],
    /// The 3D points' extent along `dir` from `centre_m`, metres.
    pub extent: (f64, f64),
    /// The pedicel's radius estimated from its width: the points' spread across the line (the scatter's
    /// second principal variance λ2 of a band of width 2r is r²/3; `p²/4` restores what sampling at pixel
    /// pitch `p` takes off it), metres.
    pub radius_m: f64,
}

/// Step 5a: P4 and the centre line through the fused pixels' 3D points (each lifted with its own depth,
/// eq. 2): the principal axis of their scatter, oriented away from `p3_m`. `None` for fewer than two
/// points or a scatter with no axis (all points at one place).
pub(crate) fn centre_line(
    kept: &[(u32, u32, f64)],
    k: &Intrinsics,
    p3_m: [f64; 3],
    q1: [f64; 3],
) -> Option<PedicelLine> {
    if kept.len() < 2 {
        return None;
    }
    let n = kept.len() as f64;
    let (sx, sy) = kept
        .iter()
        .fold((0.0, 0.0), |a, p| (a.0 + f64::from(p.0), a.1 + f64::from(p.1)));
    let p4_px = [sx / n, sy / n];
    let mut depths: Vec<f64> = kept.iter().map(|p| p.2).collect();
    let z = median(&mut depths)?;
    let p4_m = k.deproject(p4_px[0], p4_px[1], z);
    let points: Vec<Vector3<f64>> = kept
        .iter()
        .map(|&(x, y, d)| Vector3::from(k.deproject(f64::from(x), f64::from(y), d)))
        .collect();
    let centre = points.iter().sum::<Vector3<f64>>() / n;
    let mut cov = Matrix3::zeros();
    for p in &points {
        let d = p - centre;
        cov += d * d.transpose();
    }
    let eig = SymmetricEigen::new(cov / n);
    let (i, &largest) = eig
        .eigenvalues
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))?;
    if !(largest.is_finite() && largest > 0.0) {
        return None;
    }
    let second = (0..3)
        .filter(|&j| j != i)
        .map(|j| eig.eigenvalues[j])
        .fold(0.0_f64, f64::max);
    let pitch = centre[2] / ((k.fx + k.fy) / 2.0);
    let radius_m = (3.0 * second.max(0.0) + pitch * pitch / 4.0).sqrt();
    let mut dir: Vector3<f64> = eig.eigenvectors.column(i).into_owned();
    let away = centre - Vector3::from(p3_m);
    let sign = if away.norm() > 0.0 && dir.dot(&away).abs() > 1e-12 {
        dir.dot(&away)
    } else {
        dir.dot(&Vector3::from(q1))
    };
    if sign < 0.0 {
        dir = -dir;
    }
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for p in &points {
        let t = (p - centre).dot(&dir);
        lo = lo.min(t);
        hi = hi.max(t);
    }
    Some(PedicelLine {
        p4_px,
        p4_m,
        centre_m: centre.into(),
        dir: dir.into(),
        extent: (lo, hi),
        radius_m,
    })
}

/// The mean depth of a cylinder's visible half behind its front, as a share of its radius: points seen
/// at lateral offset `x` lie `√(r² − x²)` in front of the axis, whose mean over `x` is `π/4 · r`.
const SURFACE_TO_AXIS: f64 = std::f64::consts::FRAC_PI_4;

/// Step 5b, truss's cut point: the foot of P3 on the centre line moved `offset_m` along it away from the
/// fruit, clamped to the visible pedicel; with `on_axis`, moved back along the view ray from the visible
/// surface the depth map sees to the pedicel's axis ([`SURFACE_TO_AXIS`] of the estimated radius).
pub(crate) fn cut_point(line: &PedicelLine, p3_m: [f64; 3], offset_m: f64, on_axis: bool) -> [f64; 3] {
    let (c, d) = (Vector3::from(line.centre_m), Vector3::from(line.dir));
    let t0 = (Vector3::from(p3_m) - c).dot(&d);
    let t = (t0 + offset_m).clamp(line.extent.0, line.extent.1);
    let cut = c + d * t;
    if on_axis && cut.norm() > 0.0 {
        (cut + cut.normalize() * (SURFACE_TO_AXIS * line.radius_m)).into()
    } else {
        cut.into()
    }
}

/// Step 5c, the cutter's approach: from the camera toward the cut point, with its component along the
/// pedicel removed (the jaws close across the stem); the view ray itself when the camera looks along the
/// pedicel.
pub(crate) fn approach(cut_m: [f64; 3], dir: [f64; 3]) -> Option<[f64; 3]> {
    let (c, d) = (Vector3::from(cut_m), Vector3::from(dir));
    let across = c - d * c.dot(&d);
    let v = if across.norm() > 1e-9 * c.norm() {
        across
    } else {
        c
    };
    (v.norm() > 0.0).then(|| (v / v.norm()).into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_pedicel_goes_to_the_nearest_fruit_once() {
        // Two fruit side by side; pedicel 0 starts at fruit 1, pedicel 1 at fruit 0; a third lies below
        // fruit 0's P3 (on its body side) and is nobody's.
        let up = [0.0, -1.0];
        let seekers = [
            Some(Seeker {
                p3: [10.0, 50.0],
                q1: up,
                radius_px: 5.0,
            }),
            Some(Seeker {
                p3: [40.0, 50.0],
                q1: up,
                radius_px: 5.0,
            }),
        ];
        let strip = |x: u32, y0: u32, y1: u32| (y0..=y1).map(|y| (x, y)).collect::<Vec<_>>();
        let pedicels = [strip(41, 30, 48), strip(10, 30, 47), strip(10, 52, 70)];
        assert_eq!(assign(&seekers, &pedicels, -0.5), vec![Some(1), Some(0)]);
        // A pedicel leaving sideways (cosine 0 to q1) is fruit 0's; one behind P3 (cosine -0.71) is not.
        let row = |y: u32, x0: u32, x1: u32| (x0..=x1).map(|x| (x, y)).collect::<Vec<_>>();
        let sideways = [row(50, 12, 30)];
        assert_eq!(assign(&seekers[..1], &sideways, -0.5), vec![Some(0)]);
        assert_eq!(assign(&seekers[..1], &sideways, 0.1), vec![None]);
        let behind = [row(54, 4, 24)]; // nearest (10, 54), 4 px; centroid (14, 54): cosine -0.71 to q1
        assert_eq!(assign(&seekers[..1], &behind, -0.5), vec![None]);
        // One pedicel near both: the nearer fruit takes it, the other gets none.
        let shared = [strip(22, 30, 49)];
        let close = [
            Some(Seeker {
                p3: [20.0, 50.0],
                q1: up,
                radius_px: 5.0,
            }),
            Some(Seeker {
                p3: [25.0, 50.0],
                q1: up,
                radius_px: 5.0,
            }),
        ];
        assert_eq!(assign(&close, &shared, -0.5), vec![Some(0), None]);
    }

    #[test]
    fn approach_is_perpendicular_to_the_pedicel() {
        let a = approach([0.1, 0.0, 0.4], [0.0, -1.0, 0.0]).unwrap_or_default();
        let n = (0.1f64).hypot(0.4);
        assert!((a[0] - 0.1 / n).abs() < 1e-12 && a[1].abs() < 1e-12 && (a[2] - 0.4 / n).abs() < 1e-12);
        // Looking straight along the pedicel: the view ray.
        let a = approach([0.0, 0.0, 0.4], [0.0, 0.0, 1.0]).unwrap_or_default();
        assert!((a[2] - 1.0).abs() < 1e-12);
    }
}
