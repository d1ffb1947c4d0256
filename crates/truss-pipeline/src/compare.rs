//! `truss bench compare`'s pipeline: every counting method of truss-count's registry on the same
//! detections of one run, in one pass over its frames, each scored like `truss eval` with its per-frame
//! cost.

use std::fmt::Write as _;
use std::path::Path;
use std::time::Duration;

use truss_count::{CountConfig, FrameInput, Method};
use truss_detect::DetectorSpec;
use truss_io::{FrameSource, RunReader};
use truss_metrics::{CountEvaluation, count_accuracy};

use crate::count::{Lane, hypotheses_by_frame};
use crate::{PipelineError, build_detector, default_max_depth_m, read_count_truth};

/// One method's figures on one run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MethodFigures {
    /// The method.
    pub method: Method,
    /// Its count scored against the run's ground truth (density: its totals, no MOT figures).
    pub eval: CountEvaluation,
    /// Microseconds per frame of association, as each counter times it (everything in its push after
    /// building the tuples: prediction, assignment, track bookkeeping; for truss also its fruit tracks);
    /// density's is its whole push.
    pub assoc_us: f64,
    /// Of `assoc_us`, truss's fruit tracks (`None` for the methods that have none).
    pub fruit_us: Option<f64>,
    /// Microseconds per frame of everything after detection.
    pub push_us: f64,
}

/// What [`compare_run`] measured on one run.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    /// One entry per method, in [`Method::ALL`]'s order.
    pub methods: Vec<MethodFigures>,
    /// Frames in the run.
    pub frames: u64,
    /// Frames density estimation sampled (0 when it sampled none).
    pub density_sampled: u64,
}

/// Counts the run at `run` with every method on the detections of `spec`, writing each method's count
/// folder under `out/<method>` (each empty or an earlier count, unless `force`:
/// [`truss_io::prepare_output`]), calling `progress` after each frame.
///
/// Steps per frame: 1. detect once; 2. build the tuples once untimed (warm caches); 3. for each method,
/// its push (tuples and association, the counter timing its association itself); 4. its track boxes and
/// final trusses. Then each method's count is finished, written and scored against the ground truth read
/// once.
///
/// # Errors
/// A frame, detector or counter failure, or a file that cannot be read or written.
pub fn compare_run(
    run: &Path,
    spec: &DetectorSpec,
    out: &Path,
    force: bool,
    progress: &mut dyn FnMut(),
) -> Result<Comparison, PipelineError> {
    let mut reader = RunReader::open(run)?;
    let camera = *reader.camera();
    let k = camera.intrinsics;
    let mut detector = build_detector(spec, run, &k, default_max_depth_m())?;
    let mut lanes = Vec::new();
    for method in Method::ALL {
        let counter = method.counter(&method.settings(), &camera);
        let dir = out.join(method.name());
        truss_io::prepare_output(&dir, &truss_io::COUNT_OUTPUT, force)?;
        lanes.push((method, Lane::create(&dir, counter)?));
    }
    let mut detections = Vec::new();
    let mut frames = 0u64;
    while let Some(frame) = reader.next_frame() {
        let frame = frame?;
        frames += 1;
        // 1. Detect once.
        detections.clear();
        detector.detect(&frame, &mut detections)?;
        // 2. Warm-up, untimed: the frame's pixels in cache for every method alike.
        let input = FrameInput {
            frame: frame.index,
            rgb: &frame.rgb,
            depth: frame.depth.as_ref(),
            detections: &detections,
        };
        let s = frame.odometry.map_or(0.0, |o| o.x_m);
        std::hint::black_box(truss_count::build_tuples(&CountConfig::default(), &k, &input, s));
        // 3. Each method's push, timed, and 4. its boxes and final trusses.
        for (_, lane) in &mut lanes {
            lane.push(run, &frame, &detections)?;
        }
        progress();
    }
    let truth = read_count_truth(run)?;
    let mut methods = Vec::new();
    let mut density_sampled = 0;
    for (method, lane) in lanes {
        let per_frame = |d: Duration| d.as_secs_f64() * 1e6 / frames.max(1) as f64;
        let push_us = per_frame(lane.push_time);
        let fruit_us = lane.counter.fruit_time().map(per_frame);
        let assoc_us = lane.counter.assoc_time().map_or(push_us, per_frame);
        if let Some(n) = lane.counter.sampled_frames() {
            density_sampled = n;
        }
        let (summary, rows, boxes) = lane.finish()?;
        let tracks = hypotheses_by_frame(boxes.iter().map(|b| (b.frame + 1, b.id, b.bbox)));
        let mut eval = truss_metrics::evaluate_count(&truth, &tracks, &rows, None);
        if !method.tracks() {
            // Density estimation has totals, not trusses: score its estimate.
            eval.trusses = summary.trusses;
            eval.mature = summary.mature;
            eval.immature = summary.immature;
            eval.truss_acc = count_accuracy(summary.trusses, eval.gt_trusses);
            eval.mature_acc = count_accuracy(summary.mature, eval.gt_mature);
            eval.immature_acc = count_accuracy(summary.immature, eval.gt_immature);
        }
        methods.push(MethodFigures {
            method,
            eval,
            assoc_us,
            fruit_us,
            push_us,
        });
    }
    Ok(Comparison {
        methods,
        frames,
        density_sampled,
    })
}

/// A method's `--json` object: the keys of `truss eval --json` plus the costs; MOT fields null for density.
#[must_use]
pub fn row_json(r: &MethodFigures, run: &Path) -> String {
    let e = &r.eval;
    let m = &e.mot;
    let mot = |v: String| if r.method.tracks() { v } else { "null".to_owned() };
    format!(
        "{{\"run\": \"{}\", \"mota\": {}, \"motp\": {}, \"idf1\": {}, \"fp\": {}, \"fn\": {}, \"idsw\": {}, \"truss_acc\": {:.4}, \
         \"mature_acc\": {:.4}, \"immature_acc\": {:.4}, \"fruit_r2\": {}, \"fruit_slope\": {}, \"frames\": {}, \"gt\": {}, \
         \"trusses\": {}, \"gt_trusses\": {}, \"mature\": {}, \"gt_mature\": {}, \"immature\": {}, \"gt_immature\": {}, \
         \"assoc_us_per_frame\": {:.2}, \"fruit_tracks_us_per_frame\": {}, \"push_us_per_frame\": {:.2}}}",
        run.display().to_string().replace('\\', "/").replace('"', "'"),
        mot(format!("{:.4}", m.mota)),
        mot(format!("{:.4}", m.motp)),
        mot(format!("{:.4}", m.idf1)),
        mot(m.fp.to_string()),
        mot(m.fn_.to_string()),
        mot(m.idsw.to_string()),
        e.truss_acc,
        e.mature_acc,
        e.immature_acc,
        mot(format!("{:.4}", e.fruit_r2)),
        mot(format!("{:.4}", e.fruit_slope)),
        m.frames,
        mot(m.gt.to_string()),
        e.trusses,
        e.gt_trusses,
        e.mature,
        e.gt_mature,
        e.immature,
        e.gt_immature,
        r.assoc_us,
        r.fruit_us.map_or("null".to_owned(), |f| format!("{f:.2}")),
        r.push_us
    )
}

/// The Markdown table of one run: Tables 2, 3 and 4 side by side, one row per method.
#[must_use]
pub fn run_table(rows: &[MethodFigures]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| method | frames | GT | FN | FP | IDSW | MOTA | IDF1 | trusses (GT) | truss ACC | mature (GT) | mature ACC | immature (GT) | immature ACC | assoc µs/frame |"
    );
    let _ = writeln!(
        s,
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
    );
    for r in rows {
        let (e, m) = (&r.eval, &r.eval.mot);
        let mot = if r.method.tracks() {
            format!(
                "{} | {} | {} | {:.3} | {:.3}",
                m.fn_, m.fp, m.idsw, m.mota, m.idf1
            )
        } else {
            "– | – | – | – | –".to_owned()
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {mot} | {} ({}) | {:.2}% | {} ({}) | {:.2}% | {} ({}) | {:.2}% | {} |",
            r.method,
            m.frames,
            if r.method.tracks() {
                m.gt.to_string()
            } else {
                "–".to_owned()
            },
            e.trusses,
            e.gt_trusses,
            100.0 * e.truss_acc,
            e.mature,
            e.gt_mature,
            100.0 * e.mature_acc,
            e.immature,
            e.gt_immature,
            100.0 * e.immature_acc,
            assoc_cell(r.assoc_us, r.fruit_us)
        );
    }
    s
}

/// An association cost, with the part spent on fruit tracks in brackets where the method has them.
fn assoc_cell(assoc_us: f64, fruit_us: Option<f64>) -> String {
    match fruit_us {
        Some(f) => format!("{assoc_us:.1} (fruit {f:.1})"),
        None => format!("{assoc_us:.1}"),
    }
}

/// Means over runs of the headline figures, one row per method.
#[must_use]
pub fn mean_table(all: &[Vec<MethodFigures>]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| method (mean of {} runs) | MOTA | IDF1 | IDSW | FP | FN | truss ACC | mature ACC | immature ACC | assoc µs/frame |",
        all.len()
    );
    let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    let n = all.len().max(1) as f64;
    for (i, method) in Method::ALL.iter().enumerate() {
        let rows: Vec<&MethodFigures> = all.iter().filter_map(|r| r.get(i)).collect();
        let mean = |f: &dyn Fn(&MethodFigures) -> f64| rows.iter().map(|r| f(r)).sum::<f64>() / n;
        let mot = if rows.iter().all(|r| r.method.tracks()) {
            format!(
                "{:.3} | {:.3} | {:.1} | {:.1} | {:.1}",
                mean(&|r| r.eval.mot.mota),
                mean(&|r| r.eval.mot.idf1),
                mean(&|r| r.eval.mot.idsw as f64),
                mean(&|r| r.eval.mot.fp as f64),
                mean(&|r| r.eval.mot.fn_ as f64)
            )
        } else {
            "– | – | – | – | –".to_owned()
        };
        let _ = writeln!(
            s,
            "| {method} | {mot} | {:.3} | {:.3} | {:.3} | {} |",
            mean(&|r| r.eval.truss_acc),
            mean(&|r| r.eval.mature_acc),
            mean(&|r| r.eval.immature_acc),
            assoc_cell(
                mean(&|r| r.assoc_us),
                rows.iter()
                    .all(|r| r.fruit_us.is_some())
                    .then(|| mean(&|r| r.fruit_us.unwrap_or(0.0)))
            )
        );
    }
    s
}
