//! `truss bench store`'s load and query timing on one store, without the CLI (and so without its
//! detector stack): `cargo run --release -p truss-store --features postgres --example load -- LOCATION`.
//! Prints one JSON object with the keys `truss bench store --json` gives per engine.

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let Some(location) = std::env::args().nth(1) else {
        return Err(
            "usage: load LOCATION (an SQLite file to create, or an empty postgres:// database)".into(),
        );
    };
    let (writers, runs) = (8, 25);
    let l = truss_store::load::load(&location, writers, runs)?;
    let (ms, entries) = truss_store::load::time_row_days(&location, l.runs_expected, writers)?;
    println!(
        "{}",
        serde_json::json!({
            "runs_expected": l.runs_expected,
            "runs_found": l.runs_found,
            "duplicates": l.duplicates,
            "totals_match": l.totals_match,
            "runs_per_s": truss_io::round_to(l.runs_per_s, 1),
            "rows_query_runs": truss_store::load::QUERY_RUNS,
            "rows_query_ms": truss_io::round_to(ms, 2),
            "row_dates": entries,
        })
    );
    Ok(())
}
