//! Run directories: round trips through the writer and reader, and the errors users will meet.

#![allow(clippy::unwrap_used, clippy::panic)] // test helpers fail loudly on broken fixtures

use std::path::{Path, PathBuf};

use truss_core::{BBox, Camera, DepthImage, Frame, Intrinsics, Odometry, RgbImage};
use truss_io::{
    FrameSource, GroundTruth, GtFruit, GtTruss, IoError, MotRecord, MotWriter, RunReader, RunWriter,
};

const W: u32 = 32;
const H: u32 = 24;

fn temp_dir(name: &str) -> PathBuf {
    let d = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("truss-io-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn frame(index: u64) -> Frame {
    let rgb: Vec<u8> = (0..W * H * 3).map(|i| (u64::from(i) * 7 + index) as u8).collect();
    let depth: Vec<u16> = (0..W * H)
        .map(|i| if i % 11 == 0 { 0 } else { 400 + (i as u16) * 3 })
        .collect();
    let t = index as f64 * 0.2;
    Frame {
        index,
        timestamp_s: t,
        rgb: RgbImage::new(W, H, rgb).unwrap(),
        depth: Some(DepthImage::new(W, H, depth, 0.001).unwrap()),
        odometry: Some(Odometry {
            x_m: t * 0.1,
            y_m: 0.0,
            yaw_rad: 0.001,
        }),
    }
}

fn write_run(dir: &Path, indices: &[u64]) -> Vec<Frame> {
    let cam = Camera::pinhole(Intrinsics::centered(W, H, 30.0, 30.0));
    let mut w = RunWriter::create(dir, &cam).unwrap();
    let frames: Vec<Frame> = indices.iter().map(|&i| frame(i)).collect();
    for f in &frames {
        w.write_frame(f).unwrap();
    }
    w.finish().unwrap();
    frames
}

fn first_error(dir: &Path) -> IoError {
    let mut r = RunReader::open(dir).unwrap();
    while let Some(f) = r.next_frame() {
        if let Err(e) = f {
            return e;
        }
    }
    panic!("expected an error reading {}", dir.display());
}

fn rewrite_frames_csv(dir: &Path, edit: impl Fn(&str) -> String) {
    let p = dir.join("frames.csv");
    let s = std::fs::read_to_string(&p).unwrap();
    std::fs::write(&p, edit(&s)).unwrap();
}

#[test]
fn frames_round_trip_exactly_with_gaps() {
    let dir = temp_dir("roundtrip");
    let written = write_run(&dir, &[0, 1, 3, 4]);
    let reader = RunReader::open(&dir).unwrap();
    assert_eq!(reader.camera().intrinsics.width, W);
    let read: Vec<Frame> = reader.collect::<Result<_, _>>().unwrap();
    assert_eq!(read.len(), written.len());
    for (a, b) in read.iter().zip(&written) {
        assert_eq!(a.index, b.index);
        assert!((a.timestamp_s - b.timestamp_s).abs() < 1e-6);
        assert_eq!(a.rgb, b.rgb);
        assert_eq!(a.depth, b.depth);
        let (oa, ob) = (a.odometry.unwrap(), b.odometry.unwrap());
        assert!((oa.x_m - ob.x_m).abs() < 1e-6 && (oa.yaw_rad - ob.yaw_rad).abs() < 1e-6);
    }
}

#[test]
fn missing_image_names_file_and_row() {
    let dir = temp_dir("missing");
    write_run(&dir, &[0, 1]);
    std::fs::remove_file(dir.join("rgb/000001.png")).unwrap();
    let e = first_error(&dir);
    let msg = e.to_string();
    assert!(matches!(e, IoError::MissingFile { .. }), "{msg}");
    assert!(
        msg.contains("000001.png") && msg.contains("frames.csv frame 1"),
        "{msg}"
    );
}

#[test]
fn missing_camera_file_is_reported() {
    let dir = temp_dir("nocam");
    write_run(&dir, &[0]);
    std::fs::remove_file(dir.join("camera.yaml")).unwrap();
    let msg = RunReader::open(&dir).map(|_| ()).unwrap_err().to_string();
    assert!(msg.contains("camera.yaml") && msg.contains("missing"), "{msg}");
}

#[test]
fn wrong_image_size_is_reported() {
    let dir = temp_dir("size");
    write_run(&dir, &[0]);
    let small = RgbImage::black(W - 1, H);
    truss_io::write_rgb_png(&dir.join("rgb/000000.png"), &small).unwrap();
    let msg = first_error(&dir).to_string();
    assert!(
        msg.contains("000000.png") && msg.contains("31x24") && msg.contains("32x24"),
        "{msg}"
    );
}

#[test]
fn eight_bit_depth_is_refused() {
    let dir = temp_dir("depth8");
    write_run(&dir, &[0]);
    // Overwrite the depth image with an 8-bit grey PNG.
    let grey = image::GrayImage::new(W, H);
    grey.save(dir.join("depth/000000.png")).unwrap();
    let e = first_error(&dir);
    assert!(matches!(e, IoError::DepthFormat { .. }), "{e}");
    assert!(e.to_string().contains("8-bit grey"), "{e}");
}

#[test]
fn non_monotonic_timestamps_name_the_line() {
    let dir = temp_dir("mono");
    write_run(&dir, &[0, 1, 2]);
    // Line 4 (frame 2) gets a timestamp earlier than frame 1's.
    rewrite_frames_csv(&dir, |s| s.replace("\n2,0.400000,", "\n2,0.100000,"));
    let e = first_error(&dir);
    let msg = e.to_string();
    assert!(
        matches!(
            e,
            IoError::NotMonotonic {
                line: 4,
                what: "timestamp_s",
                ..
            }
        ),
        "{msg}"
    );
    assert!(msg.contains("frames.csv:4"), "{msg}");
}

#[test]
fn malformed_rows_name_the_line_and_value() {
    let dir = temp_dir("malformed");
    write_run(&dir, &[0, 1]);
    rewrite_frames_csv(&dir, |s| s.replace("\n1,0.200000,", "\n1,abc,"));
    let msg = first_error(&dir).to_string();
    assert!(msg.contains("frames.csv:3") && msg.contains("\"abc\""), "{msg}");

    rewrite_frames_csv(&dir, |s| s.replace("\n1,abc,", "\n1,0.2,x,"));
    let msg = first_error(&dir).to_string();
    assert!(
        msg.contains("frames.csv:3") && msg.contains("expected 7"),
        "{msg}"
    );

    rewrite_frames_csv(&dir, |s| s.replacen("frame,", "frame_no,", 1));
    let msg = RunReader::open(&dir).map(|_| ()).unwrap_err().to_string();
    assert!(msg.contains("frames.csv:1") && msg.contains("header"), "{msg}");
}

#[test]
fn ground_truth_round_trips() {
    let dir = temp_dir("gt");
    let gt = GroundTruth {
        trusses: vec![GtTruss {
            id: 3,
            plant: 1,
            position_m: [1.25, -0.05, 0.45],
            mature: 2,
            immature: 8,
            ridge: 0,
        }],
        fruits: vec![GtFruit {
            id: 7,
            truss_id: 3,
            position_m: [1.2, -0.04, 0.44],
            diameter_m: 0.055,
            ripeness: 0.8125,
            mature: true,
        }],
    };
    gt.write(&dir).unwrap();
    assert_eq!(GroundTruth::read(&dir).unwrap(), gt);

    let mot = dir.join("trusses_mot.txt");
    let rec = MotRecord {
        frame: 1,
        id: 3,
        bbox: BBox::new(10.5, 20.25, 110.5, 220.75),
        mark: 1.0,
        class: 1,
        visibility: 0.75,
    };
    let mut w = MotWriter::create(&mot).unwrap();
    w.write(&rec).unwrap();
    w.finish().unwrap();
    assert_eq!(truss_io::read_mot(&mot).unwrap(), vec![rec]);
    std::fs::write(&mot, "0,1,1,1,1,1,1,1,1\n").unwrap();
    assert!(
        truss_io::read_mot(&mot)
            .unwrap_err()
            .to_string()
            .contains("1-based")
    );
}

#[test]
fn detections_round_trip_and_errors() {
    use truss_core::{Class, Detection};
    use truss_io::{DetectionsReader, DetectionsWriter};
    let dir = temp_dir("detections");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("detections.csv");
    let a = Detection {
        class: Class::Truss,
        score: 0.9,
        bbox: BBox::new(1.0, 2.0, 30.5, 40.25),
    };
    let b = Detection {
        class: Class::FruitMature,
        score: 0.5,
        bbox: BBox::new(5.0, 6.0, 7.0, 8.0),
    };
    let mut w = DetectionsWriter::create(&path).unwrap();
    w.write(0, &[a, b]).unwrap();
    w.write(3, &[b]).unwrap();
    w.finish().unwrap();
    let mut r = DetectionsReader::open(&path).unwrap();
    let mut out = Vec::new();
    for (frame, expected) in [(0, vec![a, b]), (1, vec![]), (3, vec![b]), (4, vec![])] {
        out.clear();
        r.detections_for(frame, &mut out).unwrap();
        assert_eq!(out, expected, "frame {frame}");
    }
    std::fs::write(
        &path,
        "frame,class,score,x1,y1,x2,y2\n2,truss,0.9,1,1,5,5\n1,truss,0.9,1,1,5,5\n",
    )
    .unwrap();
    let mut r = DetectionsReader::open(&path).unwrap();
    out.clear();
    let e = (0..3).find_map(|f| r.detections_for(f, &mut out).err()).unwrap();
    assert!(e.to_string().contains("detections.csv:3"), "{e}");
    std::fs::write(&path, "frame,class,score,x1,y1,x2,y2\n0,banana,0.9,1,1,5,5\n").unwrap();
    let e = DetectionsReader::open(&path)
        .unwrap()
        .detections_for(0, &mut out)
        .unwrap_err();
    assert!(
        e.to_string().contains("banana") && e.to_string().contains(":2"),
        "{e}"
    );
}
