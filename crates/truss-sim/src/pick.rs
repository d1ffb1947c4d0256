//! Picking truth of a rendered view (seed 001) and the pick preset's two-stage capture.
//!
//! Per frame and fruit with visible pixels: the five keypoints of [`crate::fruit`] and the true cut point,
//! projected, with COCO visibility — 0 when the point projects outside the image (or lies behind the
//! camera), 1 when the ray from the camera meets another surface more than
//! [`OCCLUSION_TOLERANCE_M`] before the point (a leaf, another fruit, or the fruit itself for a calyx point
//! on its far side), 2 otherwise; the fruit's own calyx never hides its keypoints, and its own pedicel
//! never hides its cut point (which lies inside it). Also the pedicel image: the id of the fruit whose
//! pedicel is seen at each pixel.
//!
//! The capture follows seed 001 §III.E: first an overview pass along the ridge with the camera at the row
//! presets' 0.40–0.50 m, then the camera moved close, 0.20–0.30 m from one truss, facing it.

use truss_core::rng::Rng;
use truss_core::{Intrinsics, Odometry, TOMATO_KEYPOINTS};
use truss_io::pick_truth::{GtFrameKeypoints, GtKeypoint, GtPickFruit};

use crate::fruit::PEDICEL_RADIUS_M;
use crate::render::{Rendered, first_hit};
use crate::scene::{Kind, Scene, label, unlabel};
use crate::{FramePlan, SimConfig};

/// A keypoint is hidden when the camera's ray to it meets another surface more than this before it,
/// metres: well above the `f32` ray-casting error at half a metre (about 0.1 mm for a grazing ray), well
/// below any occluder's thickness.
pub const OCCLUSION_TOLERANCE_M: f64 = 0.001;
/// Points nearer than this to the camera plane are behind it for projection, metres.
const NEAR_M: f64 = 0.01;

/// Frames of the pick preset's overview pass.
pub const OVERVIEW_FRAMES: usize = 4;
/// Travel between overview frames, metres: four frames cover 0.45 m of ridge, a view and a half.
pub const OVERVIEW_STEP_M: f64 = 0.15;
/// Close-ups are of trusses seen in the overview: fruit centroid within this of the overview's stretch
/// along the track, metres (less than the half-width of the view at the ridge, 0.35 m at 0.45 m).
const CLOSE_UP_REACH_M: f64 = 0.3;
/// Close-ups of the pick preset, one truss each.
pub const CLOSE_UPS: usize = 4;
/// Distance from the camera to the truss's fruit centroid in a close-up, metres (seed 001's second stage:
/// the camera moved close to one truss).
pub const CLOSE_UP_DISTANCE_M: (f64, f64) = (0.20, 0.30);
/// Random stream of the close-ups' distances.
const STREAM_CLOSE_UP: u64 = 0x91C;

/// One fruit's static picking truth.
#[must_use]
pub fn fruit_truth(scene: &Scene) -> Vec<GtPickFruit> {
    scene
        .truth
        .fruits
        .iter()
        .enumerate()
        .map(|(i, f)| {
            let g = scene.fruit(i);
            GtPickFruit {
                id: f.id,
                truss_id: f.truss_id,
                ridge: scene.truth.trusses[scene.fruit_truss[i]].ridge,
                center_m: g.center,
                axis: g.axis,
                polar_radius_m: g.polar_radius_m,
                equatorial_radius_m: g.equatorial_radius_m,
                calyx_angle_rad: g.calyx_angle_rad,
                pedicel_m: g.pedicel,
                pedicel_radius_m: PEDICEL_RADIUS_M,
                cut_m: g.cut_point(),
            }
        })
        .collect()
}

/// The picking truth of one rendered view.
#[derive(Debug, Clone)]
pub struct PickFrame {
    /// Per fruit with visible pixels, in fruit order.
    pub keypoints: Vec<GtFrameKeypoints>,
    /// Per pixel, the id of the fruit whose pedicel is seen there, 0 elsewhere (ids above 65535 are 0).
    pub pedicels: Vec<u16>,
}

/// A track-frame point seen by the camera at `camera`: projected, with its visibility; `skip` names the
/// labels that cannot hide it.
fn observe(
    scene: &Scene,
    k: &Intrinsics,
    camera: [f64; 3],
    point: [f64; 3],
    skip: &dyn Fn(u32) -> bool,
) -> GtKeypoint {
    let c = [0, 1, 2].map(|i| point[i] - camera[i]);
    let mut out = GtKeypoint {
        u: 0.0,
        v: 0.0,
        visibility: 0,
        camera_m: c,
    };
    if c[2] <= NEAR_M {
        return out;
    }
    out.u = k.fx * c[0] / c[2] + k.cx;
    out.v = k.fy * c[1] / c[2] + k.cy;
    let inside = (-0.5..f64::from(k.width) - 0.5).contains(&out.u)
        && (-0.5..f64::from(k.height) - 0.5).contains(&out.v);
    if !inside {
        return out;
    }
    let rd = [(c[0] / c[2]) as f32, (c[1] / c[2]) as f32, 1.0];
    let hidden = first_hit(scene, camera.map(|x| x as f32), rd, skip)
        .is_some_and(|(z, _)| f64::from(z) < c[2] - OCCLUSION_TOLERANCE_M);
    out.visibility = if hidden { 1 } else { 2 };
    out
}

/// The picking truth of a view from `camera` (track frame) whose exact labels are `r`.
///
/// Steps: 1. read the label image for the fruit with visible pixels and their pedicel pixels; 2. per such
/// fruit, its keypoints for this camera and its cut point, each projected and tested for occlusion by
/// casting the ray against the scene.
#[must_use]
pub fn pick_frame(scene: &Scene, r: &Rendered, k: &Intrinsics, camera: [f64; 3], frame: u64) -> PickFrame {
    // 1. Visible fruit and pedicel pixels: (fruit pixels, pedicel pixels) per fruit.
    let mut seen = std::collections::BTreeMap::<usize, (u32, u32)>::new();
    let mut pedicels = vec![0u16; r.labels.len()];
    for (i, &l) in r.labels.iter().enumerate() {
        match unlabel(l) {
            (Kind::Fruit, f) => seen.entry(f).or_default().0 += 1,
            (Kind::Pedicel, f) => {
                seen.entry(f).or_default().1 += 1;
                pedicels[i] = u16::try_from(f + 1).unwrap_or(0);
            }
            _ => {}
        }
    }
    // 2. Keypoints and cut points of the fruit seen (a fruit whose pedicel alone is seen has none).
    let visible_fruit: Vec<(usize, u32)> = seen
        .into_iter()
        .filter(|&(_, (fruit_px, _))| fruit_px > 0)
        .map(|(f, (_, pedicel_px))| (f, pedicel_px))
        .collect();
    let mut keypoints = Vec::with_capacity(visible_fruit.len());
    for (f, pedicel_px) in visible_fruit {
        let g = scene.fruit(f);
        let Some(points) = g.keypoints(camera) else {
            continue;
        };
        let own_calyx = label(Kind::Calyx, f);
        let own_pedicel = label(Kind::Pedicel, f);
        let not_calyx = |l: u32| l == own_calyx;
        let kp: [GtKeypoint; TOMATO_KEYPOINTS] = points.map(|p| observe(scene, k, camera, p, &not_calyx));
        let cut = observe(scene, k, camera, g.cut_point(), &|l| {
            l == own_calyx || l == own_pedicel
        });
        keypoints.push(GtFrameKeypoints {
            frame,
            fruit_id: f as u64 + 1,
            pedicel_px,
            keypoints: kp,
            cut,
        });
    }
    PickFrame { keypoints, pedicels }
}

/// The pick preset's schedule: [`OVERVIEW_FRAMES`] frames along the track at the ridge distance, then
/// [`CLOSE_UPS`] close-ups of the target-ridge trusses seen in the overview (fruit centroid within
/// [`CLOSE_UP_REACH_M`] of its stretch, nearest the stretch's middle first), each from [`CLOSE_UP_DISTANCE_M`] in front of the centroid, level
/// with it. Frames are a step of `1 / fps` apart; the odometry reports the true travel along the track.
#[must_use]
pub fn plan(config: &SimConfig, scene: &Scene) -> Vec<FramePlan> {
    let mut rng = Rng::new(config.seed, STREAM_CLOSE_UP);
    let mut cameras: Vec<[f64; 3]> = (0..OVERVIEW_FRAMES)
        .map(|i| [i as f64 * OVERVIEW_STEP_M, 0.0, 0.0])
        .collect();
    let stretch = (OVERVIEW_FRAMES.saturating_sub(1)) as f64 * OVERVIEW_STEP_M;
    let middle = 0.5 * stretch;
    let mut trusses: Vec<[f64; 3]> = scene
        .truth
        .trusses
        .iter()
        .filter(|t| {
            t.ridge == 0 && (-CLOSE_UP_REACH_M..=stretch + CLOSE_UP_REACH_M).contains(&t.position_m[0])
        })
        .map(|t| t.position_m)
        .collect();
    trusses.sort_by(|a, b| (a[0] - middle).abs().total_cmp(&(b[0] - middle).abs()));
    for t in trusses.into_iter().take(CLOSE_UPS) {
        let distance = rng.uniform(CLOSE_UP_DISTANCE_M.0, CLOSE_UP_DISTANCE_M.1);
        cameras.push([t[0], t[1], t[2] - distance]);
    }
    cameras
        .into_iter()
        .enumerate()
        .map(|(n, c)| FramePlan {
            index: n as u64,
            timestamp_s: n as f64 / config.fps,
            true_x_m: c[0],
            true_yz_m: [c[1], c[2]],
            odometry: Odometry {
                x_m: c[0],
                ..Odometry::default()
            },
        })
        .collect()
}
