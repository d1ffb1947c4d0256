//! Which topics of a recording truss reads, found by type and name unless named by flags, each choice with
//! its reason (`truss info` prints them).

use crate::{Connection, Recording, RosError};

/// Message types, ROS 2 spelling.
pub mod types {
    /// Raw image.
    pub const IMAGE: &str = "sensor_msgs/msg/Image";
    /// Compressed image.
    pub const COMPRESSED: &str = "sensor_msgs/msg/CompressedImage";
    /// Camera calibration.
    pub const CAMERA_INFO: &str = "sensor_msgs/msg/CameraInfo";
    /// Wheel / visual odometry.
    pub const ODOMETRY: &str = "nav_msgs/msg/Odometry";
    /// A stamped pose.
    pub const POSE_STAMPED: &str = "geometry_msgs/msg/PoseStamped";
    /// The transform tree.
    pub const TF: &str = "tf2_msgs/msg/TFMessage";
    /// A bare transform (RealSense SDK extrinsics).
    pub const TRANSFORM: &str = "geometry_msgs/msg/Transform";
    /// A float (RealSense SDK options).
    pub const FLOAT32: &str = "std_msgs/msg/Float32";
}

/// Topic names given on the command line; `None` = find by type and name.
#[derive(Debug, Clone, Default)]
pub struct TopicFlags {
    /// `--color-topic`.
    pub color: Option<String>,
    /// `--depth-topic` (`none` for no depth).
    pub depth: Option<String>,
    /// `--camera-info-topic` (the colour camera's).
    pub camera_info: Option<String>,
    /// `--odom-topic` (`none` for no odometry).
    pub odom: Option<String>,
    /// `--camera-frame`: the TF frame of the colour camera, for the odometry's base → camera offset.
    pub camera_frame: Option<String>,
}

/// The topics truss reads and why.
#[derive(Debug, Clone, PartialEq)]
pub struct Selection {
    /// Colour images.
    pub color: usize,
    /// Depth images.
    pub depth: Option<usize>,
    /// The colour camera's camera_info.
    pub color_info: Option<usize>,
    /// The depth camera's camera_info (unaligned depth).
    pub depth_info: Option<usize>,
    /// Whether depth is already in the colour camera (a RealSense `aligned_depth_to_color` topic, or one
    /// sharing the colour camera_info).
    pub depth_aligned: bool,
    /// Odometry (Odometry or PoseStamped).
    pub odom: Option<usize>,
    /// TF topics (`/tf`, `/tf_static`).
    pub tf: Vec<usize>,
    /// RealSense SDK: the depth sensor's `Depth_Units` option.
    pub depth_units: Option<usize>,
    /// RealSense SDK: the colour and depth streams' extrinsics (`.../tf/0`).
    pub stream_extrinsics: Option<(usize, usize)>,
    /// One line per choice.
    pub reasons: Vec<String>,
}

pub(crate) fn is_image(c: &Connection) -> bool {
    c.msgtype == types::IMAGE || c.msgtype == types::COMPRESSED
}

pub(crate) fn lower(c: &Connection) -> String {
    c.topic.to_ascii_lowercase()
}

/// Higher is a likelier colour stream.
fn color_score(c: &Connection) -> Option<i32> {
    let t = lower(c);
    if !is_image(c) || t.contains("depth") || t.contains("infra") || t.contains("disparity") {
        return None;
    }
    let mut s = 0;
    if t.contains("color") || t.contains("colour") || t.contains("rgb") {
        s += 4;
    }
    if c.msgtype == types::IMAGE {
        s += 2; // lossless beats the same stream as JPEG
    }
    if t.contains("image_raw") || t.ends_with("image/data") {
        s += 1;
    }
    Some(s)
}

fn depth_score(c: &Connection) -> Option<i32> {
    let t = lower(c);
    if !is_image(c) || !t.contains("depth") {
        return None;
    }
    let mut s = 0;
    if t.contains("aligned_depth_to_color") || t.contains("aligned_depth_to_colour") {
        s += 4;
    }
    if c.msgtype == types::IMAGE {
        s += 2;
    }
    Some(s)
}

/// Best by score, the first connection on ties.
pub(crate) fn best(conns: &[Connection], score: impl Fn(&Connection) -> Option<i32>) -> Option<usize> {
    let mut found: Option<(i32, usize)> = None;
    for c in conns {
        if let Some(s) = score(c)
            && found.is_none_or(|(b, _)| s > b)
        {
            found = Some((s, c.id));
        }
    }
    found.map(|(_, id)| id)
}

/// Leading path segments two topics share.
fn common_segments(a: &str, b: &str) -> usize {
    a.split('/').zip(b.split('/')).take_while(|(x, y)| x == y).count()
}

/// The connection of type `ty` whose topic shares the most leading segments with `near` (at least one
/// beyond the root), preferring names containing `hint`.
pub(crate) fn nearest(conns: &[Connection], ty: &str, near: &str, hint: &str) -> Option<usize> {
    best(conns, |c| {
        (c.msgtype == ty).then(|| {
            let shared = i32::try_from(common_segments(&c.topic, near)).unwrap_or(i32::MAX);
            shared * 2 + i32::from(c.topic.contains(hint))
        })
    })
    .filter(|&id| common_segments(&conns[id].topic, near) >= 2)
}

pub(crate) fn named(rec: &Recording, topic: &str, flag: &str) -> Result<usize, RosError> {
    rec.connections()
        .iter()
        .find(|c| c.topic == topic)
        .map(|c| c.id)
        .ok_or_else(|| RosError::Missing {
            path: rec.path().to_owned(),
            message: format!("{flag} {topic}: no such topic"),
        })
}

/// Picks the topics of `rec` truss reads, honouring `flags`.
///
/// # Errors
/// [`RosError::Missing`] for no colour image topic, or a flag naming a topic that is not there.
pub fn select(rec: &Recording, flags: &TopicFlags) -> Result<Selection, RosError> {
    let conns = rec.connections();
    let mut reasons = Vec::new();
    let color = match &flags.color {
        Some(t) => {
            reasons.push(format!("colour: {t} (--color-topic)"));
            named(rec, t, "--color-topic")?
        }
        None => {
            let id = best(conns, color_score).ok_or_else(|| RosError::Missing {
                path: rec.path().to_owned(),
                message:
                    "no colour image topic (sensor_msgs Image or CompressedImage without \"depth\" in its \
                          name); name one with --color-topic"
                        .to_owned(),
            })?;
            reasons.push(format!(
                "colour: {} ({}; named like a colour stream, raw preferred to compressed)",
                conns[id].topic, conns[id].msgtype
            ));
            id
        }
    };
    let depth = match flags.depth.as_deref() {
        Some("none") => None,
        Some(t) => {
            reasons.push(format!("depth: {t} (--depth-topic)"));
            Some(named(rec, t, "--depth-topic")?)
        }
        None => {
            let id = best(conns, depth_score);
            match id {
                Some(id) => reasons.push(format!(
                    "depth: {} ({}; \"depth\" in the name, aligned_depth_to_color preferred)",
                    conns[id].topic, conns[id].msgtype
                )),
                None => reasons.push("depth: none found (frames without depth)".to_owned()),
            }
            id
        }
    };
    let color_topic = conns[color].topic.clone();
    let color_info = match &flags.camera_info {
        Some(t) => {
            reasons.push(format!("camera_info: {t} (--camera-info-topic)"));
            Some(named(rec, t, "--camera-info-topic")?)
        }
        None => {
            let id = nearest(conns, types::CAMERA_INFO, &color_topic, "color");
            if let Some(id) = id {
                reasons.push(format!(
                    "camera_info: {} (beside the colour topic)",
                    conns[id].topic
                ));
            }
            id
        }
    };
    let depth_topic = depth.map(|d| conns[d].topic.clone());
    let depth_info = depth_topic
        .as_deref()
        .and_then(|t| nearest(conns, types::CAMERA_INFO, t, "depth"))
        .filter(|&i| Some(i) != color_info);
    let depth_aligned = depth_topic.as_deref().is_some_and(|t| {
        let t = t.to_ascii_lowercase();
        t.contains("aligned_depth_to_color") || t.contains("aligned_depth_to_colour")
    }) || depth_info.is_none();
    if let Some(t) = &depth_topic {
        reasons.push(if depth_aligned {
            format!("depth {t} is taken as aligned to colour (its name, or no camera_info of its own)")
        } else {
            format!(
                "depth {t} has its own camera_info {}: registered into the colour camera",
                depth_info.map_or("", |i| conns[i].topic.as_str())
            )
        });
    }
    let odom = match flags.odom.as_deref() {
        Some("none") => None,
        Some(t) => {
            reasons.push(format!("odometry: {t} (--odom-topic)"));
            Some(named(rec, t, "--odom-topic")?)
        }
        None => {
            let id = best(conns, |c| {
                let s = i32::from(c.topic.contains("odom"));
                if c.msgtype == types::ODOMETRY {
                    Some(4 + s)
                } else if c.msgtype == types::POSE_STAMPED {
                    Some(s)
                } else {
                    None
                }
            });
            match id {
                Some(id) => reasons.push(format!(
                    "odometry: {} ({}; Odometry preferred to PoseStamped)",
                    conns[id].topic, conns[id].msgtype
                )),
                None => reasons.push("odometry: none found (frames without odometry)".to_owned()),
            }
            id
        }
    };
    let tf = conns
        .iter()
        .filter(|c| c.msgtype == types::TF)
        .map(|c| c.id)
        .collect();
    let depth_units = depth_topic.as_deref().and_then(|t| {
        let sensor = t.split('/').take(3).collect::<Vec<_>>().join("/");
        conns
            .iter()
            .find(|c| c.msgtype == types::FLOAT32 && c.topic == format!("{sensor}/option/Depth_Units/value"))
            .map(|c| c.id)
    });
    let stream_tf = |topic: &str| {
        let stream = topic.rsplitn(3, '/').nth(2)?.to_owned();
        conns
            .iter()
            .find(|c| c.msgtype == types::TRANSFORM && c.topic == format!("{stream}/tf/0"))
            .map(|c| c.id)
    };
    let stream_extrinsics = depth_topic
        .as_deref()
        .and_then(|d| Some((stream_tf(&color_topic)?, stream_tf(d)?)));
    if let Some(u) = depth_units {
        reasons.push(format!("depth units: {} (RealSense SDK option)", conns[u].topic));
    }
    Ok(Selection {
        color,
        depth,
        color_info,
        depth_info,
        depth_aligned,
        odom,
        tf,
        depth_units,
        stream_extrinsics,
        reasons,
    })
}
