//! truss's CSV files: detections, MOTChallenge tracks, ground truth (trusses, fruits, poses, boxes) and a
//! count's tuples and fruits. The first byte picks the reader; the rest is the file.
#![no_main]

#[path = "scratch.rs"]
mod scratch;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let Some((&pick, body)) = data.split_first() else {
        return;
    };
    let p = scratch::file("file.csv", body);
    match pick % 7 {
        0 => drop(truss_io::read_detections(&p)),
        1 => drop(truss_io::read_mot(&p)),
        2 => drop(truss_io::read_trusses(&p)),
        3 => drop(truss_io::read_fruits(&p)),
        4 => drop(truss_io::read_poses(&p)),
        5 => drop(truss_io::read_tuples(&p)),
        _ => drop(truss_io::read_counted_fruits(&p)),
    }
});
