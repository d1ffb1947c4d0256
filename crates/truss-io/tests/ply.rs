//! The PLY reader against files `plyfile` wrote (tools/golden/grow_ply.py) and the real photogrammetry clouds
//! of ../shared/data/tomatopgt-clouds (skipped when absent).

#![allow(clippy::unwrap_used, clippy::panic)] // test helpers fail loudly on broken fixtures

use std::path::{Path, PathBuf};

use truss_io::ply::{PlyFormat, read_ply, write_ply};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/ply")
}

#[test]
fn reads_plyfile_ascii_and_both_endians() {
    let want: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(fixtures().join("values.json")).unwrap()).unwrap();
    let col = |n: &str| -> Vec<f64> {
        want[n]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect()
    };
    for file in ["ascii.ply", "le.ply", "be.ply"] {
        let c = read_ply(&fixtures().join(file)).unwrap();
        assert_eq!(c.points.len(), 50, "{file}");
        for (k, p) in c.points.iter().enumerate() {
            // serde_json's default float parser may miss the nearest double by an ulp: compare to 1e-15.
            let close = |a: f64, b: f64| (a - b).abs() <= 1e-15 * b.abs();
            assert!(
                close(p[0], col("x")[k]) && close(p[1], col("y")[k]) && close(p[2], col("z")[k]),
                "{file} vertex {k}"
            );
            let n = c.normals.as_ref().unwrap()[k];
            assert!(
                close(f64::from(n[0]), col("nx")[k]) && close(f64::from(n[2]), col("nz")[k]),
                "{file} vertex {k}"
            );
            let rgb = c.colours.as_ref().unwrap()[k];
            assert_eq!(
                [f64::from(rgb[0]), f64::from(rgb[1]), f64::from(rgb[2])],
                [col("red")[k], col("green")[k], col("blue")[k]]
            );
        }
        assert_eq!(c.property("label").unwrap(), col("label").as_slice(), "{file}");
        for (a, b) in c.property("confidence").unwrap().iter().zip(col("confidence")) {
            assert!((a - b).abs() <= 1e-15 * b.abs(), "{file}: confidence {a} vs {b}");
        }
    }
}

#[test]
fn write_then_read_keeps_every_field() {
    let c = read_ply(&fixtures().join("le.ply")).unwrap();
    let out = std::env::temp_dir().join(format!("truss-ply-rt-{}.ply", std::process::id()));
    for f in [PlyFormat::Ascii, PlyFormat::BinaryBigEndian] {
        write_ply(&out, &c, f, true).unwrap();
        assert_eq!(read_ply(&out).unwrap(), c, "{f:?}");
    }
}

#[test]
fn reads_the_tomatopgt_clouds() {
    let root =
        std::env::var_os("TRUSS_DATA").map_or_else(|| PathBuf::from("../../../shared/data"), PathBuf::from);
    let dir = root.join("tomatopgt-clouds");
    if !dir.exists() {
        eprintln!("skipped: {} absent (set TRUSS_DATA)", dir.display());
        return;
    }
    // Counts from SOURCE.txt: binary little endian, float x y z, float normals, uchar colour, uchar class.
    for (file, n) in [("BFS_R_05082025.ply", 28_961), ("BFS_R_05152025.ply", 48_447)] {
        let c = read_ply(&dir.join(file)).unwrap();
        assert_eq!(c.points.len(), n, "{file}");
        assert!(c.normals.is_some() && c.colours.is_some(), "{file}");
        let class = c.property("class").unwrap();
        assert!(
            class
                .iter()
                .all(|&v| (0.0..=255.0).contains(&v) && v.fract() == 0.0)
        );
        // The extent SOURCE.txt states: about 0.02 x 0.02 x 0.03 file units.
        for axis in 0..3 {
            let (lo, hi) = c.points.iter().fold((f64::MAX, f64::MIN), |(lo, hi), p| {
                (lo.min(p[axis]), hi.max(p[axis]))
            });
            assert!(hi - lo > 0.005 && hi - lo < 0.1, "{file} axis {axis}: {lo}..{hi}");
        }
    }
}
