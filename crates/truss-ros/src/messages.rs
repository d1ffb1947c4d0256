//! The message types truss reads, taken out of decoded [`Value`]s: `sensor_msgs` Image, CompressedImage and
//! CameraInfo, `nav_msgs/Odometry`, `geometry_msgs` PoseStamped and Transform(Stamped), `tf2_msgs/TFMessage`,
//! `std_msgs/Float32`. ROS 1 and ROS 2 spellings alike (`K` / `k`, `secs` / `sec`).

use crate::decode::Value;

/// Nanoseconds since the epoch of a `{sec, nanosec}` (or ROS 1 `{secs, nsecs}`) value.
#[must_use]
pub fn stamp_ns(v: &Value) -> Option<i64> {
    let sec = v.field("sec").or_else(|| v.field("secs"))?.as_i64()?;
    let nsec = v.field("nanosec").or_else(|| v.field("nsecs"))?.as_i64()?;
    Some(sec * 1_000_000_000 + nsec)
}

/// The stamp of a message's header, ns.
#[must_use]
pub fn header_stamp_ns(v: &Value) -> Option<i64> {
    stamp_ns(v.field("header")?.field("stamp")?)
}

/// A header's stamp and frame id.
fn header(v: &Value) -> Option<(i64, String)> {
    let h = v.field("header")?;
    Some((
        stamp_ns(h.field("stamp")?)?,
        h.field("frame_id")?.as_str()?.to_owned(),
    ))
}

fn u32_field(v: &Value, name: &str) -> Option<u32> {
    u32::try_from(v.field(name)?.as_i64()?).ok()
}

fn floats(v: &Value) -> Option<Vec<f64>> {
    match v {
        Value::Array(a) => a.iter().map(Value::as_f64).collect(),
        Value::Bytes(b) => Some(b.iter().map(|&x| f64::from(x)).collect()),
        _ => None,
    }
}

/// A fixed-size float array field.
fn fixed<const N: usize>(v: &Value, name: &str) -> Option<[f64; N]> {
    floats(v.field(name)?)?.try_into().ok()
}

fn take_bytes(v: Value, name: &str) -> Option<Vec<u8>> {
    let Value::Struct(fields) = v else {
        return None;
    };
    fields
        .into_iter()
        .find(|(n, _)| n == name)
        .and_then(|(_, v)| match v {
            Value::Bytes(b) => Some(b),
            _ => None,
        })
}

/// `sensor_msgs/Image`.
#[derive(Debug, Clone, PartialEq)]
pub struct ImageMsg {
    /// Header stamp, ns.
    pub stamp_ns: i64,
    /// Header frame id.
    pub frame_id: String,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Pixel encoding (`rgb8`, `16UC1`, ...).
    pub encoding: String,
    /// Whether multi-byte pixels are big-endian.
    pub is_bigendian: bool,
    /// Bytes per row.
    pub step: u32,
    /// Pixels.
    pub data: Vec<u8>,
}

impl ImageMsg {
    /// From a decoded message (consumed: the pixels move, they are not copied).
    #[must_use]
    pub fn from_value(v: Value) -> Option<Self> {
        let (stamp_ns, frame_id) = header(&v)?;
        let width = u32_field(&v, "width")?;
        let height = u32_field(&v, "height")?;
        let encoding = v.field("encoding")?.as_str()?.to_owned();
        let is_bigendian = v.field("is_bigendian")?.as_i64()? != 0;
        let step = u32_field(&v, "step")?;
        let data = take_bytes(v, "data")?;
        Some(Self {
            stamp_ns,
            frame_id,
            width,
            height,
            encoding,
            is_bigendian,
            step,
            data,
        })
    }
}

/// `sensor_msgs/CompressedImage`.
#[derive(Debug, Clone, PartialEq)]
pub struct CompressedMsg {
    /// Header stamp, ns.
    pub stamp_ns: i64,
    /// Header frame id.
    pub frame_id: String,
    /// `jpeg`, `png`, `16UC1; compressedDepth png`, ...
    pub format: String,
    /// The compressed bytes.
    pub data: Vec<u8>,
}

impl CompressedMsg {
    /// From a decoded message.
    #[must_use]
    pub fn from_value(v: Value) -> Option<Self> {
        let (stamp_ns, frame_id) = header(&v)?;
        let format = v.field("format")?.as_str()?.to_owned();
        let data = take_bytes(v, "data")?;
        Some(Self {
            stamp_ns,
            frame_id,
            format,
            data,
        })
    }
}

/// `sensor_msgs/CameraInfo`.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraInfoMsg {
    /// Header frame id.
    pub frame_id: String,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `plumb_bob`, `rational_polynomial`, ...
    pub distortion_model: String,
    /// Distortion coefficients.
    pub d: Vec<f64>,
    /// Camera matrix, row-major.
    pub k: [f64; 9],
    /// Rectification rotation, row-major (all zero: not set, or no `r` field).
    pub r: [f64; 9],
    /// Rectified projection, row-major 3x4 (a stereo pair's right camera: `P[3] = −fx·baseline`).
    pub p: [f64; 12],
}

impl CameraInfoMsg {
    /// From a decoded message.
    #[must_use]
    pub fn from_value(v: &Value) -> Option<Self> {
        let (_, frame_id) = header(v)?;
        Some(Self {
            frame_id,
            width: u32_field(v, "width")?,
            height: u32_field(v, "height")?,
            distortion_model: v.field("distortion_model")?.as_str()?.to_owned(),
            d: floats(v.field("d")?)?,
            k: fixed(v, "k")?,
            // Absent in a trimmed definition: zero, which a stereo pair refuses and nothing else reads.
            r: fixed(v, "r").unwrap_or([0.0; 9]),
            p: fixed(v, "p").unwrap_or([0.0; 12]),
        })
    }
}

/// A rigid transform: translation (m) and rotation as a unit quaternion `[x, y, z, w]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transform {
    /// Translation, metres.
    pub translation: [f64; 3],
    /// Rotation quaternion `[x, y, z, w]`.
    pub rotation: [f64; 4],
}

impl Transform {
    /// The identity.
    pub const IDENTITY: Self = Self {
        translation: [0.0; 3],
        rotation: [0.0, 0.0, 0.0, 1.0],
    };

    /// From a `geometry_msgs/Transform` value (or a Pose: `position` / `orientation`).
    #[must_use]
    pub fn from_value(v: &Value) -> Option<Self> {
        let t = v.field("translation").or_else(|| v.field("position"))?;
        let r = v.field("rotation").or_else(|| v.field("orientation"))?;
        let g = |v: &Value, n: &str| v.field(n).and_then(Value::as_f64);
        Some(Self {
            translation: [g(t, "x")?, g(t, "y")?, g(t, "z")?],
            rotation: [g(r, "x")?, g(r, "y")?, g(r, "z")?, g(r, "w")?],
        })
    }

    /// The rotation as a row-major matrix.
    #[must_use]
    pub fn matrix(&self) -> [[f64; 3]; 3] {
        let [x, y, z, w] = self.rotation;
        let n = (x * x + y * y + z * z + w * w).sqrt().max(f64::MIN_POSITIVE);
        let (x, y, z, w) = (x / n, y / n, z / n, w / n);
        [
            [
                1.0 - 2.0 * (y * y + z * z),
                2.0 * (x * y - z * w),
                2.0 * (x * z + y * w),
            ],
            [
                2.0 * (x * y + z * w),
                1.0 - 2.0 * (x * x + z * z),
                2.0 * (y * z - x * w),
            ],
            [
                2.0 * (x * z - y * w),
                2.0 * (y * z + x * w),
                1.0 - 2.0 * (x * x + y * y),
            ],
        ]
    }

    /// Heading about z, radians.
    #[must_use]
    pub fn yaw(&self) -> f64 {
        let [x, y, z, w] = self.rotation;
        (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
    }

    /// Applies the transform to a point.
    #[must_use]
    pub fn apply(&self, p: [f64; 3]) -> [f64; 3] {
        let m = self.matrix();
        let t = self.translation;
        [
            m[0][0] * p[0] + m[0][1] * p[1] + m[0][2] * p[2] + t[0],
            m[1][0] * p[0] + m[1][1] * p[1] + m[1][2] * p[2] + t[1],
            m[2][0] * p[0] + m[2][1] * p[1] + m[2][2] * p[2] + t[2],
        ]
    }

    /// The inverse transform.
    #[must_use]
    pub fn inverse(&self) -> Self {
        let [x, y, z, w] = self.rotation;
        let inv = Self {
            translation: [0.0; 3],
            rotation: [-x, -y, -z, w],
        };
        let t = inv.apply(self.translation);
        Self {
            translation: [-t[0], -t[1], -t[2]],
            rotation: inv.rotation,
        }
    }

    /// `self ∘ other`: first `other`, then `self`.
    #[must_use]
    pub fn compose(&self, other: &Self) -> Self {
        let [x1, y1, z1, w1] = self.rotation;
        let [x2, y2, z2, w2] = other.rotation;
        Self {
            translation: self.apply(other.translation),
            rotation: [
                w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
                w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            ],
        }
    }
}

/// A stamped pose of `child` in `frame_id`: `nav_msgs/Odometry` or `geometry_msgs/PoseStamped`.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseMsg {
    /// Header stamp, ns.
    pub stamp_ns: i64,
    /// The fixed frame (`odom`).
    pub frame_id: String,
    /// The moving frame (`base_link`; empty for PoseStamped).
    pub child_frame_id: String,
    /// The pose.
    pub pose: Transform,
}

impl PoseMsg {
    /// From a decoded Odometry (`pose.pose`) or PoseStamped (`pose`).
    #[must_use]
    pub fn from_value(v: &Value) -> Option<Self> {
        let (stamp_ns, frame_id) = header(v)?;
        let pose = v.field("pose")?;
        let pose = pose.field("pose").unwrap_or(pose);
        Some(Self {
            stamp_ns,
            frame_id,
            child_frame_id: v
                .field("child_frame_id")
                .and_then(Value::as_str)
                .unwrap_or("")
                .to_owned(),
            pose: Transform::from_value(pose)?,
        })
    }
}

/// One `geometry_msgs/TransformStamped`: `child` in `parent`.
#[derive(Debug, Clone, PartialEq)]
pub struct TransformMsg {
    /// Header stamp, ns.
    pub stamp_ns: i64,
    /// Parent frame.
    pub parent: String,
    /// Child frame.
    pub child: String,
    /// The transform taking child coordinates to parent coordinates.
    pub transform: Transform,
}

/// The transforms of a `tf2_msgs/TFMessage`.
#[must_use]
pub fn tf_message(v: &Value) -> Option<Vec<TransformMsg>> {
    let Value::Array(items) = v.field("transforms")? else {
        return None;
    };
    items
        .iter()
        .map(|t| {
            let (stamp_ns, parent) = header(t)?;
            Some(TransformMsg {
                stamp_ns,
                parent,
                child: t.field("child_frame_id")?.as_str()?.to_owned(),
                transform: Transform::from_value(t.field("transform")?)?,
            })
        })
        .collect()
}

/// `std_msgs/Float32` (and Float64): the value.
#[must_use]
pub fn float_value(v: &Value) -> Option<f64> {
    v.field("data")?.as_f64()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transform_inverse_and_compose() {
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let t = Transform {
            translation: [1.0, 2.0, 3.0],
            rotation: [0.0, 0.0, h, h],
        };
        let p = [0.5, -1.0, 2.0];
        let q = t.inverse().apply(t.apply(p));
        for i in 0..3 {
            assert!((q[i] - p[i]).abs() < 1e-12);
        }
        let c = t.compose(&t.inverse());
        assert!(c.translation.iter().all(|v| v.abs() < 1e-12));
        assert!((t.yaw() - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        let r = t.apply([1.0, 0.0, 0.0]);
        assert!((r[0] - 1.0).abs() < 1e-12 && (r[1] - 3.0).abs() < 1e-12);
    }
}
