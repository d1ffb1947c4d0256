//! `truss bench locate`'s pipeline: 3D fruit centres from a simulated stereo run (`truss sim
//! --stereo-baseline-m`) located by every method of truss-stereo, each scored against the simulator's
//! exact centres.

use std::path::Path;

use truss_core::{BBox, Detection, Frame, Intrinsics, RgbImage};
use truss_detect::{Detector, DetectorSpec};
use truss_io::{gt_files, paths};
use truss_stereo::{
    LocateMethod, RectifiedPair, SgmParams, compute_disparity, point_from_disparity, sphere_from_boxes,
};

use crate::{PipelineError, build_detector, default_max_depth_m};

/// A detection is scored against the true fruit whose projected centre is nearest its box centre, among
/// those whose projected centre lies inside the box and whose projected diameter is within this factor of
/// the box's mean side (a background fruit seen through a gap is much smaller than the box).
pub const GT_SIZE_FACTOR: f64 = 1.6;

/// The ways of locating a fruit that are compared, in table order: key, description.
pub const LOCATE_METHODS: [(&str, &str); 9] = [
    ("box_centres", "box centres triangulated (seed 002), paired fruit"),
    ("tangent", "tangent planes of the detector's boxes, paired fruit"),
    ("truss_paired", "truss stereo, the same paired fruit"),
    ("truss", "truss stereo, every located fruit"),
    (
        "truss_rim_fit",
        "- of which from both views' rims, fitted around a first estimate",
    ),
    (
        "truss_rim",
        "- of which from both rims' cones (the rim fit refused)",
    ),
    (
        "truss_rim_box",
        "- of which from one rim and the other view's refined box (the rim fit refused)",
    ),
    (
        "truss_pair",
        "- of which from the refined boxes' tangent planes (the rim fit refused)",
    ),
    (
        "truss_disparity",
        "- of which from the matcher's disparity (no partner)",
    ),
];

/// What [`locate_run`] measured: per method of [`LOCATE_METHODS`], the errors of the fruit it located,
/// millimetres, sorted.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LocateScores {
    /// Frames used.
    pub frames: usize,
    /// Fruit detected in the left views.
    pub left_fruit: usize,
    /// Of those, paired with a right-view box.
    pub paired: usize,
    /// Errors per method, in [`LOCATE_METHODS`]' order, millimetres, ascending.
    pub errors_mm: [Vec<f64>; 9],
}

/// The fruit detections of one image.
///
/// # Errors
/// The detector failed on it.
pub fn detect_fruit(
    detector: &mut dyn Detector,
    rgb: &RgbImage,
    index: u64,
) -> Result<Vec<Detection>, PipelineError> {
    let frame = Frame {
        index,
        timestamp_s: 0.0,
        rgb: rgb.clone(),
        depth: None,
        odometry: None,
    };
    let mut out = Vec::new();
    detector.detect(&frame, &mut out)?;
    out.retain(|d| d.class.is_fruit());
    Ok(out)
}

/// Locates the fruit of every `every`-th frame of the simulated stereo run at `run` with `spec`'s
/// detections in both views, scoring fruit whose true centre is nearer than `max_depth_m`.
///
/// Per frame: 1. match; 2. detect fruit in both views; 3. pair them; 4. locate each fruit by every method
/// and score it against the nearest true fruit.
///
/// # Errors
/// A run that is not a rectified simulated pair, a detector that needs no image, or a file, matcher or
/// detector failure.
pub fn locate_run(
    run: &Path,
    spec: &DetectorSpec,
    params: &SgmParams,
    max_depth_m: f64,
    every: usize,
) -> Result<LocateScores, PipelineError> {
    let setting = |m: String| PipelineError::Setting(m);
    let camera = truss_io::read_camera(&run.join(paths::CAMERA))?;
    let st = camera.stereo.ok_or_else(|| {
        setting(format!(
            "{} is not a stereo run (simulate with --stereo-baseline-m)",
            run.display()
        ))
    })?;
    let identity = st.rotation == [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    if !identity || st.translation_m[1] != 0.0 || st.translation_m[2] != 0.0 || st.right != camera.intrinsics
    {
        return Err(setting(format!(
            "{}: truss bench locate needs a rectified simulated pair (truss sim --stereo-baseline-m)",
            run.display()
        )));
    }
    let (k, baseline) = (camera.intrinsics, st.baseline_m);
    let gt = run.join(paths::GT_DIR);
    let fruits = truss_io::read_fruits(&gt.join(gt_files::FRUITS))?;
    let poses = truss_io::read_poses(&gt.join(gt_files::POSES))?;
    if matches!(spec, DetectorSpec::Oracle(_) | DetectorSpec::File(_)) {
        return Err(setting(format!(
            "--detector {}: the right view needs an image detector (yolo, yolo-ort or color)",
            spec.describe()
        )));
    }
    let mut detector = build_detector(spec, run, &k, default_max_depth_m())?;
    let mut errors: [Vec<f64>; 9] = Default::default();
    let (mut frames, mut left_fruit, mut paired) = (0usize, 0usize, 0usize);
    for pose in poses.iter().step_by(every.max(1)) {
        if pose.yaw_rad != 0.0 || pose.y_m != 0.0 {
            return Err(setting(format!(
                "frame {}: the camera turned or moved sideways; the simulator's rows are straight",
                pose.frame
            )));
        }
        let name = format!("{:06}.png", pose.frame);
        let pair = RectifiedPair::as_given(
            truss_io::read_rgb_image(&run.join(paths::RGB_DIR).join(&name))?,
            truss_io::read_rgb_image(&run.join(paths::RIGHT_DIR).join(&name))?,
            Some((k, baseline)),
        )?;
        // 1. Match.
        let disp = compute_disparity(&pair.left, &pair.right, params)?;
        // 2. Detect.
        let [left, right] = [&pair.left_rgb, &pair.right_rgb].map(|rgb| {
            detect_fruit(detector.as_mut(), rgb, pose.frame)
                .map(|d| d.iter().map(|d| d.bbox).collect::<Vec<BBox>>())
        });
        let (left, right) = (left?, right?);
        // 3. Pair and locate, as `truss stereo` does.
        let (pairs, located) = pair.locate((&k, baseline), &disp, params, (&left, &right));
        frames += 1;
        left_fruit += left.len();
        paired += pairs.iter().flatten().count();
        // 4. Score.
        let truth: Vec<([f64; 3], f64)> = fruits
            .iter()
            .map(|f| {
                (
                    [f.position_m[0] - pose.x_m, f.position_m[1], f.position_m[2]],
                    f.diameter_m,
                )
            })
            .collect();
        for ((l, pair), found) in left.iter().zip(&pairs).zip(&located) {
            let Some(centre) = true_centre(&k, l, &truth).filter(|c| c[2] < max_depth_m) else {
                continue;
            };
            let mut score = |m: usize, p: Option<[f64; 3]>| {
                if let Some(p) = p {
                    errors[m].push(1000.0 * distance(p, centre));
                }
            };
            if let Some(j) = *pair {
                let r = &right[j];
                let (u, v) = l.center();
                let d = u - r.center().0;
                score(
                    0,
                    point_from_disparity(&k, baseline, f64::from(u), f64::from(v), f64::from(d)),
                );
                score(1, sphere_from_boxes(&k, baseline, l, r).map(|s| s.centre_m));
            }
            if let Some(found) = found {
                let by_method = match found.method {
                    LocateMethod::RimFit => 4,
                    LocateMethod::Rim => 5,
                    LocateMethod::RimAndBox => 6,
                    LocateMethod::Pair => 7,
                    LocateMethod::Disparity => 8,
                };
                if pair.is_some() && found.method != LocateMethod::Disparity {
                    score(2, Some(found.sphere.centre_m));
                }
                score(3, Some(found.sphere.centre_m));
                score(by_method, Some(found.sphere.centre_m));
            }
        }
    }
    for e in &mut errors {
        e.sort_by(f64::total_cmp);
    }
    Ok(LocateScores {
        frames,
        left_fruit,
        paired,
        errors_mm: errors,
    })
}

/// The true fruit a left box shows (see [`GT_SIZE_FACTOR`]).
fn true_centre(k: &Intrinsics, b: &BBox, truth: &[([f64; 3], f64)]) -> Option<[f64; 3]> {
    let (bu, bv) = b.center();
    let side = f64::from(b.width() + b.height()) / 2.0;
    let mut best: Option<(f64, [f64; 3])> = None;
    for &(c, diameter) in truth {
        let Some((u, v)) = k.project(c) else { continue };
        let inside = b.contains(u as f32, v as f32);
        let size = k.fx * diameter / c[2];
        if !inside || size > side * GT_SIZE_FACTOR || size * GT_SIZE_FACTOR < side {
            continue;
        }
        let dist = (u - f64::from(bu)).hypot(v - f64::from(bv));
        if best.is_none_or(|(d, _)| dist < d) {
            best = Some((dist, c));
        }
    }
    best.map(|(_, c)| c)
}

/// Euclidean distance.
fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt()
}

/// The `q`-quantile of sorted values (nearest rank; NaN for none).
#[must_use]
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    let i = ((sorted.len() as f64 - 1.0) * q).round() as usize;
    sorted.get(i).copied().unwrap_or(f64::NAN)
}
