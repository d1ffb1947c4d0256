//! Seed 001's picking pipeline for one frame, as numbered steps.

use truss_core::{Intrinsics, TOMATO_KEYPOINTS, TomatoKeypoint};

use crate::depth::{
    CALYX_DISTANCE_SHARE, calyx_on_ray, depth_direct_m, depth_on_surface_m, fruit_centre_m,
    fruit_median_depth_m, growth_directions, growth_directions_from_outline, norm, sub, unit,
};
use crate::pedicel::{PedicelLine, Seeker, approach, assign, centre_line, cut_point, fuse};
use crate::{FruitDetection, FruitPick, Geometry, Keypoint, PickError, PickInput, PickSettings, PickStatus};

/// The keypoints that must be confident: P1 and P2 give P3. The bottom gives the seed's q1 and, where
/// confident, the growth vector's sense in the image (the pedicel grows out on the calyx side; else the
/// fruit's centre gives it); the sides only refine the centre.
const NEEDED: [TomatoKeypoint; 2] = [TomatoKeypoint::P1, TomatoKeypoint::P2];

/// A fruit after steps 1–2.
#[derive(Debug, Clone, Default)]
struct Lifted {
    /// The keypoints.
    keypoints: [Keypoint; TOMATO_KEYPOINTS],
    /// P3 in the image.
    p3_px: [f64; 2],
    /// Its status so far (`None`: still a candidate).
    status: Option<PickStatus>,
    /// P3 in 3D.
    p3_m: Option<[f64; 3]>,
    /// Where the growth vector starts in the image: the bottom keypoint when confident, else the centre.
    base_px: [f64; 2],
    /// The fruit's centre in 3D.
    centre_m: Option<[f64; 3]>,
    /// truss's q1 (centre to P3), unit: the calyx facing the camera.
    q1: Option<[f64; 3]>,
    /// The other q1 the fruit's shape allows: the calyx facing away.
    q1_away: Option<[f64; 3]>,
    /// The fruit's radius, metres.
    radius_m: Option<f64>,
    /// The seed's q1 (bottom to P3), unit.
    q1_seed: Option<[f64; 3]>,
}

/// Checks the input's sizes and values.
fn check(input: &PickInput<'_>) -> Result<(), PickError> {
    let k = &input.intrinsics;
    for (what, w, h) in [
        ("the colour image", input.rgb.width(), input.rgb.height()),
        ("the depth image", input.depth.width(), input.depth.height()),
    ] {
        if (w, h) != (k.width, k.height) {
            return Err(PickError::SizeMismatch {
                what,
                found_w: w,
                found_h: h,
                width: k.width,
                height: k.height,
            });
        }
    }
    for (fruit, f) in input.fruits.iter().enumerate() {
        if f.keypoints.len() != TOMATO_KEYPOINTS {
            return Err(PickError::KeypointCount {
                fruit,
                found: f.keypoints.len(),
                expected: TOMATO_KEYPOINTS,
            });
        }
        for (i, kp) in f.keypoints.iter().enumerate() {
            for v in [kp.x, kp.y, kp.confidence] {
                if !v.is_finite() {
                    return Err(PickError::NotFinite {
                        what: format!("fruit {fruit} keypoint {i}"),
                        value: v,
                    });
                }
            }
        }
    }
    for (pedicel, m) in input.pedicels.iter().enumerate() {
        let expected = m.width.saturating_mul(m.height);
        if m.bits.len() != expected {
            return Err(PickError::MaskSize {
                pedicel,
                width: m.width,
                height: m.height,
                expected,
                found: m.bits.len(),
            });
        }
    }
    let pose = input
        .pose
        .rotation
        .iter()
        .flatten()
        .chain(&input.pose.translation_m);
    if let Some(&v) = pose.clone().find(|v| !v.is_finite()) {
        return Err(PickError::NotFinite {
            what: "the camera pose".into(),
            value: v,
        });
    }
    Ok(())
}

/// Steps 1–2 for one fruit: keypoints to 3D (eq. 1–2) with truss's depth rule, P3, q1.
fn lift(f: &FruitDetection, input: &PickInput<'_>, s: &PickSettings) -> Lifted {
    let mut keypoints = [Keypoint::default(); TOMATO_KEYPOINTS];
    keypoints.copy_from_slice(&f.keypoints[..TOMATO_KEYPOINTS]);
    let (p1, p2) = (keypoints[0], keypoints[1]);
    let mut out = Lifted {
        keypoints,
        p3_px: [(p1.x + p2.x) / 2.0, (p1.y + p2.y) / 2.0],
        ..Lifted::default()
    };
    // 1a. The keypoints the growth vector needs must be confident.
    if NEEDED
        .iter()
        .any(|k| keypoints[k.index()].confidence < s.keypoint_confidence)
    {
        out.status = Some(PickStatus::KeypointsNotConfident);
        return out;
    }
    // 1b. Their depth: the neighbourhood median on the fruit (module depth), then eq. 2.
    let Some(surface) = fruit_median_depth_m(input.depth, &f.bbox) else {
        out.status = Some(PickStatus::DepthMissing);
        return out;
    };
    let lift_one = |k: TomatoKeypoint| {
        let kp = keypoints[k.index()];
        let r = s.depth_radius_px;
        let z = depth_on_surface_m(
            input.depth,
            (kp.x, kp.y),
            r,
            surface,
            s.fruit_depth_band_m,
            s.min_depth_samples,
        )?;
        Some(input.intrinsics.deproject(kp.x, kp.y, z))
    };
    let confident = |k: TomatoKeypoint| keypoints[k.index()].confidence >= s.keypoint_confidence;
    // 2. The fruit's centre and radius (module depth); truss's q1 from the outline's keypoints where the
    //    bottom and the sides are confident, else from the centre to P3 placed on the fruit's shape, unit.
    let sides = (confident(TomatoKeypoint::Left) && confident(TomatoKeypoint::Right)).then(|| {
        let (l, r) = (
            keypoints[TomatoKeypoint::Left.index()],
            keypoints[TomatoKeypoint::Right.index()],
        );
        ([l.x, l.y], [r.x, r.y])
    });
    let k = &input.intrinsics;
    let Some((centre, radius)) = fruit_centre_m(k, &f.bbox, sides, surface) else {
        out.status = Some(PickStatus::DepthMissing);
        return out;
    };
    // The centre counts for the other fruits' clearance even if this one goes no further.
    out.centre_m = Some(centre);
    out.radius_m = Some(radius);
    let bottom = keypoints[TomatoKeypoint::Bottom.index()];
    let bottom_px = [bottom.x, bottom.y];
    let from_outline = sides
        .filter(|_| confident(TomatoKeypoint::Bottom))
        .and_then(|sides| growth_directions_from_outline(k, centre, out.p3_px, bottom_px, sides))
        .map(|(near, away)| (near, Some(away)));
    let Some((q1, q1_away)) = from_outline.or_else(|| growth_directions(k, centre, radius, out.p3_px)) else {
        out.status = Some(PickStatus::DepthMissing);
        return out;
    };
    // 2b. P3 = (P1 + P2) / 2 (seed §III.D) from their depths; where either has none on the fruit (a
    //     keypoint on the silhouette or over a hole), where P3's ray meets the fruit's shape.
    let p3 = match (lift_one(TomatoKeypoint::P1), lift_one(TomatoKeypoint::P2)) {
        (Some(a), Some(b)) => Some([0, 1, 2].map(|i| (a[i] + b[i]) / 2.0)),
        _ => calyx_on_ray(k, centre, radius, out.p3_px),
    };
    let Some(p3) = p3 else {
        out.status = Some(PickStatus::DepthMissing);
        return out;
    };
    // 2c. The seed's q1, from the bottom keypoint to P3, and the growth vector's start in the image.
    if confident(TomatoKeypoint::Bottom) {
        out.q1_seed = lift_one(TomatoKeypoint::Bottom).and_then(|b| unit(sub(p3, b)));
        out.base_px = bottom_px;
    } else {
        out.base_px = k.project(centre).map_or(bottom_px, |(u, v)| [u, v]);
    }
    out.p3_m = Some(p3);
    out.q1 = Some(q1);
    out.q1_away = q1_away;
    out
}

/// Of a fruit's two possible growth vectors, the one whose calyx point (the centre plus
/// [`CALYX_DISTANCE_SHARE`] radii along it) lies nearer the pedicel's end at the fruit: the pedicel grows
/// out of the calyx, so its 3D points tell a calyx facing away from one facing the camera.
fn facing_the_pedicel(l: &Lifted, line: &PedicelLine) -> Option<[f64; 3]> {
    let (Some(near), Some(away), Some(c), Some(r)) = (l.q1, l.q1_away, l.centre_m, l.radius_m) else {
        return l.q1;
    };
    let end = [0, 1, 2].map(|i| line.centre_m[i] + line.extent.0 * line.dir[i]);
    let calyx = |q: [f64; 3]| [0, 1, 2].map(|i| c[i] + CALYX_DISTANCE_SHARE * r * q[i]);
    let gap = |q: [f64; 3]| norm(sub(calyx(q), end));
    Some(if gap(away) < gap(near) { away } else { near })
}

/// The search radius in pixels for `radius_m` at P3's depth.
fn radius_px(k: &Intrinsics, p3_m: [f64; 3], radius_m: f64) -> f64 {
    radius_m * k.fx.max(k.fy) / p3_m[2].max(f64::MIN_POSITIVE)
}

/// Picks every fruit of one frame: seed 001's steps with truss's depth rule, pedicel matching, cut point
/// and reasons.
///
/// 1. each fruit's P1 and P2 must reach the confidence setting; the keypoints are lifted to 3D by eq. 1–2
///    with truss's depth rule (the median of on-fruit depths around each keypoint, module `depth`);
/// 2. the fruit's centre (the side keypoints' midpoint, one radius and a bit behind the fruit's median
///    depth); truss's growth vector q1 from the outline's keypoints, where the bottom and both sides are
///    confident (`depth::growth_directions_from_outline`: the axis's tilt out of the image from how far
///    P3 and the bottom lie from the outline's centre), else from the centre to P3 placed on the fruit's
///    shape (`depth::growth_direction`); P3 = (P1 + P2) / 2, or where P1 or P2 has no depth, P3's ray on the
///    fruit's shape (`depth::calyx_on_ray`); the seed's q1 from the bottom keypoint (where confident) to
///    P3, unit;
/// 3. each fruit's pedicel: the instance whose nearest pixel lies within the fruit's radius plus
///    `pedicel_search_m` of P3 and that grows out of the calyx side (`pedicel_side_min_cos`), nearest
///    first, each instance used once;
/// 4. P4 from the pedicel's pixels whose colour is stem-green and whose depth agrees with the pedicel's
///    median (the seed's fusion; with `fill_pedicel_depth`, a pedicel in the depth camera's shadow takes
///    P3's depth); the calyx's side (facing the camera or away) from the pedicel's 3D end,
///    which picks q1 between the two crossings of P3's ray with the fruit's shape;
/// 5. the seed's P = (P3 + P4) / 2 in the image, lifted with the depth read straight from the map at P;
///    truss's cut point `cut_offset_m` above P3 along the pedicel's 3D centre line (moved from the visible
///    surface to the axis with `cut_on_axis`), the pedicel direction and the cutter's approach;
/// 6. the status: the first failing step's reason, `Crowded` when another fruit's centre lies within
///    `gripper_clearance_m` of the cut point, else `Pickable`; every result also in the track frame.
///
/// # Errors
/// [`PickError`] for settings out of their domain, images that do not fit the intrinsics, a fruit without
/// five keypoints, a mask whose bits do not fill it, or values that are not finite.
pub fn pick_frame(input: &PickInput<'_>, s: &PickSettings) -> Result<Vec<FruitPick>, PickError> {
    s.validate()?;
    check(input)?;
    let k = input.intrinsics;
    // 1.–2. Keypoints to 3D, P3, q1.
    let lifted: Vec<Lifted> = input.fruits.iter().map(|f| lift(f, input, s)).collect();
    // 3. Pedicels to fruit.
    let pixels: Vec<Vec<(u32, u32)>> = input
        .pedicels
        .iter()
        .map(|m| m.pixels(k.width, k.height).collect())
        .collect();
    let seekers: Vec<Option<Seeker>> = lifted
        .iter()
        .map(|l| {
            let (p3_m, None) = (l.p3_m?, l.status) else {
                return None;
            };
            Some(Seeker {
                p3: l.p3_px,
                q1: [l.p3_px[0] - l.base_px[0], l.p3_px[1] - l.base_px[1]],
                radius_px: radius_px(&k, p3_m, s.pedicel_search_m + l.radius_m.unwrap_or(0.0)),
            })
        })
        .collect();
    let owner = assign(&seekers, &pixels, s.pedicel_side_min_cos);
    let centres: Vec<Option<[f64; 3]>> = lifted.iter().map(|l| l.centre_m).collect();
    let mut picks = Vec::with_capacity(lifted.len());
    for (i, (f, l)) in input.fruits.iter().zip(&lifted).enumerate() {
        let mut status = l.status;
        let mut camera = Geometry {
            q1: l.q1,
            q1_seed: l.q1_seed,
            centre_m: l.centre_m,
            p3_m: l.p3_m,
            ..Geometry::default()
        };
        let (mut p4_px, mut p_px) = (None, None);
        let pedicel = owner[i];
        if status.is_none() && pedicel.is_none() {
            status = Some(PickStatus::NoPedicel);
        }
        if let (None, Some(p), Some(p3_m), Some(q1)) = (status, pedicel, l.p3_m, l.q1) {
            // 4. The seed's fusion of colour and depth.
            let kept = fuse(&input.pedicels[p], input.rgb, input.depth, s, p3_m[2]);
            let line: Option<PedicelLine> = (kept.len() >= s.min_pedicel_pixels)
                .then(|| centre_line(&kept, &k, p3_m, q1))
                .flatten();
            match line {
                None => status = Some(PickStatus::PedicelHidden),
                Some(line) => {
                    // 4b. The calyx faces the camera or away from it: the growth vector whose calyx
                    //     point lies nearer the pedicel's end at the fruit.
                    camera.q1 = facing_the_pedicel(l, &line);
                    // 5. The seed's P, truss's cut point and the cutter pose.
                    p4_px = Some(line.p4_px);
                    camera.p4_m = Some(line.p4_m);
                    let p = [
                        (l.p3_px[0] + line.p4_px[0]) / 2.0,
                        (l.p3_px[1] + line.p4_px[1]) / 2.0,
                    ];
                    p_px = Some(p);
                    camera.p_seed_m =
                        depth_direct_m(input.depth, p[0], p[1]).map(|z| k.deproject(p[0], p[1], z));
                    let cut = cut_point(&line, p3_m, s.cut_offset_m, s.cut_on_axis);
                    camera.cut_m = Some(cut);
                    camera.pedicel_dir = Some(line.dir);
                    camera.approach = approach(cut, line.dir);
                    // 6. The clearance around the cut.
                    let crowded = centres
                        .iter()
                        .enumerate()
                        .any(|(j, c)| j != i && c.is_some_and(|c| norm(sub(c, cut)) < s.gripper_clearance_m));
                    status = Some(if crowded {
                        PickStatus::Crowded
                    } else {
                        PickStatus::Pickable
                    });
                }
            }
        }
        picks.push(FruitPick {
            frame: input.frame,
            fruit: i,
            class_id: f.class_id,
            class: f.class.clone(),
            score: f.score,
            keypoints: l.keypoints,
            p3_px: l.p3_px,
            p4_px,
            p_px,
            pedicel,
            track: camera.in_track(&input.pose),
            camera,
            status: status.unwrap_or(PickStatus::PedicelHidden),
        });
    }
    Ok(picks)
}
