//! `truss db` (the season's record: add counts, list runs and per-row totals, export every table) and the
//! `--db` flags of `truss count`. The store is truss-store's; this file parses flags and prints.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use truss_store::{RowDay, RunMeta, RunRecord, Store};

/// The site a run is filed under unless told otherwise.
pub const DEFAULT_SITE: &str = "greenhouse";

/// Where a run is filed in the store: `truss count --db` and `truss db add`.
#[derive(Args, Clone, Default)]
pub struct RunFlags {
    /// The row (a named ridge side) the run is filed under [default: the counted run's folder name].
    #[arg(long)]
    pub row: Option<String>,
    /// The site (greenhouse) of the row.
    #[arg(long, default_value = DEFAULT_SITE)]
    pub site: String,
    /// The robot that recorded the run.
    #[arg(long)]
    pub robot: Option<String>,
    /// When the run was recorded, YYYY-MM-DD or YYYY-MM-DDTHH:MM:SSZ (UTC) [default: a recording's first
    /// frame stamp; else `truss count`: now, `truss db add`: when the count's summary.json was written].
    #[arg(long)]
    pub started_at: Option<String>,
}

/// `truss count --db`: the store a count goes into, and where in it.
#[derive(Args, Clone, Default)]
pub struct StoreArgs {
    /// Also write the count into this store: an SQLite file (created when missing) or a
    /// postgres://user@host/db URL (built with feature `postgres`).
    #[arg(long)]
    pub db: Option<String>,
    #[command(flatten)]
    pub run: RunFlags,
}

/// `truss db` subcommands.
#[derive(Subcommand)]
pub enum DbCommand {
    /// Add count folders (`truss count --out DIR`) and growth folders (`truss grow --out DIR`) to the
    /// store; one already there (same content hash) is replaced.
    Add(AddArgs),
    /// List the stored runs.
    Runs(RunsArgs),
    /// Per row and date: trusses, mature and immature fruit of the day's last run, and the change since
    /// the row's previous date.
    Rows(RowsArgs),
    /// Write every table as CSV and JSON Lines into a folder.
    Export(ExportArgs),
}

/// The store flag every `db` subcommand takes.
#[derive(Args)]
pub struct DbFlag {
    /// The store: an SQLite file or a postgres:// URL.
    #[arg(long, default_value = truss_store::DEFAULT_LOCATION)]
    pub db: String,
}

/// Flags of `truss db add`.
#[derive(Args)]
pub struct AddArgs {
    /// Count folders and growth folders.
    #[arg(required = true)]
    pub counts: Vec<PathBuf>,
    #[command(flatten)]
    pub store: DbFlag,
    #[command(flatten)]
    pub run: RunFlags,
}

/// Flags of `truss db runs`.
#[derive(Args)]
pub struct RunsArgs {
    #[command(flatten)]
    store: DbFlag,
    /// Print a JSON list.
    #[arg(long)]
    json: bool,
}

/// Flags of `truss db rows`.
#[derive(Args)]
pub struct RowsArgs {
    #[command(flatten)]
    store: DbFlag,
    /// Only dates from this one on (YYYY-MM-DD); their change still counts from the date before.
    #[arg(long)]
    since: Option<String>,
    /// Print a JSON list of objects.
    #[arg(long, conflicts_with = "csv")]
    json: bool,
    /// Print CSV.
    #[arg(long)]
    csv: bool,
}

/// Flags of `truss db export`.
#[derive(Args)]
pub struct ExportArgs {
    #[command(flatten)]
    store: DbFlag,
    /// Folder for TABLE.csv and TABLE.jsonl.
    #[arg(long, default_value = "truss-export")]
    out: PathBuf,
}

/// Opens the store at `location`, naming it in errors.
pub fn open(location: &str) -> Result<Store> {
    Store::open(location).with_context(|| format!("opening the store {location}"))
}

/// The name of the folder (or file) `path` ends in, for a row named after its run.
fn folder_name(path: &str) -> String {
    Path::new(path.trim_end_matches('/'))
        .file_name()
        .map_or_else(|| path.to_owned(), |n| n.to_string_lossy().into_owned())
}

/// When a count's run started: `--started-at` if given, else when its recording's first frame was
/// recorded (summary.json's `recorded_at_unix_s`), else `fallback` (a simulated run has no clock).
fn started_at(
    flag: Option<&str>,
    summary: &truss_io::CountSummaryFile,
    fallback: impl FnOnce() -> Result<String>,
) -> Result<String> {
    match (flag, summary.recorded_at_unix_s) {
        (Some(t), _) => Ok(truss_store::parse_time(t)?),
        (None, Some(s)) => Ok(truss_store::format_unix(s)),
        (None, None) => fallback(),
    }
}

/// Reads a count folder into a run filed by `flags` (the row defaults to the counted run's folder name),
/// started at [`started_at`] with `fallback` when nothing dates it.
fn record(dir: &Path, flags: &RunFlags, fallback: impl FnOnce() -> Result<String>) -> Result<RunRecord> {
    let summary_path = dir.join(truss_io::count_files::SUMMARY);
    let summary: truss_io::CountSummaryFile = truss_io::read_json(&summary_path)
        .with_context(|| format!("{}: not a count folder", dir.display()))?;
    let meta = RunMeta {
        site: flags.site.clone(),
        row: flags
            .row
            .clone()
            .unwrap_or_else(|| folder_name(&summary.source.path)),
        robot: flags.robot.clone(),
        started_at: started_at(flags.started_at.as_deref(), &summary, fallback)?,
    };
    Ok(RunRecord::from_count_dir(dir, meta)?)
}

/// When `summary` (a count folder's summary.json) was written, for a count `truss db add` cannot date
/// otherwise.
fn written_at(summary: &Path) -> Result<String> {
    let modified = std::fs::metadata(summary)
        .and_then(|m| m.modified())
        .with_context(|| format!("reading the time of {}", summary.display()))?;
    Ok(truss_store::format_system_time(modified))
}

/// Adds one run, printing what happened on stderr (stdout stays the command's own output).
fn add(store: &mut Store, run: &RunRecord, dir: &Path) -> Result<()> {
    let added = store
        .add_run(run)
        .with_context(|| format!("adding {} to {}", dir.display(), store.location()))?;
    eprintln!(
        "{} run {} ({} / {}, {}: {} trusses, {} mature, {} immature) in {}",
        if added.replaced { "replaced" } else { "stored" },
        added.run_id,
        run.meta.site,
        run.meta.row,
        run.meta.started_at,
        run.summary.trusses,
        run.summary.mature,
        run.summary.immature,
        store.location()
    );
    Ok(())
}

/// Adds a `truss grow --out DIR` folder: its row defaults to the series folder's name, day 0 to when
/// grow.json was written.
fn add_growth(store: &mut Store, dir: &Path, flags: &RunFlags) -> Result<()> {
    let summary = dir.join(truss_store::GROW_SUMMARY_FILE);
    let started_at = match &flags.started_at {
        Some(t) => truss_store::parse_time(t)?,
        None => written_at(&summary)?,
    };
    let series: serde_json::Value = truss_io::read_json(&summary)?;
    let meta = RunMeta {
        site: flags.site.clone(),
        row: flags
            .row
            .clone()
            .unwrap_or_else(|| folder_name(series["series"].as_str().unwrap_or(&dir.display().to_string()))),
        robot: flags.robot.clone(),
        started_at,
    };
    let g = truss_store::GrowthRecord::from_grow_dir(dir, meta)?;
    let added = store
        .add_growth(&g)
        .with_context(|| format!("adding {} to {}", dir.display(), store.location()))?;
    eprintln!(
        "{} growth series {} ({} / {}, day 0 {}: {} days, {} fruit) in {}",
        if added.replaced { "replaced" } else { "stored" },
        added.run_id,
        g.meta.site,
        g.meta.row,
        g.meta.started_at,
        g.days,
        g.curves.len(),
        store.location()
    );
    Ok(())
}

/// `truss count --db`: files the count just written to `out` (started now unless told) under `--row`.
pub fn store_count(args: &StoreArgs, out: &Path) -> Result<()> {
    let Some(location) = &args.db else {
        return Ok(());
    };
    let run = record(out, &args.run, || Ok(truss_store::now()))?;
    add(&mut open(location)?, &run, out)
}

/// `truss db ...`.
pub fn db(cmd: &DbCommand) -> Result<()> {
    match cmd {
        DbCommand::Add(a) => {
            let mut store = open(&a.store.db)?;
            for dir in &a.counts {
                if dir.join(truss_store::GROW_SUMMARY_FILE).is_file() {
                    add_growth(&mut store, dir, &a.run)?;
                    continue;
                }
                let run = record(dir, &a.run, || {
                    written_at(&dir.join(truss_io::count_files::SUMMARY))
                })?;
                add(&mut store, &run, dir)?;
            }
            Ok(())
        }
        DbCommand::Runs(a) => runs(a),
        DbCommand::Rows(a) => rows(a),
        DbCommand::Export(a) => {
            let mut store = open(&a.store.db)?;
            for (table, n) in store.export(&a.out)? {
                println!("{table}: {n} rows");
            }
            println!("wrote {} (TABLE.csv and TABLE.jsonl)", a.out.display());
            Ok(())
        }
    }
}

fn runs(a: &RunsArgs) -> Result<()> {
    let runs = open(&a.store.db)?.runs()?;
    if a.json {
        let list: Vec<serde_json::Value> = runs
            .iter()
            .map(|r| {
                serde_json::json!({
                    "id": r.id, "site": r.site, "row": r.row, "started_at": r.started_at, "robot": r.robot,
                    "source": r.source, "detector": r.detector, "frames": r.frames, "trusses": r.trusses,
                    "mature": r.mature, "immature": r.immature, "truss_version": r.truss_version,
                    "content_hash": r.content_hash,
                })
            })
            .collect();
        println!("{}", serde_json::Value::Array(list));
        return Ok(());
    }
    println!("| id | started | site | row | robot | trusses | mature | immature | detector | source |");
    println!("|---:|---|---|---|---|---:|---:|---:|---|---|");
    for r in &runs {
        println!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            r.id,
            r.started_at,
            r.site,
            r.row,
            r.robot.as_deref().unwrap_or("–"),
            r.trusses,
            r.mature,
            r.immature,
            r.detector,
            r.source
        );
    }
    Ok(())
}

fn signed(v: Option<i64>) -> String {
    v.map_or_else(|| "–".to_owned(), |v| format!("{v:+}"))
}

fn rows(a: &RowsArgs) -> Result<()> {
    let days = open(&a.store.db)?.row_days(a.since.as_deref())?;
    if a.json {
        let list: Vec<serde_json::Value> = days.iter().map(RowDay::to_json).collect();
        println!("{}", serde_json::Value::Array(list));
    } else if a.csv {
        println!("{}", RowDay::CSV_HEADER);
        for d in &days {
            println!("{}", d.csv_line());
        }
    } else {
        println!(
            "| site | row | date | runs | trusses | mature | immature | Δ trusses | Δ mature | Δ immature |"
        );
        println!("|---|---|---|---:|---:|---:|---:|---:|---:|---:|");
        for d in &days {
            println!(
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                d.site,
                d.row,
                d.date,
                d.runs,
                d.trusses,
                d.mature,
                d.immature,
                signed(d.change.map(|c| c.trusses)),
                signed(d.change.map(|c| c.mature)),
                signed(d.change.map(|c| c.immature)),
            );
        }
    }
    Ok(())
}
