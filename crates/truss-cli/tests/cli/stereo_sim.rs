//! The whole stereo path on a simulated pair against the simulator's exact fruit centres (issue 6: fruit at
//! 0.3 m, 60 mm baseline), and ROS camera_info files as the rectification source.

#![allow(clippy::unwrap_used, clippy::panic)] // test helpers fail loudly on broken fixtures

use crate::common::{temp_dir, truss};

use std::path::{Path, PathBuf};
use std::process::Output;

fn ok(o: &Output) -> String {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A stereo run (a frame per 2 cm) at the geometry: the target ridge at 0.3 m, a 60 mm baseline.
fn stereo_run(name: &str, seed: &str, length_m: &str) -> PathBuf {
    let run = temp_dir(name);
    ok(&truss(&[
        "sim",
        "--seed",
        seed,
        "--length-m",
        length_m,
        "--ridge-distance-m",
        "0.3",
        "--stereo-baseline-m",
        "0.06",
        "--out",
        run.to_str().unwrap(),
    ]));
    run
}

/// `"key": {... "median_mm": V ...}` of a `truss bench locate --json` line.
fn median_mm(json: &str, key: &str) -> f64 {
    let at = json
        .find(&format!("\"{key}\": {{"))
        .unwrap_or_else(|| panic!("{key} missing in {json}"));
    let rest = &json[at..];
    let m = rest.find("\"median_mm\": ").unwrap() + "\"median_mm\": ".len();
    rest[m..rest[m..].find([',', '}']).unwrap() + m]
        .trim()
        .parse()
        .unwrap()
}

/// `"key": {... "field": V ...}` of a `truss bench locate --json` line.
fn number_in(json: &str, key: &str, field: &str) -> f64 {
    let at = json
        .find(&format!("\"{key}\": {{"))
        .unwrap_or_else(|| panic!("{key} missing in {json}"));
    number(&json[at + key.len() + 4..], field)
}

fn number(json: &str, key: &str) -> f64 {
    let pat = format!("\"{key}\": ");
    let at = json.find(&pat).unwrap() + pat.len();
    json[at..json[at..].find([',', '}']).unwrap() + at]
        .trim()
        .parse()
        .unwrap()
}

#[test]
fn simulated_pair_locates_fruit_centres_within_millimetres() {
    // Seed 9 was used for nothing else in the stereo work (the edge search was chosen on seeds 7 and 11).
    let run = stereo_run("locate", "9", "0.1");
    let json = ok(&truss(&[
        "bench",
        "locate",
        run.to_str().unwrap(),
        "--num-disparities",
        "256",
        "--mode",
        "3way",
        "--json",
    ]));
    let paired = number(&json, "paired");
    assert!(paired >= 20.0, "{json}");
    // The same pairs: the seed's box-centre rule is biased by the silhouette's perspective, the boxes'
    // tangent planes are not.
    assert!(
        median_mm(&json, "tangent") < median_mm(&json, "box_centres"),
        "{json}"
    );
    // truss on the same pairs (both views' rims fitted by a sphere, then an ellipsoid, around a first
    // estimate) meets the bar (median <= 3 mm) and beats the raw tangent planes. Measured
    // (docs/stereo.md): 0.55 mm against the tangent planes' 2.18 with the bundled model, 0.57 against 2.11
    // with stage 4's; the sphere fit alone gave 2.46 with stage 4's, over the tangent planes.
    assert!(median_mm(&json, "truss_paired") <= 3.0, "{json}");
    assert!(
        median_mm(&json, "truss_paired") < median_mm(&json, "tangent"),
        "{json}"
    );
    assert!(number_in(&json, "truss_rim_fit", "fruit") >= 10.0, "{json}");
    assert!(median_mm(&json, "truss_rim_fit") <= 3.0, "{json}");
    // Every located fruit has a plausible size (a wrong disparity would give metres).
    assert!(number_in(&json, "truss", "p90_mm") < 100.0, "{json}");
    let _ = std::fs::remove_dir_all(&run);
}

#[test]
fn camera_info_pair_rectifies_as_the_camera_file_does() {
    let run = stereo_run("info", "9", "0.04");
    let dir = temp_dir("info-files");
    let (left_info, right_info) = crate::common::write_pair_camera_infos(&run, &dir);
    let (left, right) = (run.join("rgb/000001.png"), run.join("right/000001.png"));
    let stereo = |out: &Path, camera: &[&str]| {
        let mut args = vec!["stereo", left.to_str().unwrap(), right.to_str().unwrap()];
        args.extend_from_slice(camera);
        args.extend_from_slice(&[
            "--num-disparities",
            "64",
            "--mode",
            "3way",
            "--out",
            out.to_str().unwrap(),
        ]);
        args.extend_from_slice(&["--detector", "yolo"]);
        ok(&truss(&args))
    };
    let (a, b) = (dir.join("from-camera-file"), dir.join("from-camera-info"));
    stereo(&a, &["--camera", run.join("camera.yaml").to_str().unwrap()]);
    let said = stereo(
        &b,
        &[
            "--camera",
            left_info.to_str().unwrap(),
            "--right-camera",
            right_info.to_str().unwrap(),
        ],
    );
    assert!(said.contains("located from both views"), "{said}");
    for f in ["disparity.png", "detections_3d.csv"] {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f} differs"
        );
    }
    let located = std::fs::read_to_string(b.join("detections_3d.csv")).unwrap();
    assert!(
        located
            .lines()
            .any(|l| l.ends_with(",rim_fit") || l.ends_with(",rim") || l.ends_with(",pair")),
        "{located}"
    );
    // A camera_info file alone has no right camera: the error says what to add.
    let o = truss(&[
        "stereo",
        left.to_str().unwrap(),
        right.to_str().unwrap(),
        "--camera",
        left_info.to_str().unwrap(),
        "--out",
        dir.join("never").to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--right-camera"));
    let _ = std::fs::remove_dir_all(&run);
    let _ = std::fs::remove_dir_all(&dir);
}
