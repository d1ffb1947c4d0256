//! `truss db` (the season's record: add counts, list runs and per-row totals, export every table) and the
//! `--db` flags of `truss count`. The store is truss-store's; this file parses flags and prints.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use truss_store::{RowDay, RunMeta, RunRecord, Store};

/// The site a run is filed under unless told otherwise.
pub const DEFAULT_SITE: &str = "greenhouse";

/// Where a count goes in the store: `truss count --db` and `truss db add`.
#[derive(Args, Clone, Default)]
pub struct StoreArgs {
    /// Also write the count into this store: an SQLite file (created when missing) or a
    /// postgres://user@host/db URL (built with feature `postgres`).
    #[arg(long)]
    pub db: Option<String>,
    /// With --db: the row (a named ridge side) the run is filed under [default: the run's folder name].
    #[arg(long)]
    pub row: Option<String>,
    /// With --db: the site (greenhouse) of the row.
    #[arg(long, default_value = DEFAULT_SITE)]
    pub site: String,
    /// With --db: the robot that recorded the run.
    #[arg(long)]
    pub robot: Option<String>,
    /// With --db: when the run was recorded, YYYY-MM-DD or YYYY-MM-DDTHH:MM:SSZ (UTC) [default: `truss
    /// count`: now; `truss db add`: when the count's summary.json was written].
    #[arg(long)]
    pub started_at: Option<String>,
}

/// `truss db` subcommands.
#[derive(Subcommand)]
pub enum DbCommand {
    /// Add count folders (`truss count --out DIR`) to the store; one already there (same content hash) is
    /// replaced.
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
    /// Count folders.
    #[arg(required = true)]
    pub counts: Vec<PathBuf>,
    /// The store: an SQLite file or a postgres:// URL.
    #[arg(long, default_value = truss_store::DEFAULT_LOCATION)]
    pub db: String,
    /// The row the runs are filed under [default: each run's folder name].
    #[arg(long)]
    pub row: Option<String>,
    /// The site of the row.
    #[arg(long, default_value = DEFAULT_SITE)]
    pub site: String,
    /// The robot that recorded the runs.
    #[arg(long)]
    pub robot: Option<String>,
    /// When the runs were recorded, YYYY-MM-DD or YYYY-MM-DDTHH:MM:SSZ [default: when each count's
    /// summary.json was written].
    #[arg(long)]
    pub started_at: Option<String>,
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

/// Reads a count folder into a run of `row` (default: the counted run's folder name) at `started_at`
/// (default: when summary.json was written).
fn record(
    dir: &Path,
    site: &str,
    row: Option<&str>,
    robot: Option<&str>,
    started_at: Option<&str>,
) -> Result<RunRecord> {
    let started_at = match started_at {
        Some(t) => truss_store::parse_time(t)?,
        None => {
            let summary = dir.join(truss_io::count_files::SUMMARY);
            let modified = std::fs::metadata(&summary)
                .and_then(|m| m.modified())
                .with_context(|| format!("{}: not a count folder", dir.display()))?;
            truss_store::format_system_time(modified)
        }
    };
    let row = match row {
        Some(r) => r.to_owned(),
        None => {
            let summary: truss_io::CountSummaryFile =
                truss_io::read_json(&dir.join(truss_io::count_files::SUMMARY))?;
            folder_name(&summary.source.path)
        }
    };
    let meta = RunMeta {
        site: site.to_owned(),
        row,
        robot: robot.map(str::to_owned),
        started_at,
    };
    Ok(RunRecord::from_count_dir(dir, meta)?)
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

/// `truss count --db`: files the count just written to `out` (started now unless told) under `--row`.
pub fn store_count(args: &StoreArgs, out: &Path) -> Result<()> {
    let Some(location) = &args.db else {
        return Ok(());
    };
    let now = truss_store::now();
    let started_at = args.started_at.as_deref().unwrap_or(&now);
    let run = record(
        out,
        &args.site,
        args.row.as_deref(),
        args.robot.as_deref(),
        Some(started_at),
    )?;
    add(&mut open(location)?, &run, out)
}

/// `truss db ...`.
pub fn db(cmd: &DbCommand) -> Result<()> {
    match cmd {
        DbCommand::Add(a) => {
            let mut store = open(&a.db)?;
            for dir in &a.counts {
                let run = record(
                    dir,
                    &a.site,
                    a.row.as_deref(),
                    a.robot.as_deref(),
                    a.started_at.as_deref(),
                )?;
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
