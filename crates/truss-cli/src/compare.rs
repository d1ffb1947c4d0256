//! `truss bench compare`: truss's tracker, its paper-faithful configuration and the baselines (SORT,
//! DeepSORT-style, ByteTrack, density estimation) on the same detections of the same runs, scored like
//! `truss eval` (seed 000 Tables 2–4, IDF1) with the per-frame cost of association.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Result;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use truss_count::Method;
use truss_pipeline::MethodFigures as Row;

use crate::detector::DetectorSpec;

/// Flags of `truss bench compare`.
#[derive(Args)]
pub struct BenchCompareArgs {
    /// Run directories with ground truth.
    #[arg(required = true)]
    runs: Vec<PathBuf>,
    /// Detector (the same detections go to every method).
    #[arg(long, default_value = crate::count::DEFAULT_DETECTOR)]
    detector: DetectorSpec,
    /// Keep each method's outputs (tuples.csv, tracks_mot.txt, ...) under DIR/<run>/<method>; by default
    /// they go to a temporary directory that is removed.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print one JSON object per run, keyed by method.
    #[arg(long)]
    json: bool,
}

/// A method's `--json` object: the keys of `truss eval --json` plus the costs; MOT fields null for density.
fn row_json(r: &Row, run: &Path) -> String {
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
fn run_table(rows: &[Row]) -> String {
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
fn mean_table(all: &[Vec<Row>]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| method (mean of {} runs) | MOTA | IDF1 | IDSW | FP | FN | truss ACC | mature ACC | immature ACC | assoc µs/frame |",
        all.len()
    );
    let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    let n = all.len().max(1) as f64;
    for (i, method) in Method::ALL.iter().enumerate() {
        let rows: Vec<&Row> = all.iter().filter_map(|r| r.get(i)).collect();
        let mean = |f: &dyn Fn(&Row) -> f64| rows.iter().map(|r| f(r)).sum::<f64>() / n;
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

/// `truss bench compare`.
pub fn compare(args: &BenchCompareArgs) -> Result<()> {
    let spec = &args.detector;
    let temp = std::env::temp_dir().join(format!("truss-compare-{}", std::process::id()));
    let root = args.out.clone().unwrap_or_else(|| temp.clone());
    let mut all = Vec::new();
    for (i, run) in args.runs.iter().enumerate() {
        let name = run
            .file_name()
            .map_or_else(|| format!("run-{i}"), |n| format!("{i}-{}", n.to_string_lossy()));
        let bar = ProgressBar::new_spinner();
        bar.set_style(
            ProgressStyle::with_template("{spinner} comparing {pos} frames {per_sec}")
                .unwrap_or_else(|_| ProgressStyle::default_spinner()),
        );
        let c = truss_pipeline::compare_run(run, spec, &root.join(name), &mut || bar.inc(1))?;
        bar.finish_and_clear();
        if c.density_sampled > 0 {
            eprintln!(
                "density estimation sampled {} of {} frames",
                c.density_sampled, c.frames
            );
        }
        let rows = c.methods;
        if args.json {
            let body: Vec<String> = rows
                .iter()
                .map(|r| format!("\"{}\": {}", r.method, row_json(r, run)))
                .collect();
            println!("{{{}}}", body.join(", "));
        } else {
            println!(
                "truss bench compare: {} (detector {}; association: tracker steps (baselines), push less tuples (truss; in brackets its fruit tracks), whole push (density); one core)",
                run.display(),
                spec.describe()
            );
            println!();
            print!("{}", run_table(&rows));
            println!();
        }
        all.push(rows);
    }
    if !args.json && all.len() > 1 {
        print!("{}", mean_table(&all));
    }
    if args.out.is_none() {
        let _ = std::fs::remove_dir_all(&temp);
    }
    Ok(())
}
