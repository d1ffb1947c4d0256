#!/usr/bin/env python3
"""Recordings of a simulated row, written by writers that are not truss's: PyPI `mcap` 1.6.0 +
`mcap-ros2-support` 0.6.0 (ROS 2 MCAP) and `rosbags` 0.11.9 (ROS 2 SQLite3, ROS 1 bags).

    truss sim --seed 5 --length-m 0.2 --width 64 --height 36 --out /tmp/rosrow/run
    python3 tools/golden/ros_recordings.py /tmp/rosrow/run crates/truss-ros/tests/fixtures/recordings

Writes, for the run's frames (colour PNG, 16-bit depth PNG in mm, odometry, camera.yaml):
- row_zstd.mcap: zstd chunks with a summary; raw rgb8 colour, the same colour as JPEG (CompressedImage),
  aligned 16UC1 depth, both camera_infos, nav_msgs/Odometry, /tf_static;
- row_lz4.mcap: lz4 chunks, no summary section (no statistics, indexes or summary offsets); bgr8 colour,
  depth as image_transport compressedDepth (12-byte header + 16-bit PNG); odometry stamped half-way between
  the frames, so the reader interpolates it;
- row_db3/: a rosbag2 SQLite3 bag (metadata.yaml + .db3), raw colour, aligned depth, odometry;
- row_wrapper.bag: ROS 1, bz2 chunks, the realsense-ros layout (/camera/color/image_raw,
  /camera/aligned_depth_to_color/image_raw, their camera_infos), /odom;
- row_realsense.bag: ROS 1, lz4 chunks, the RealSense SDK layout (/device_0/sensor_0/Depth_0/...,
  /device_0/sensor_1/Color_0/..., option/Depth_Units/value, tf/0 stream extrinsics) with depth NOT aligned:
  the run's depth re-rendered (forward warp, z-buffer) into a depth camera of another size and focal length,
  DEPTH_OFFSET_M to the colour camera's left; plus /odom (a robot's recording beside the SDK's topics).

Stamps: EPOCH_S + the run's timestamp_s; odometry pose (x, y, yaw) = the run's odom columns.
"""
import io
import math
import struct
import sys
from pathlib import Path

import numpy as np
from PIL import Image
from mcap.writer import CompressionType, IndexType, Writer as McapWriter
from mcap_ros2._dynamic import serialize_dynamic
from rosbags.rosbag1 import Writer as Bag1Writer
from rosbags.rosbag2 import Writer as Bag2Writer
from rosbags.interfaces import Nodetype
from rosbags.typesys import Stores, get_typestore

EPOCH_S = 1_700_000_000
CHUNK_BYTES = 64 * 1024
JPEG_QUALITY = 90
# The unaligned depth camera of row_realsense.bag, a RealSense D435's: its 848x480 depth stream beside its 640x360
# colour stream, scaled with the run's colour camera. Size: 848 / 640 of the colour's. Angular resolution: the
# depth focal length over the colour's, (424 / tan(87 deg / 2)) / (320 / tan(69 deg / 2)) = 0.960 (the datasheet's
# horizontal fields of view, depth 87 deg and colour 69 deg). The depth camera sits DEPTH_OFFSET_M to the colour
# camera's left (the D435's left imager is 15 mm from its colour camera).
DEPTH_SIZE_RATIO = 848 / 640
DEPTH_FOCAL_RATIO = (424 / math.tan(math.radians(87 / 2))) / (320 / math.tan(math.radians(69 / 2)))
DEPTH_OFFSET_M = -0.015


def depth_camera(w, h, fx):
    """(width, height, focal px) of the unaligned depth camera for a w x h colour camera of focal length fx."""
    return round(w * DEPTH_SIZE_RATIO), round(h * DEPTH_SIZE_RATIO), DEPTH_FOCAL_RATIO * fx


MSG = {
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec",
    "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id",
    "sensor_msgs/Image": "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\n"
                         "uint8 is_bigendian\nuint32 step\nuint8[] data",
    "sensor_msgs/CompressedImage": "std_msgs/Header header\nstring format\nuint8[] data",
    "sensor_msgs/RegionOfInterest": "uint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify",
    "sensor_msgs/CameraInfo": "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\n"
                              "float64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\n"
                              "uint32 binning_y\nsensor_msgs/RegionOfInterest roi",
    "geometry_msgs/Point": "float64 x\nfloat64 y\nfloat64 z",
    "geometry_msgs/Vector3": "float64 x\nfloat64 y\nfloat64 z",
    "geometry_msgs/Quaternion": "float64 x\nfloat64 y\nfloat64 z\nfloat64 w",
    "geometry_msgs/Pose": "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation",
    "geometry_msgs/PoseWithCovariance": "geometry_msgs/Pose pose\nfloat64[36] covariance",
    "geometry_msgs/Twist": "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular",
    "geometry_msgs/TwistWithCovariance": "geometry_msgs/Twist twist\nfloat64[36] covariance",
    "nav_msgs/Odometry": "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\n"
                         "geometry_msgs/TwistWithCovariance twist",
    "geometry_msgs/Transform": "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation",
    "geometry_msgs/TransformStamped": "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform",
    "tf2_msgs/TFMessage": "geometry_msgs/TransformStamped[] transforms",
}


def msgdef(name):
    """The ros2msg text of `name` with its dependencies, as rosbag2 stores it in MCAP schemas."""
    order, todo = [], [name]
    while todo:
        n = todo.pop(0)
        if n in order:
            continue
        order.append(n)
        todo += [line.split()[0].split("[")[0] for line in MSG[n].splitlines() if line.split()[0].split("[")[0] in MSG]
    text = MSG[name] + "\n"
    for dep in order[1:]:
        text += "=" * 80 + "\nMSG: " + dep + "\n" + MSG[dep] + "\n"
    return text


def read_camera(run):
    """camera.yaml's keys (a stereo block's too, unindented) as strings."""
    cam = {}
    for line in (run / "camera.yaml").read_text().splitlines():
        if ":" in line and not line.startswith("#"):
            k, v = line.split(":", 1)
            cam[k.strip()] = v.strip()
    return cam


def read_run(run):
    cam = read_camera(run)
    frames = []
    lines = (run / "frames.csv").read_text().splitlines()[1:]
    for line in lines:
        f, t, rgb, depth, x, y, yaw = line.split(",")
        frames.append({
            "t": float(t), "rgb": np.array(Image.open(run / rgb).convert("RGB")),
            "depth": np.array(Image.open(run / depth)).astype(np.uint16),
            "odom": (float(x), float(y), float(yaw)),
        })
    return cam, frames


def stamp(t):
    ns = EPOCH_S * 10**9 + round(t * 1e9)
    return {"sec": ns // 10**9, "nanosec": ns % 10**9}, ns


def header(t, frame):
    return {"stamp": stamp(t)[0], "frame_id": frame}


def camera_info(t, frame, w, h, fx, fy, cx, cy):
    return {"header": header(t, frame), "height": h, "width": w, "distortion_model": "plumb_bob",
            "d": [0.0] * 5, "k": [fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0],
            "r": [1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0], "p": [fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
            "binning_x": 0, "binning_y": 0,
            "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0, "do_rectify": False}}


def image(t, frame, arr, encoding):
    h, w = arr.shape[:2]
    data = arr.astype("<u2").tobytes() if arr.dtype == np.uint16 else arr.tobytes()
    return {"header": header(t, frame), "height": h, "width": w, "encoding": encoding, "is_bigendian": 0,
            "step": len(data) // h, "data": data}


def png(arr):
    buf = io.BytesIO()
    Image.fromarray(arr).save(buf, format="PNG")
    return buf.getvalue()


def jpeg(arr):
    buf = io.BytesIO()
    Image.fromarray(arr).save(buf, format="JPEG", quality=JPEG_QUALITY)
    return buf.getvalue()


def odometry(t, x, y, yaw):
    zero = {"x": 0.0, "y": 0.0, "z": 0.0}
    return {"header": header(t, "odom"), "child_frame_id": "base_link",
            "pose": {"pose": {"position": {"x": x, "y": y, "z": 0.0},
                              "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2), "w": math.cos(yaw / 2)}},
                     "covariance": [0.0] * 36},
            "twist": {"twist": {"linear": zero, "angular": zero}, "covariance": [0.0] * 36}}


def intrinsics(cam):
    return int(cam["width"]), int(cam["height"]), float(cam["fx"]), float(cam["fy"]), float(cam["cx"]), float(cam["cy"])


def midway_odometry(frames):
    """Odometry stamped half-way between frames (and half a period before the first, after the last), its pose
    linear between the run's: the reader must interpolate it back to each frame's stamp."""
    out = []
    for i in range(len(frames) + 1):
        j = min(max(i, 1), len(frames) - 1)  # the frames (j - 1, j) the sample lies between or beyond
        a, b, k = frames[j - 1], frames[j], i - j + 0.5
        t = a["t"] + k * (b["t"] - a["t"])
        out.append((t, [pa + k * (pb - pa) for pa, pb in zip(a["odom"], b["odom"])]))
    return out


def ros2_messages(cam, frames, color_encoding="rgb8", jpeg_topic=False, depth_compressed=False, odom_midway=False):
    """(topic, type, log_time_ns, dict) in recording order, realsense-ros 2 topic names; odometry at the frames'
    stamps, or with `odom_midway` between them (`midway_odometry`)."""
    w, h, fx, fy, cx, cy = intrinsics(cam)
    # base_link -> the colour camera's optical frame: 0.2 m left of the base's centre, 0.5 m up, looking left
    # at the row (optical z = base y, optical x = base x: image right is the direction of travel), a
    # rotation of -90 deg about x.
    out = [("/tf_static", "tf2_msgs/TFMessage", stamp(0)[1], {"transforms": [{
        "header": header(0, "base_link"), "child_frame_id": "camera_color_optical_frame",
        "transform": {"translation": {"x": 0.0, "y": 0.2, "z": 0.5},
                      "rotation": {"x": -math.sqrt(0.5), "y": 0.0, "z": 0.0, "w": math.sqrt(0.5)}}}]})]
    for f in frames:
        t = f["t"]
        ns = stamp(t)[1]
        info = camera_info(t, "camera_color_optical_frame", w, h, fx, fy, cx, cy)
        out.append(("/camera/color/camera_info", "sensor_msgs/CameraInfo", ns, info))
        rgb = f["rgb"] if color_encoding == "rgb8" else f["rgb"][:, :, ::-1].copy()
        out.append(("/camera/color/image_raw", "sensor_msgs/Image", ns + 1000,
                    image(t, "camera_color_optical_frame", rgb, color_encoding)))
        if jpeg_topic:
            out.append(("/camera/color/image_raw/compressed", "sensor_msgs/CompressedImage", ns + 2000,
                        {"header": header(t, "camera_color_optical_frame"), "format": "rgb8; jpeg compressed bgr8",
                         "data": jpeg(f["rgb"])}))
        out.append(("/camera/aligned_depth_to_color/camera_info", "sensor_msgs/CameraInfo", ns + 3000, info))
        if depth_compressed:
            config = struct.pack("<iff", 0, 0.0, 0.0)
            out.append(("/camera/aligned_depth_to_color/image_raw/compressedDepth", "sensor_msgs/CompressedImage",
                        ns + 4000, {"header": header(t, "camera_color_optical_frame"),
                                    "format": "16UC1; compressedDepth png", "data": config + png(f["depth"])}))
        else:
            out.append(("/camera/aligned_depth_to_color/image_raw", "sensor_msgs/Image", ns + 4000,
                        image(t, "camera_color_optical_frame", f["depth"], "16UC1")))
        if not odom_midway:
            out.append(("/odom", "nav_msgs/Odometry", ns + 5000, odometry(t, *f["odom"])))
    if odom_midway:
        # Each odometry message logged at its own stamp, among the frames'.
        out += [("/odom", "nav_msgs/Odometry", stamp(t)[1] + 5000, odometry(t, *pose)) for t, pose in midway_odometry(frames)]
        out.sort(key=lambda m: m[2])
    return out


def write_mcap(path, messages, compression, summary):
    with open(path, "wb") as fh:
        opts = {} if summary else {"use_statistics": False, "use_summary_offsets": False,
                                   "index_types": IndexType.NONE, "repeat_channels": False, "repeat_schemas": False}
        w = McapWriter(fh, chunk_size=CHUNK_BYTES, compression=compression, **opts)
        w.start(profile="ros2", library="tools/golden/ros_recordings.py")
        schemas, channels, encoders = {}, {}, {}
        for topic, ty, ns, msg in messages:
            name = ty.replace("/", "/msg/")
            if ty not in schemas:
                schemas[ty] = w.register_schema(name=name, encoding="ros2msg", data=msgdef(ty).encode())
                encoders[ty] = serialize_dynamic(name, msgdef(ty))[name]
            if topic not in channels:
                channels[topic] = w.register_channel(topic=topic, message_encoding="cdr", schema_id=schemas[ty])
            w.add_message(channel_id=channels[topic], log_time=ns, publish_time=ns, data=encoders[ty](msg))
        w.finish()


NUMPY = {"uint8": np.uint8, "int8": np.int8, "float32": np.float32, "float64": np.float64, "uint32": np.uint32}


def to_obj(store, name, msg):
    """A dict message as an object of rosbags' typestore (type `name`, ROS 2 spelling pkg/msg/Type)."""
    kwargs = {}
    for fname, (kind, spec) in store.fielddefs[name][1]:
        v = msg[fname]
        if kind == Nodetype.NAME:
            kwargs[fname] = to_obj(store, spec, v)
        elif kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            (sub_kind, sub), _ = spec
            if sub_kind == Nodetype.NAME:
                kwargs[fname] = [to_obj(store, sub, x) for x in v]
            elif isinstance(v, (bytes, bytearray)):
                kwargs[fname] = np.frombuffer(v, dtype=np.uint8)
            else:
                kwargs[fname] = np.array(v, dtype=NUMPY[sub[0]])
        else:
            kwargs[fname] = v
    return store.types[name](**kwargs)


def write_db3(path, messages):
    store = get_typestore(Stores.ROS2_HUMBLE)
    with Bag2Writer(path, version=8) as w:
        conns = {}
        for topic, ty, ns, msg in messages:
            name = ty.replace("/", "/msg/")
            if topic not in conns:
                conns[topic] = w.add_connection(topic, name, typestore=store)
            w.write(conns[topic], ns, store.serialize_cdr(to_obj(store, name, msg), name))


def ros1_fix(ty, msg):
    """ROS 2 dicts into ROS 1 spelling: Header gains seq, CameraInfo's d k r p become D K R P."""
    msg = dict(msg)
    if "header" in msg:
        msg["header"] = {"seq": 0, **msg["header"]}
    if ty == "sensor_msgs/CameraInfo":
        for k in "dkrp":
            msg[k.upper()] = msg.pop(k)
    if ty == "tf2_msgs/TFMessage":
        msg["transforms"] = [ros1_fix("geometry_msgs/TransformStamped", t) for t in msg["transforms"]]
    return msg


def write_bag1(path, messages, compression):
    store = get_typestore(Stores.ROS1_NOETIC)
    w = Bag1Writer(path)
    w.set_compression(compression)
    w.chunk_threshold = CHUNK_BYTES  # rosbags' default is 1 MiB: one chunk for the whole fixture
    with w:
        conns = {}
        for topic, ty, ns, msg in messages:
            name = ty.replace("/", "/msg/")
            if topic not in conns:
                conns[topic] = w.add_connection(topic, name, typestore=store)
            obj = to_obj(store, name, ros1_fix(ty, msg))
            w.write(conns[topic], ns, store.serialize_ros1(obj, name))


def warp_depth(depth, cam):
    """The colour camera's aligned depth (mm) as the unaligned depth camera would see it: every colour pixel
    deprojected, moved into the depth camera (DEPTH_OFFSET_M along x), projected, nearest kept."""
    w, h, fx, fy, cx, cy = intrinsics(cam)
    dw, dh, df = depth_camera(w, h, fx)
    dcx, dcy = (dw - 1) / 2, (dh - 1) / 2
    v, u = np.nonzero(depth)
    z = depth[v, u].astype(np.float64) / 1000.0
    x = (u - cx) / fx * z - DEPTH_OFFSET_M
    y = (v - cy) / fy * z
    pu = np.round(df * x / z + dcx).astype(int)
    pv = np.round(df * y / z + dcy).astype(int)
    ok = (pu >= 0) & (pu < dw) & (pv >= 0) & (pv < dh)
    out = np.full((dh, dw), np.iinfo(np.uint16).max, dtype=np.uint16)
    np.minimum.at(out, (pv[ok], pu[ok]), np.round(z[ok] * 1000).astype(np.uint16))
    out[out == np.iinfo(np.uint16).max] = 0
    return out


def realsense_messages(cam, frames):
    w, h, fx, fy, cx, cy = intrinsics(cam)
    dw, dh, df = depth_camera(w, h, fx)
    color, depth = "/device_0/sensor_1/Color_0", "/device_0/sensor_0/Depth_0"
    t0 = stamp(0)[1]
    # Each stream's tf/0: its extrinsic to the device's reference stream (here the depth stream).
    ident = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
    out = [
        ("/device_0/sensor_0/option/Depth_Units/value", "std_msgs/Float32", t0, {"data": 0.001}),
        (depth + "/tf/0", "geometry_msgs/Transform", t0, {"translation": {"x": 0.0, "y": 0.0, "z": 0.0}, "rotation": ident}),
        (color + "/tf/0", "geometry_msgs/Transform", t0,
         {"translation": {"x": -DEPTH_OFFSET_M, "y": 0.0, "z": 0.0}, "rotation": ident}),
    ]
    for f in frames:
        t = f["t"]
        ns = stamp(t)[1]
        out.append((color + "/info/camera_info", "sensor_msgs/CameraInfo", ns,
                    camera_info(t, "Color_0", w, h, fx, fy, cx, cy)))
        out.append((color + "/image/data", "sensor_msgs/Image", ns + 1000, image(t, "Color_0", f["rgb"], "rgb8")))
        out.append((depth + "/info/camera_info", "sensor_msgs/CameraInfo", ns + 2000,
                    camera_info(t, "Depth_0", dw, dh, df, df, (dw - 1) / 2, (dh - 1) / 2)))
        out.append((depth + "/image/data", "sensor_msgs/Image", ns + 3000,
                    image(t, "Depth_0", warp_depth(f["depth"], cam), "16UC1")))
        out.append(("/odom", "nav_msgs/Odometry", ns + 5000, odometry(t, *f["odom"])))
    return out


def main():
    run, out = Path(sys.argv[1]), Path(sys.argv[2])
    out.mkdir(parents=True, exist_ok=True)
    cam, frames = read_run(run)
    MSG["std_msgs/Float32"] = "float32 data"
    write_mcap(out / "row_zstd.mcap", ros2_messages(cam, frames, jpeg_topic=True), CompressionType.ZSTD, True)
    write_mcap(out / "row_lz4.mcap", ros2_messages(cam, frames, "bgr8", depth_compressed=True, odom_midway=True), CompressionType.LZ4, False)
    db3 = out / "row_db3"
    if db3.exists():
        for p in db3.iterdir():
            p.unlink()
        db3.rmdir()
    write_db3(db3, ros2_messages(cam, frames))
    for name in ("row_wrapper.bag", "row_realsense.bag"):
        (out / name).unlink(missing_ok=True)
    wrapper = [m for m in ros2_messages(cam, frames) if m[0] != "/tf_static"]
    write_bag1(out / "row_wrapper.bag", wrapper, Bag1Writer.CompressionFormat.BZ2)
    write_bag1(out / "row_realsense.bag", realsense_messages(cam, frames), Bag1Writer.CompressionFormat.LZ4)


if __name__ == "__main__":
    main()
