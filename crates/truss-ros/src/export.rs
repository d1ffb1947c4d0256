//! `truss export --mcap`: a run's frames as a ROS 2 MCAP recording in realsense-ros's layout (the one
//! [`crate::RecordingSource`] reads back), with a count's results as Foxglove schemas beside them:
//! `foxglove.ImageAnnotations` (each track's box, id and counts on its frames) and `foxglove.SceneUpdate`
//! (the counted fruit in 3D, in the track frame), so a count opens in Foxglove and scrubs.

use std::collections::BTreeMap;
use std::path::Path;

use mcap::records::MessageHeader;
use truss_core::{FruitRecord, TupleRow};
use truss_io::{FrameSource, MotRecord};

use crate::RosError;
use crate::cdr_write::{self, NS_PER_S};

/// Topics of the export, realsense-ros 2 names.
pub mod topics {
    /// Colour images (`sensor_msgs/Image`, rgb8).
    pub const COLOR: &str = "/camera/color/image_raw";
    /// Colour camera_info.
    pub const COLOR_INFO: &str = "/camera/color/camera_info";
    /// Depth aligned to colour (`sensor_msgs/Image`, 16UC1 in the run's depth unit).
    pub const DEPTH: &str = "/camera/aligned_depth_to_color/image_raw";
    /// Depth camera_info (the colour camera's: the depth is aligned).
    pub const DEPTH_INFO: &str = "/camera/aligned_depth_to_color/camera_info";
    /// Wheel odometry (`nav_msgs/Odometry`): the run's (x, y, yaw).
    pub const ODOM: &str = "/odom";
    /// The base → camera transform.
    pub const TF_STATIC: &str = "/tf_static";
    /// Track boxes with ids and counts (`foxglove.ImageAnnotations`).
    pub const TRACKS: &str = "/truss/tracks";
    /// Counted fruit in 3D (`foxglove.SceneUpdate`).
    pub const FRUITS: &str = "/truss/fruits";
}

/// The camera's TF frame.
const CAMERA_FRAME: &str = "camera_color_optical_frame";
/// The frame counted fruit positions are in (along the travel, down, away from the path).
const TRACK_FRAME: &str = "truss_track";
/// Bytes of an MCAP chunk before it is compressed and closed: a few 1280x720 frames.
const CHUNK_BYTES: u64 = 8 << 20;
/// realsense-ros's optical frame on the base: 0.5 m up, 0.2 m to the right, looking sideways (x right,
/// y down, z out of the row side) — the layout of the committed fixtures the reader is tested on.
const BASE_TO_CAMERA: ([f64; 3], [f64; 4]) = ([0.0, -0.2, 0.5], [-0.5, 0.5, -0.5, 0.5]);
/// Radius of a counted fruit's marker, metres.
const FRUIT_MARKER_RADIUS_M: f64 = 0.03;

/// A count to draw over the frames: its tuples (counts per truss id), tracks and fruit.
#[derive(Debug, Clone, Default)]
pub struct CountOverlay {
    /// tuples.csv.
    pub tuples: Vec<TupleRow>,
    /// tracks_mot.txt (1-based frames).
    pub tracks: Vec<MotRecord>,
    /// fruits.csv.
    pub fruits: Vec<FruitRecord>,
}

/// What [`export_mcap`] wrote.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ExportStats {
    /// Frames written.
    pub frames: u64,
    /// Messages written, all topics.
    pub messages: u64,
}

/// The MCAP writer with its channels, by topic.
struct Out {
    w: mcap::Writer<truss_io::AtomicFile>,
    channels: BTreeMap<&'static str, u16>,
    sequence: u32,
    messages: u64,
}

impl Out {
    fn channel(
        &mut self,
        topic: &'static str,
        schema: &str,
        encoding: &str,
        data: &[u8],
        msg_encoding: &str,
    ) -> Result<(), mcap::McapError> {
        let schema_id = self.w.add_schema(schema, encoding, data)?;
        let id = self
            .w
            .add_channel(schema_id, topic, msg_encoding, &BTreeMap::new())?;
        self.channels.insert(topic, id);
        Ok(())
    }

    fn write(&mut self, topic: &str, stamp_ns: i64, data: &[u8]) -> Result<(), mcap::McapError> {
        self.sequence += 1;
        self.messages += 1;
        #[allow(clippy::cast_sign_loss)] // clamped at 0
        let t = stamp_ns.max(0) as u64;
        let header = MessageHeader {
            channel_id: self.channels[topic],
            sequence: self.sequence,
            log_time: t,
            publish_time: t,
        };
        self.w.write_to_known_channel(&header, data)
    }
}

fn ros2(ty: &str) -> Result<String, RosError> {
    cdr_write::schema(ty).ok_or_else(|| RosError::container(ty, "no built-in definition"))
}

/// A Foxglove schema in JSON Schema form: the name is what Foxglove's panels go by; the object accepts
/// the fields truss writes.
fn foxglove_schema(name: &str) -> String {
    format!("{{\"title\":\"{name}\",\"type\":\"object\"}}")
}

fn time_json(stamp_ns: i64) -> serde_json::Value {
    serde_json::json!({"sec": stamp_ns.div_euclid(NS_PER_S), "nsec": stamp_ns.rem_euclid(NS_PER_S)})
}

/// One frame's track boxes as `foxglove.ImageAnnotations`: a line loop and a label `#id nM nI` each.
fn annotations(stamp_ns: i64, boxes: &[&MotRecord], counts: &BTreeMap<u64, (u32, u32)>) -> Vec<u8> {
    let t = time_json(stamp_ns);
    let colour = serde_json::json!({"r": 0.0, "g": 0.8, "b": 1.0, "a": 1.0});
    let points: Vec<_> = boxes
        .iter()
        .map(|r| {
            let b = &r.bbox;
            serde_json::json!({"timestamp": t, "type": 2, "thickness": 2.0, "outline_color": colour,
                "outline_colors": [], "fill_color": {"r": 0.0, "g": 0.0, "b": 0.0, "a": 0.0},
                "points": [{"x": b.x1, "y": b.y1}, {"x": b.x2, "y": b.y1}, {"x": b.x2, "y": b.y2}, {"x": b.x1, "y": b.y2}]})
        })
        .collect();
    let texts: Vec<_> = boxes
        .iter()
        .map(|r| {
            let (m, i) = counts.get(&r.id).copied().unwrap_or((0, 0));
            serde_json::json!({"timestamp": t, "position": {"x": r.bbox.x1, "y": r.bbox.y1}, "text": format!("#{} {m}M {i}I", r.id),
                "font_size": 14.0, "text_color": {"r": 1.0, "g": 1.0, "b": 1.0, "a": 1.0},
                "background_color": {"r": 0.0, "g": 0.0, "b": 0.0, "a": 0.6}})
        })
        .collect();
    serde_json::json!({"circles": [], "points": points, "texts": texts})
        .to_string()
        .into_bytes()
}

/// The counted fruit as one `foxglove.SceneUpdate` entity of spheres (red mature, green immature).
fn scene(stamp_ns: i64, fruits: &[FruitRecord]) -> Vec<u8> {
    let d = 2.0 * FRUIT_MARKER_RADIUS_M;
    let spheres: Vec<_> = fruits
        .iter()
        .map(|f| {
            let colour = if f.mature {
                serde_json::json!({"r": 0.85, "g": 0.1, "b": 0.1, "a": 1.0})
            } else {
                serde_json::json!({"r": 0.1, "g": 0.7, "b": 0.1, "a": 1.0})
            };
            serde_json::json!({"pose": {"position": {"x": f.x_m, "y": f.y_m, "z": f.z_m},
                "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
                "size": {"x": d, "y": d, "z": d}, "color": colour})
        })
        .collect();
    serde_json::json!({"deletions": [], "entities": [{"timestamp": time_json(stamp_ns), "frame_id": TRACK_FRAME,
        "id": "counted_fruit", "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": false, "metadata": [],
        "arrows": [], "cubes": [], "spheres": spheres, "cylinders": [], "lines": [], "triangles": [],
        "texts": [], "models": []}]})
    .to_string()
    .into_bytes()
}

/// Writes every frame of `source` into the MCAP file `out` (whole or not at all), stamped `epoch_ns` +
/// each frame's time, with `count`'s tracks and fruit when given. Steps: 1. channels; 2. the static
/// transform; 3. per frame its camera_info, colour, depth, odometry and track boxes; 4. the fruit.
///
/// # Errors
/// A frame that cannot be read, or the file cannot be written.
pub fn export_mcap(
    source: &mut dyn FrameSource,
    out: &Path,
    epoch_ns: i64,
    count: Option<&CountOverlay>,
) -> Result<ExportStats, RosError> {
    let mcap_err = |e: mcap::McapError| RosError::container(out, e.to_string());
    let file = truss_io::AtomicFile::create(out).map_err(|e| RosError::container(out, e.to_string()))?;
    let options = mcap::WriteOptions::new()
        .profile("ros2")
        .library(concat!("truss ", env!("CARGO_PKG_VERSION")))
        .compression(Some(mcap::Compression::Zstd))
        .chunk_size(Some(CHUNK_BYTES));
    let mut o = Out {
        w: options.create(file).map_err(mcap_err)?,
        channels: BTreeMap::new(),
        sequence: 0,
        messages: 0,
    };
    // 1. Channels.
    let (image, info, odom, tf) = (
        ros2("sensor_msgs/msg/Image")?,
        ros2("sensor_msgs/msg/CameraInfo")?,
        ros2("nav_msgs/msg/Odometry")?,
        ros2("tf2_msgs/msg/TFMessage")?,
    );
    let ros =
        |o: &mut Out, topic, ty: &str, def: &str| o.channel(topic, ty, "ros2msg", def.as_bytes(), "cdr");
    ros(&mut o, topics::TF_STATIC, "tf2_msgs/msg/TFMessage", &tf).map_err(mcap_err)?;
    ros(&mut o, topics::COLOR_INFO, "sensor_msgs/msg/CameraInfo", &info).map_err(mcap_err)?;
    ros(&mut o, topics::COLOR, "sensor_msgs/msg/Image", &image).map_err(mcap_err)?;
    ros(&mut o, topics::DEPTH_INFO, "sensor_msgs/msg/CameraInfo", &info).map_err(mcap_err)?;
    ros(&mut o, topics::DEPTH, "sensor_msgs/msg/Image", &image).map_err(mcap_err)?;
    ros(&mut o, topics::ODOM, "nav_msgs/msg/Odometry", &odom).map_err(mcap_err)?;
    if count.is_some() {
        for (topic, name) in [
            (topics::TRACKS, "foxglove.ImageAnnotations"),
            (topics::FRUITS, "foxglove.SceneUpdate"),
        ] {
            o.channel(
                topic,
                name,
                "jsonschema",
                foxglove_schema(name).as_bytes(),
                "json",
            )
            .map_err(mcap_err)?;
        }
    }
    // 2. The static transform.
    let (translation, rotation) = BASE_TO_CAMERA;
    let msg = cdr_write::tf(epoch_ns, "base_link", CAMERA_FRAME, translation, rotation);
    o.write(topics::TF_STATIC, epoch_ns, &msg).map_err(mcap_err)?;
    // 3. The frames, each stream a microsecond after the one before (as a driver publishes them).
    let k = source.camera().intrinsics;
    let d = source.camera().distortion.coefficients;
    let counts: BTreeMap<u64, (u32, u32)> = count
        .map(|c| c.tuples.iter().map(|t| (t.id, (t.mature, t.immature))).collect())
        .unwrap_or_default();
    let mut boxes: BTreeMap<u64, Vec<&MotRecord>> = BTreeMap::new();
    for r in count.map_or(&[][..], |c| &c.tracks) {
        boxes.entry(r.frame.saturating_sub(1)).or_default().push(r);
    }
    let mut stats = ExportStats::default();
    let mut last_ns = epoch_ns;
    while let Some(frame) = source.next_frame() {
        let frame = frame.map_err(|e| RosError::container(out, e.to_string()))?;
        #[allow(clippy::cast_possible_truncation)] // seconds of a run
        let t = epoch_ns + (frame.timestamp_s * 1e9).round() as i64;
        last_ns = t;
        let info = cdr_write::camera_info(t, CAMERA_FRAME, &k, d);
        o.write(topics::COLOR_INFO, t, &info).map_err(mcap_err)?;
        let rgb = &frame.rgb;
        let msg = cdr_write::image(t, CAMERA_FRAME, rgb.width(), rgb.height(), "rgb8", rgb.as_bytes());
        o.write(topics::COLOR, t + 1_000, &msg).map_err(mcap_err)?;
        if let Some(depth) = &frame.depth {
            o.write(topics::DEPTH_INFO, t + 3_000, &info).map_err(mcap_err)?;
            let bytes: Vec<u8> = depth.as_raw().iter().flat_map(|v| v.to_le_bytes()).collect();
            let msg = cdr_write::image(t, CAMERA_FRAME, depth.width(), depth.height(), "16UC1", &bytes);
            o.write(topics::DEPTH, t + 4_000, &msg).map_err(mcap_err)?;
        }
        if let Some(p) = &frame.odometry {
            let msg = cdr_write::odometry(t, "odom", "base_link", p.x_m, p.y_m, p.yaw_rad);
            o.write(topics::ODOM, t + 5_000, &msg).map_err(mcap_err)?;
        }
        if count.is_some() {
            let frame_boxes = boxes.get(&frame.index).map_or(&[][..], Vec::as_slice);
            o.write(topics::TRACKS, t + 6_000, &annotations(t, frame_boxes, &counts))
                .map_err(mcap_err)?;
        }
        stats.frames += 1;
    }
    // 4. The counted fruit, once, at the last frame.
    if let Some(c) = count {
        o.write(topics::FRUITS, last_ns + 7_000, &scene(last_ns, &c.fruits))
            .map_err(mcap_err)?;
    }
    stats.messages = o.messages;
    o.w.finish().map_err(mcap_err)?;
    let Out { w, .. } = o;
    w.into_inner()
        .commit()
        .map_err(|e| RosError::container(out, e.to_string()))?;
    Ok(stats)
}
