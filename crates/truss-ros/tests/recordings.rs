//! The simulated row of `tests/fixtures/recordings/` (written by `tools/golden/ros_recordings.py` with PyPI
//! `mcap` / `mcap-ros2-support` and `rosbags`, not by truss) read back: frames equal to the run directory's
//! (the simulator re-renders it here, byte-identical for the same seed and flags), counts equal to the
//! run's, registered depth close to the simulator's aligned depth.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests fail loudly on broken fixtures

use std::path::{Path, PathBuf};

use truss_core::Frame;
use truss_io::{FrameSource, RunReader};
use truss_ros::{RecordingSource, SourceOptions, TopicFlags};

/// The run the fixtures were made from: `truss sim --seed 5 --length-m 0.2 --width 64 --height 36`.
fn simulate(dir: &Path) {
    let mut config = truss_sim::SimConfig::preset(truss_sim::Preset::RowShort, 5).with_size(64, 36);
    config.length_m = 0.2;
    truss_sim::Simulation::new(config)
        .unwrap()
        .write_run(dir, |_| {})
        .unwrap();
}

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/recordings")
        .join(name)
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("truss-ros-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn frames(source: &mut dyn FrameSource) -> Vec<Frame> {
    let mut out = Vec::new();
    while let Some(f) = source.next_frame() {
        out.push(f.unwrap());
    }
    out
}

fn run_dir(test: &str) -> PathBuf {
    let dir = scratch(test).join("run");
    simulate(&dir);
    dir
}

fn open(name: &str, topics: TopicFlags) -> RecordingSource {
    RecordingSource::open(
        fixture(name),
        &SourceOptions {
            topics,
            pair_tolerance_s: None,
        },
    )
    .unwrap()
}

/// `EPOCH_S` of tools/golden/ros_recordings.py: the fixtures' stamp of the run's time 0.
const FIXTURE_EPOCH_S: i64 = 1_700_000_000;

const LOSSLESS_ALIGNED: [&str; 4] = ["row_zstd.mcap", "row_lz4.mcap", "row_db3", "row_wrapper.bag"];

#[test]
fn lossless_aligned_recordings_give_the_run_directory_frames() {
    let run = run_dir("frames");
    let expected = frames(&mut RunReader::open(&run).unwrap());
    let camera = *RunReader::open(&run).unwrap().camera();
    assert_eq!(
        RunReader::open(&run).unwrap().recorded_at_unix_s(),
        None,
        "a simulated run has no clock"
    );
    assert_eq!(expected.len(), 10);
    for name in LOSSLESS_ALIGNED {
        let mut source = open(name, TopicFlags::default());
        assert_eq!(source.camera().intrinsics, camera.intrinsics, "{name}");
        let got = frames(&mut source);
        assert_eq!(got.len(), expected.len(), "{name}");
        for (g, e) in got.iter().zip(&expected) {
            assert_eq!(g.index, e.index, "{name}");
            assert_eq!(g.rgb, e.rgb, "{name} frame {}", e.index);
            assert_eq!(g.depth, e.depth, "{name} frame {}", e.index);
            if name == "row_lz4.mcap" {
                // Its odometry is stamped half-way between frames: interpolated back, to rounding.
                let (g, e) = (g.odometry.unwrap(), e.odometry.unwrap());
                assert!(
                    (g.x_m - e.x_m).abs() < 1e-12 && g.y_m == e.y_m && g.yaw_rad == e.yaw_rad,
                    "{g:?} vs {e:?}"
                );
            } else {
                assert_eq!(g.odometry, e.odometry, "{name} frame {}", e.index);
            }
            assert!((g.timestamp_s - e.timestamp_s).abs() < 1e-9, "{name}");
        }
        // The fixtures' stamps are FIXTURE_EPOCH_S + the run's timestamps: the wall-clock start.
        #[allow(clippy::cast_possible_truncation)] // a few seconds
        let start = FIXTURE_EPOCH_S + expected[0].timestamp_s.floor() as i64;
        assert_eq!(source.recorded_at_unix_s(), Some(start), "{name}");
        let s = source.stats();
        assert_eq!(
            (s.color_unpaired, s.depth_unpaired, s.frame_gaps),
            (0, 0, 0),
            "{name}"
        );
    }
}

#[test]
fn odometry_moves_along_tf_static_to_the_named_camera_frame() {
    let run = run_dir("tf");
    let expected = frames(&mut RunReader::open(&run).unwrap());
    let with_frame = |frame: &str| TopicFlags {
        camera_frame: Some(frame.to_owned()),
        ..TopicFlags::default()
    };
    // The MCAPs' /tf_static puts the colour camera 0.2 m left of base_link, looking left (-90 deg about x):
    // its x axis is the base's, so its travel along its own initial x is the run's travel. The forward-
    // looking optical rotation (x = -y of the base) would give travel 0 and a sideways offset instead. In
    // the lz4 MCAP the first odometry message comes before /tf_static.
    for name in ["row_zstd.mcap", "row_lz4.mcap"] {
        let got = frames(&mut open(name, with_frame("camera_color_optical_frame")));
        assert_eq!(got.len(), expected.len());
        for (g, e) in got.iter().zip(&expected) {
            let (g, e) = (g.odometry.unwrap(), e.odometry.unwrap());
            assert!((g.x_m - e.x_m).abs() < 1e-9, "{name}: {g:?} vs {e:?}");
            assert!((g.y_m - e.y_m).abs() < 1e-9, "{name}: {g:?} vs {e:?}");
            assert!((g.yaw_rad - e.yaw_rad).abs() < 1e-9, "{name}: {g:?} vs {e:?}");
        }
    }
    assert!(
        expected.last().unwrap().odometry.unwrap().x_m > 0.1,
        "the row moves"
    );
    // A frame the tree does not hold is an error naming it, not the base's pose.
    let mut source = open("row_zstd.mcap", with_frame("camera_depth_optical_frame"));
    let err = source.next_frame().unwrap().unwrap_err().to_string();
    assert!(
        err.contains(
            "--camera-frame camera_depth_optical_frame: no transform from the odometry's child frame \
                      'base_link'"
        ) && err.matches("row_zstd.mcap").count() == 1,
        "{err}"
    );
}

fn count(run: &Path, source: &mut dyn FrameSource, out: &Path) -> (String, String) {
    let spec: truss_detect::DetectorSpec = "oracle".parse().unwrap();
    let config = truss_count::CountConfig::default();
    let k = source.camera().intrinsics;
    let mut detector = truss_pipeline::build_detector(&spec, run, &k, config.max_depth_m).unwrap();
    truss_pipeline::count_run(run, source, detector.as_mut(), "oracle", &config, out, &mut || {}).unwrap();
    let read = |f: &str| std::fs::read_to_string(out.join(f)).unwrap();
    (read("tuples.csv"), read("fruits.csv"))
}

#[test]
fn counting_each_recording_gives_the_run_directory_count() {
    let run = run_dir("count");
    let dir = scratch("count-out");
    let want = count(&run, &mut RunReader::open(&run).unwrap(), &dir.join("run"));
    assert!(
        want.0.lines().count() > 1,
        "the row has counted trusses:\n{}",
        want.0
    );
    for name in LOSSLESS_ALIGNED {
        let got = count(&run, &mut open(name, TopicFlags::default()), &dir.join(name));
        assert_eq!(got, want, "{name}");
    }
}

#[test]
fn jpeg_colour_counts_like_the_run() {
    let run = run_dir("jpeg");
    let dir = scratch("jpeg-out");
    let want = count(&run, &mut RunReader::open(&run).unwrap(), &dir.join("run"));
    let topics = TopicFlags {
        color: Some("/camera/color/image_raw/compressed".to_owned()),
        ..TopicFlags::default()
    };
    let mut source = open("row_zstd.mcap", topics);
    let got = count(&run, &mut source, &dir.join("jpeg"));
    // The oracle's boxes do not depend on the pixels; depth and odometry are lossless: the count is the
    // same, and the JPEG colour differs from the PNG by compression error only.
    assert_eq!(got.0.lines().count(), want.0.lines().count());
    let mut source = open(
        "row_zstd.mcap",
        TopicFlags {
            color: Some("/camera/color/image_raw/compressed".to_owned()),
            ..TopicFlags::default()
        },
    );
    let expected = frames(&mut RunReader::open(&run).unwrap());
    let got = frames(&mut source);
    let diff: f64 = got
        .iter()
        .zip(&expected)
        .flat_map(|(g, e)| {
            g.rgb
                .as_slice()
                .iter()
                .zip(e.rgb.as_slice())
                .map(|(&a, &b)| f64::from(a.abs_diff(b)))
        })
        .sum::<f64>()
        / (expected.len() * 64 * 36 * 3) as f64;
    eprintln!("JPEG colour: mean absolute error {diff:.2} levels");
    // Measured 8.7 levels at quality 90 on this small, noisy image.
    assert!(diff > 0.0 && diff < 12.0, "{diff}");
}

#[test]
fn realsense_sdk_bag_registers_unaligned_depth_into_colour() {
    let run = run_dir("realsense");
    let expected = frames(&mut RunReader::open(&run).unwrap());
    let mut source = open("row_realsense.bag", TopicFlags::default());
    assert!(!source.selection().depth_aligned);
    let got = frames(&mut source);
    assert_eq!(got.len(), expected.len());
    assert_eq!(source.stats().registered, 10);
    let (mut both, mut truth, mut err_sum, mut within_1cm) = (0usize, 0usize, 0.0f64, 0usize);
    let mut errors = Vec::new();
    for (g, e) in got.iter().zip(&expected) {
        assert_eq!(g.rgb, e.rgb);
        assert_eq!(g.odometry, e.odometry);
        let (gd, ed) = (g.depth.as_ref().unwrap(), e.depth.as_ref().unwrap());
        for (&a, &b) in gd.as_raw().iter().zip(ed.as_raw()) {
            if b > 0 {
                truth += 1;
            }
            if a > 0 && b > 0 {
                both += 1;
                let d = f64::from(a.abs_diff(b));
                errors.push(a.abs_diff(b));
                err_sum += d;
                within_1cm += usize::from(d <= 10.0);
            }
        }
    }
    let coverage = both as f64 / truth as f64;
    let mean_mm = err_sum / both as f64;
    let share = within_1cm as f64 / both as f64;
    errors.sort_unstable();
    let median = errors[errors.len() / 2];
    eprintln!(
        "registered depth vs the simulator's aligned depth: coverage {coverage:.3}, mean |error| {mean_mm:.1} mm, \
         median {median} mm, {share:.3} of pixels within 10 mm"
    );
    let dir = scratch("realsense-out");
    let want = count(&run, &mut RunReader::open(&run).unwrap(), &dir.join("run"));
    let got = count(
        &run,
        &mut open("row_realsense.bag", TopicFlags::default()),
        &dir.join("rs"),
    );
    eprintln!("run:\n{}\nregistered:\n{}", want.0, got.0);
    // Measured: coverage 0.899, median |error| 0 mm, mean 30.5 mm, 0.965 of pixels within 10 mm (the D435's
    // depth camera beside its colour camera, 15 mm apart: the background in gaps the depth camera does not
    // see from there, and the generator's forward-warp holes, stay holes); the same trusses counted.
    assert!(coverage > 0.85, "{coverage}");
    assert!(median <= 2, "{median}");
    assert!(share > 0.9, "{share}");
    assert_eq!(got.0.lines().count(), want.0.lines().count(), "trusses counted");
}

#[test]
fn a_recording_cut_mid_chunk_reads_to_the_break_then_names_the_offset() {
    let dir = scratch("cut");
    for name in ["row_zstd.mcap", "row_wrapper.bag"] {
        let bytes = std::fs::read(fixture(name)).unwrap();
        let cut = dir.join(name);
        std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
        let mut source = RecordingSource::open(&cut, &SourceOptions::default()).unwrap();
        let mut n = 0;
        let err = loop {
            match source.read_frame() {
                Ok(Some(_)) => n += 1,
                Ok(None) => panic!("{name}: read to the end of a cut file"),
                Err(e) => break e.to_string(),
            }
        };
        assert!(n > 0, "{name}: frames before the break");
        assert!(err.contains("cut at byte"), "{name}: {err}");
        eprintln!("{name}: {n} frames, then: {err}");
    }
}

#[test]
fn a_stereo_recording_gives_each_left_image_its_right_partner_and_calibration() {
    // The run stereo.mcap was recorded from (tools/golden/ros_stereo.py's header).
    let dir = scratch("stereo").join("run");
    let mut config = truss_sim::SimConfig::preset(truss_sim::Preset::RowShort, 9).with_size(160, 90);
    config.length_m = 0.06;
    config.ridge_distance_m = Some(0.3);
    config.stereo_baseline_m = Some(0.06);
    truss_sim::Simulation::new(config)
        .unwrap()
        .write_run(&dir, |_| {})
        .unwrap();
    let camera = truss_io::read_camera(&dir.join("camera.yaml")).unwrap();
    let baseline = camera.stereo.unwrap().baseline_m;
    let rec = fixture("stereo.mcap");
    for frame in 0..3u64 {
        let pair = truss_ros::read_stereo_pair(&rec, &truss_ros::StereoTopics::default(), frame).unwrap();
        let png = |side: &str| truss_io::read_rgb_image(&dir.join(format!("{side}/{frame:06}.png"))).unwrap();
        assert_eq!(pair.left, png("rgb"), "frame {frame}");
        // Not the early right image (100 ms before frame 0): the one 0.5 ms after each left image.
        assert_eq!(pair.right, png("right"), "frame {frame}");
        assert_eq!(pair.right_offset_ns, 500_000);
        assert_eq!(pair.left_info.intrinsics, camera.intrinsics);
        let p = pair.right_info.projection;
        assert!((-p[0][3] / p[0][0] - baseline).abs() < 1e-12, "{p:?}");
        assert_eq!(pair.left_info.projection[0][3], 0.0);
    }
    let err = truss_ros::read_stereo_pair(&rec, &truss_ros::StereoTopics::default(), 3).unwrap_err();
    assert!(err.to_string().contains("has 3 images"), "{err}");
}
