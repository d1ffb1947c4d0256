//! Helpers shared by the `truss` binary's integration tests.

#![allow(clippy::unwrap_used, clippy::panic)] // test helpers fail loudly

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs `truss` with `args`.
pub fn truss(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_truss"))
        .args(args)
        .output()
        .unwrap()
}

/// An empty scratch path under the target's temporary directory, unique to this test binary, `name` and
/// process.
pub fn temp_dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!(
        "truss-{}-{name}-{}",
        env!("CARGO_CRATE_NAME"),
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// `truss sim` of a `length_m` row at `width` x `height` into `run`, which it returns; fails the test if
/// the simulator does.
pub fn simulate_into(run: PathBuf, seed: &str, length_m: &str, width: &str, height: &str) -> PathBuf {
    let o = truss(&[
        "sim",
        "--seed",
        seed,
        "--length-m",
        length_m,
        "--width",
        width,
        "--height",
        height,
        "--out",
        run.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    run
}

/// [`simulate_into`] a new scratch folder named `name`.
pub fn simulate(name: &str, seed: &str, length_m: &str, width: &str, height: &str) -> PathBuf {
    simulate_into(temp_dir(name), seed, length_m, width, height)
}

/// A committed tiny YOLO model of truss-detect's golden tests (tools/golden/yolo.py, our own), as a path.
pub fn yolo_fixture(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../truss-detect/tests/fixtures/yolo")
        .join(name)
        .to_str()
        .unwrap()
        .to_owned()
}

/// One numeric field of a JSON text: the first `"key":` in it (with or without a space after the colon).
pub fn json_number(json: &str, key: &str) -> f64 {
    let pat = format!("\"{key}\":");
    let at = json
        .find(&pat)
        .unwrap_or_else(|| panic!("{key} missing from {json}"))
        + pat.len();
    let rest = &json[at..];
    rest[..rest.find([',', '}']).unwrap()].trim().parse().unwrap()
}

/// `sub` in the shared data folder (`$TRUSS_DATA`, else `../shared/data` beside the repository), or `None`
/// with a note when it is not there (the tests that need it are skipped).
pub fn data(sub: &str) -> Option<PathBuf> {
    let root = std::env::var_os("TRUSS_DATA").map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
        PathBuf::from,
    );
    let d = root.join(sub);
    if d.is_dir() {
        Some(d)
    } else {
        eprintln!("skipping: {} not found (set TRUSS_DATA)", d.display());
        None
    }
}

/// The ROS camera_info files of a simulated stereo run's rectified pair, `left.yaml` and `right.yaml` in
/// `dir`: identity rectification, the right P carrying -fx * baseline. Returns their paths.
pub fn write_pair_camera_infos(run: &Path, dir: &Path) -> (PathBuf, PathBuf) {
    let camera = truss_io::read_camera(&run.join("camera.yaml")).unwrap();
    let (k, baseline) = (camera.intrinsics, camera.stereo.unwrap().baseline_m);
    std::fs::create_dir_all(dir).unwrap();
    let [left, right] = [("left.yaml", 0.0), ("right.yaml", -k.fx * baseline)].map(|(name, tx)| {
        let mut info = truss_io::CameraInfo::mono(k, camera.distortion);
        info.projection[0][3] = tx;
        truss_io::write_camera_info(&dir.join(name), name, &info).unwrap();
        dir.join(name)
    });
    (left, right)
}
