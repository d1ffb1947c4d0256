//! `truss bench store`: concurrent writers into one store, every run then checked present exactly once
//! with the per-row totals equal to the sum of the runs' counts; and the per-row query timed on a store
//! of [`QUERY_RUNS`] runs.

use std::collections::{BTreeMap, HashMap};
use std::sync::{Arc, Barrier};
use std::time::Instant;

use crate::{RunMeta, RunRecord, Store, StoreError};

/// Rows the synthetic runs are spread over; each run gets its own (row, date), so that each row's totals
/// over the season are the sum of its runs' counts.
pub const LOAD_ROWS: u64 = 10;
/// The store size at which [`Store::row_days`] is timed.
pub const QUERY_RUNS: u64 = 1000;
/// Timed repeats of the query; the median is reported.
const QUERY_REPEATS: usize = 5;

/// What one load on one store found.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadReport {
    /// Runs written.
    pub runs_expected: u64,
    /// Of those, how many are in the store.
    pub runs_found: u64,
    /// Stored runs beyond one per written run.
    pub duplicates: u64,
    /// Whether every row's totals (trusses, mature, immature over its dates) equal the sum of the written
    /// runs' counts, and the trusses table holds every written truss.
    pub totals_match: bool,
    /// Runs written per second, all writers together (wall clock from their common start to the last).
    pub runs_per_s: f64,
}

/// The synthetic run number `k` of the bench: its row, date (one day each `LOAD_ROWS` runs) and seed.
fn bench_run(k: u64) -> RunRecord {
    let day = k / LOAD_ROWS;
    let meta = RunMeta {
        site: "bench".to_owned(),
        row: format!("row-{:02}", k % LOAD_ROWS),
        robot: Some(format!("robot-{}", k % 8)),
        started_at: crate::time::format_unix(1_767_225_600 + i64::try_from(day).unwrap_or(0) * 86_400),
    };
    RunRecord::synthetic(meta, k)
}

/// Writes runs `first..first + writers * per_writer` with `writers` threads, each on its own connection
/// to `location`; gives the seconds from their common start to the last one's end.
fn write_concurrently(location: &str, first: u64, writers: u64, per_writer: u64) -> Result<f64, StoreError> {
    let barrier = Arc::new(Barrier::new(usize::try_from(writers).unwrap_or(1) + 1));
    let handles: Vec<_> = (0..writers)
        .map(|w| {
            let (barrier, location) = (Arc::clone(&barrier), location.to_owned());
            std::thread::spawn(move || -> Result<(), StoreError> {
                let mut store = Store::open(&location);
                barrier.wait();
                let store = store.as_mut().map_err(|e| StoreError::db(&location, e))?;
                for i in 0..per_writer {
                    store.add_run(&bench_run(first + w * per_writer + i))?;
                }
                Ok(())
            })
        })
        .collect();
    barrier.wait();
    let start = Instant::now();
    for h in handles {
        h.join()
            .map_err(|_| StoreError::db(location, "a writer thread panicked"))??;
    }
    Ok(start.elapsed().as_secs_f64())
}

/// Checks runs `0..n` against the store: found, duplicates, and the per-row totals.
fn check(store: &mut Store, n: u64) -> Result<(u64, u64, bool), StoreError> {
    let mut stored: HashMap<String, u64> = HashMap::new();
    for r in store.runs()? {
        *stored.entry(r.content_hash).or_default() += 1;
    }
    let mut want: BTreeMap<String, [i64; 3]> = BTreeMap::new();
    let (mut found, mut trusses) = (0, 0);
    for k in 0..n {
        let run = bench_run(k);
        found += u64::from(stored.contains_key(&run.content_hash));
        let s = &run.summary;
        let t = want.entry(run.meta.row.clone()).or_default();
        for (slot, v) in t.iter_mut().zip([s.trusses, s.mature, s.immature]) {
            *slot += i64::try_from(v).unwrap_or(i64::MAX);
        }
        trusses += i64::try_from(s.trusses).unwrap_or(i64::MAX);
    }
    let duplicates = stored.values().map(|c| c - 1).sum();
    let mut got: BTreeMap<String, [i64; 3]> = BTreeMap::new();
    for d in store.row_days(None)? {
        let t = got.entry(d.row).or_default();
        t[0] += d.trusses;
        t[1] += d.mature;
        t[2] += d.immature;
    }
    let totals_match = got == want && store.count_rows("trusses")? == trusses;
    Ok((found, duplicates, totals_match))
}

/// The load: `writers` x `per_writer` synthetic runs written at once into the empty store at
/// `location`, then checked.
///
/// # Errors
/// A store that already holds runs, or one that fails a write.
pub fn load(location: &str, writers: u64, per_writer: u64) -> Result<LoadReport, StoreError> {
    let mut store = Store::open(location)?;
    if store.count_rows("runs")? > 0 {
        return Err(StoreError::invalid(
            location,
            "the store bench needs an empty store",
        ));
    }
    let seconds = write_concurrently(location, 0, writers, per_writer)?;
    let n = writers * per_writer;
    let (runs_found, duplicates, totals_match) = check(&mut store, n)?;
    #[allow(clippy::cast_precision_loss)] // run counts far below 2^53
    let runs_per_s = n as f64 / seconds.max(1e-9);
    Ok(LoadReport {
        runs_expected: n,
        runs_found,
        duplicates,
        totals_match,
        runs_per_s,
    })
}

/// Tops the store at `location` (holding runs `0..have` of the bench) up to [`QUERY_RUNS`] runs with
/// `writers` threads, then times [`Store::row_days`]: the median milliseconds of a few repeats, and how
/// many row-date entries it gave.
///
/// # Errors
/// A write or the query fails.
pub fn time_row_days(location: &str, have: u64, writers: u64) -> Result<(f64, usize), StoreError> {
    if have < QUERY_RUNS {
        let per_writer = (QUERY_RUNS - have).div_ceil(writers.max(1));
        write_concurrently(location, have, writers.max(1), per_writer)?;
    }
    let mut store = Store::open(location)?;
    let mut times = Vec::with_capacity(QUERY_REPEATS);
    let mut entries = 0;
    for _ in 0..QUERY_REPEATS {
        let t = Instant::now();
        entries = store.row_days(None)?.len();
        times.push(t.elapsed().as_secs_f64() * 1e3);
    }
    times.sort_by(f64::total_cmp);
    Ok((times[times.len() / 2], entries))
}
