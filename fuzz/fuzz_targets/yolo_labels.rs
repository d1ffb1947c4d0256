//! YOLO label files (`class cx cy w h`, normalised) of labelled photo folders.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let _ = truss_io::parse_yolo_labels(text, std::path::Path::new("labels.txt"), 1008, 756);
});
