//! `truss bench store`: concurrent writers into SQLite and PostgreSQL (truss-store's `load`), and the
//! per-row query on a store of 1,000 runs, in process and as the `truss db rows` command.

use std::time::Instant;

use anyhow::{Context, Result};
use clap::Args;
use truss_store::load::{self, LoadReport};

/// Flags of `truss bench store`.
#[derive(Args)]
pub struct BenchStoreArgs {
    /// An empty PostgreSQL database to load too, e.g. postgres://truss@127.0.0.1:55432/bench (needs a
    /// truss built with feature `postgres`).
    #[arg(long)]
    postgres: Option<String>,
    /// Concurrent writers, each on its own connection.
    #[arg(long, default_value_t = 8)]
    writers: u64,
    /// Runs each writer writes.
    #[arg(long, default_value_t = 25)]
    runs: u64,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
}

/// One engine's figures.
struct EngineFigures {
    load: LoadReport,
    rows_query_ms: f64,
    rows_command_ms: f64,
    row_dates: usize,
}

/// Milliseconds of `truss db rows --db LOCATION --json` as a process, output discarded.
fn time_command(location: &str) -> Result<f64> {
    let exe = std::env::current_exe().context("finding the truss binary")?;
    let t = Instant::now();
    let status = std::process::Command::new(exe)
        .args(["db", "rows", "--db", location, "--json"])
        .stdout(std::process::Stdio::null())
        .status()?;
    anyhow::ensure!(status.success(), "truss db rows --db {location} failed");
    Ok(t.elapsed().as_secs_f64() * 1e3)
}

fn measure(location: &str, args: &BenchStoreArgs) -> Result<EngineFigures> {
    let load =
        load::load(location, args.writers, args.runs).with_context(|| format!("loading {location}"))?;
    let (rows_query_ms, row_dates) = load::time_row_days(location, load.runs_expected, args.writers)?;
    let rows_command_ms = time_command(location)?;
    Ok(EngineFigures {
        load,
        rows_query_ms,
        rows_command_ms,
        row_dates,
    })
}

fn json(f: &EngineFigures) -> serde_json::Value {
    let l = &f.load;
    serde_json::json!({
        "runs_expected": l.runs_expected,
        "runs_found": l.runs_found,
        "duplicates": l.duplicates,
        "totals_match": l.totals_match,
        "runs_per_s": truss_io::round_to(l.runs_per_s, 1),
        "rows_query_runs": load::QUERY_RUNS,
        "rows_query_ms": truss_io::round_to(f.rows_query_ms, 2),
        "rows_command_ms": truss_io::round_to(f.rows_command_ms, 1),
        "row_dates": f.row_dates,
    })
}

/// `truss bench store`.
pub fn bench_store(args: &BenchStoreArgs) -> Result<()> {
    let dir = std::env::temp_dir().join(format!("truss-bench-store-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let sqlite_path = dir.join("bench.db");
    let sqlite = measure(&sqlite_path.display().to_string(), args);
    let _ = std::fs::remove_dir_all(&dir);
    let sqlite = sqlite?;
    let postgres = args
        .postgres
        .as_deref()
        .map(|url| measure(url, args))
        .transpose()?;
    if args.json {
        let out = serde_json::json!({
            "writers": args.writers,
            "runs_per_writer": args.runs,
            "sqlite": json(&sqlite),
            "postgres": postgres.as_ref().map(json),
        });
        println!("{out}");
        return Ok(());
    }
    println!(
        "{} writers x {} synthetic runs each; `db rows` timed on {} runs",
        args.writers,
        args.runs,
        load::QUERY_RUNS
    );
    println!(
        "| store | runs expected | found | duplicates | totals match | runs/s | row_days ms | truss db rows ms |"
    );
    println!("|---|---:|---:|---:|---|---:|---:|---:|");
    for (name, f) in [("SQLite", Some(&sqlite)), ("PostgreSQL", postgres.as_ref())] {
        let Some(f) = f else { continue };
        let l = &f.load;
        println!(
            "| {name} | {} | {} | {} | {} | {:.1} | {:.2} | {:.1} |",
            l.runs_expected,
            l.runs_found,
            l.duplicates,
            l.totals_match,
            l.runs_per_s,
            f.rows_query_ms,
            f.rows_command_ms
        );
    }
    Ok(())
}
