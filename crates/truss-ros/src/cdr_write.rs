//! Writing the ROS 2 messages of an export in CDR (little-endian, the encapsulation header first,
//! alignment counted from the payload's start, as the decoder reads it): sensor_msgs Image and
//! CameraInfo, nav_msgs Odometry, tf2_msgs TFMessage; and each type's `ros2msg` schema text with its
//! dependencies, as rosbag2 stores it in MCAP.

use crate::builtin::DEFINITIONS;

/// CDR little-endian encapsulation: representation id 0x0001, options 0.
const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Field types that name no message.
const PRIMITIVES: [&str; 17] = [
    "bool", "byte", "char", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64",
    "float32", "float64", "string", "wstring", "time", "duration",
];

/// A CDR payload being written.
pub(crate) struct Cdr {
    buf: Vec<u8>,
}

impl Cdr {
    pub fn new() -> Self {
        Self {
            buf: CDR_LE_HEADER.to_vec(),
        }
    }

    fn align(&mut self, n: usize) {
        while !(self.buf.len() - CDR_LE_HEADER.len()).is_multiple_of(n) {
            self.buf.push(0);
        }
    }

    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }

    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// A length, as CDR prefixes sequences and strings (truss's messages stay far below 4 GiB).
    fn len(&mut self, n: usize) {
        self.u32(u32::try_from(n).unwrap_or(u32::MAX));
    }

    pub fn string(&mut self, s: &str) {
        self.len(s.len() + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }

    pub fn bytes(&mut self, b: &[u8]) {
        self.len(b.len());
        self.buf.extend_from_slice(b);
    }

    /// A fixed-size array (no length prefix) of float64.
    pub fn f64_array(&mut self, v: &[f64]) {
        for x in v {
            self.f64(*x);
        }
    }

    /// `std_msgs/Header`: a stamp in nanoseconds and a frame id.
    pub fn header(&mut self, stamp_ns: i64, frame_id: &str) {
        #[allow(clippy::cast_possible_truncation)] // seconds of any plausible stamp fit in i32
        self.i32(stamp_ns.div_euclid(NS_PER_S) as i32);
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)] // 0..1e9
        self.u32(stamp_ns.rem_euclid(NS_PER_S) as u32);
        self.string(frame_id);
    }

    pub fn finish(self) -> Vec<u8> {
        self.buf
    }
}

/// Nanoseconds in a second.
pub(crate) const NS_PER_S: i64 = 1_000_000_000;

/// A `sensor_msgs/Image`.
pub(crate) fn image(
    stamp_ns: i64,
    frame_id: &str,
    width: u32,
    height: u32,
    encoding: &str,
    data: &[u8],
) -> Vec<u8> {
    let mut c = Cdr::new();
    c.header(stamp_ns, frame_id);
    c.u32(height);
    c.u32(width);
    c.string(encoding);
    c.u8(0); // little-endian data
    c.u32(u32::try_from(data.len() / height.max(1) as usize).unwrap_or(u32::MAX));
    c.bytes(data);
    c.finish()
}

/// A `sensor_msgs/CameraInfo` of a pinhole camera with `plumb_bob` distortion `d` (k1, k2, p1, p2, k3).
pub(crate) fn camera_info(stamp_ns: i64, frame_id: &str, k: &truss_core::Intrinsics, d: [f64; 5]) -> Vec<u8> {
    let mut c = Cdr::new();
    c.header(stamp_ns, frame_id);
    c.u32(k.height);
    c.u32(k.width);
    c.string("plumb_bob");
    c.len(d.len());
    c.f64_array(&d);
    c.f64_array(&[k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0]);
    c.f64_array(&[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
    c.f64_array(&[k.fx, 0.0, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0]);
    c.u32(0); // binning
    c.u32(0);
    for _ in 0..4 {
        c.u32(0); // roi: the whole image
    }
    c.u8(0);
    c.finish()
}

/// A `nav_msgs/Odometry` of a planar pose (x, y, yaw), zero covariance and twist.
pub(crate) fn odometry(stamp_ns: i64, frame_id: &str, child: &str, x: f64, y: f64, yaw: f64) -> Vec<u8> {
    let mut c = Cdr::new();
    c.header(stamp_ns, frame_id);
    c.string(child);
    c.f64_array(&[x, y, 0.0]);
    c.f64_array(&[0.0, 0.0, (yaw / 2.0).sin(), (yaw / 2.0).cos()]);
    c.f64_array(&[0.0; 36]);
    c.f64_array(&[0.0; 6]);
    c.f64_array(&[0.0; 36]);
    c.finish()
}

/// A `tf2_msgs/TFMessage` of one transform: `child` in `parent`, translation and quaternion (x, y, z, w).
pub(crate) fn tf(
    stamp_ns: i64,
    parent: &str,
    child: &str,
    translation: [f64; 3],
    rotation: [f64; 4],
) -> Vec<u8> {
    let mut c = Cdr::new();
    c.len(1);
    c.header(stamp_ns, parent);
    c.string(child);
    c.f64_array(&translation);
    c.f64_array(&rotation);
    c.finish()
}

/// The `ros2msg` schema of `ty` (`pkg/msg/Type`): its definition, then each type it nests under a line
/// of 80 `=` and `MSG: pkg/Type`; `None` for a type truss has no definition of.
pub(crate) fn schema(ty: &str) -> Option<String> {
    let def = |t: &str| DEFINITIONS.iter().find(|(n, _)| *n == t).map(|(_, d)| *d);
    let mut order = vec![ty.to_owned()];
    let mut i = 0;
    while let Some(current) = order.get(i).cloned() {
        let package = current.split('/').next().unwrap_or("");
        for line in def(&current)?.lines() {
            let Some(field_type) = line.split_whitespace().next() else {
                continue;
            };
            let base = field_type.split('[').next().unwrap_or(field_type);
            if PRIMITIVES.contains(&base) {
                continue;
            }
            let full = match base.split_once('/') {
                Some((p, t)) => format!("{p}/msg/{t}"),
                None => format!("{package}/msg/{base}"),
            };
            if !order.contains(&full) {
                order.push(full);
            }
        }
        i += 1;
    }
    let mut text = def(ty)?.to_owned();
    for dep in &order[1..] {
        text += &format!(
            "{}\nMSG: {}\n{}",
            "=".repeat(80),
            dep.replacen("/msg/", "/", 1),
            def(dep)?
        );
    }
    Some(text)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::decode::{Encoding, decode};
    use crate::msgdef::Schemas;

    fn decoded(ty: &str, bytes: &[u8]) -> crate::Value {
        let mut schemas = Schemas::default();
        schemas.add_definition(ty, &schema(ty).unwrap(), false).unwrap();
        decode(&schemas, ty, Encoding::Cdr, bytes).unwrap()
    }

    #[test]
    fn written_messages_decode_to_what_was_written() {
        use crate::messages::{CameraInfoMsg, ImageMsg, PoseMsg};
        let k = truss_core::Intrinsics::new(64, 36, 50.0, 51.0, 31.5, 17.5);
        let v = decoded(
            "sensor_msgs/msg/CameraInfo",
            &camera_info(1_500_000_001, "cam", &k, [0.1, 0.0, 0.0, 0.0, 0.0]),
        );
        let info = CameraInfoMsg::from_value(&v).unwrap();
        assert_eq!((info.width, info.height), (64, 36));
        assert_eq!((info.k[0], info.k[4], info.k[5]), (50.0, 51.0, 17.5));
        assert_eq!(info.d, vec![0.1, 0.0, 0.0, 0.0, 0.0]);
        let data: Vec<u8> = (0..64 * 36 * 3).map(|i| (i % 251) as u8).collect();
        let img = ImageMsg::from_value(decoded(
            "sensor_msgs/msg/Image",
            &image(-7, "cam", 64, 36, "rgb8", &data),
        ))
        .unwrap();
        assert_eq!((img.width, img.height, img.step, img.stamp_ns), (64, 36, 192, -7));
        assert_eq!((img.encoding.as_str(), img.frame_id.as_str()), ("rgb8", "cam"));
        assert_eq!(img.data, data);
        let p = PoseMsg::from_value(&decoded(
            "nav_msgs/msg/Odometry",
            &odometry(3, "odom", "base_link", 1.5, -0.25, 0.3),
        ))
        .unwrap();
        assert_eq!((p.stamp_ns, p.child_frame_id.as_str()), (3, "base_link"));
        assert!((p.pose.translation[0] - 1.5).abs() < 1e-12 && (p.pose.translation[1] + 0.25).abs() < 1e-12);
        assert!((p.pose.yaw() - 0.3).abs() < 1e-12);
        let t = crate::messages::tf_message(&decoded(
            "tf2_msgs/msg/TFMessage",
            &tf(0, "base_link", "cam", [0.0, -0.2, 0.5], [-0.5, 0.5, -0.5, 0.5]),
        ))
        .unwrap();
        assert_eq!(t.len(), 1);
    }

    #[test]
    fn schemas_carry_their_dependencies_once() {
        let s = schema("nav_msgs/msg/Odometry").unwrap();
        assert!(s.starts_with("std_msgs/Header header\n"), "{s}");
        assert_eq!(s.matches("MSG: geometry_msgs/Point\n").count(), 1, "{s}");
        assert_eq!(s.matches("MSG: builtin_interfaces/Time\n").count(), 1, "{s}");
        assert!(
            schema("sensor_msgs/msg/CameraInfo")
                .unwrap()
                .contains("MSG: sensor_msgs/RegionOfInterest\n")
        );
        assert_eq!(schema("no_msgs/msg/Nothing"), None);
    }
}
