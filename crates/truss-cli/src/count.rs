//! `truss count` and `truss eval`.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use truss_count::{
    Assignment, CountConfig, CountSummary, Counter, FruitCount, FruitRecord, RipenessSource, TrussCounter,
    TrussRecord,
};
use truss_io::{FrameSource, MotRecord, MotWriter, RunReader, gt_files, paths};
use truss_metrics::{GtObject, Hypothesis, MotEvaluator, count_accuracy, r2_and_slope};

use crate::detector::DetectorSpec;

/// The detector `truss count` and `truss demo` use unless told otherwise: the bundled model on tract. On the
/// previous simulator's held-out 60 m rows (seeds 4-6) it beat the colour detector (`color`, the default
/// before it) on MOTA (0.74-0.80 against -0.22 to -0.02) and truss ACC (97-99% against 85-93%) on every row
/// and reached 95% on all 6 fruit figures against colour's 4; on the current simulator's it reaches MOTA
/// 0.97-0.98 (colour not re-run; docs/benchmarks.md).
pub const DEFAULT_DETECTOR: &str = "yolo";

/// The oracle at issue 3's noise (5% misses, 3% spurious boxes, 5% box jitter): detections of a simulated
/// run that test the counting logic apart from vision, and the input of `truss bench count`.
pub const ORACLE_DETECTOR: &str = "oracle:miss=0.05,fp=0.03,jitter=0.05";

/// Outputs of `truss count` inside `--out` (DESIGN.md §3).
pub mod outputs {
    /// One final row per truss: the retained tuple of seed 000 eq. 1 with the counted fruit.
    pub const TUPLES: &str = "tuples.csv";
    /// The tracker's boxes, MOTChallenge.
    pub const TRACKS: &str = "tracks_mot.txt";
    /// Totals, settings, drop counters and timings.
    pub const SUMMARY: &str = "summary.json";
    /// Header of [`TUPLES`].
    pub const TUPLES_HEADER: &str = "frame,id,X,Y,x_m,y_m,W,H,w_m,h_m,mature,immature,D_m,S_m";
    /// One row per counted fruit: its truss and 3D position in the track frame.
    pub const FRUITS: &str = "fruits.csv";
    /// Header of [`FRUITS`].
    pub const FRUITS_HEADER: &str = "truss_id,x_m,y_m,z_m,mature,views";
}

/// Flags of `truss count`.
#[derive(Args)]
pub struct CountArgs {
    /// Run directory (DESIGN.md §3).
    pub run: PathBuf,
    /// Output directory for tuples.csv, tracks_mot.txt and summary.json.
    #[arg(long)]
    pub out: PathBuf,
    /// Detector: color[:key=value,...] (no model), yolo[:MODEL.onnx] (the bundled model or yours, on
    /// tract), yolo-ort[:MODEL.onnx] (on ONNX Runtime), oracle[:miss=0.05,fp=0.03,jitter=0.05,flip=0.02,seed=1]
    /// (simulated runs) or file:PATH.
    #[arg(long, default_value = DEFAULT_DETECTOR)]
    pub detector: String,
    /// Counting settings (YAML: field names of CountConfig, e.g. `iou_threshold: 0.5`), applied on top of
    /// the defaults (or of `--paper`).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Start from seed 000's published settings instead of truss's defaults.
    #[arg(long)]
    pub paper: bool,
    /// Print one JSON object with the totals.
    #[arg(long)]
    pub json: bool,
}

/// A YAML integer or real as a number.
fn yaml_number(v: &yaml_rust2::Yaml) -> Option<f64> {
    #[allow(clippy::cast_precision_loss)]
    match v {
        yaml_rust2::Yaml::Integer(i) => Some(*i as f64),
        yaml_rust2::Yaml::Real(s) => s.parse().ok(),
        _ => None,
    }
}

/// Applies a YAML settings file on top of `c`.
pub fn apply_config_file(c: &mut CountConfig, path: &Path) -> Result<()> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let docs = yaml_rust2::YamlLoader::load_from_str(&text)
        .with_context(|| format!("{}: invalid YAML", path.display()))?;
    let Some(yaml_rust2::Yaml::Hash(map)) = docs.first() else {
        bail!("{}: expected a mapping of CountConfig fields", path.display());
    };
    for (k, v) in map {
        let key = k.as_str().unwrap_or_default();
        let num = || -> Result<f64> {
            yaml_number(v).with_context(|| format!("{}: {key} must be a number, found {v:?}", path.display()))
        };
        let flag = || {
            v.as_bool()
                .with_context(|| format!("{}: {key} must be true or false", path.display()))
        };
        let whole = || -> Result<u64> {
            let n = num()?;
            if n >= 0.0 && n.fract() == 0.0 && n <= 1e9 {
                #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
                // checked whole and in range
                Ok(n as u64)
            } else {
                bail!("{}: {key} must be a whole number >= 0, found {n}", path.display())
            }
        };
        // `null` (off) or `[a, b]`.
        let pair = || -> Result<Option<(f64, f64)>> {
            if v.is_null() {
                return Ok(None);
            }
            match v.as_vec().map(Vec::as_slice) {
                Some([a, b]) => match (yaml_number(a), yaml_number(b)) {
                    (Some(a), Some(b)) => Ok(Some((a, b))),
                    _ => bail!("{}: {key} must hold two numbers, found {v:?}", path.display()),
                },
                _ => bail!("{}: {key} must be null or [a, b], found {v:?}", path.display()),
            }
        };
        let word = || {
            v.as_str()
                .with_context(|| format!("{}: {key} must be a word", path.display()))
        };
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        match key {
            "max_depth_m" | "fruit_max_depth_m" | "truss_max_depth_m" => c.max_depth_m = num()?,
            "edge_min_x_px" => c.edge_min_x_px = num()?,
            "edge_max_x_px" => c.edge_max_x_px = num()?,
            "depth_window_px" => c.depth_window_px = u32::try_from(whole()?)?,
            "min_score" => c.min_score = num()? as f32,
            "depth_consistency_m" => c.depth_consistency_m = if v.is_null() { None } else { Some(num()?) },
            "iou_threshold" => c.iou_threshold = num()? as f32,
            "max_track_frames" => c.max_track_frames = whole()?,
            "assignment" => {
                c.assignment = match word()? {
                    "greedy" => Assignment::Greedy,
                    "hungarian" => Assignment::Hungarian,
                    o => bail!("{}: assignment {o:?} must be greedy or hungarian", path.display()),
                }
            }
            "confirmed_first" => c.confirmed_first = flag()?,
            "nested_truss_depth" => c.nested_truss_depth = flag()?,
            "odometry_correction" => c.odometry_correction = flag()?,
            "max_correction_m" => c.max_correction_m = num()?,
            "min_correction_m" => c.min_correction_m = num()?,
            "fruit_recent_first" => c.fruit_recent_first = flag()?,
            "coast_frames" => c.coast_frames = whole()?,
            "min_hits" => c.min_hits = u32::try_from(whole()?)?,
            "coast_inside_only" => c.coast_inside_only = flag()?,
            "backfill_score" => c.backfill_score = num()? as f32,
            "min_track_score" => c.min_track_score = num()? as f32,
            "min_truss_fruits" => c.min_truss_fruits = u32::try_from(whole()?)?,
            "count_ties_to_smaller" => c.count_ties_to_smaller = flag()?,
            "ripeness_source" => {
                c.ripeness_source = match word()? {
                    "detector" => RipenessSource::Detector,
                    "k_index" => RipenessSource::KIndex,
                    o => bail!(
                        "{}: ripeness_source {o:?} must be detector or k_index",
                        path.display()
                    ),
                }
            }
            "k_mature" => c.k_mature = num()?,
            "fruit_count" => {
                c.fruit_count = match word()? {
                    "best_view" => FruitCount::BestView,
                    "distinct_3d" => FruitCount::Distinct3d,
                    o => bail!(
                        "{}: fruit_count {o:?} must be best_view or distinct_3d",
                        path.display()
                    ),
                }
            }
            "fruit_match_radius" => c.fruit_match_radius = num()? as f32,
            "fruit_min_views" => c.fruit_min_views = u32::try_from(whole()?)?,
            "parallax_gate" => c.parallax_gate = flag()?,
            "fruit_size_ratio" => {
                #[allow(clippy::cast_possible_truncation)]
                let r = pair()?.map(|(lo, hi)| (lo as f32, hi as f32));
                c.fruit_size_ratio = r;
            }
            "edge_compensation" => c.edge_compensation = flag()?,
            "occlusion_compensation" => c.occlusion_compensation = flag()?,
            "occlusion_min_iou" => c.occlusion_min_iou = num()? as f32,
            "edge_touch_px" => c.edge_touch_px = num()? as f32,
            "max_backward_m" => c.max_backward_m = num()?,
            other => bail!("{}: unknown setting {other:?}", path.display()),
        }
    }
    Ok(())
}

/// What `count_run` produced.
pub struct CountOutcome {
    /// The totals.
    pub summary: CountSummary,
    /// Frames/s of everything after detection.
    pub post_detection_fps: f64,
}

/// Counts a run into `out`: tuples.csv, tracks_mot.txt, summary.json.
pub fn count_run(
    run: &Path,
    out: &Path,
    spec: &DetectorSpec,
    config: &CountConfig,
    progress: bool,
) -> Result<CountOutcome> {
    let mut reader = RunReader::open(run)?;
    let camera = *reader.camera();
    let k = camera.intrinsics;
    let mut detector = crate::detector::build(spec, run, &k, config.max_depth_m)?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut mot = MotWriter::create(&out.join(outputs::TRACKS))?;
    let mut counter = TrussCounter::new(config.clone(), &camera);
    let bar = if progress {
        ProgressBar::new_spinner()
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template("{spinner} counting {pos} frames {per_sec}")
            .unwrap_or_else(|_| ProgressStyle::default_spinner()),
    );
    let mut detections = Vec::new();
    let mut records: Vec<TrussRecord> = Vec::new();
    let mut count_time = std::time::Duration::ZERO;
    while let Some(frame) = reader.next_frame() {
        let frame = frame?;
        detections.clear();
        detector.detect(&frame, &mut detections)?;
        let t = std::time::Instant::now();
        counter
            .push(&frame, &detections)
            .with_context(|| format!("counting {}", run.display()))?;
        count_time += t.elapsed();
        write_track_boxes(&mut mot, counter.frame_tracks())?;
        counter.drain_final(&mut records);
        bar.inc(1);
    }
    bar.finish_and_clear();
    let summary = counter.finish(&mut records);
    mot.finish()?;
    records.sort_by_key(|r| r.id);
    write_tuples(&out.join(outputs::TUPLES), &records)?;
    write_fruits(&out.join(outputs::FRUITS), &records)?;
    #[allow(clippy::cast_precision_loss)]
    let post_detection_fps = summary.frames as f64 / count_time.as_secs_f64().max(1e-9);
    write_summary(
        &out.join(outputs::SUMMARY),
        &summary,
        spec,
        config,
        post_detection_fps,
    )?;
    Ok(CountOutcome {
        summary,
        post_detection_fps,
    })
}

/// Writes a counter's boxes of one frame as MOTChallenge hypotheses (1-based frames).
pub(crate) fn write_track_boxes(mot: &mut MotWriter, boxes: &[truss_count::TrackBox]) -> Result<()> {
    for b in boxes {
        mot.write(&MotRecord {
            frame: b.frame + 1,
            id: b.id,
            bbox: b.bbox,
            mark: 1.0,
            class: 1,
            visibility: 1.0,
        })?;
    }
    Ok(())
}

pub(crate) fn write_tuples(path: &Path, records: &[TrussRecord]) -> Result<()> {
    let mut s = format!("{}\n", outputs::TUPLES_HEADER);
    for r in records {
        let t = &r.tuple;
        let _ = writeln!(
            s,
            "{},{},{:.1},{:.1},{:.4},{:.4},{:.1},{:.1},{:.4},{:.4},{},{},{:.4},{:.4}",
            t.frame,
            r.id,
            t.x_px,
            t.y_px,
            t.x_m,
            t.y_m,
            t.w_px,
            t.h_px,
            t.w_m,
            t.h_m,
            r.mature,
            r.immature,
            t.depth_m,
            t.odometry_m
        );
    }
    std::fs::write(path, s).with_context(|| format!("writing {}", path.display()))
}

pub(crate) fn write_fruits(path: &Path, records: &[TrussRecord]) -> Result<()> {
    let mut s = format!("{}\n", outputs::FRUITS_HEADER);
    for f in records.iter().flat_map(|r| &r.fruits) {
        let _ = writeln!(
            s,
            "{},{:.4},{:.4},{:.4},{},{}",
            f.truss_id,
            f.x_m,
            f.y_m,
            f.z_m,
            u8::from(f.mature),
            f.views
        );
    }
    std::fs::write(path, s).with_context(|| format!("writing {}", path.display()))
}

fn write_summary(
    path: &Path,
    s: &CountSummary,
    spec: &DetectorSpec,
    c: &CountConfig,
    fps: f64,
) -> Result<()> {
    let st = &s.stats;
    let json = format!(
        "{{\n  \"trusses\": {},\n  \"mature\": {},\n  \"immature\": {},\n  \"frames\": {},\n  \"detector\": \"{}\",\n  \
         \"settings\": \"{}\",\n  \"frames_without_depth\": {},\n  \"fruits_detected\": {},\n  \"fruits_without_depth\": {},\n  \
         \"fruits_ambiguous_depth\": {},\n  \"fruits_beyond_gate\": {},\n  \"fruits_unassigned\": {},\n  \"trusses_detected\": {},\n  \"trusses_beyond_gate\": {},\n  \
         \"trusses_without_fruit\": {},\n  \"trusses_at_edge\": {},\n  \"unconfirmed_tracks\": {},\n  \"fruitless_tracks\": {},\n  \
         \"ripeness_disagreements\": {},\n  \"odometry_correction_m\": {:.4},\n  \"post_detection_fps\": {:.1}\n}}\n",
        s.trusses,
        s.mature,
        s.immature,
        s.frames,
        spec.describe().replace('\\', "/").replace('"', "'"),
        format!("{c:?}").replace('"', "'"),
        s.frames_without_depth,
        st.fruits,
        st.fruits_without_depth,
        st.fruits_ambiguous_depth,
        st.fruits_beyond_gate,
        st.fruits_unassigned,
        st.trusses,
        st.trusses_beyond_gate,
        st.trusses_without_fruit,
        st.trusses_at_edge,
        s.unconfirmed_tracks,
        s.fruitless_tracks,
        st.ripeness_disagreements,
        s.odometry_correction_m,
        fps
    );
    std::fs::write(path, json).with_context(|| format!("writing {}", path.display()))
}

/// Builds the counting settings from flags.
pub fn settings(paper: bool, file: Option<&Path>) -> Result<CountConfig> {
    let mut c = if paper {
        CountConfig::paper()
    } else {
        CountConfig::default()
    };
    if let Some(f) = file {
        apply_config_file(&mut c, f)?;
    }
    Ok(c)
}

/// `truss count`.
pub fn count(args: &CountArgs) -> Result<()> {
    let spec = DetectorSpec::parse(&args.detector)?;
    let config = settings(args.paper, args.config.as_deref())?;
    let o = count_run(&args.run, &args.out, &spec, &config, !args.json)?;
    let s = &o.summary;
    if args.json {
        println!(
            "{{\"trusses\": {}, \"mature\": {}, \"immature\": {}, \"frames\": {}, \"post_detection_fps\": {:.1}}}",
            s.trusses, s.mature, s.immature, s.frames, o.post_detection_fps
        );
    } else {
        println!(
            "counted {} ({} frames, detector {})",
            args.run.display(),
            s.frames,
            spec.describe()
        );
        println!("| trusses | mature fruit | immature fruit |");
        println!("|---:|---:|---:|");
        println!("| {} | {} | {} |", s.trusses, s.mature, s.immature);
        println!(
            "outputs in {} ({}, {}, {})",
            args.out.display(),
            outputs::TUPLES,
            outputs::TRACKS,
            outputs::SUMMARY
        );
    }
    Ok(())
}

/// Flags of `truss eval`.
#[derive(Args)]
pub struct EvalArgs {
    /// Run directory with ground truth.
    pub run: PathBuf,
    /// Output directory of `truss count`.
    pub out: PathBuf,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
    /// The detections the count ran on (`truss detect`'s detections.csv): splits the misses (FN) into
    /// the detector's, where these held no truss box of the truss's own, and the tracker's.
    #[arg(long)]
    pub detections: Option<PathBuf>,
    /// With --detections, the score a truss detection needs (the count's: 0.45 for YOLO models).
    #[arg(long, default_value_t = crate::detector::COUNT_CONF_TRUSS)]
    pub min_score: f32,
}

/// How a count's misses (FN) split between the detector and the tracker (`truss eval --detections`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct MissSplit {
    /// Misses where the detections held no truss box of the truss's own (one-to-one at CLEAR-MOT's IoU,
    /// with MOTChallenge's ignored boxes): no tracker reporting detected boxes could have hit them.
    pub detector: u64,
    /// Misses where they held one: the tracker lost or never started the truss.
    pub tracker: u64,
}

/// The figures of `truss eval`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Evaluation {
    /// Tracking metrics.
    pub mot: truss_metrics::MotMetrics,
    /// Ground-truth trusses (box centre inside the edge gate band in at least one frame).
    pub gt_trusses: u64,
    /// Their mature fruit.
    pub gt_mature: u64,
    /// Their immature fruit.
    pub gt_immature: u64,
    /// Counted trusses.
    pub trusses: u64,
    /// Counted mature fruit.
    pub mature: u64,
    /// Counted immature fruit.
    pub immature: u64,
    /// Truss count accuracy.
    pub truss_acc: f64,
    /// Mature fruit accuracy.
    pub mature_acc: f64,
    /// Immature fruit accuracy.
    pub immature_acc: f64,
    /// R² of per-truss fruit counts.
    pub fruit_r2: f64,
    /// Slope of per-truss fruit counts.
    pub fruit_slope: f64,
    /// With the detections the count ran on: whose its misses are.
    pub misses: Option<MissSplit>,
}

fn by_frame(records: Vec<MotRecord>) -> BTreeMap<u64, Vec<MotRecord>> {
    let mut m: BTreeMap<u64, Vec<MotRecord>> = BTreeMap::new();
    for r in records {
        m.entry(r.frame).or_default().push(r);
    }
    m
}

/// The truss detections of MOT frame `frame` (1-based; detection frames count from 0) scoring `min_score`
/// or more, each a one-frame hypothesis with an id of its own from `next_id`.
fn detection_hypotheses(
    reader: &mut truss_io::DetectionsReader,
    frame: u64,
    min_score: f32,
    next_id: &mut u64,
) -> Result<Vec<Hypothesis>> {
    let mut dets = Vec::new();
    reader.detections_for(frame - 1, &mut dets)?;
    Ok(dets
        .iter()
        .filter(|d| d.class == truss_core::Class::Truss && d.score >= min_score)
        .map(|d| {
            *next_id += 1;
            Hypothesis {
                id: *next_id,
                bbox: d.bbox,
            }
        })
        .collect())
}

/// Evaluates a count against a run's ground truth. With `detections` (the file the count ran on and the
/// score a truss detection needs), also splits its misses: the detections are scored against the same
/// ground truth by a second evaluator, and a miss of the count is the detector's when the detections
/// missed that truss too.
pub fn evaluate(run: &Path, out: &Path, detections: Option<(&Path, f32)>) -> Result<Evaluation> {
    let gt_dir = run.join(paths::GT_DIR);
    let gt = by_frame(truss_io::read_mot(&gt_dir.join(gt_files::TRUSSES_MOT))?);
    let hyp = by_frame(truss_io::read_mot(&out.join(outputs::TRACKS))?);
    let mut ev = MotEvaluator::new(truss_metrics::CLEAR_MOT_MIN_IOU);
    // The detections, the score they need, their evaluator and the split so far.
    let mut scored_detections = match detections {
        Some((_, min_score)) if !(0.0..=1.0).contains(&min_score) => {
            bail!("--min-score {min_score} must lie in [0, 1]")
        }
        Some((path, min_score)) => Some((
            truss_io::DetectionsReader::open(path)?,
            min_score,
            MotEvaluator::new(truss_metrics::CLEAR_MOT_MIN_IOU),
            MissSplit::default(),
        )),
        None => None,
    };
    let mut next_id = 0;
    let frames: BTreeSet<u64> = gt.keys().chain(hyp.keys()).copied().collect();
    let empty = Vec::new();
    // The trusses to count: every target truss whose box centre passes through seed 000's edge gate band
    // in some frame (a truss that never reaches the middle of the view is not on the stretch driven).
    let mut reader = RunReader::open(run)?;
    let (lo, hi) = CountConfig::paper().edge_band_px(reader.camera().intrinsics.width);
    let mut scored = BTreeSet::new();
    for f in frames {
        let g: Vec<GtObject> = gt
            .get(&f)
            .unwrap_or(&empty)
            .iter()
            .map(|r| GtObject {
                id: r.id,
                bbox: r.bbox,
                consider: r.mark > 0.0,
            })
            .collect();
        scored.extend(
            g.iter()
                .filter(|o| (lo..=hi).contains(&f64::from(o.bbox.center().0)))
                .map(|o| o.id),
        );
        let h: Vec<Hypothesis> = hyp
            .get(&f)
            .unwrap_or(&empty)
            .iter()
            .map(|r| Hypothesis {
                id: r.id,
                bbox: r.bbox,
            })
            .collect();
        ev.update(&g, &h);
        if let Some((reader, min_score, det_ev, m)) = &mut scored_detections {
            det_ev.update(&g, &detection_hypotheses(reader, f, *min_score, &mut next_id)?);
            for id in ev.missed() {
                if det_ev.missed().contains(id) {
                    m.detector += 1;
                } else {
                    m.tracker += 1;
                }
            }
        }
    }
    // Every frame of the run counts, even those with nothing in them.
    let mut mot = ev.result();
    let mut n = 0;
    while reader.next_record()?.is_some() {
        n += 1;
    }
    mot.frames = n;
    let trusses = truss_io::read_trusses(&gt_dir.join(gt_files::TRUSSES))?;
    let truth: BTreeMap<u64, (u32, u32)> = trusses.iter().map(|t| (t.id, (t.mature, t.immature))).collect();
    let (gt_mature, gt_immature) = scored
        .iter()
        .filter_map(|id| truth.get(id))
        .fold((0, 0), |a, t| (a.0 + u64::from(t.0), a.1 + u64::from(t.1)));
    let counted = read_counted(&out.join(outputs::TUPLES))?;
    let (mature, immature) = counted
        .values()
        .fold((0, 0), |a, c| (a.0 + u64::from(c.0), a.1 + u64::from(c.1)));
    let majority = ev.majority_gt();
    let pairs: Vec<(f64, f64)> = counted
        .iter()
        .filter_map(|(id, c)| {
            let g = truth.get(majority.get(id)?)?;
            Some((f64::from(c.0 + c.1), f64::from(g.0 + g.1)))
        })
        .collect();
    let (fruit_r2, fruit_slope) = r2_and_slope(&pairs).unwrap_or((0.0, 0.0));
    let gt_trusses = scored.len() as u64;
    let trusses_n = counted.len() as u64;
    Ok(Evaluation {
        mot,
        gt_trusses,
        gt_mature,
        gt_immature,
        trusses: trusses_n,
        mature,
        immature,
        truss_acc: count_accuracy(trusses_n, gt_trusses),
        mature_acc: count_accuracy(mature, gt_mature),
        immature_acc: count_accuracy(immature, gt_immature),
        fruit_r2,
        fruit_slope,
        misses: scored_detections.map(|(.., split)| split),
    })
}

/// The rows of a count's fruits.csv.
pub fn read_fruits(path: &Path) -> Result<Vec<FruitRecord>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = text.lines().enumerate();
    if lines.next().map(|(_, h)| h.trim()) != Some(outputs::FRUITS_HEADER) {
        bail!(
            "{}:1: header must be {:?}",
            path.display(),
            outputs::FRUITS_HEADER
        );
    }
    let mut out = Vec::new();
    for (i, line) in lines {
        let bad = || {
            format!(
                "{}:{}: expected {}, found {line:?}",
                path.display(),
                i + 1,
                outputs::FRUITS_HEADER
            )
        };
        let f: Vec<&str> = line.split(',').collect();
        let [id, x, y, z, mature, views] = f.as_slice() else {
            bail!(bad())
        };
        let num = |v: &str| v.parse::<f64>().with_context(bad);
        out.push(FruitRecord {
            truss_id: id.parse().with_context(bad)?,
            x_m: num(x)?,
            y_m: num(y)?,
            z_m: num(z)?,
            mature: match *mature {
                "1" => true,
                "0" => false,
                _ => bail!(bad()),
            },
            views: views.parse().with_context(bad)?,
        });
    }
    Ok(out)
}

/// id -> (mature, immature) from tuples.csv.
pub fn read_counted(path: &Path) -> Result<BTreeMap<u64, (u32, u32)>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut out = BTreeMap::new();
    let mut lines = text.lines().enumerate();
    if lines.next().map(|(_, h)| h.trim()) != Some(outputs::TUPLES_HEADER) {
        bail!(
            "{}:1: header must be {:?}",
            path.display(),
            outputs::TUPLES_HEADER
        );
    }
    for (i, line) in lines {
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != 14 {
            bail!(
                "{}:{}: expected 14 fields, found {}",
                path.display(),
                i + 1,
                f.len()
            );
        }
        let parse = |j: usize| {
            f[j].parse::<u64>()
                .with_context(|| format!("{}:{}: bad number {:?}", path.display(), i + 1, f[j]))
        };
        #[allow(clippy::cast_possible_truncation)]
        out.insert(parse(1)?, (parse(10)? as u32, parse(11)? as u32));
    }
    Ok(out)
}

/// The `--json` object of `truss eval`.
pub fn eval_json(e: &Evaluation) -> String {
    let m = &e.mot;
    let misses = e.misses.map_or(String::new(), |s| {
        format!(", \"fn_detector\": {}, \"fn_tracker\": {}", s.detector, s.tracker)
    });
    format!(
        "{{\"mota\": {:.4}, \"motp\": {:.4}, \"idf1\": {:.4}, \"fp\": {}, \"fn\": {}, \"idsw\": {}, \"truss_acc\": {:.4}, \
         \"mature_acc\": {:.4}, \"immature_acc\": {:.4}, \"fruit_r2\": {:.4}, \"fruit_slope\": {:.4}, \"frames\": {}, \"gt\": {}, \
         \"trusses\": {}, \"gt_trusses\": {}, \"mature\": {}, \"gt_mature\": {}, \"immature\": {}, \"gt_immature\": {}{misses}}}",
        m.mota,
        m.motp,
        m.idf1,
        m.fp,
        m.fn_,
        m.idsw,
        e.truss_acc,
        e.mature_acc,
        e.immature_acc,
        e.fruit_r2,
        e.fruit_slope,
        m.frames,
        m.gt,
        e.trusses,
        e.gt_trusses,
        e.mature,
        e.gt_mature,
        e.immature,
        e.gt_immature
    )
}

/// The seed's Tables 2–4 for one evaluation, as Markdown.
pub fn tables(e: &Evaluation) -> String {
    let m = &e.mot;
    let mut s = String::new();
    let _ = writeln!(s, "| frames | GT | FN | FP | IDSW | MOTA | MOTP | IDF1 |");
    let _ = writeln!(s, "|---:|---:|---:|---:|---:|---:|---:|---:|");
    let _ = writeln!(
        s,
        "| {} | {} | {} | {} | {} | {:.3} | {:.3} | {:.3} |",
        m.frames, m.gt, m.fn_, m.fp, m.idsw, m.mota, m.motp, m.idf1
    );
    let _ = writeln!(s);
    let _ = writeln!(s, "| | ground truth | counted | ACC |");
    let _ = writeln!(s, "|---|---:|---:|---:|");
    let _ = writeln!(
        s,
        "| trusses | {} | {} | {:.2}% |",
        e.gt_trusses,
        e.trusses,
        100.0 * e.truss_acc
    );
    let _ = writeln!(
        s,
        "| mature fruit | {} | {} | {:.2}% |",
        e.gt_mature,
        e.mature,
        100.0 * e.mature_acc
    );
    let _ = writeln!(
        s,
        "| immature fruit | {} | {} | {:.2}% |",
        e.gt_immature,
        e.immature,
        100.0 * e.immature_acc
    );
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "per-truss fruit counts: R² {:.3}, slope {:.3}",
        e.fruit_r2, e.fruit_slope
    );
    if let Some(split) = e.misses {
        let _ = writeln!(
            s,
            "misses (FN {}): {} where the detections held no truss box of the truss's own (the detector's), \
             {} where they held one (the tracker's)",
            m.fn_, split.detector, split.tracker
        );
    }
    s
}

/// `truss eval`.
pub fn eval(args: &EvalArgs) -> Result<()> {
    let detections = args.detections.as_deref().map(|d| (d, args.min_score));
    let e = evaluate(&args.run, &args.out, detections)?;
    if args.json {
        println!("{}", eval_json(&e));
    } else {
        print!("{}", tables(&e));
    }
    let _ = std::io::stdout().flush();
    Ok(())
}
