//! The `truss` binary as a user runs it.

#![allow(clippy::unwrap_used, clippy::panic)] // test helpers fail loudly on broken fixtures

use crate::common::{json_number, simulate, temp_dir, truss};

use std::process::Output;

use truss_io::{FrameSource, RunReader};

fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn sim_writes_a_readable_run_with_ground_truth() {
    let out = temp_dir("sim");
    let o = truss(&[
        "sim",
        "--preset",
        "row-short",
        "--seed",
        "3",
        "--length-m",
        "0.1",
        "--width",
        "320",
        "--height",
        "180",
        "--lighting",
        "morning",
        "--odometry-noise",
        "0.02",
        "--out",
        out.to_str().unwrap(),
    ]);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stderr}");
    assert!(
        stdout.contains("5 frames") && stdout.contains("morning"),
        "{stdout}"
    );
    let mut run = RunReader::open(&out).unwrap();
    assert_eq!(run.camera().intrinsics.width, 320);
    // The focal length scales with the width: 823.88 px at 1280.
    assert!((run.camera().intrinsics.fx - 823.88 / 4.0).abs() < 1e-9);
    let mut frames = 0;
    while let Some(f) = run.next_frame() {
        let f = f.unwrap();
        assert!(f.depth.is_some() && f.odometry.is_some());
        frames += 1;
    }
    assert_eq!(frames, 5);
    for gt in ["trusses.csv", "fruits.csv", "trusses_mot.txt", "poses.csv"] {
        assert!(out.join("gt").join(gt).is_file(), "gt/{gt} missing");
    }
}

#[test]
fn bad_flags_get_clear_errors() {
    let out = temp_dir("row-bad");
    let o = truss(&["sim", "--preset", "row-medium", "--out", out.to_str().unwrap()]);
    let (_, stderr) = text(&o);
    assert!(!o.status.success());
    assert!(
        stderr.contains("row-medium") && stderr.contains("row-short"),
        "{stderr}"
    );

    let o = truss(&["sim", "--lighting", "dusk", "--out", out.to_str().unwrap()]);
    assert!(!o.status.success() && text(&o).1.contains("dusk"));

    let o = truss(&["sim", "--drop-rate", "1.5", "--out", out.to_str().unwrap()]);
    assert!(!o.status.success() && text(&o).1.contains("drop rate"));
}

#[test]
fn sim_exports_a_yolo_dataset_and_refuses_export_flags_without_it() {
    let dir = temp_dir("yolo");
    let d = dir.to_str().unwrap();
    let args = [
        "sim",
        "--length-m",
        "0.2",
        "--width",
        "320",
        "--height",
        "180",
        "--export-yolo",
        d,
    ];
    let o = truss(&[&args[..], &["--export-every", "5"]].concat());
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stderr}");
    assert!(stdout.contains("exported 2 images"), "{stdout}");
    for sub in ["images", "labels", "ignore"] {
        assert_eq!(std::fs::read_dir(dir.join(sub)).unwrap().count(), 2, "{sub}");
    }
    assert!(dir.join("data.yaml").is_file());
    assert!(!dir.join("frames.csv").exists(), "an export writes no run");

    let o = truss(&[&args[..], &["--export-every", "0"]].concat());
    assert!(!o.status.success() && text(&o).1.contains("--export-every (0)"));
    let tiny = ["--length-m", "0.02", "--width", "32", "--height", "32"];
    let o = truss(&[&["sim", "--out", d, "--export-every", "3"][..], &tiny].concat());
    assert!(!o.status.success() && text(&o).1.contains("--export-yolo"));
}

#[test]
fn demo_counts_evaluates_and_writes_a_report() {
    let out = temp_dir("demo");
    let o = truss(&[
        "demo",
        "--length-m",
        "0.4",
        "--width",
        "640",
        "--height",
        "360",
        "--out",
        out.to_str().unwrap(),
    ]);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stderr}");
    for needle in [
        "| trusses |",
        "| frames | GT | FN | FP | IDSW | MOTA |",
        "| mature fruit |",
        "report:",
    ] {
        assert!(stdout.contains(needle), "{needle:?} missing from {stdout}");
    }
    // The store and its report are written once.
    assert_eq!(stdout.matches("store: ").count(), 1, "{stdout}");
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("truss demo") && report.contains("MOTA"));
    for f in [
        "run/frames.csv",
        "count/tuples.csv",
        "count/tracks_mot.txt",
        "count/summary.json",
        "count/fruits.csv",
        "frame.png",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    // Every counted fruit has one row in fruits.csv, under a counted truss (no post-processing by default).
    let tuples = std::fs::read_to_string(out.join("count/tuples.csv")).unwrap();
    let per_truss: u64 = tuples
        .lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            f[10].parse::<u64>().unwrap() + f[11].parse::<u64>().unwrap()
        })
        .sum();
    let fruits = std::fs::read_to_string(out.join("count/fruits.csv")).unwrap();
    assert_eq!(fruits.lines().count() as u64 - 1, per_truss);
    assert!(per_truss > 10, "the test row has dozens of fruit: {per_truss}");
}

/// The keys issue 3 asks of `truss eval --json`.
const EVAL_KEYS: [&str; 12] = [
    "mota",
    "motp",
    "idf1",
    "fp",
    "fn",
    "idsw",
    "truss_acc",
    "mature_acc",
    "immature_acc",
    "fruit_r2",
    "fruit_slope",
    "frames",
];

#[test]
fn count_and_eval_a_simulated_row() {
    let run = simulate("count-run", "5", "1.6", "640", "360");
    let score = |flags: &[&str], name: &str| {
        let out = temp_dir(name);
        let mut args = vec![
            "count",
            run.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--json",
        ];
        args.extend_from_slice(flags);
        let o = truss(&args);
        assert!(o.status.success(), "{}", text(&o).1);
        let o = truss(&["eval", run.to_str().unwrap(), out.to_str().unwrap(), "--json"]);
        assert!(o.status.success(), "{}", text(&o).1);
        text(&o).0
    };
    // A perfect detector: truss counts the trusses of the run almost exactly and tracks them cleanly.
    let perfect = score(
        &["--detector", "oracle:miss=0,fp=0,jitter=0,flip=0"],
        "count-perfect",
    );
    for key in EVAL_KEYS {
        let _ = json_number(&perfect, key);
    }
    assert!(json_number(&perfect, "truss_acc") >= 0.85, "{perfect}");
    assert!(json_number(&perfect, "mota") >= 0.75, "{perfect}");
    assert_eq!(json_number(&perfect, "idsw"), 0.0, "{perfect}");
    // The colour detector sees only the images: it finds trusses in this row too (eval's figures for it
    // are measured in docs, not pinned here).
    let color = score(&["--detector", "color"], "count-color");
    assert!(json_number(&color, "trusses") >= 1.0, "{color}");
    assert!(json_number(&color, "truss_acc") >= 0.5, "{color}");
    // The paper's settings split tracks when boxes change shape, and count too many trusses.
    let paper = score(
        &["--detector", "oracle:miss=0,fp=0,jitter=0,flip=0", "--paper"],
        "count-paper",
    );
    assert!(
        json_number(&paper, "truss_acc") < json_number(&perfect, "truss_acc"),
        "{paper}"
    );
}

#[test]
fn eval_splits_misses_between_the_detector_and_the_tracker() {
    let run = simulate("split-run", "5", "1.6", "640", "360");
    // A truss scored in the most frames, and a stretch of 10 consecutive frames where it is scored.
    let mot = std::fs::read_to_string(run.join("gt/trusses_mot.txt")).unwrap();
    let mut scored: std::collections::BTreeMap<u64, Vec<u64>> = Default::default();
    for line in mot.lines() {
        let f: Vec<&str> = line.split(',').collect();
        if f[6].parse::<f64>().unwrap() > 0.0 {
            scored
                .entry(f[1].parse().unwrap())
                .or_default()
                .push(f[0].parse().unwrap());
        }
    }
    let (&id, frames) = scored.iter().max_by_key(|(_, f)| f.len()).unwrap();
    let start = frames.windows(10).find(|w| w[9] == w[0] + 9).unwrap()[0];
    // Detections: the run's ground-truth boxes of every ridge and class at score 0.9 (MOT frames are
    // 1-based, detection frames 0-based); the second file lacks that truss's box in those 10 frames.
    let boxes = std::fs::read_to_string(run.join("gt/boxes.csv")).unwrap();
    let (mut all, mut cut) = (
        String::from(truss_io::DETECTIONS_HEADER),
        String::from(truss_io::DETECTIONS_HEADER),
    );
    for line in boxes.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let row = format!("\n{},{},0.9,{},{},{},{}", f[0], f[1], f[4], f[5], f[6], f[7]);
        all.push_str(&row);
        let frame: u64 = f[0].parse().unwrap();
        let gone = f[1] == "truss" && f[2] == id.to_string() && (start..start + 10).contains(&(frame + 1));
        if !gone {
            cut.push_str(&row);
        }
    }
    let split = |name: &str, csv: &str| {
        let dir = temp_dir(name);
        std::fs::create_dir_all(&dir).unwrap();
        let dets = dir.join("detections.csv");
        std::fs::write(&dets, csv).unwrap();
        let out = temp_dir(&format!("{name}-count"));
        let (r, o, d) = (
            run.to_str().unwrap(),
            out.to_str().unwrap(),
            dets.to_str().unwrap(),
        );
        let c = truss(&["count", r, "--out", o, "--detector", &format!("file:{d}")]);
        assert!(c.status.success(), "{}", text(&c).1);
        let e = truss(&["eval", r, o, "--detections", d, "--json"]);
        assert!(e.status.success(), "{}", text(&e).1);
        let json = text(&e).0;
        let n = |k| json_number(&json, k);
        assert_eq!(n("fn_detector") + n("fn_tracker"), n("fn"), "{json}");
        (n("fn_detector"), n("fn"), out)
    };
    // Every truss has a box of its own: any miss is the tracker's.
    let (detector, fn_all, out) = split("split-all", &all);
    assert_eq!(detector, 0.0);
    // Ten frames without the truss's box: the tracker misses it in 9 or 10 (it may coast over one), and
    // every miss added is the detector's, in the frames where it happened.
    let (detector, fn_cut, _) = split("split-cut", &cut);
    assert!((9.0..=10.0).contains(&(fn_cut - fn_all)), "{fn_all} -> {fn_cut}");
    assert_eq!(detector, fn_cut - fn_all);
    // A detections file that is not one is refused with its name.
    let (r, o) = (run.to_str().unwrap(), out.to_str().unwrap());
    let e = truss(&[
        "eval",
        r,
        o,
        "--detections",
        "/nonexistent.csv",
        "--min-score",
        "2",
    ]);
    assert!(
        !e.status.success() && text(&e).1.contains("--min-score 2"),
        "{}",
        text(&e).1
    );
    let o = truss(&["eval", r, o, "--detections", "/nonexistent.csv"]);
    assert!(
        !o.status.success() && text(&o).1.contains("nonexistent.csv"),
        "{}",
        text(&o).1
    );
}

#[test]
fn count_refuses_bad_detectors_and_settings() {
    let run = simulate("count-bad", "7", "0.06", "160", "90");
    let out = temp_dir("count-bad-out");
    let count = |extra: &[&str]| {
        let mut args = vec!["count", run.to_str().unwrap(), "--out", out.to_str().unwrap()];
        args.extend_from_slice(extra);
        truss(&args)
    };
    let o = count(&["--detector", "magic"]);
    assert!(
        !o.status.success() && text(&o).1.contains("unknown detector"),
        "{}",
        text(&o).1
    );
    let o = count(&["--detector", "color:bogus=1"]);
    assert!(
        !o.status.success() && text(&o).1.contains("bogus"),
        "{}",
        text(&o).1
    );
    let o = count(&["--detector", "oracle:miss=3"]);
    assert!(
        !o.status.success() && text(&o).1.contains("miss=3"),
        "{}",
        text(&o).1
    );
    let o = count(&["--detector", "file:/nonexistent/detections.csv"]);
    assert!(
        !o.status.success() && text(&o).1.contains("detections.csv"),
        "{}",
        text(&o).1
    );
    let cfg = out.with_extension("yaml");
    std::fs::write(&cfg, "iou_treshold: 0.5\n").unwrap();
    let o = count(&["--config", cfg.to_str().unwrap()]);
    assert!(
        !o.status.success() && text(&o).1.contains("iou_treshold"),
        "{}",
        text(&o).1
    );
    // A setting outside its domain is refused, not run to a count of nothing.
    std::fs::write(&cfg, "iou_threshold: 1.5\n").unwrap();
    let o = count(&["--config", cfg.to_str().unwrap()]);
    assert!(
        !o.status.success() && text(&o).1.contains("iou_threshold"),
        "{}",
        text(&o).1
    );
}

#[test]
fn bench_compare_scores_every_method_on_the_same_detections() {
    let run = simulate("compare-run", "6", "1.6", "640", "360");
    let o = truss(&[
        "bench",
        "compare",
        run.to_str().unwrap(),
        "--detector",
        "oracle:miss=0,fp=0,jitter=0,flip=0",
        "--json",
    ]);
    assert!(o.status.success(), "{}", text(&o).1);
    let json = text(&o).0;
    assert_eq!(json.lines().count(), 1, "one line per run: {json}");
    // Each method's object, as the text between its key and the next '}'.
    let object = |method: &str| {
        let at = json
            .find(&format!("\"{method}\": {{"))
            .unwrap_or_else(|| panic!("{method} missing from {json}"));
        let rest = &json[at..];
        rest[..=rest.find('}').unwrap()].to_owned()
    };
    let more = [
        "gt",
        "trusses",
        "gt_trusses",
        "mature",
        "gt_mature",
        "immature",
        "gt_immature",
        "assoc_us_per_frame",
    ];
    for method in ["truss", "truss-paper", "sort", "deepsort", "bytetrack"] {
        let o = object(method);
        for key in EVAL_KEYS.iter().chain(&more) {
            let _ = json_number(&o, key);
        }
        assert!(json_number(&o, "assoc_us_per_frame") >= 0.0, "{o}");
    }
    // truss's fruit tracks are part of its association cost; the other methods have none.
    let t = object("truss");
    let fruit = json_number(&t, "fruit_tracks_us_per_frame");
    assert!(
        fruit > 0.0 && fruit <= json_number(&t, "assoc_us_per_frame"),
        "{t}"
    );
    assert!(
        object("sort").contains("\"fruit_tracks_us_per_frame\": null"),
        "{json}"
    );
    // Same run, same ground truth for everyone.
    let gt = json_number(&object("truss"), "gt_trusses");
    assert!(gt > 0.0);
    for method in ["sort", "bytetrack", "density"] {
        assert_eq!(json_number(&object(method), "gt_trusses"), gt, "{json}");
    }
    // Density estimation tracks nothing: no MOT figures, but a count.
    let d = object("density");
    assert!(
        d.contains("\"mota\": null") && d.contains("\"idsw\": null"),
        "{d}"
    );
    assert!(json_number(&d, "trusses") > 0.0, "{d}");
    // With perfect detections the trackers follow every truss without switches.
    for method in ["truss", "sort", "bytetrack"] {
        let o = object(method);
        assert_eq!(json_number(&o, "idsw"), 0.0, "{o}");
        assert!(json_number(&o, "mota") > 0.7, "{o}");
    }
}

/// `--dr-*` randomises the exported images, never their labels; off by default; a one-line error outside
/// --export-yolo or its domain.
#[test]
fn export_randomisation_changes_images_not_labels() {
    let export = |name: &str, extra: &[&str]| {
        let dir = temp_dir(name);
        let d = dir.to_str().unwrap().to_owned();
        let mut args = vec![
            "sim",
            "--length-m",
            "0.2",
            "--width",
            "160",
            "--height",
            "90",
            "--export-yolo",
            &d,
            "--export-every",
            "5",
        ];
        args.extend_from_slice(extra);
        let o = truss(&args);
        assert!(o.status.success(), "{}", text(&o).1);
        dir
    };
    let plain = export("dr-plain", &[]);
    let dr = export(
        "dr-on",
        &[
            "--dr-cast",
            "0.15",
            "--dr-saturation",
            "0.6",
            "--dr-blur-px",
            "1.5",
            "--dr-noise",
            "3",
            "--dr-light",
            "0.3",
            "--dr-texture",
            "0.1",
            "--dr-distractors",
            "3",
            "--dr-jpeg",
            "50",
        ],
    );
    let mut stems: Vec<String> = std::fs::read_dir(plain.join("labels"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    stems.sort();
    assert!(!stems.is_empty());
    for s in &stems {
        let read = |d: &std::path::Path, sub: &str, ext: &str| {
            std::fs::read(d.join(sub).join(s.replace(".txt", ext))).unwrap()
        };
        assert_eq!(read(&plain, "labels", ".txt"), read(&dr, "labels", ".txt"), "{s}");
        assert_ne!(read(&plain, "images", ".png"), read(&dr, "images", ".png"), "{s}");
    }
    let o = truss(&[
        "sim",
        "--out",
        temp_dir("dr-run").to_str().unwrap(),
        "--dr-jpeg",
        "60",
    ]);
    let err = text(&o).1;
    assert!(
        !o.status.success() && err.contains("--dr-*") && err.lines().count() == 1,
        "{err}"
    );
    let d = temp_dir("dr-bad");
    let o = truss(&[
        "sim",
        "--export-yolo",
        d.to_str().unwrap(),
        "--dr-saturation",
        "2",
    ]);
    let err = text(&o).1;
    assert!(
        !o.status.success() && err.contains("--dr-saturation") && err.lines().count() == 1,
        "{err}"
    );
    let o = truss(&["sim", "--export-yolo", d.to_str().unwrap(), "--dr-jpeg", "99"]);
    let err = text(&o).1;
    assert!(
        !o.status.success() && err.contains("--dr-jpeg") && err.lines().count() == 1,
        "{err}"
    );
}
