//! `truss sim --preset growth`, `truss grow` and `truss eval-grow` on a short simulated season, both cloud
//! paths, against the season's exact truth; and the bad inputs a user meets.

#![allow(clippy::unwrap_used, clippy::panic)] // test helpers fail loudly

use crate::common::{json_number, temp_dir, truss};

fn ok(o: &std::process::Output) -> String {
    assert!(
        o.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

#[test]
fn a_season_both_ways_meets_the_bar() {
    let dir = temp_dir("grow");
    let series = dir.join("season");
    ok(&truss(&[
        "sim",
        "--preset",
        "growth",
        "--days",
        "34",
        "--seed",
        "5",
        "--out",
        series.to_str().unwrap(),
    ]));
    for cloud in ["fused", "mvs"] {
        let out = dir.join(format!("out-{cloud}"));
        let o = out.to_str().unwrap();
        ok(&truss(&[
            "grow",
            series.to_str().unwrap(),
            "--out",
            o,
            "--cloud",
            cloud,
            "--json",
        ]));
        for f in ["fruit_days.csv", "growth.csv", "growth.svg"] {
            assert!(out.join(f).is_file(), "{cloud}: {f}");
        }
        let j = ok(&truss(&["eval-grow", series.to_str().unwrap(), o, "--json"]));
        // The bar (held-out season: seed 5 is not a training seed of the stage bounds).
        assert!(json_number(&j, "fruits") >= 10.0, "{j}");
        assert!(json_number(&j, "recall") >= 0.95, "{cloud}: {j}");
        assert!(json_number(&j, "diameter_err_median") <= 0.02, "{cloud}: {j}");
        assert!(json_number(&j, "diameter_err_p90") <= 0.05, "{cloud}: {j}");
        assert!(json_number(&j, "volume_err_median") <= 0.06, "{cloud}: {j}");
        assert!(json_number(&j, "stage_accuracy") >= 0.9, "{cloud}: {j}");
        assert!(json_number(&j, "id_accuracy") >= 0.98, "{cloud}: {j}");
        assert!(json_number(&j, "curves_scored") >= 5.0, "{cloud}: {j}");
        assert!(json_number(&j, "curve_a_err_median") <= 0.03, "{cloud}: {j}");
        assert!(json_number(&j, "curve_x0_err_days_median") <= 1.0, "{cloud}: {j}");
    }
    // The same season through both cloud paths, side by side: the same curve medians.
    let (fused_s, mvs_s) = (dir.join("out-fused"), dir.join("out-mvs"));
    let cmp = ok(&truss(&[
        "grow-compare",
        fused_s.to_str().unwrap(),
        mvs_s.to_str().unwrap(),
        "--json",
    ]));
    let v: serde_json::Value = serde_json::from_str(&cmp).unwrap();
    assert!(v["a"]["fruit"].as_u64().unwrap() >= 5, "{cmp}");
    for k in ["a_mm", "x0_day", "d_per_day", "g_max_mm_per_day", "plateau95_day"] {
        let (a, b) = (v["a"][k].as_f64().unwrap(), v["b"][k].as_f64().unwrap());
        assert!((a - b).abs() <= 0.02 * a.abs(), "{k}: {a} vs {b}");
    }
    let o = truss(&[
        "grow-compare",
        series.to_str().unwrap(),
        fused_s.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("growth.csv"), "{err}");
    // Into the season's record: stored once, its forecasts in the report.
    let db = dir.join("truss.db");
    let (db_s, fused) = (db.to_str().unwrap(), dir.join("out-fused"));
    for _ in 0..2 {
        let o = truss(&[
            "db",
            "add",
            fused.to_str().unwrap(),
            "--db",
            db_s,
            "--row",
            "r1",
            "--started-at",
            "2026-05-01",
        ]);
        ok(&o);
    }
    let export = dir.join("export");
    let listed = ok(&truss(&[
        "db",
        "export",
        "--db",
        db_s,
        "--out",
        export.to_str().unwrap(),
    ]));
    assert!(listed.contains("grow_series: 1 rows"), "{listed}");
    let curves = std::fs::read_to_string(fused.join("growth.csv"))
        .unwrap()
        .lines()
        .count()
        - 1;
    assert!(listed.contains(&format!("growth: {curves} rows")), "{listed}");
    let report = dir.join("report.html");
    ok(&truss(&[
        "report",
        "--db",
        db_s,
        "--out",
        report.to_str().unwrap(),
    ]));
    let html = std::fs::read_to_string(&report).unwrap();
    assert!(
        html.contains("<section class=\"growth\" data-row=\"r1\">"),
        "{html}"
    );
    assert!(
        html.contains("-day series from 2026-05-01 (fused clouds)"),
        "{html}"
    );
    // A missing day is a counted skip.
    std::fs::remove_dir_all(series.join("day_012")).unwrap();
    let out = dir.join("out-gap");
    let j = ok(&truss(&[
        "grow",
        series.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]));
    assert!(j.contains("\"days_missing\": [\n    12\n  ]"), "{j}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_clouds_give_one_line_errors() {
    let dir = temp_dir("grow-bad");
    let day = dir.join("day_000");
    std::fs::create_dir_all(&day).unwrap();
    std::fs::write(dir.join("series.json"), "{\"days\": 1}\n").unwrap();
    let head = "ply\nformat ascii 1.0\nelement vertex N\nproperty float x\nproperty float y\nproperty float z\n\
                property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n";
    // No vertices.
    std::fs::write(day.join("cloud.ply"), head.replace('N', "0")).unwrap();
    let o = truss(&[
        "grow",
        dir.to_str().unwrap(),
        "--out",
        dir.join("o").to_str().unwrap(),
    ]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && e.contains("no vertices") && e.lines().count() == 1,
        "{e}"
    );
    // A NaN coordinate.
    std::fs::write(
        day.join("cloud.ply"),
        head.replace('N', "1") + "0 nan 1 10 200 10\n",
    )
    .unwrap();
    let e = String::from_utf8_lossy(
        &truss(&[
            "grow",
            dir.to_str().unwrap(),
            "--out",
            dir.join("o").to_str().unwrap(),
        ])
        .stderr,
    )
    .into_owned();
    assert!(e.contains("not finite"), "{e}");
    // An SfM cloud (unknown scale) with no reference ball.
    let body: String = (0..200)
        .map(|i| {
            format!(
                "{} {} 0.5 30 160 40\n",
                f64::from(i % 20) * 0.001,
                f64::from(i / 20) * 0.001
            )
        })
        .collect();
    std::fs::write(day.join("cloud_mvs.ply"), head.replace('N', "200") + &body).unwrap();
    let o = truss(&[
        "grow",
        dir.to_str().unwrap(),
        "--cloud",
        "mvs",
        "--out",
        dir.join("o").to_str().unwrap(),
    ]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && e.contains("no reference sphere"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `truss cloud` on a simulated row: the fused points near each true fruit lie on its surface (a wrong
/// pose or deprojection would scatter other surfaces through the fruit's ball), and bad input is refused.
#[test]
fn cloud_fuses_a_run_onto_the_true_fruit_surfaces() {
    let run = crate::common::simulate("cloud-run", "5", "0.3", "320", "180");
    let ply = temp_dir("cloud-out").with_extension("ply");
    let j = ok(&truss(&[
        "cloud",
        run.to_str().unwrap(),
        "--out",
        ply.to_str().unwrap(),
        "--json",
    ]));
    let cloud = truss_io::ply::read_ply(&ply).unwrap();
    assert_eq!(json_number(&j, "points") as usize, cloud.points.len(), "{j}");
    assert!(cloud.property("frame").is_some() && cloud.property("samples").is_some());
    let fruits = truss_io::read_fruits(&run.join("gt").join(truss_io::gt_files::FRUITS)).unwrap();
    // Points within 1.1 radii of a fruit centre: how many lie on the surface shell (0.75 to 1.1 radii,
    // room for the oblate fruit and the depth noise)? Scattered through the ball at random, 68 % would.
    let (mut near, mut on_shell, mut fruit_seen) = (0usize, 0usize, 0usize);
    for f in &fruits {
        let r = f.diameter_m / 2.0;
        let d: Vec<f64> = cloud
            .points
            .iter()
            .map(|p| {
                (0..3)
                    .map(|k| (p[k] - f.position_m[k]).powi(2))
                    .sum::<f64>()
                    .sqrt()
                    / r
            })
            .filter(|&d| d < 1.1)
            .collect();
        if d.len() >= 20 {
            fruit_seen += 1;
            near += d.len();
            on_shell += d.iter().filter(|&&d| d >= 0.75).count();
        }
    }
    assert!(fruit_seen >= 5, "{fruit_seen} fruit with points near them");
    let share = on_shell as f64 / near as f64;
    assert!(
        share > 0.95,
        "{share:.3} of {near} points near fruit lie on their surfaces"
    );
    // Bad input: a folder as --out, a stride of 0.
    let o = truss(&["cloud", run.to_str().unwrap(), "--out", run.to_str().unwrap()]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("a folder"));
    let o = truss(&[
        "cloud",
        run.to_str().unwrap(),
        "--out",
        ply.to_str().unwrap(),
        "--every",
        "0",
    ]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("--every"));
}

/// `truss cloud --detections` with the run's true fruit boxes, then `truss grow`: the boxes split the
/// clusters that hold touching fruit of a truss, so more fruit are found, each near a true fruit of about
/// its size.
#[test]
fn fruit_boxes_split_a_fused_row_into_more_true_fruit() {
    let run = crate::common::simulate("cloud-det-run", "5", "0.6", "640", "360");
    let dir = temp_dir("cloud-det");
    std::fs::create_dir_all(&dir).unwrap();
    // The true boxes of fruit at least half visible, as a detector's file.
    let boxes = std::fs::read_to_string(run.join("gt/boxes.csv")).unwrap();
    let mut det = String::from("frame,class,score,x1,y1,x2,y2\n");
    for l in boxes.lines().skip(1) {
        let f: Vec<&str> = l.split(',').collect();
        if f[1].starts_with("fruit") && f[3] == "0" && f[8].parse::<f64>().unwrap() >= 0.5 {
            det.push_str(&format!(
                "{},{},0.9,{},{},{},{}\n",
                f[0], f[1], f[4], f[5], f[6], f[7]
            ));
        }
    }
    let detections = dir.join("detections.csv");
    std::fs::write(&detections, det).unwrap();
    let fruits = truss_io::read_fruits(&run.join("gt").join(truss_io::gt_files::FRUITS)).unwrap();
    let mut found = Vec::new();
    for with_boxes in [false, true] {
        let series = dir.join(format!("series-{with_boxes}"));
        std::fs::create_dir_all(series.join("day_000")).unwrap();
        std::fs::write(series.join("series.json"), "{\"days\": 1}").unwrap();
        let ply = series.join("day_000/cloud.ply");
        let mut args = vec![
            "cloud",
            run.to_str().unwrap(),
            "--out",
            ply.to_str().unwrap(),
            "--json",
        ];
        if with_boxes {
            args.extend(["--detections", detections.to_str().unwrap()]);
        }
        let j = ok(&truss(&args));
        assert_eq!(json_number(&j, "fruit_labelled") > 0.0, with_boxes, "{j}");
        let out = dir.join(format!("grown-{with_boxes}"));
        ok(&truss(&[
            "grow",
            series.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]));
        let t = truss_io::Table::read(&out.join("fruit_days.csv")).unwrap();
        // Good fits within 5 mm of a true centre and 2 mm of its diameter.
        let mut right = 0;
        for r in 0..t.len() {
            if t.number(r, "good").unwrap() < 0.5 {
                continue;
            }
            let c = ["cx_mm", "cy_mm", "cz_mm"].map(|k| t.number(r, k).unwrap() / 1000.0);
            let d = t.number(r, "transverse_mm").unwrap();
            right += usize::from(fruits.iter().any(|f| {
                let dist = (0..3)
                    .map(|k| (c[k] - f.position_m[k]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                dist < 0.005 && (d - f.diameter_m * 1000.0).abs() < 2.0
            }));
        }
        found.push(right);
    }
    // Measured: 2 without boxes, 9 with them.
    assert!(
        found[1] >= 5 && found[1] >= 2 * found[0],
        "true fruit found without boxes, with: {found:?}"
    );
}
