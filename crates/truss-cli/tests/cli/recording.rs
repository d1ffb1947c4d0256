//! Recordings through the binary: `truss info`, `truss import`, `truss count REC` (the recordings are
//! truss-ros's fixtures, written by tools/golden/ros_recordings.py with rosbags / mcap, not by truss).

#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};

use crate::common::{simulate_into, temp_dir, truss};

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../truss-ros/tests/fixtures/recordings")
        .join(name)
}

/// The run the fixtures were recorded from.
fn sim(dir: &Path) -> PathBuf {
    simulate_into(dir.join("run"), "5", "0.2", "64", "36")
}

/// `truss count INPUT --out OUT --detector color`: its tuples.csv and fruits.csv.
fn color_count(input: &Path, out: &Path) -> (String, String) {
    let o = truss(&[
        "count",
        input.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--detector",
        "color",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let read = |f: &str| std::fs::read_to_string(out.join(f)).unwrap();
    (read("tuples.csv"), read("fruits.csv"))
}

#[test]
fn info_lists_topics_and_what_truss_uses() {
    let o = truss(&["info", fixture("row_wrapper.bag").to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("ROS 1 bag v2.0"), "{out}");
    assert!(
        out.contains("| /camera/color/image_raw | sensor_msgs/msg/Image | 10 | 5.00 | yes |"),
        "{out}"
    );
    assert!(out.contains("- colour: /camera/color/image_raw"), "{out}");
    assert!(
        out.contains("- depth: /camera/aligned_depth_to_color/image_raw"),
        "{out}"
    );
    assert!(out.contains("- odometry: /odom"), "{out}");
    let o = truss(&["info", "--json", fixture("row_lz4.mcap").to_str().unwrap()]);
    let json = String::from_utf8_lossy(&o.stdout);
    // 10 messages on each of four topics, 11 odometry messages (half-way between frames, and one beyond
    // each end), and one /tf_static.
    assert!(json.contains("\"messages\":52"), "{json}");
}

#[test]
fn counting_a_recording_gives_the_run_directory_count() {
    let dir = temp_dir("rec-count");
    let run = sim(&dir);
    let want = color_count(&run, &dir.join("run-count"));
    for name in ["row_lz4.mcap", "row_db3", "row_wrapper.bag"] {
        assert_eq!(color_count(&fixture(name), &dir.join(name)), want, "{name}");
    }
}

#[test]
fn import_writes_the_run_directory_back() {
    let dir = temp_dir("rec-import");
    let run = sim(&dir);
    let out = dir.join("imported");
    let o = truss(&[
        "import",
        fixture("row_zstd.mcap").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("imported 10 frames"));
    let read = |d: &Path, f: &str| std::fs::read(d.join(f)).unwrap();
    assert_eq!(read(&out, "frames.csv"), read(&run, "frames.csv"));
    for f in ["rgb/000004.png", "depth/000009.png"] {
        let (a, b) = (
            image::open(out.join(f)).unwrap(),
            image::open(run.join(f)).unwrap(),
        );
        assert_eq!(a.as_bytes(), b.as_bytes(), "{f}");
    }
}

#[test]
fn a_cut_recording_fails_with_the_byte_offset() {
    let dir = temp_dir("rec-cut");
    std::fs::create_dir_all(&dir).unwrap();
    let bytes = std::fs::read(fixture("row_wrapper.bag")).unwrap();
    let cut = dir.join("cut.bag");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let o = truss(&[
        "count",
        cut.to_str().unwrap(),
        "--out",
        dir.join("c").to_str().unwrap(),
        "--detector",
        "color",
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("recording is cut at byte"), "{err}");
    assert_eq!(
        err.lines().filter(|l| l.starts_with("error:")).count(),
        1,
        "{err}"
    );
}

#[test]
fn a_stored_recording_is_dated_by_its_first_frame() {
    let dir = temp_dir("rec-db");
    std::fs::create_dir_all(&dir).unwrap();
    let db = dir.join("truss.db");
    let o = truss(&[
        "count",
        fixture("row_db3").to_str().unwrap(),
        "--out",
        dir.join("c").to_str().unwrap(),
        "--detector",
        "color",
        "--db",
        db.to_str().unwrap(),
        "--row",
        "r1",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = truss(&["db", "runs", "--db", db.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let runs = String::from_utf8_lossy(&o.stdout);
    // tools/golden/ros_recordings.py stamps the first frame 1,700,000,000 s after the Unix epoch.
    assert!(runs.contains("\"started_at\":\"2023-11-14T22:13:20Z\""), "{runs}");
}

#[test]
fn detecting_on_a_recording_gives_the_run_directory_detections() {
    let dir = temp_dir("rec-detect");
    let run = sim(&dir);
    let detect = |input: &Path, out: &str| {
        let out = dir.join(out);
        let o = truss(&[
            "detect",
            input.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--conf",
            "0.01",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(out.join("annotated/000000.png").is_file());
        std::fs::read_to_string(out.join("detections.csv")).unwrap()
    };
    let want = detect(&run, "run-detect");
    assert!(
        want.lines().count() > 1,
        "the bundled model finds something:\n{want}"
    );
    // Lossless, aligned colour: the same pixels, the same boxes.
    assert_eq!(detect(&fixture("row_zstd.mcap"), "mcap-detect"), want);
}

#[test]
fn an_exported_count_reads_back_and_counts_the_same() {
    let dir = temp_dir("rec-export");
    let run = sim(&dir);
    let counted = dir.join("run-count");
    let (tuples, fruits) = color_count(&run, &counted);
    let mcap = dir.join("row.mcap");
    let o = truss(&[
        "export",
        counted.to_str().unwrap(),
        "--mcap",
        mcap.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(
        said.contains("exported 10 frames") && said.contains("with the count's tracks and fruit"),
        "{said}"
    );
    // Round trip: the export's frames give the run's count.
    assert_eq!(
        color_count(&mcap, &dir.join("mcap-count")),
        (tuples.clone(), fruits)
    );
    // The Foxglove topics are there, one annotation message per frame and the fruit once.
    let o = truss(&["info", "--json", mcap.to_str().unwrap()]);
    let info = String::from_utf8_lossy(&o.stdout);
    for (topic, ty, n) in [
        ("/truss/tracks", "foxglove.ImageAnnotations", 10),
        ("/truss/fruits", "foxglove.SceneUpdate", 1),
    ] {
        let want = format!("\"count\":{n},");
        let entry = info.split("{\"count\"").find(|e| e.contains(topic)).unwrap_or("");
        assert!(
            format!("{{\"count\"{entry}").contains(&want) && entry.contains(ty),
            "{topic}: {info}"
        );
    }
    // A run without a count exports its frames only.
    let plain = dir.join("plain.mcap");
    let o = truss(&["export", run.to_str().unwrap(), "--mcap", plain.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(!String::from_utf8_lossy(&o.stdout).contains("tracks"));
    assert!(tuples.lines().count() > 1, "the row has counted trusses");
}

#[test]
fn bench_count_reads_a_recording_and_the_oracle_is_refused_on_one() {
    let rec = fixture("row_lz4.mcap");
    let o = truss(&[
        "bench",
        "count",
        rec.to_str().unwrap(),
        "--detector",
        "color",
        "--repeat",
        "1",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("\"frames\": 10,"), "{out}");
    let dir = temp_dir("rec-oracle");
    let o = truss(&[
        "count",
        rec.to_str().unwrap(),
        "--out",
        dir.join("c").to_str().unwrap(),
        "--detector",
        "oracle",
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("a recording has none"), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
}

#[test]
fn show_draws_a_recordings_frame_with_its_count() {
    let dir = temp_dir("rec-show");
    std::fs::create_dir_all(&dir).unwrap();
    let rec = fixture("row_zstd.mcap");
    let count = dir.join("c");
    let o = truss(&[
        "count",
        rec.to_str().unwrap(),
        "--out",
        count.to_str().unwrap(),
        "--detector",
        "color",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let png = dir.join("f.png");
    let o = truss(&[
        "show",
        rec.to_str().unwrap(),
        "--frame",
        "4",
        "--shrink",
        "1",
        "--count",
        count.to_str().unwrap(),
        "--out",
        png.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let img = image::open(&png).unwrap();
    // Colour above depth, each 64x36.
    assert_eq!((img.width(), img.height()), (64, 72));
    let o = truss(&[
        "show",
        rec.to_str().unwrap(),
        "--frame",
        "10",
        "--out",
        png.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("has no frame 10"));
}

/// `truss stereo ARGS... --out OUT`, successful: its stdout.
fn stereo(args: &[&str], out: &Path) -> String {
    let mut all = vec!["stereo"];
    all.extend_from_slice(args);
    all.extend_from_slice(&[
        "--num-disparities",
        "64",
        "--mode",
        "3way",
        "--detector",
        "yolo",
        "--out",
    ]);
    all.push(out.to_str().unwrap());
    let o = truss(&all);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

#[test]
fn stereo_on_a_recording_matches_the_pair_and_its_camera_info_files() {
    // The simulated stereo run stereo.mcap was recorded from (tools/golden/ros_stereo.py).
    let dir = temp_dir("rec-stereo");
    let run = dir.join("run");
    let o = truss(&[
        "sim",
        "--seed",
        "9",
        "--length-m",
        "0.06",
        "--ridge-distance-m",
        "0.3",
        "--stereo-baseline-m",
        "0.06",
        "--width",
        "160",
        "--height",
        "90",
        "--out",
        run.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (left_info, right_info) = crate::common::write_pair_camera_infos(&run, &dir);
    let path = |p: PathBuf| p.to_str().unwrap().to_owned();
    let (left, right) = (
        path(run.join("rgb/000001.png")),
        path(run.join("right/000001.png")),
    );
    let (l, r) = (path(left_info), path(right_info));
    let files = stereo(
        &[
            &left,
            &right,
            "--camera",
            &l,
            "--right-camera",
            &r,
            "--frame",
            "1",
        ],
        &dir.join("files"),
    );
    let rec = fixture("stereo.mcap");
    let recorded = stereo(&[rec.to_str().unwrap(), "--frame", "1"], &dir.join("rec"));
    // The same report but for the output folder and the matcher's time, and the same files byte for byte.
    let body = |s: &str| {
        s.lines()
            .filter(|l| !l.starts_with("wrote"))
            .map(|l| l.split(" valid,").next().unwrap())
            .collect::<Vec<_>>()
            .join("\n")
    };
    assert_eq!(body(&recorded), body(&files));
    assert!(recorded.contains("located from both views"), "{recorded}");
    for f in ["disparity.png", "points.csv", "detections_3d.csv"] {
        let read = |d: &str| std::fs::read(dir.join(d).join(f)).unwrap();
        assert_eq!(read("rec"), read("files"), "{f}");
    }
    // Another frame is another pair.
    let other = stereo(&[rec.to_str().unwrap(), "--frame", "2"], &dir.join("rec2"));
    assert_ne!(
        std::fs::read(dir.join("rec2/points.csv")).unwrap(),
        std::fs::read(dir.join("rec/points.csv")).unwrap(),
        "{other}"
    );
    // Bad asks are one-line errors.
    let bad = path(dir.join("bad"));
    for (args, says) in [
        (vec![rec.to_str().unwrap(), "--frame", "3"], "has 3 images"),
        (vec![rec.to_str().unwrap(), &right], "holds both views"),
        (vec![&left], "give the right image"),
        (vec![rec.to_str().unwrap(), "--right-camera", &r], "give both"),
        (
            vec![rec.to_str().unwrap(), "--left-topic", "/nope"],
            "--left-topic /nope: no such topic",
        ),
        (
            vec![fixture("row_zstd.mcap").to_str().unwrap()],
            "no left image topic",
        ),
    ] {
        let mut all = vec!["stereo"];
        all.extend_from_slice(&args);
        all.extend_from_slice(&["--out", &bad]);
        let o = truss(&all);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(says), "{args:?}: {err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn info_names_a_recordings_stereo_pair() {
    let o = truss(&["info", fixture("stereo.mcap").to_str().unwrap()]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        out.contains("truss stereo would use:\n- left: /stereo/left/image_raw"),
        "{out}"
    );
    assert!(
        out.contains("- right camera_info: /stereo/right/camera_info"),
        "{out}"
    );
    // An RGB-D recording has no pair: no stereo lines.
    let o = truss(&["info", fixture("row_wrapper.bag").to_str().unwrap()]);
    assert!(!String::from_utf8_lossy(&o.stdout).contains("truss stereo"));
}
