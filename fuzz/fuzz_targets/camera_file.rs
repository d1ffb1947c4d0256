//! camera.yaml, ROS camera_info and OpenCV FileStorage files: every reader on any bytes returns a value or
//! an error, never panics, hangs or exhausts memory.
#![no_main]

#[path = "scratch.rs"]
mod scratch;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let p = scratch::file("camera.yaml", data);
    let _ = truss_io::read_camera(&p);
    let _ = truss_io::read_camera_any(&p);
    let _ = truss_io::read_camera_info(&p);
    let _ = truss_io::read_opencv_camera(&p, Some((640, 480)));
});
