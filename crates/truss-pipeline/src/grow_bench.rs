//! `truss bench grow`'s measurements: the whole day (cloud → fruit table) on a simulated day cloud of
//! about a million points, DBSCAN alone on that day's features on N threads and on one (their labels
//! must agree) and, given a Python with scikit-learn, scikit-learn's DBSCAN on the same features
//! (tools/bench_grow_sklearn.py); and the real TomatoPGT clouds read and clustered.

use std::path::{Path, PathBuf};
use std::time::Instant;

use truss_grow::Dbscan;
use truss_grow::day::{DaySettings, analyse_day, cluster_in_spacing_units, coloured, features};
use truss_sim::growth::{GrowthConfig, GrowthScene, Season};

use crate::PipelineError;

/// Most plants simulated side by side, whatever `points` asks.
const MAX_PLANTS: u32 = 10_000;
/// The simulated season's seed (any fixed one: the bench compares runs of the same cloud).
const SEASON_SEED: u64 = 11;
/// The TomatoPGT folder under the data folder (`SOURCE.txt` there says what it holds).
pub const TOMATOPGT_DIR: &str = "tomatopgt-clouds";

/// What to measure.
#[derive(Debug, Clone)]
pub struct GrowBenchSettings {
    /// Points wanted in the cloud (plants are added side by side until it has at least this many).
    pub points: usize,
    /// Day of the season simulated.
    pub day: u32,
    /// Threads of truss's passes.
    pub threads: usize,
    /// A Python with numpy and scikit-learn, to time sklearn's DBSCAN in the same run.
    pub sklearn_python: Option<PathBuf>,
    /// The folder of TomatoPGT PLYs (skipped, with the reason, when absent).
    pub tomatopgt: PathBuf,
}

/// scikit-learn's DBSCAN on the same features, one thread.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SklearnFigures {
    /// Its seconds.
    pub seconds: f64,
    /// Whether its labels are truss's, point for point.
    pub labels_equal: bool,
}

/// One TomatoPGT cloud read and clustered.
#[derive(Debug, Clone, PartialEq)]
pub struct PgtFigures {
    /// The file's name.
    pub file: String,
    /// Its points.
    pub points: usize,
    /// Its median spacing, in its own unit.
    pub spacing: f64,
    /// Clusters found.
    pub clusters: usize,
    /// Points left as noise.
    pub noise: usize,
    /// Points of the largest cluster.
    pub largest_cluster: usize,
    /// Seconds to read it.
    pub read_s: f64,
    /// Seconds to cluster it (CIELAB and features included).
    pub dbscan_s: f64,
}

/// Everything [`bench_grow`] measured.
#[derive(Debug, Clone, PartialEq)]
pub struct GrowBench {
    /// Points of the simulated day cloud.
    pub points: usize,
    /// Plants it took.
    pub plants: u32,
    /// Fruit the day step found.
    pub fruit_found: usize,
    /// Clusters of DBSCAN alone.
    pub clusters: usize,
    /// The whole day, seconds, on `threads` threads.
    pub day_s: f64,
    /// DBSCAN alone, seconds, on `threads` threads.
    pub dbscan_s: f64,
    /// DBSCAN alone, seconds, on one thread.
    pub dbscan_1_thread_s: f64,
    /// scikit-learn's figures, when a Python was given.
    pub sklearn: Option<SklearnFigures>,
    /// Threads of truss's passes.
    pub threads: usize,
    /// DBSCAN's eps, mm, and min_samples (the day step's).
    pub eps_mm: f64,
    /// DBSCAN's min_samples.
    pub min_samples: usize,
    /// The TomatoPGT clouds, or why they were skipped.
    pub tomatopgt: Result<Vec<PgtFigures>, String>,
}

impl GrowBench {
    /// The figures as `truss bench grow --json` prints them.
    #[must_use]
    pub fn to_json(&self) -> serde_json::Value {
        let pgt = match &self.tomatopgt {
            Err(why) => serde_json::json!({ "skipped": why }),
            Ok(files) => files
                .iter()
                .map(|f| {
                    serde_json::json!({
                        "file": f.file,
                        "points": f.points,
                        "spacing": f.spacing,
                        "clusters": f.clusters,
                        "noise": f.noise,
                        "largest_cluster": f.largest_cluster,
                        "read_s": f.read_s,
                        "dbscan_s": f.dbscan_s,
                    })
                })
                .collect(),
        };
        serde_json::json!({
            "points": self.points,
            "plants": self.plants,
            "fruit_found": self.fruit_found,
            "clusters": self.clusters,
            "day_s": self.day_s,
            "dbscan_s": self.dbscan_s,
            "sklearn_dbscan_s": self.sklearn.map(|s| s.seconds),
            "dbscan_1_thread_s": self.dbscan_1_thread_s,
            "sklearn_over_truss_1_thread": self.sklearn.map(|s| s.seconds / self.dbscan_1_thread_s),
            "labels_equal_sklearn": self.sklearn.map(|s| s.labels_equal),
            "threads": self.threads,
            "tomatopgt": pgt,
        })
    }
}

fn thread_pool(threads: usize) -> Result<rayon::ThreadPool, PipelineError> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| PipelineError::Setting(format!("starting {threads} threads: {e}")))
}

/// Runs the measurements.
///
/// # Errors
/// No threads, a failed day step, DBSCAN labels that differ between thread counts, a failed
/// scikit-learn run, or an unreadable TomatoPGT file.
pub fn bench_grow(s: &GrowBenchSettings) -> Result<GrowBench, PipelineError> {
    if s.threads == 0 {
        return Err(PipelineError::Setting("--threads must be at least 1".into()));
    }
    let pool = thread_pool(s.threads)?;
    // 1. A day cloud of at least `points` points: one plant's count sizes the first try, then plants are
    // added until the cloud is large enough.
    let day_cloud = |plants: u32| {
        GrowthScene::new(GrowthConfig {
            seed: SEASON_SEED,
            days: s.day + 1,
            season: Season::Summer,
            plants,
        })
        .day_cloud(s.day)
    };
    let per_plant = day_cloud(1).points.len().max(1);
    let mut plants = s.points.div_ceil(per_plant).clamp(1, MAX_PLANTS as usize) as u32;
    let cloud = loop {
        let c = day_cloud(plants);
        if c.points.len() >= s.points || plants >= MAX_PLANTS {
            break c;
        }
        plants += (s.points - c.points.len()).div_ceil(per_plant).max(1) as u32;
    };
    let settings = DaySettings {
        fallback_mm_per_unit: Some(1000.0),
        ..DaySettings::default()
    };
    // 2. The whole day on `threads` threads.
    let t = Instant::now();
    let day = pool.install(|| analyse_day(&cloud.points, &cloud.colours, &settings))?;
    let day_s = t.elapsed().as_secs_f64();
    // 3. DBSCAN alone on the day's own features (its coloured points, mm from the ball, a*, b* scaled).
    let lab = truss_grow::lab_points(&cloud.colours);
    let origin = day.reference.map_or([0.0; 3], |r| r.sphere.centre);
    let keep = coloured(&lab);
    let feats = features(
        &cloud.points,
        &lab,
        &keep,
        origin,
        day.mm_per_unit,
        settings.colour_mm,
    );
    let db = Dbscan {
        eps: settings.eps_mm,
        min_samples: settings.min_samples,
    };
    let t = Instant::now();
    let ours = pool.install(|| db.fit(&feats))?;
    let dbscan_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let ours_1 = thread_pool(1)?.install(|| db.fit(&feats))?;
    let dbscan_1_thread_s = t.elapsed().as_secs_f64();
    if ours_1.labels != ours.labels {
        return Err(PipelineError::Setting(format!(
            "DBSCAN labels differ between 1 and {} threads",
            s.threads
        )));
    }
    // 4. scikit-learn on the same features.
    let sklearn = match &s.sklearn_python {
        None => None,
        Some(py) => Some(sklearn_dbscan(py, &feats, &db, &ours.labels)?),
    };
    // 5. The real TomatoPGT clouds.
    let tomatopgt = pool.install(|| tomatopgt(&s.tomatopgt, &settings))?;
    Ok(GrowBench {
        points: cloud.points.len(),
        plants,
        fruit_found: day.fruit.len(),
        clusters: ours.clusters,
        day_s,
        dbscan_s,
        dbscan_1_thread_s,
        sklearn,
        threads: s.threads,
        eps_mm: settings.eps_mm,
        min_samples: settings.min_samples,
        tomatopgt,
    })
}

/// scikit-learn's DBSCAN timed on `feats` (written as little-endian f64 for the script), its labels
/// compared with `ours`.
fn sklearn_dbscan(
    py: &Path,
    feats: &[[f64; 5]],
    db: &Dbscan,
    ours: &[i32],
) -> Result<SklearnFigures, PipelineError> {
    let io = |p: &Path, e: std::io::Error| PipelineError::Io(truss_io::IoError::os(p, e));
    let dir = std::env::temp_dir().join(format!("truss-bench-grow-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| io(&dir, e))?;
    let (feat, labels) = (dir.join("features.f64"), dir.join("labels.i32"));
    let bytes: Vec<u8> = feats.iter().flatten().flat_map(|v| v.to_le_bytes()).collect();
    std::fs::write(&feat, bytes).map_err(|e| io(&feat, e))?;
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/../../tools/bench_grow_sklearn.py");
    let o = std::process::Command::new(py)
        .arg(script)
        .arg(&feat)
        .args(["5".to_string(), db.eps.to_string(), db.min_samples.to_string()])
        .arg(&labels)
        .output()
        .map_err(|e| io(py, e))?;
    let failed = |why: String| PipelineError::Setting(format!("scikit-learn timer: {why}"));
    if !o.status.success() {
        return Err(failed(String::from_utf8_lossy(&o.stderr).into_owned()));
    }
    let seconds: f64 = String::from_utf8_lossy(&o.stdout)
        .trim()
        .parse()
        .map_err(|e| failed(format!("its output is not seconds: {e}")))?;
    let theirs: Vec<i32> = std::fs::read(&labels)
        .map_err(|e| io(&labels, e))?
        .chunks_exact(4)
        .map(|b| i32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    let _ = std::fs::remove_dir_all(&dir);
    Ok(SklearnFigures {
        seconds,
        labels_equal: theirs == ours,
    })
}

/// Each PLY of `dir` (young plants, no fruit, unknown unit) read and clustered by
/// [`cluster_in_spacing_units`]; `Err(why)` when the folder is not there.
fn tomatopgt(dir: &Path, settings: &DaySettings) -> Result<Result<Vec<PgtFigures>, String>, PipelineError> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(Err(format!(
            "{} not found: give --data DIR or set TRUSS_DATA",
            dir.display()
        )));
    };
    let mut files: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x.eq_ignore_ascii_case("ply")))
        .collect();
    files.sort();
    let mut out = Vec::new();
    for path in files {
        let t = Instant::now();
        let cloud = truss_io::ply::read_ply(&path)?;
        let read_s = t.elapsed().as_secs_f64();
        let rgb = cloud
            .colours
            .clone()
            .unwrap_or_else(|| vec![[128, 128, 128]; cloud.points.len()]);
        let t = Instant::now();
        let c = cluster_in_spacing_units(&cloud.points, &rgb, settings)
            .map_err(|e| PipelineError::Setting(format!("{}: {e}", path.display())))?;
        let dbscan_s = t.elapsed().as_secs_f64();
        out.push(PgtFigures {
            file: path
                .file_name()
                .map_or_else(String::new, |f| f.to_string_lossy().into_owned()),
            points: cloud.points.len(),
            spacing: c.spacing,
            clusters: c.clustering.clusters,
            noise: c
                .clustering
                .labels
                .iter()
                .filter(|&&l| l == truss_grow::NOISE)
                .count(),
            largest_cluster: c.sizes.iter().copied().max().unwrap_or(0),
            read_s,
            dbscan_s,
        });
    }
    Ok(Ok(out))
}
