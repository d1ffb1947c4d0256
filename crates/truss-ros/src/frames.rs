//! A recording as a stream of truss frames ([`RecordingSource`], a [`FrameSource`]).
//!
//! Messages arrive in file order; colour frames wait in a short queue until their depth partner and the
//! odometry after their stamp have arrived (or the recording ends), then leave as frames:
//! 1. colour and depth paired by nearest stamp within the tolerance (default half the colour period);
//! 2. depth not already in the colour camera registered into it ([`register_depth`]);
//! 3. odometry interpolated to the colour stamp (position linearly, yaw on the circle), moved along the TF
//!    tree to `--camera-frame` when one is named, then expressed from the first frame's pose: `x_m` travel
//!    along the initial heading, `y_m` to its left, `yaw_rad` turned since (a run directory's `odom_*`
//!    columns, docs/design.md §3);
//! 4. frame index `round((t − t₀) / period)`, so dropped frames leave gaps as in a run directory.
//!
//! Memory: the queue holds at most [`MAX_IN_FLIGHT`] decoded frames.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};

use truss_core::{Camera, DepthImage, Frame, FrameIndex, Odometry, RgbImage};
use truss_io::{FrameSource, IoError};

use crate::imaging::{self, DEPTH_SCALE_M};
use crate::messages::{self, CameraInfoMsg, CompressedMsg, ImageMsg, PoseMsg, Transform};
use crate::register::{CameraModel, TfTree, register_depth};
use crate::select::{Selection, TopicFlags, select, types};
use crate::{RawMessage, Recording, RosError, Value};

/// Most colour frames waiting for their depth and odometry; past it the oldest leaves with what is known.
pub const MAX_IN_FLIGHT: usize = 32;
/// Colour stamps the period is estimated from (their median interval).
const PERIOD_SAMPLES: usize = 8;
/// Messages read while looking for the colour camera_info before giving up.
const MAX_BEFORE_INFO: usize = 2000;

/// Settings of a [`RecordingSource`].
#[derive(Debug, Clone, Default)]
pub struct SourceOptions {
    /// Topics named on the command line.
    pub topics: TopicFlags,
    /// Colour–depth pairing tolerance, seconds (default: half the colour period).
    pub pair_tolerance_s: Option<f64>,
}

/// What the stream skipped or approximated, for the report.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct SourceStats {
    /// Frames handed out.
    pub frames: u64,
    /// Colour frames without a depth image within the tolerance.
    pub color_unpaired: u64,
    /// Depth images no colour frame took.
    pub depth_unpaired: u64,
    /// Colour images whose stamp did not increase, skipped.
    pub out_of_order: u64,
    /// Frames whose stamp was outside the odometry's time span (odometry held at its end).
    pub odometry_clamped: u64,
    /// Frame indices missing between handed-out frames (dropped frames).
    pub frame_gaps: u64,
    /// Depth images registered into the colour camera.
    pub registered: u64,
}

struct Pending {
    stamp_ns: i64,
    rgb: RgbImage,
}

/// A recording as a [`FrameSource`].
pub struct RecordingSource {
    rec: Recording,
    sel: Selection,
    camera: Camera,
    color_model: CameraModel,
    depth_model: Option<CameraModel>,
    depth_scale_m: f64,
    tf: TfTree,
    stream_extrinsics: [Option<Transform>; 2],
    camera_frame: Option<String>,
    /// The odometry's child frame (the base), the start of the TF lookup to `camera_frame`.
    odom_child: Option<String>,
    tolerance_ns: Option<i64>,
    color: VecDeque<Pending>,
    depth: VecDeque<(i64, DepthImage, u64)>,
    depth_used: VecDeque<bool>,
    odom: VecDeque<(i64, [f64; 3])>,
    latest_depth_ns: Option<i64>,
    latest_odom_ns: Option<i64>,
    stamps: Vec<i64>,
    period_ns: Option<i64>,
    origin: Option<(i64, [f64; 3])>,
    first_ns: Option<i64>,
    last: Option<(FrameIndex, i64)>,
    ended: bool,
    /// A container error met while reading ahead, reported after the frames read before it.
    broken: Option<RosError>,
    failed: bool,
    backlog: VecDeque<(RawMessage, u64)>,
    stats: SourceStats,
}

impl RecordingSource {
    /// Opens a recording, picks its topics and reads up to the colour camera_info.
    ///
    /// # Errors
    /// No colour topic or camera_info, a camera_info truss cannot use, or a broken container.
    pub fn open(path: impl Into<PathBuf>, options: &SourceOptions) -> Result<Self, RosError> {
        let rec = Recording::open(path.into())?;
        Self::new(rec, options)
    }

    /// A source over an open recording.
    ///
    /// # Errors
    /// As [`RecordingSource::open`].
    pub fn new(mut rec: Recording, options: &SourceOptions) -> Result<Self, RosError> {
        let sel = select(&rec, &options.topics)?;
        let path = rec.path().to_owned();
        let missing = |message: String| RosError::Missing {
            path: path.clone(),
            message,
        };
        let info_id = sel.color_info.ok_or_else(|| {
            missing(format!(
                "no camera_info beside colour topic {}: name one with --camera-info-topic",
                rec.connections()[sel.color].topic
            ))
        })?;
        // Read ahead to the colour camera_info, keeping what comes before it.
        let mut backlog = VecDeque::new();
        let info = loop {
            let Some((m, index)) = rec.next_message()? else {
                return Err(missing(format!(
                    "camera_info topic {} has no message",
                    rec.connections()[info_id].topic
                )));
            };
            if m.connection == info_id {
                let v = rec.decode(&m, index)?;
                break content(&rec, &m, index, CameraInfoMsg::from_value(&v), "CameraInfo")?;
            }
            backlog.push_back((m, index));
            if backlog.len() > MAX_BEFORE_INFO {
                return Err(missing(format!(
                    "no camera_info on {} in the first {MAX_BEFORE_INFO} messages",
                    rec.connections()[info_id].topic
                )));
            }
        };
        let color_model = CameraModel::from_info(&info).map_err(|e| RosError::Content {
            topic: rec.connections()[info_id].topic.clone(),
            index: 0,
            message: e,
        })?;
        let tolerance_ns = options.pair_tolerance_s.map(|s| (s * 1e9).round() as i64);
        Ok(Self {
            camera: color_model.camera(DEPTH_SCALE_M),
            color_model,
            depth_model: None,
            depth_scale_m: DEPTH_SCALE_M,
            tf: TfTree::default(),
            stream_extrinsics: [None, None],
            camera_frame: options.topics.camera_frame.clone(),
            odom_child: None,
            tolerance_ns,
            color: VecDeque::new(),
            depth: VecDeque::new(),
            depth_used: VecDeque::new(),
            odom: VecDeque::new(),
            latest_depth_ns: None,
            latest_odom_ns: None,
            stamps: Vec::new(),
            period_ns: None,
            origin: None,
            first_ns: None,
            last: None,
            ended: false,
            broken: None,
            failed: false,
            backlog,
            stats: SourceStats::default(),
            rec,
            sel,
        })
    }

    /// The topics in use and why.
    #[must_use]
    pub fn selection(&self) -> &Selection {
        &self.sel
    }

    /// The recording.
    #[must_use]
    pub fn recording(&self) -> &Recording {
        &self.rec
    }

    /// What was skipped or approximated so far.
    #[must_use]
    pub fn stats(&self) -> &SourceStats {
        &self.stats
    }

    /// The next frame.
    ///
    /// # Errors
    /// A broken container, a message that does not decode, an image truss cannot use.
    pub fn read_frame(&mut self) -> Result<Option<Frame>, RosError> {
        loop {
            if let Some(frame) = self.try_emit()? {
                return Ok(Some(frame));
            }
            if self.ended {
                // The frames before a break first, then the break.
                return self.broken.take().map_or(Ok(None), Err);
            }
            let next = match self.backlog.pop_front() {
                Some(m) => Ok(Some(m)),
                None => self.rec.next_message(),
            };
            match next {
                Ok(Some((m, index))) => self.take(&m, index)?,
                Ok(None) => self.ended = true,
                Err(e) => {
                    self.broken = Some(e);
                    self.ended = true;
                }
            }
        }
    }

    /// Decodes and files one message of a topic in use.
    fn take(&mut self, m: &RawMessage, index: u64) -> Result<(), RosError> {
        let c = m.connection;
        let s = &self.sel;
        let wanted = c == s.color
            || Some(c) == s.depth
            || Some(c) == s.odom
            || Some(c) == s.depth_info
            || Some(c) == s.depth_units
            || s.tf.contains(&c)
            || s.stream_extrinsics.is_some_and(|(a, b)| c == a || c == b);
        if !wanted || !self.rec.decodable(c) {
            return Ok(());
        }
        let v = self.rec.decode(m, index)?;
        let ty = self.rec.connections()[c].msgtype.clone();
        if c == self.sel.color {
            let (stamp, rgb) = self.color_image(m, index, v)?;
            if self.stamps.last().is_some_and(|&t| stamp <= t) {
                self.stats.out_of_order += 1;
                return Ok(());
            }
            if self.stamps.len() < PERIOD_SAMPLES {
                self.stamps.push(stamp);
            }
            self.color.push_back(Pending { stamp_ns: stamp, rgb });
        } else if Some(c) == self.sel.depth {
            let (stamp, depth) = self.depth_image(m, index, &ty, v)?;
            self.latest_depth_ns = Some(self.latest_depth_ns.map_or(stamp, |t| t.max(stamp)));
            self.depth.push_back((stamp, depth, index));
            self.depth_used.push_back(false);
        } else if Some(c) == self.sel.odom {
            let p = content(&self.rec, m, index, PoseMsg::from_value(&v), "odometry")?;
            if self.camera_frame.is_some() && p.child_frame_id.is_empty() {
                return Err(self.content_error(
                    m,
                    index,
                    "--camera-frame needs the odometry's child frame, and a PoseStamped has none: record \
                     nav_msgs/Odometry or leave --camera-frame out"
                        .to_owned(),
                ));
            }
            if self.odom_child.is_none() {
                self.odom_child = Some(p.child_frame_id.clone());
            }
            if self.odom.back().is_some_and(|&(t, _)| p.stamp_ns <= t) {
                return Ok(());
            }
            self.latest_odom_ns = Some(p.stamp_ns);
            let t = p.pose.translation;
            self.odom.push_back((p.stamp_ns, [t[0], t[1], p.pose.yaw()]));
        } else if Some(c) == self.sel.depth_info {
            let info = content(&self.rec, m, index, CameraInfoMsg::from_value(&v), "CameraInfo")?;
            let model = CameraModel::from_info(&info).map_err(|e| self.content_error(m, index, e))?;
            self.depth_model = Some(model);
        } else if Some(c) == self.sel.depth_units {
            if let Some(units) = messages::float_value(&v).filter(|u| *u > 0.0) {
                self.depth_scale_m = units;
                self.camera.depth_scale_m = units;
            }
        } else if self.sel.tf.contains(&c) {
            for t in messages::tf_message(&v).unwrap_or_default() {
                self.tf.insert(&t.parent, &t.child, t.transform);
            }
        } else if let Some((color_tf, _)) = self.sel.stream_extrinsics {
            let t = Transform::from_value(&v);
            self.stream_extrinsics[usize::from(c != color_tf)] = t;
        }
        Ok(())
    }

    fn content_error(&self, m: &RawMessage, index: u64, message: String) -> RosError {
        content_error(&self.rec, m, index, message)
    }

    fn color_image(&self, m: &RawMessage, index: u64, v: Value) -> Result<(i64, RgbImage), RosError> {
        let (stamp, rgb) = rgb_message(&self.rec, m, index, v)?;
        if let Some(message) = size_mismatch(&rgb, &self.color_model.intrinsics) {
            return Err(self.content_error(m, index, message));
        }
        Ok((stamp, rgb))
    }

    fn depth_image(
        &self,
        m: &RawMessage,
        index: u64,
        ty: &str,
        v: Value,
    ) -> Result<(i64, DepthImage), RosError> {
        let (stamp, depth) = if ty == types::IMAGE {
            let img = content(&self.rec, m, index, ImageMsg::from_value(v), "Image")?;
            (img.stamp_ns, imaging::raw_depth(&img, self.depth_scale_m))
        } else {
            let img = content(
                &self.rec,
                m,
                index,
                CompressedMsg::from_value(v),
                "CompressedImage",
            )?;
            (img.stamp_ns, imaging::compressed_depth(&img, self.depth_scale_m))
        };
        Ok((stamp, depth.map_err(|e| self.content_error(m, index, e))?))
    }

    /// A planar base pose `[x, y, yaw]` moved to the camera frame when `--camera-frame` names one, along the
    /// TF tree as read so far (a static `/tf_static` may be recorded after the first odometry: the frames
    /// wait for odometry beyond their stamps, so it is read by then).
    fn camera_pose(&self, base: [f64; 3]) -> Result<[f64; 3], RosError> {
        let Some(cam) = self.camera_frame.as_deref() else {
            return Ok(base);
        };
        let child = self.odom_child.as_deref().unwrap_or_default();
        let offset = self.tf.lookup(child, cam).ok_or_else(|| RosError::Missing {
            path: self.rec.path().to_owned(),
            message: format!(
                "--camera-frame {cam}: no transform from the odometry's child frame '{child}' to it on \
                 /tf_static or /tf"
            ),
        })?;
        let half = base[2] / 2.0;
        let base = Transform {
            translation: [base[0], base[1], 0.0],
            rotation: [0.0, 0.0, half.sin(), half.cos()],
        };
        let camera = base.compose(&offset);
        Ok([camera.translation[0], camera.translation[1], camera.yaw()])
    }

    fn period_ready(&mut self) -> bool {
        if self.period_ns.is_none() && (self.stamps.len() >= PERIOD_SAMPLES || self.ended) {
            let mut d: Vec<i64> = self.stamps.windows(2).map(|w| w[1] - w[0]).collect();
            d.sort_unstable();
            self.period_ns = Some(d.get(d.len() / 2).copied().unwrap_or(0).max(1));
        }
        self.period_ns.is_some()
    }

    /// The front colour frame, when everything it waits for has arrived.
    fn try_emit(&mut self) -> Result<Option<Frame>, RosError> {
        let Some(front) = self.color.front() else {
            return Ok(None);
        };
        let tc = front.stamp_ns;
        let forced = self.color.len() > MAX_IN_FLIGHT;
        if !self.period_ready() && !forced {
            return Ok(None);
        }
        let period = self.period_ns.unwrap_or(1);
        let tol = self.tolerance_ns.unwrap_or(period / 2);
        let depth_ready = self.sel.depth.is_none() || self.latest_depth_ns.is_some_and(|t| t > tc + tol);
        let odom_ready = self.sel.odom.is_none() || self.latest_odom_ns.is_some_and(|t| t >= tc);
        if !(self.ended || forced || (depth_ready && odom_ready)) {
            return Ok(None);
        }
        let Some(front) = self.color.pop_front() else {
            return Ok(None);
        };
        let depth = self.pair_depth(tc, tol)?;
        let odometry = self.odometry_at(tc)?;
        let t0 = *self.first_ns.get_or_insert(tc);
        let steps = ((tc - t0) as f64 / period as f64).round() as FrameIndex;
        let index = match self.last {
            Some((last, _)) if steps <= last => last + 1,
            _ => steps,
        };
        if let Some((last, _)) = self.last {
            self.stats.frame_gaps += index - last - 1;
        }
        self.last = Some((index, tc));
        self.stats.frames += 1;
        Ok(Some(Frame {
            index,
            timestamp_s: (tc - t0) as f64 * 1e-9,
            rgb: front.rgb,
            depth,
            odometry,
        }))
    }

    /// Step 1 and 2: the nearest depth within `tol` of `tc`, registered when it is not aligned.
    fn pair_depth(&mut self, tc: i64, tol: i64) -> Result<Option<DepthImage>, RosError> {
        if self.sel.depth.is_none() {
            return Ok(None);
        }
        // Depth too old for this frame is too old for every later one.
        while self.depth.front().is_some_and(|(t, _, _)| *t < tc - tol) {
            self.depth.pop_front();
            if self.depth_used.pop_front() == Some(false) {
                self.stats.depth_unpaired += 1;
            }
        }
        let best = self
            .depth
            .iter()
            .enumerate()
            .filter(|(i, (t, _, _))| (t - tc).abs() <= tol && !self.depth_used[*i])
            .min_by_key(|(_, (t, _, _))| (t - tc).abs())
            .map(|(i, _)| i);
        let Some(i) = best else {
            self.stats.color_unpaired += 1;
            return Ok(None);
        };
        self.depth_used[i] = true;
        let (_, depth, index) = &self.depth[i];
        let depth = DepthImage::new(
            depth.width(),
            depth.height(),
            depth.as_raw().to_vec(),
            self.depth_scale_m,
        )
        .map_err(|e| RosError::container(self.rec.path(), e.to_string()))?;
        let index = *index;
        let k = self.color_model.intrinsics;
        if self.sel.depth_aligned {
            if (depth.width(), depth.height()) != (k.width, k.height) {
                let topic = self
                    .sel
                    .depth
                    .map_or(String::new(), |d| self.rec.connections()[d].topic.clone());
                return Err(RosError::Content {
                    topic,
                    index,
                    message: format!(
                        "aligned depth is {}x{}, the colour camera {}x{}",
                        depth.width(),
                        depth.height(),
                        k.width,
                        k.height
                    ),
                });
            }
            return Ok(Some(depth));
        }
        let (model, extrinsic) = self.registration()?;
        self.stats.registered += 1;
        Ok(Some(register_depth(
            &depth,
            &model,
            &self.color_model,
            &extrinsic,
        )))
    }

    /// The depth camera and the depth → colour transform: RealSense SDK stream extrinsics (each stream's
    /// `tf/0` maps it to the device's reference stream), else the TF tree between the two images' frames.
    fn registration(&self) -> Result<(CameraModel, Transform), RosError> {
        let missing = |message: &str| RosError::Missing {
            path: self.rec.path().to_owned(),
            message: message.to_owned(),
        };
        let model = self.depth_model.ok_or_else(|| {
            missing("unaligned depth but no depth camera_info before the first depth image")
        })?;
        if let [Some(color), Some(depth)] = self.stream_extrinsics {
            return Ok((model, color.inverse().compose(&depth)));
        }
        Err(missing(
            "unaligned depth but no depth → colour extrinsic (RealSense SDK .../tf/0 topics); record \
             aligned_depth_to_color or name the topics",
        ))
    }

    /// Step 3: odometry at `tc`, moved to the camera frame, relative to the first frame's.
    fn odometry_at(&mut self, tc: i64) -> Result<Option<Odometry>, RosError> {
        if self.sel.odom.is_none() {
            return Ok(None);
        }
        while self.odom.len() > 1 && self.odom[1].0 <= tc {
            self.odom.pop_front();
        }
        let Some(&(t0, p0)) = self.odom.front() else {
            return Ok(None);
        };
        let pose = match self.odom.get(1) {
            Some(&(t1, p1)) if t0 <= tc => {
                let a = (tc - t0) as f64 / (t1 - t0) as f64;
                let dyaw = wrap(p1[2] - p0[2]);
                [
                    p0[0] + (p1[0] - p0[0]) * a,
                    p0[1] + (p1[1] - p0[1]) * a,
                    wrap(p0[2] + dyaw * a),
                ]
            }
            _ => {
                if tc != t0 {
                    self.stats.odometry_clamped += 1;
                }
                p0
            }
        };
        let pose = self.camera_pose(pose)?;
        let (_, origin) = *self.origin.get_or_insert((tc, pose));
        let (dx, dy) = (pose[0] - origin[0], pose[1] - origin[1]);
        let (s, c) = origin[2].sin_cos();
        Ok(Some(Odometry {
            x_m: dx * c + dy * s,
            y_m: -dx * s + dy * c,
            yaw_rad: wrap(pose[2] - origin[2]),
        }))
    }
}

/// An angle in (−π, π].
fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let r = a.rem_euclid(t);
    if r > std::f64::consts::PI { r - t } else { r }
}

/// What is wrong with a message's content, with its topic and index.
pub(crate) fn content_error(rec: &Recording, m: &RawMessage, index: u64, message: String) -> RosError {
    RosError::Content {
        topic: rec.connections()[m.connection].topic.clone(),
        index,
        message,
    }
}

/// A colour image message (Image or CompressedImage, by its connection's type): its stamp and pixels.
pub(crate) fn rgb_message(
    rec: &Recording,
    m: &RawMessage,
    index: u64,
    v: Value,
) -> Result<(i64, RgbImage), RosError> {
    let (stamp, rgb) = if rec.connections()[m.connection].msgtype == types::IMAGE {
        let img = content(rec, m, index, ImageMsg::from_value(v), "Image")?;
        (img.stamp_ns, imaging::raw_rgb(&img))
    } else {
        let img = content(rec, m, index, CompressedMsg::from_value(v), "CompressedImage")?;
        (img.stamp_ns, imaging::compressed_rgb(&img))
    };
    Ok((stamp, rgb.map_err(|e| content_error(rec, m, index, e))?))
}

/// Why an image does not fit its camera_info's size, if it does not.
pub(crate) fn size_mismatch(img: &RgbImage, k: &truss_core::Intrinsics) -> Option<String> {
    ((img.width(), img.height()) != (k.width, k.height)).then(|| {
        format!(
            "image is {}x{}, its camera_info says {}x{}",
            img.width(),
            img.height(),
            k.width,
            k.height
        )
    })
}

/// The typed view of a decoded message, or an error naming what it should have held.
pub(crate) fn content<T>(
    rec: &Recording,
    m: &RawMessage,
    index: u64,
    v: Option<T>,
    what: &str,
) -> Result<T, RosError> {
    v.ok_or_else(|| content_error(rec, m, index, format!("does not hold the fields of a {what}")))
}

impl FrameSource for RecordingSource {
    fn camera(&self) -> &Camera {
        &self.camera
    }

    fn next_frame(&mut self) -> Option<Result<Frame, IoError>> {
        if self.failed {
            return None;
        }
        match self.read_frame() {
            Ok(f) => f.map(Ok),
            Err(e) => {
                self.failed = true;
                Some(Err(e.into_io(self.rec.path())))
            }
        }
    }

    /// The first frame's colour stamp, when it reads as wall-clock time (on or after
    /// [`EARLIEST_WALL_CLOCK_S`]); stamps from a clock that starts at boot or at a simulation's zero
    /// give `None`.
    fn recorded_at_unix_s(&self) -> Option<i64> {
        let s = self.first_ns?.div_euclid(NS_PER_S);
        (s >= EARLIEST_WALL_CLOCK_S).then_some(s)
    }
}

/// 2000-01-01T00:00:00Z in seconds since 1970: a message stamp before it comes from a clock that started
/// at boot or at a simulation's zero (ROS `use_sim_time`), not from the wall clock, so it dates nothing.
pub const EARLIEST_WALL_CLOCK_S: i64 = 946_684_800;

/// Nanoseconds in a second.
const NS_PER_S: i64 = 1_000_000_000;

/// Whether `path` is a recording (MCAP, rosbag2 folder, ROS 1 bag) rather than a run directory (which
/// has frames.csv).
#[must_use]
pub fn is_recording(path: &Path) -> bool {
    !path.join(truss_io::paths::FRAMES).is_file() && Recording::detect(path).is_some()
}

/// The frames at `path`: a run directory's, or a recording's with `options` ([`is_recording`]).
///
/// # Errors
/// A run directory or recording that cannot be opened.
pub fn open_frames(path: &Path, options: &SourceOptions) -> Result<Box<dyn truss_io::FrameSource>, RosError> {
    Ok(if is_recording(path) {
        Box::new(RecordingSource::open(path, options)?)
    } else {
        Box::new(truss_io::RunReader::open(path)?)
    })
}
