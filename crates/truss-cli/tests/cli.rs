//! The `truss` binary as a user runs it.

#![allow(clippy::unwrap_used, clippy::panic)] // test helpers fail loudly on broken fixtures

use std::path::PathBuf;
use std::process::{Command, Output};

use truss_io::{FrameSource, RunReader};

fn truss(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_truss"))
        .args(args)
        .output()
        .unwrap()
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("truss-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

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
    let out = temp_dir("bad");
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
fn demo_prints_the_table_and_writes_a_report() {
    let out = temp_dir("demo");
    let o = truss(&[
        "demo",
        "--length-m",
        "0.2",
        "--width",
        "320",
        "--height",
        "180",
        "--out",
        out.to_str().unwrap(),
    ]);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stderr}");
    assert!(
        stdout.contains("| trusses |") && stdout.contains("report:"),
        "{stdout}"
    );
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("truss demo"));
    assert!(out.join("run/frames.csv").is_file());
}
