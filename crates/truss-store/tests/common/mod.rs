//! Helpers of the store's tests: the stores to run each test on (a fresh SQLite file always; a fresh
//! PostgreSQL database too when built with `--features postgres` and `TRUSS_TEST_PG_URL` names a server),
//! and synthetic runs.

#![allow(clippy::unwrap_used, clippy::panic, dead_code)] // test helpers fail loudly

use std::path::PathBuf;

use truss_store::{RunMeta, RunRecord, parse_time};

/// The variable naming a PostgreSQL server for the tests, e.g. `postgres://truss@127.0.0.1:55432/postgres`.
pub const PG_URL_VAR: &str = "TRUSS_TEST_PG_URL";

/// A scratch folder unique to this test binary, `name` and process, empty.
pub fn scratch(name: &str) -> PathBuf {
    let d =
        PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("truss-store-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A new, empty SQLite store's path for `name`.
pub fn sqlite_location(name: &str) -> String {
    scratch(name).join("truss.db").display().to_string()
}

/// `url` with its database name replaced by `db`.
fn with_database(url: &str, db: &str) -> String {
    let (base, query) = url.split_once('?').map_or((url, ""), |(b, q)| (b, q));
    let scheme_end = base.find("://").map_or(0, |i| i + 3);
    let base = match base[scheme_end..].find('/') {
        Some(i) => &base[..scheme_end + i],
        None => base,
    };
    if query.is_empty() {
        format!("{base}/{db}")
    } else {
        format!("{base}/{db}?{query}")
    }
}

/// A fresh PostgreSQL database for `name` on the server of [`PG_URL_VAR`], if there is one.
#[cfg(feature = "postgres")]
fn pg_location(name: &str) -> Option<String> {
    let Ok(url) = std::env::var(PG_URL_VAR) else {
        eprintln!("note: {PG_URL_VAR} is not set: PostgreSQL half of `{name}` skipped");
        return None;
    };
    let db = format!("truss_t_{name}_{}", std::process::id()).to_lowercase();
    let mut admin = postgres::Client::connect(&url, postgres::NoTls)
        .unwrap_or_else(|e| panic!("{PG_URL_VAR}={url}: {e}"));
    admin
        .batch_execute(&format!("DROP DATABASE IF EXISTS {db}"))
        .unwrap();
    admin.batch_execute(&format!("CREATE DATABASE {db}")).unwrap();
    Some(with_database(&url, &db))
}

/// Every store `name` runs on: a fresh SQLite file, and a fresh PostgreSQL database where there is one.
pub fn locations(name: &str) -> Vec<String> {
    #[allow(unused_mut)]
    let mut out = vec![sqlite_location(name)];
    #[cfg(feature = "postgres")]
    out.extend(pg_location(name));
    out
}

/// Run metadata for `row` on `time` (a date or a UTC time).
pub fn meta(row: &str, time: &str) -> RunMeta {
    RunMeta {
        site: "test-house".into(),
        row: row.into(),
        robot: Some("bot-1".into()),
        started_at: parse_time(time).unwrap(),
    }
}

/// A synthetic run of `row` on `time` from `seed`.
pub fn run(row: &str, time: &str, seed: u64) -> RunRecord {
    RunRecord::synthetic(meta(row, time), seed)
}

#[test]
fn database_names_are_replaced_in_urls() {
    assert_eq!(
        with_database("postgres://u@h:5/postgres", "x"),
        "postgres://u@h:5/x"
    );
    assert_eq!(
        with_database("postgres://u@h/db?host=/tmp", "x"),
        "postgres://u@h/x?host=/tmp"
    );
    assert_eq!(with_database("postgres://u@h", "x"), "postgres://u@h/x");
}
