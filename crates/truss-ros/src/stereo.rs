//! A stereo pair out of a recording, for `truss stereo REC`: the left and right image topics (found by name
//! unless named), the N-th left image with the right image nearest its stamp, and both cameras'
//! camera_info (K, D, R, P: a ROS stereo calibration rectifies the pair).

use std::path::Path;

use truss_core::RgbImage;
use truss_io::CameraInfo;

use crate::frames::{content, content_error, rgb_message, size_mismatch};
use crate::messages::{CameraInfoMsg, header_stamp_ns};
use crate::register::CameraModel;
use crate::select::{best, is_image, lower, named, nearest, types};
use crate::{RawMessage, Recording, RosError};

/// Largest stamp difference between a left image and its right partner, nanoseconds: a stereo camera
/// exposes both at once (hardware-synchronised drivers stamp them equal); 5 ms is a few millimetres of
/// travel at a robot's walking pace, beyond which the pair's disparity mixes motion into depth.
pub const MAX_PAIR_OFFSET_NS: i64 = 5_000_000;

/// Right images kept while waiting for the wanted left image (the right stream may run ahead of it).
const RIGHT_KEPT: usize = 4;

/// Topic names given on the command line; `None` = find by name.
#[derive(Debug, Clone, Default)]
pub struct StereoTopics {
    /// `--left-topic`.
    pub left: Option<String>,
    /// `--right-topic`.
    pub right: Option<String>,
}

/// One stereo pair read from a recording.
#[derive(Debug, Clone)]
pub struct StereoFrame {
    /// The left image.
    pub left: RgbImage,
    /// The right image nearest the left's stamp.
    pub right: RgbImage,
    /// The left camera's calibration.
    pub left_info: CameraInfo,
    /// The right camera's calibration (its P carries −fx·baseline).
    pub right_info: CameraInfo,
    /// The left image's stamp, ns.
    pub stamp_ns: i64,
    /// The right image's stamp minus the left's, ns.
    pub right_offset_ns: i64,
    /// One line per topic choice.
    pub reasons: Vec<String>,
}

/// Names of a stereo camera's left / right streams: `stereo_image_proc`'s `left` / `right`, a RealSense's
/// infrared `infra1` (left) / `infra2`.
const SIDE_NAMES: [[&str; 2]; 2] = [["left", "infra1"], ["right", "infra2"]];

/// Higher is a likelier image stream of `side` (0 left, 1 right).
fn side_score(c: &crate::Connection, side: usize) -> Option<i32> {
    let t = lower(c);
    // A copy rectified by `stereo_image_proc` (`image_rect`, `image_rect_color`) keeps the raw camera's D and
    // R in its camera_info: rectifying it again would be wrong, so only a named topic (with --rectified) takes
    // it. A RealSense's `image_rect_raw` is rectified by the camera and says so (D = 0, R = I).
    let rectified_copy = t.contains("image_rect") && !t.contains("image_rect_raw");
    if !is_image(c)
        || t.contains("depth")
        || t.contains("disparity")
        || rectified_copy
        || !SIDE_NAMES[side].iter().any(|n| t.contains(n))
    {
        return None;
    }
    // Lossless beats the same stream compressed; raw is preferred by name.
    Some(2 * i32::from(c.msgtype == types::IMAGE) + i32::from(t.contains("image_raw")))
}

/// The connections of a pair's left / right images and their camera_infos, and a reason per choice.
struct PairTopics {
    images: [usize; 2],
    infos: [usize; 2],
    reasons: Vec<String>,
}

/// Step 1: the topics of the pair and of their camera_infos.
fn pick(rec: &Recording, topics: &StereoTopics) -> Result<PairTopics, RosError> {
    let missing = |message: String| RosError::Missing {
        path: rec.path().to_owned(),
        message,
    };
    let conns = rec.connections();
    let mut reasons = Vec::new();
    let mut images = [0; 2];
    for (side, (given, flag)) in [(&topics.left, "--left-topic"), (&topics.right, "--right-topic")]
        .into_iter()
        .enumerate()
    {
        let name = ["left", "right"][side];
        images[side] = match given {
            Some(t) => {
                reasons.push(format!("{name}: {t} ({flag})"));
                named(rec, t, flag)?
            }
            None => {
                let id = best(conns, |c| side_score(c, side)).ok_or_else(|| {
                    missing(format!(
                        "no {name} image topic (an Image or CompressedImage named with {}); name one with {flag}",
                        SIDE_NAMES[side].join(" or ")
                    ))
                })?;
                reasons.push(format!(
                    "{name}: {} (named {})",
                    conns[id].topic,
                    SIDE_NAMES[side].join(" / ")
                ));
                id
            }
        };
    }
    if images[0] == images[1] {
        return Err(missing(format!(
            "the left and right topics are both {}",
            conns[images[0]].topic
        )));
    }
    let mut infos = [0; 2];
    for side in 0..2 {
        let topic = &conns[images[side]].topic;
        infos[side] = nearest(conns, types::CAMERA_INFO, topic, "camera_info")
            .ok_or_else(|| missing(format!("no camera_info beside {topic}")))?;
        reasons.push(format!(
            "{} camera_info: {}",
            ["left", "right"][side],
            conns[infos[side]].topic
        ));
    }
    if infos[0] == infos[1] {
        return Err(missing(format!(
            "the left and right images share camera_info {}: a stereo pair needs each camera's own",
            conns[infos[0]].topic
        )));
    }
    Ok(PairTopics {
        images,
        infos,
        reasons,
    })
}

/// Which topics [`read_stereo_pair`] would read and why (`truss info`), one line each.
///
/// # Errors
/// [`RosError::Missing`] when the recording has no left / right image topic or camera_info beside one, or a
/// named topic is not there.
pub fn stereo_selection(rec: &Recording, topics: &StereoTopics) -> Result<Vec<String>, RosError> {
    pick(rec, topics).map(|p| p.reasons)
}

/// A CameraInfo message as truss's stereo calibration of one camera: K and plumb_bob D, R and P.
fn calibration(msg: &CameraInfoMsg) -> Result<CameraInfo, String> {
    let model = CameraModel::from_info(msg)?;
    let d = model.distortion;
    if d[5..].iter().any(|&c| c != 0.0) {
        return Err(
            "rational_polynomial distortion (k4..k6) cannot rectify a stereo pair; give --camera".to_owned(),
        );
    }
    let (r, p) = (msg.r, msg.p);
    if r.iter().all(|&x| x == 0.0) || p.iter().all(|&x| x == 0.0) {
        return Err(
            "R or P is zero (an uncalibrated camera): give a stereo calibration with --camera".to_owned(),
        );
    }
    let mut info = CameraInfo::mono(
        model.intrinsics,
        truss_core::Distortion {
            coefficients: [d[0], d[1], d[2], d[3], d[4]],
        },
    );
    info.rectification = std::array::from_fn(|i| std::array::from_fn(|j| r[3 * i + j]));
    info.projection = std::array::from_fn(|i| std::array::from_fn(|j| p[4 * i + j]));
    Ok(info)
}

/// Reads the stereo pair of left image `frame` (0-based, in the order of the left topic) from the
/// recording at `path`.
///
/// Steps: 1. the topics; 2. stream messages, keeping each camera_info's first message, the wanted left
/// image and the last few right images; 3. stop at the first right image stamped at or after the left's;
/// 4. the nearest right image, within [`MAX_PAIR_OFFSET_NS`]; 5. sizes checked against the camera_infos.
///
/// # Errors
/// Topics not found or named wrongly, fewer left images than `frame + 1`, no right image within
/// [`MAX_PAIR_OFFSET_NS`], a camera_info that is not a stereo calibration, an image of another size than its
/// camera_info, or a broken recording.
pub fn read_stereo_pair(path: &Path, topics: &StereoTopics, frame: u64) -> Result<StereoFrame, RosError> {
    let mut rec = Recording::open(path)?;
    // 1. Topics.
    let PairTopics {
        images,
        infos,
        reasons,
    } = pick(&rec, topics)?;
    let names: Vec<String> = rec.connections().iter().map(|c| c.topic.clone()).collect();
    let topic = |id: usize| names[id].clone();
    let (mut left_seen, mut left, mut cal) = (0u64, None, [None, None]);
    let mut rights: std::collections::VecDeque<(i64, RawMessage, u64)> = std::collections::VecDeque::new();
    let mut right_done = false;
    // 2. Stream.
    while let Some((m, index)) = rec.next_message()? {
        let c = m.connection;
        if let Some(side) = infos.iter().position(|&i| i == c) {
            if cal[side].is_none() {
                let v = rec.decode(&m, index)?;
                let msg = content(&rec, &m, index, CameraInfoMsg::from_value(&v), "CameraInfo")?;
                cal[side] = Some(calibration(&msg).map_err(|e| content_error(&rec, &m, index, e))?);
            }
        } else if c == images[0] {
            if left_seen == frame {
                left = Some(rgb_message(&rec, &m, index, rec.decode(&m, index)?)?);
            }
            left_seen += 1;
        } else if c == images[1] && !right_done {
            // The stamp read here; the pixels of the one image chosen are converted in step 4.
            let v = rec.decode(&m, index)?;
            let stamp = content(&rec, &m, index, header_stamp_ns(&v), "header stamp")?;
            rights.push_back((stamp, m, index));
            if rights.len() > RIGHT_KEPT {
                rights.pop_front();
            }
            // 3. The right candidates are complete once one reaches the left's stamp.
            right_done = left.as_ref().is_some_and(|(t, _)| stamp >= *t);
        }
        if right_done && cal.iter().all(Option::is_some) {
            break;
        }
    }
    let missing = |message: String| RosError::Missing {
        path: path.to_owned(),
        message,
    };
    let Some((stamp_ns, left)) = left else {
        return Err(missing(format!(
            "--frame {frame}: left topic {} has {left_seen} images",
            topic(images[0])
        )));
    };
    let [Some(left_info), Some(right_info)] = cal else {
        let side = usize::from(cal[0].is_some());
        return Err(missing(format!(
            "camera_info topic {} has no message",
            topic(infos[side])
        )));
    };
    // 4. The nearest right image.
    let (right_ns, m, index) = rights
        .into_iter()
        .min_by_key(|(t, _, _)| (t - stamp_ns).abs())
        .filter(|(t, _, _)| (t - stamp_ns).abs() <= MAX_PAIR_OFFSET_NS)
        .ok_or_else(|| {
            missing(format!(
                "no image on {} within {} ms of left image {frame} (stamp {stamp_ns} ns): the pair is not \
                 synchronised",
                topic(images[1]),
                MAX_PAIR_OFFSET_NS / 1_000_000
            ))
        })?;
    let (_, right) = rgb_message(&rec, &m, index, rec.decode(&m, index)?)?;
    // 5. Sizes.
    for (img, info, id) in [(&left, &left_info, images[0]), (&right, &right_info, images[1])] {
        if let Some(message) = size_mismatch(img, &info.intrinsics) {
            return Err(missing(format!("{}: {message}", topic(id))));
        }
    }
    Ok(StereoFrame {
        left,
        right,
        left_info,
        right_info,
        stamp_ns,
        right_offset_ns: right_ns - stamp_ns,
        reasons,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn info(r: [f64; 9], model: &str, d: Vec<f64>) -> CameraInfoMsg {
        CameraInfoMsg {
            frame_id: "left".to_owned(),
            width: 64,
            height: 48,
            distortion_model: model.to_owned(),
            d,
            k: [50.0, 0.0, 31.5, 0.0, 51.0, 23.5, 0.0, 0.0, 1.0],
            r,
            p: [49.0, 0.0, 30.0, -2.94, 0.0, 49.5, 22.0, 0.1, 0.0, 0.0, 1.0, 0.2],
        }
    }

    #[test]
    fn camera_info_matrices_are_read_row_major() {
        // R: 90 degrees about z, not symmetric, so a transposed read would show.
        let r = [0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0];
        let c = calibration(&info(r, "plumb_bob", vec![0.1, -0.2, 0.001, 0.002, 0.03])).unwrap();
        assert_eq!(c.rectification[0], [0.0, -1.0, 0.0]);
        assert_eq!(c.rectification[1], [1.0, 0.0, 0.0]);
        assert_eq!(c.projection[0], [49.0, 0.0, 30.0, -2.94]);
        assert_eq!(c.projection[1], [0.0, 49.5, 22.0, 0.1]);
        assert_eq!(c.projection[2], [0.0, 0.0, 1.0, 0.2]);
        assert_eq!(
            (c.intrinsics.fx, c.intrinsics.fy, c.intrinsics.cy),
            (50.0, 51.0, 23.5)
        );
        assert_eq!(c.distortion.coefficients, [0.1, -0.2, 0.001, 0.002, 0.03]);
    }

    #[test]
    fn an_uncalibrated_or_rational_camera_info_is_refused() {
        let err = calibration(&info([0.0; 9], "plumb_bob", vec![0.0; 5])).unwrap_err();
        assert!(err.contains("R or P is zero"), "{err}");
        let identity = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        let d = vec![0.1, 0.0, 0.0, 0.0, 0.0, 0.05, 0.0, 0.0];
        let err = calibration(&info(identity, "rational_polynomial", d)).unwrap_err();
        assert!(err.contains("rational_polynomial"), "{err}");
    }
}
