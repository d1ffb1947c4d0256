//! No silent wrong answer, no half-written output, bounded resources: each case of issue 26 as a user
//! meets it, ending in a non-zero exit and a one-line error naming the file, flag or value.

#![allow(clippy::unwrap_used, clippy::panic)] // test helpers fail loudly on broken fixtures

use std::path::Path;
use std::process::Output;

use crate::common::{data, simulate, temp_dir, truss};

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Asserts that `o` failed with one line of error holding every one of `parts`.
fn fails_with(o: &Output, parts: &[&str]) {
    let e = stderr(o);
    assert!(!o.status.success(), "expected a failure, got success: {e}");
    let lines: Vec<&str> = e.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "one line of error expected: {e}");
    for p in parts {
        assert!(e.contains(p), "{p:?} missing from {e}");
    }
    assert_eq!(
        e.matches("(os error").count().min(1),
        e.matches("(os error").count(),
        "{e}"
    );
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn count(run: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["count", s(run), "--out", s(out), "--detector", "oracle"];
    args.extend_from_slice(extra);
    truss(&args)
}

/// Copies a run directory (files and one level of folders).
fn copy_run(from: &Path, to: &Path) {
    let _ = std::fs::remove_dir_all(to);
    for entry in std::fs::read_dir(from).unwrap() {
        let p = entry.unwrap().path();
        let dest = to.join(p.file_name().unwrap());
        if p.is_dir() {
            std::fs::create_dir_all(&dest).unwrap();
            for f in std::fs::read_dir(&p).unwrap() {
                let f = f.unwrap().path();
                std::fs::copy(&f, dest.join(f.file_name().unwrap())).unwrap();
            }
        } else {
            std::fs::create_dir_all(to).unwrap();
            std::fs::copy(&p, dest).unwrap();
        }
    }
}

#[test]
fn a_count_is_scored_only_against_its_own_run_and_only_whole() {
    let a = simulate("rel-a", "3", "0.3", "160", "90");
    let b = simulate("rel-b", "4", "0.3", "160", "90");
    let out = temp_dir("rel-count");
    assert!(count(&a, &out, &[]).status.success());
    assert!(truss(&["eval", s(&a), s(&out)]).status.success());
    // Another seed of the same layout: same frames.csv, other images.
    fails_with(
        &truss(&["eval", s(&b), s(&out)]),
        &["was counted from", "not from"],
    );
    let png = out.with_extension("png");
    fails_with(
        &truss(&["show", s(&b), "--count", s(&out), "--out", s(&png)]),
        &["was counted from"],
    );
    // A file changed after the count (another count's tracks put there, say).
    let tracks = out.join("tracks_mot.txt");
    let mut text = std::fs::read_to_string(&tracks).unwrap();
    text.push_str("1,99,1,1,5,5,1,1,1\n");
    std::fs::write(&tracks, text).unwrap();
    fails_with(
        &truss(&["eval", s(&a), s(&out)]),
        &["tracks_mot.txt", "not the file this count wrote"],
    );
    // No manifest: an interrupted count.
    std::fs::remove_file(out.join("summary.json")).unwrap();
    fails_with(
        &truss(&["eval", s(&a), s(&out)]),
        &["summary.json", "not a complete count"],
    );
}

#[test]
fn outputs_go_to_empty_folders_or_over_their_own_kind() {
    let run = simulate("rel-out", "5", "0.2", "160", "90");
    // sim over an earlier run removes the earlier run's stale frames.
    let stale = run.join("rgb/999999.png");
    std::fs::copy(run.join("rgb/000000.png"), &stale).unwrap();
    let o = truss(&[
        "sim",
        "--seed",
        "5",
        "--length-m",
        "0.2",
        "--width",
        "160",
        "--height",
        "90",
        "--out",
        s(&run),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stale.exists(), "a stale frame of the earlier run survived");
    // A folder holding anything else is refused, and kept as it was; --force writes beside its files.
    let foreign = temp_dir("rel-foreign");
    std::fs::create_dir_all(&foreign).unwrap();
    std::fs::write(foreign.join("notes.txt"), "mine").unwrap();
    fails_with(&count(&run, &foreign, &[]), &["notes.txt", "--force"]);
    assert_eq!(std::fs::read_dir(&foreign).unwrap().count(), 1);
    assert!(count(&run, &foreign, &["--force"]).status.success());
    assert!(foreign.join("notes.txt").is_file() && foreign.join("summary.json").is_file());
    fails_with(
        &truss(&[
            "sim",
            "--length-m",
            "0.1",
            "--width",
            "160",
            "--height",
            "90",
            "--out",
            s(&foreign),
        ]),
        &["not an earlier run", "--force"],
    );
    // Nothing is left under a temporary name.
    let partial = std::fs::read_dir(&foreign)
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .file_name()
                .to_string_lossy()
                .ends_with(".partial")
        })
        .count();
    assert_eq!(partial, 0);
}

#[test]
fn bench_compare_writes_only_over_its_own_counts() {
    let run = simulate("rel-compare", "5", "0.2", "160", "90");
    let out = temp_dir("rel-compare-out");
    let compare = |extra: &[&str]| {
        let mut args = vec![
            "bench",
            "compare",
            s(&run),
            "--detector",
            "oracle",
            "--json",
            "--out",
            s(&out),
        ];
        args.extend_from_slice(extra);
        truss(&args)
    };
    let o = compare(&[]);
    assert!(o.status.success(), "{}", stderr(&o));
    // Again over its own counts: fine. Over a method folder holding a stranger: refused, then --force.
    let o = compare(&[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let method = std::fs::read_dir(&out)
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path()
        .join("truss");
    assert!(method.join("tuples.csv").is_file(), "{}", method.display());
    std::fs::write(method.join("notes.txt"), "mine").unwrap();
    fails_with(&compare(&[]), &["notes.txt", "--force"]);
    assert!(compare(&["--force"]).status.success());
    assert!(method.join("notes.txt").is_file() && method.join("tuples.csv").is_file());
}

/// Kills a count of a 300-frame run at many moments, into a folder holding a count of another run: the
/// folder is then either the earlier count, whole, or the new one, whole, or refused; never a mix.
#[test]
fn a_killed_count_never_leaves_a_folder_that_scores_as_another_count() {
    /// Kill points, spread over twice the count's duration (a spawned count starts slower).
    const KILLS: u32 = 24;
    let a = simulate("rel-kill-a", "8", "6", "160", "90");
    let b = simulate("rel-kill-b", "9", "6", "160", "90");
    let (ref_a, ref_b) = (temp_dir("rel-kill-ref-a"), temp_dir("rel-kill-ref-b"));
    let t = std::time::Instant::now();
    assert!(count(&a, &ref_a, &[]).status.success());
    let duration = t.elapsed();
    assert!(count(&b, &ref_b, &[]).status.success());
    let tuples = |d: &Path| std::fs::read_to_string(d.join("tuples.csv")).unwrap_or_default();
    let (tuples_a, tuples_b) = (tuples(&ref_a), tuples(&ref_b));
    let out = temp_dir("rel-kill-out");
    let (mut old, mut new, mut none) = (0, 0, 0);
    for i in 0..KILLS {
        let _ = std::fs::remove_dir_all(&out);
        assert!(count(&b, &out, &[]).status.success());
        let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_truss"))
            .args(["count", s(&a), "--out", s(&out), "--detector", "oracle", "--json"])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(duration.mul_f64(2.0 * f64::from(i) / f64::from(KILLS)));
        let _ = child.kill();
        let _ = child.wait();
        let scores_a = truss(&["eval", s(&a), s(&out)]).status.success();
        let scores_b = truss(&["eval", s(&b), s(&out)]).status.success();
        assert!(
            !(scores_a && scores_b),
            "kill {i}: the folder scores as both counts"
        );
        if scores_a {
            assert_eq!(
                tuples(&out),
                tuples_a,
                "kill {i}: accepted as run a's count but not it"
            );
            new += 1;
        } else if scores_b {
            assert_eq!(
                tuples(&out),
                tuples_b,
                "kill {i}: accepted as run b's count but not it"
            );
            old += 1;
        } else {
            none += 1;
        }
    }
    eprintln!("{KILLS} kills: {old} left the earlier count, {new} the new one, {none} no count");
    assert!(
        none > 0,
        "no kill landed mid-count: the test did not test anything"
    );
}

#[test]
fn runs_that_cannot_be_counted_are_refused_by_name() {
    let run = simulate("rel-runs", "6", "0.2", "160", "90");
    let out = temp_dir("rel-runs-out");
    // A header-only frames.csv.
    let empty = temp_dir("rel-runs-empty");
    copy_run(&run, &empty);
    let header = std::fs::read_to_string(run.join("frames.csv")).unwrap();
    std::fs::write(
        empty.join("frames.csv"),
        format!("{}\n", header.lines().next().unwrap()),
    )
    .unwrap();
    fails_with(&count(&empty, &out, &[]), &["has no frames"]);
    // An image path leaving the run folder.
    let escape = temp_dir("rel-runs-escape");
    copy_run(&run, &escape);
    let rows = header.replacen(",rgb/", ",../elsewhere/rgb/", 1);
    std::fs::write(escape.join("frames.csv"), rows).unwrap();
    fails_with(
        &count(&escape, &out, &[]),
        &["frames.csv:2", "leaves the run directory"],
    );
    let absolute = header.replacen(",rgb/", ",/etc/rgb/", 1);
    std::fs::write(escape.join("frames.csv"), absolute).unwrap();
    fails_with(
        &count(&escape, &out, &[]),
        &["frames.csv:2", "leaves the run directory"],
    );
    // Odometry of 1e30 is blamed on its own file and line.
    let odom = temp_dir("rel-runs-odom");
    copy_run(&run, &odom);
    let mut lines: Vec<String> = header.lines().map(str::to_owned).collect();
    let mut f: Vec<String> = lines[3].split(',').map(str::to_owned).collect();
    f[4] = "1e30".to_owned();
    lines[3] = f.join(",");
    std::fs::write(odom.join("frames.csv"), lines.join("\n") + "\n").unwrap();
    fails_with(&count(&odom, &out, &[]), &["frames.csv:4", "odom_x_m 1e30"]);
    // A file given as the run.
    fails_with(
        &count(&run.join("frames.csv"), &out, &[]),
        &["is a file, not a run directory"],
    );
    // A camera.yaml value shown as YAML, not as Rust's debug text.
    let cam = temp_dir("rel-runs-cam");
    copy_run(&run, &cam);
    let text = std::fs::read_to_string(cam.join("camera.yaml")).unwrap();
    let bad: String = text
        .lines()
        .map(|l| {
            if l.starts_with("fx:") {
                "fx: .nan".to_owned()
            } else {
                l.to_owned()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(cam.join("camera.yaml"), bad).unwrap();
    let o = count(&cam, &out, &[]);
    fails_with(&o, &["camera.yaml", "fx", ".nan"]);
    assert!(!stderr(&o).contains("Real("), "{}", stderr(&o));
    // A camera file built of aliases ("billion laughs") is refused before it expands.
    let mut bomb = String::from("a0: &a0 [x, x, x, x, x, x, x, x, x, x]\n");
    for i in 1..10 {
        let p = format!("*a{}", i - 1);
        bomb.push_str(&format!("a{i}: &a{i} [{}]\n", [p.as_str(); 10].join(", ")));
    }
    std::fs::write(cam.join("camera.yaml"), format!("{bomb}{text}")).unwrap();
    fails_with(&count(&cam, &out, &[]), &["camera.yaml", "aliases"]);
    // The counting settings: a bomb under a key truss knows, and a setting outside its domain.
    let cfg = out.with_extension("yaml");
    std::fs::write(&cfg, format!("{bomb}max_depth_m: 0.9\n")).unwrap();
    fails_with(&count(&run, &out, &["--config", s(&cfg)]), &["counting settings"]);
    std::fs::write(&cfg, "fruit_max_depth_m: -1\n").unwrap();
    fails_with(&count(&run, &out, &["--config", s(&cfg)]), &["max_depth_m", "-1"]);
    // An OS error is named once, not twice.
    fails_with(
        &count(&run, &run.join("frames.csv").join("sub"), &[]),
        &["frames.csv"],
    );
}

#[test]
fn detections_of_another_run_are_refused() {
    let run = simulate("rel-dets", "2", "0.3", "160", "90");
    // The ground truth's boxes as a detections file (what a perfect outside detector would give).
    let dets = temp_dir("rel-dets-detect");
    let file = dets.join("detections.csv");
    let boxes = std::fs::read_to_string(run.join("gt/boxes.csv")).unwrap();
    let mut text = String::from("frame,class,score,x1,y1,x2,y2\n");
    for l in boxes.lines().skip(1) {
        let f: Vec<&str> = l.split(',').collect();
        text.push_str(&format!(
            "{},{},0.9,{},{},{},{}\n",
            f[0], f[1], f[4], f[5], f[6], f[7]
        ));
    }
    std::fs::create_dir_all(&dets).unwrap();
    std::fs::write(&file, text).unwrap();
    let out = temp_dir("rel-dets-out");
    let file_count = |p: &Path| {
        truss(&[
            "count",
            s(&run),
            "--out",
            s(&out),
            "--detector",
            &format!("file:{}", s(p)),
        ])
    };
    assert!(
        file_count(&file).status.success(),
        "{}",
        stderr(&file_count(&file))
    );
    let text = std::fs::read_to_string(&file).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    let shifted: String = lines
        .map(|l| {
            let (frame, rest) = l.split_once(',').unwrap();
            format!("{},{rest}\n", frame.parse::<u64>().unwrap() + 1000)
        })
        .collect();
    let p = dets.join("shifted.csv");
    std::fs::write(&p, format!("{header}\n{shifted}")).unwrap();
    fails_with(
        &file_count(&p),
        &["shifted.csv", "names frame 10", "does not have"],
    );
    std::fs::write(&p, format!("{header}\n")).unwrap();
    fails_with(&file_count(&p), &["shifted.csv", "holds no detections"]);
}

#[test]
fn truncated_images_are_errors_naming_the_file() {
    let dir = temp_dir("rel-jpeg");
    std::fs::create_dir_all(dir.join("labels")).unwrap();
    let img = image::RgbImage::from_fn(64, 48, |x, y| image::Rgb([(x * 4) as u8, (y * 5) as u8, 90]));
    let jpg = dir.join("a.jpg");
    img.save(&jpg).unwrap();
    let bytes = std::fs::read(&jpg).unwrap();
    std::fs::write(&jpg, &bytes[..bytes.len() * 2 / 3]).unwrap();
    std::fs::write(dir.join("labels/a.txt"), "1 0.5 0.5 0.4 0.4\n").unwrap();
    fails_with(
        &truss(&["ripeness", s(&dir), "--labels", s(&dir.join("labels"))]),
        &["a.jpg", "truncated JPEG"],
    );
    let png = dir.join("b.png");
    img.save(&png).unwrap();
    let bytes = std::fs::read(&png).unwrap();
    std::fs::write(&png, &bytes[..bytes.len() - 12]).unwrap();
    let out = dir.join("out");
    fails_with(
        &truss(&["detect", s(&png), "--out", s(&out)]),
        &["b.png", "truncated PNG"],
    );
}

#[test]
fn stereo_settings_and_calibrations_that_cannot_work_are_refused() {
    let Some(c) = data("opencv-chessboard") else {
        return;
    };
    let dir = temp_dir("rel-stereo");
    std::fs::create_dir_all(&dir).unwrap();
    let cam = dir.join("cam.yaml");
    let (left, right) = (c.join("left*.jpg"), c.join("right*.jpg"));
    let o = truss(&[
        "calib",
        "--board",
        "9x6",
        "--left",
        s(&left),
        "--right",
        s(&left),
        "--out",
        s(&cam),
    ]);
    fails_with(&o, &["same place", "baseline"]);
    let o = truss(&[
        "calib",
        "--board",
        "9x6",
        "--left",
        s(&left),
        "--right",
        s(&right),
        "--out",
        s(&cam),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let stereo = |flags: &[&str]| {
        let (l, r) = (c.join("left01.jpg"), c.join("right01.jpg"));
        let mut args = vec!["stereo", s(&l), s(&r), "--camera", s(&cam), "--out"];
        let out = dir.join("out");
        let out = out.to_str().unwrap().to_owned();
        args.push(&out);
        args.extend_from_slice(flags);
        truss(&args)
    };
    fails_with(
        &stereo(&["--min-disparity", "1000000000"]),
        &["min_disparity", "1000000000"],
    );
    fails_with(
        &stereo(&["--num-disparities", "2047"]),
        &["num_disparities", "2047"],
    );
    fails_with(&stereo(&["--num-disparities", "1024"]), &["640 px wide"]);
    fails_with(&stereo(&["--min-disparity", "1000"]), &["640 px wide"]);
}
