//! PLY point clouds (ASCII, binary little and big endian, any properties).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = truss_io::ply::parse_ply(data, std::path::Path::new("cloud.ply"));
});
