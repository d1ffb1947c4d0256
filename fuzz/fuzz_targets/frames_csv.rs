//! A run directory's frames.csv (with a valid camera.yaml beside it): rows, paths, odometry and the images
//! they name are read as `truss count` reads them.
#![no_main]

#[path = "scratch.rs"]
mod scratch;

use truss_io::FrameSource as _;

/// A small valid camera file.
const CAMERA: &str = "width: 8\nheight: 6\nfx: 10\nfy: 10\ncx: 4\ncy: 3\n";

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    scratch::file("camera.yaml", CAMERA.as_bytes());
    scratch::file("frames.csv", data);
    let Ok(mut run) = truss_io::RunReader::open(scratch::dir()) else {
        return;
    };
    // Bounded: a fuzzed file holds at most a few thousand rows.
    for _ in 0..10_000 {
        match run.next_frame() {
            Some(Ok(_)) => {}
            Some(Err(_)) | None => break,
        }
    }
});
