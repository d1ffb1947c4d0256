//! Colour images (PNG, JPEG) as truss reads photos and frames: strict about truncation, bounded in size.
#![no_main]

#[path = "scratch.rs"]
mod scratch;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let p = scratch::file("image", data);
    let _ = truss_io::read_rgb_image(&p);
});
