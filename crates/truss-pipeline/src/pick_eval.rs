//! `truss eval-pick`: a pick output's `picks.csv` scored against its simulated run's picking truth.
//!
//! Per frame, the true fruit are the fruit within the arm's reach (`reach_m`, by default [`REACH_M`]) that the pose export labels
//! (`pick_oracle::labelled_fruit`: visible share and box size); the others are COCO's ignored labels (a
//! detection of one is neither right nor wrong), and detections whose own 3D centre lies beyond reach are
//! left out. Keypoint AP is COCOeval's (class-agnostic, [`TOMATO_SIGMAS`] with `truss_metrics::keypoints::oks`,
//! the box area as `s²`, greedy matching best score first, 101-point interpolated precision) with its
//! 20-detections-per-image cap lifted (`maxDets` covering every detection, as ultralytics' pose validation
//! does): an overview frame holds up to fifty fruit. The picking figures use the matches at OKS 0.5; each
//! true fruit is then scored by `truss_pick::eval` in the
//! camera frame (the truth moved there by the camera's true position, `gt/pick_cameras.csv`): growth
//! direction against the true axis, truss's cut point and the seed's P against the true pedicel's centre
//! line, success within its radius plus `success_tolerance_m`. The success rates count fruit whose pedicel
//! is visible: at least the seg export's `MIN_PEDICEL_PX` pixels in the frame. The pickable precision asks
//! the other way round: of the detections within reach that truss calls `pickable`, the share matched to
//! a true fruit and cut on its pedicel (one matched to no fruit is wrong, one matched to an ignored fruit
//! not scored).

use std::collections::BTreeMap;
use std::path::Path;

use truss_io::pick_truth::{self, GtFrameKeypoints, GtPickFruit};
use truss_io::{BoxesReader, GtBox, IoError, gt_files, paths};
use truss_metrics::detection::Selection;
use truss_metrics::keypoints::{
    ImageKeypoints, KeypointDt, KeypointGt, PCK_ALPHA, TOMATO_SIGMAS, keypoint_ap_capped, match_keypoints,
    pck_capped,
};
use truss_pick::eval::{PickErrors, PickSummary, PickTruth, angle_deg, quantile, score_pick, summarise};
use truss_pick::{FruitPick, PickSettings, PickStatus};

use crate::PipelineError;
use crate::pick::PICKS_FILE;

/// Fruit are scored within this many metres of the camera along its axis: 0.7, the counting pipeline's
/// depth gate (seed 000), beyond which lie the far side of the ridge (0.74 m and more) and the next ridge;
/// the seed's arm reaches the target ridge it faces, 0.2–0.5 m away.
pub const REACH_M: f64 = 0.7;
use crate::pick_oracle::labelled_fruit;

/// A pick output's figures against the truth.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PickEvaluation {
    /// Frames of the run scored.
    pub frames: usize,
    /// Detections in picks.csv.
    pub detections: usize,
    /// Keypoint AP at OKS 0.5 (COCOeval, [`TOMATO_SIGMAS`]); `None` without true fruit.
    pub keypoint_ap50: Option<f64>,
    /// Keypoint AP over OKS 0.50:0.05:0.95.
    pub keypoint_ap50_95: Option<f64>,
    /// PCK@0.05 over every labelled keypoint of the true fruit (a missed fruit's keypoints count as wrong).
    pub pck05: f64,
    /// The picking figures (truss's and the seed's P) over the true fruit.
    pub summary: PickSummary,
    /// Median angle of the seed's q1 (bottom keypoint to P3) to the true growth axis, degrees.
    pub seed_angle_median_deg: Option<f64>,
    /// Its 90th percentile.
    pub seed_angle_p90_deg: Option<f64>,
    /// Detections per status, in [`PickStatus::ALL`]'s order.
    pub by_status: [usize; PickStatus::ALL.len()],
    /// Why true fruit with a visible pedicel failed: the matched pick's status (`pickable` and `crowded`:
    /// a cut point off the pedicel), or `missed` when no detection matched.
    pub failures: BTreeMap<String, usize>,
    /// Detections within reach that truss calls `pickable` and that matched a true fruit or none
    /// (one matched to an ignored fruit is not scored): the claims a harvester would act on.
    pub pickable_claims: usize,
    /// Of those, the ones matched to a true fruit whose cut point lies on its pedicel (the success
    /// tolerance); a claim that matched no fruit is wrong.
    pub pickable_right: usize,
    /// The reach the figures are for, metres along the camera's axis.
    pub reach_m: f64,
    /// Detections within reach scored (the others' own centre lies beyond `reach_m`).
    pub detections_in_reach: usize,
    /// Most detections within reach of one frame: above COCOeval's 20 the keypoint AP leaves the
    /// lowest-scoring out.
    pub max_frame_detections: usize,
}

impl PickEvaluation {
    /// The seed's "successfully detected" share: true fruit a detection matched, over all true fruit.
    #[must_use]
    pub fn detected_share(&self) -> f64 {
        if self.summary.fruits == 0 {
            0.0
        } else {
            self.summary.detected as f64 / self.summary.fruits as f64
        }
    }

    /// The share of `pickable` claims that are right ([`Self::pickable_right`] over
    /// [`Self::pickable_claims`]); `None` without claims.
    #[must_use]
    pub fn pickable_precision(&self) -> Option<f64> {
        (self.pickable_claims > 0).then(|| self.pickable_right as f64 / self.pickable_claims as f64)
    }

    /// The figures as one JSON object (`truss eval-pick --json`).
    #[must_use]
    pub fn to_json(&self) -> serde_json::Value {
        let s = &self.summary;
        let statuses: serde_json::Map<String, serde_json::Value> = PickStatus::ALL
            .iter()
            .zip(self.by_status)
            .map(|(st, n)| (st.name().to_owned(), n.into()))
            .collect();
        serde_json::json!({
            "frames": self.frames,
            "detections": self.detections,
            "detections_in_reach": self.detections_in_reach,
            "max_frame_detections": self.max_frame_detections,
            "reach_m": self.reach_m,
            "fruits": s.fruits,
            "detected": s.detected,
            "detected_share": self.detected_share(),
            "pedicel_visible": s.pedicel_visible,
            "keypoint_ap50": self.keypoint_ap50,
            "keypoint_ap50_95": self.keypoint_ap50_95,
            "keypoint_sigmas": TOMATO_SIGMAS,
            "pck05": self.pck05,
            "angle_median_deg": s.angle_median_deg,
            "angle_p90_deg": s.angle_p90_deg,
            "seed_angle_median_deg": self.seed_angle_median_deg,
            "seed_angle_p90_deg": self.seed_angle_p90_deg,
            "cut_median_mm": s.cut_median_mm,
            "cut_p90_mm": s.cut_p90_mm,
            "seed_p_median_mm": s.seed_median_mm,
            "seed_p_p90_mm": s.seed_p90_mm,
            "success_rate": s.success_rate,
            "seed_success_rate": s.seed_success_rate,
            "pickable_claims": self.pickable_claims,
            "pickable_precision": self.pickable_precision(),
            "statuses": statuses,
            "failures": self.failures,
        })
    }
}

/// A run's picking truth, read once.
struct Truth {
    fruits: BTreeMap<u64, GtPickFruit>,
    keypoints: BTreeMap<u64, Vec<GtFrameKeypoints>>,
    cameras: BTreeMap<u64, [f64; 3]>,
    boxes: BTreeMap<u64, Vec<GtBox>>,
}

/// Reads `run`'s picking truth.
fn read_truth(run: &Path) -> Result<Truth, PipelineError> {
    let gt = run.join(paths::GT_DIR);
    let keypoints_path = gt.join(pick_truth::files::TOMATO_KEYPOINTS);
    if !keypoints_path.is_file() {
        return Err(PipelineError::Setting(format!(
            "{}: no picking truth (gt/{} is missing): truss eval-pick scores runs of `truss sim --preset pick`",
            run.display(),
            pick_truth::files::TOMATO_KEYPOINTS
        )));
    }
    let fruits = pick_truth::read_pick_fruits(&gt.join(pick_truth::files::PICK_FRUITS))?
        .into_iter()
        .map(|f| (f.id, f))
        .collect();
    let mut keypoints: BTreeMap<u64, Vec<GtFrameKeypoints>> = BTreeMap::new();
    for k in pick_truth::read_keypoints(&keypoints_path)? {
        keypoints.entry(k.frame).or_default().push(k);
    }
    let cameras: BTreeMap<u64, [f64; 3]> =
        pick_truth::read_pick_cameras(&gt.join(pick_truth::files::PICK_CAMERAS))?
            .into_iter()
            .collect();
    let mut reader = BoxesReader::open(&gt.join(gt_files::BOXES))?;
    let mut boxes = BTreeMap::new();
    for &frame in cameras.keys() {
        let mut b = Vec::new();
        reader.boxes_for(frame, &mut b)?;
        boxes.insert(frame, b);
    }
    Ok(Truth {
        fruits,
        keypoints,
        cameras,
        boxes,
    })
}

/// One true fruit of a frame: its label for the keypoint metrics and, when scored, its picking truth.
fn labels(truth: &Truth, frame: u64, reach_m: f64) -> Vec<(KeypointGt, Option<PickTruth>)> {
    let camera = truth.cameras.get(&frame).copied().unwrap_or_default();
    let to_camera = |p: [f64; 3]| [p[0] - camera[0], p[1] - camera[1], p[2] - camera[2]];
    let rows = truth.keypoints.get(&frame).map_or(&[][..], Vec::as_slice);
    let boxes = truth.boxes.get(&frame).map_or(&[][..], Vec::as_slice);
    let mut out = Vec::new();
    for b in boxes.iter().filter(|b| b.class.is_fruit()) {
        let (Some(row), Some(fruit)) = (rows.iter().find(|r| r.fruit_id == b.id), truth.fruits.get(&b.id))
        else {
            continue;
        };
        let centre_z = fruit.center_m[2] - camera[2];
        let scored = labelled_fruit(b) && centre_z <= reach_m;
        let keypoints = row
            .keypoints
            .iter()
            .map(|k| {
                if scored && k.visibility > 0 {
                    [k.u, k.v, f64::from(k.visibility)]
                } else {
                    [0.0; 3]
                }
            })
            .collect();
        let label = KeypointGt {
            class: 0,
            bbox: b.bbox,
            area: f64::from(b.bbox.width()) * f64::from(b.bbox.height()),
            keypoints,
        };
        let pick = scored.then(|| PickTruth {
            q1: fruit.axis,
            pedicel_m: fruit.pedicel_m.iter().map(|&p| to_camera(p)).collect(),
            pedicel_radius_m: fruit.pedicel_radius_m,
            pedicel_visible: row.pedicel_px as usize >= truss_sim::yolo_pick::MIN_PEDICEL_PX,
        });
        out.push((label, pick));
    }
    out
}

/// Whether a pick's fruit lies within reach by its own estimate (centre, else P3); a pick without 3D is
/// kept (it may be a near fruit whose depth failed).
fn in_reach(p: &FruitPick, reach_m: f64) -> bool {
    p.camera
        .centre_m
        .or(p.camera.p3_m)
        .is_none_or(|c| c[2] <= reach_m)
}

/// Detections matched per frame: no cap (COCOeval's 20 is for people; an overview frame holds up to
/// about 50 fruit).
const NO_CAP: usize = usize::MAX;

/// Scores the picks in `dir/picks.csv` against `run`'s picking truth with `settings`' success tolerance,
/// over the fruit within `reach_m` of the camera ([`REACH_M`] for the arm's reach; 0.35 for the close-ups).
///
/// Steps: 1. read the truth and the picks (a pick of a frame the run lacks is refused); 2. per frame, the
/// true fruit as keypoint labels and the picks as detections; 3. match them at OKS 0.5 and score each
/// true fruit (its matched pick, or a miss), then each `pickable` claim; 4. keypoint AP, PCK@0.05 and
/// the summary.
///
/// # Errors
/// A run without picking truth, an unreadable picks.csv, picks of frames the run does not have, or
/// settings or a reach out of their domain.
pub fn evaluate_picks(
    run: &Path,
    dir: &Path,
    settings: &PickSettings,
    reach_m: f64,
) -> Result<PickEvaluation, PipelineError> {
    settings.validate()?;
    if !(reach_m.is_finite() && reach_m > 0.0) {
        return Err(PipelineError::Setting(format!(
            "the reach {reach_m} m must be a positive number of metres"
        )));
    }
    // 1. Truth and picks.
    let truth = read_truth(run)?;
    let path = dir.join(PICKS_FILE);
    let file = std::fs::File::open(&path).map_err(|e| IoError::os(&path, e))?;
    let picks = truss_pick::read_picks(std::io::BufReader::new(file))?;
    let mut by_frame: BTreeMap<u64, Vec<&FruitPick>> = BTreeMap::new();
    let mut eval = PickEvaluation {
        detections: picks.len(),
        reach_m,
        ..PickEvaluation::default()
    };
    for p in &picks {
        if !truth.cameras.contains_key(&p.frame) {
            return Err(PipelineError::Setting(format!(
                "{}: names frame {}, which {} does not have: the picks are not this run's",
                path.display(),
                p.frame,
                run.display()
            )));
        }
        if let Some(i) = PickStatus::ALL.iter().position(|&s| s == p.status) {
            eval.by_status[i] += 1;
        }
        by_frame.entry(p.frame).or_default().push(p);
    }
    let mut images = Vec::new();
    let mut errors: Vec<PickErrors> = Vec::new();
    let mut seed_angles = Vec::new();
    for &frame in truth.cameras.keys() {
        // 2. Labels and detections.
        let (gt, picking): (Vec<KeypointGt>, Vec<Option<PickTruth>>) =
            labels(&truth, frame, reach_m).into_iter().unzip();
        let dets: Vec<&FruitPick> = by_frame
            .get(&frame)
            .map_or(&[][..], Vec::as_slice)
            .iter()
            .copied()
            .filter(|p| in_reach(p, reach_m))
            .collect();
        eval.detections_in_reach += dets.len();
        eval.max_frame_detections = eval.max_frame_detections.max(dets.len());
        let image = ImageKeypoints {
            gt,
            dt: dets
                .iter()
                .map(|p| KeypointDt {
                    class: 0,
                    score: p.score,
                    keypoints: p.keypoints.iter().map(|k| [k.x, k.y, k.confidence]).collect(),
                })
                .collect(),
        };
        // 3. COCOeval's matches; each scored true fruit's pick is the one matched at OKS 0.5.
        let m = match_keypoints(&image, &Selection::Class(0), &TOMATO_SIGMAS, NO_CAP);
        let mut matched: Vec<Option<usize>> = vec![None; image.gt.len()];
        let mut matched_by: Vec<Option<usize>> = vec![None; dets.len()];
        for (k, pos) in m.matches[0].iter().enumerate() {
            if let Some(pos) = *pos {
                matched[m.gt[pos]] = Some(m.dt[k]);
                matched_by[m.dt[k]] = Some(m.gt[pos]);
            }
        }
        let mut right = vec![false; picking.len()];
        for (g, t) in picking.iter().enumerate() {
            let Some(t) = t else { continue };
            let pick = matched[g].map(|d| &dets[d].camera);
            let e = score_pick(pick, t, settings);
            right[g] = e.success;
            if e.pedicel_visible && !e.success {
                let why = matched[g].map_or("missed", |d| dets[d].status.name());
                *eval.failures.entry(why.to_owned()).or_default() += 1;
            }
            errors.push(e);
            if let Some(a) = pick.and_then(|p| p.q1_seed).and_then(|q| angle_deg(q, t.q1)) {
                seed_angles.push(a);
            }
        }
        // 3b. The pickable claims: right on a true fruit's pedicel, wrong on no fruit, unscored on an
        //     ignored one.
        for (d, p) in dets.iter().enumerate() {
            if p.status != PickStatus::Pickable {
                continue;
            }
            match matched_by[d] {
                Some(g) if picking[g].is_none() => {}
                Some(g) => {
                    eval.pickable_claims += 1;
                    eval.pickable_right += usize::from(right[g]);
                }
                None => eval.pickable_claims += 1,
            }
        }
        images.push(image);
    }
    // 4. The figures: keypoint AP and PCK as truss-metrics computes them (COCOeval's), without the cap.
    let select = Selection::Class(0);
    let refused = |e: truss_metrics::keypoints::KeypointError| PipelineError::Setting(e.to_string());
    let ap = keypoint_ap_capped(&images, &select, &TOMATO_SIGMAS, NO_CAP).map_err(refused)?;
    let pck = pck_capped(&images, &select, &TOMATO_SIGMAS, PCK_ALPHA, NO_CAP).map_err(refused)?;
    eval.frames = images.len();
    eval.keypoint_ap50 = ap.ap50;
    eval.keypoint_ap50_95 = ap.ap50_95;
    eval.pck05 = pck.pck;
    eval.summary = summarise(&errors);
    eval.seed_angle_median_deg = quantile(&seed_angles, 0.5);
    eval.seed_angle_p90_deg = quantile(&seed_angles, 0.9);
    Ok(eval)
}
