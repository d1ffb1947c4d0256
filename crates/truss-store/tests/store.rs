//! The store as its users meet it, on every engine available (see `common::locations`): migrations and
//! the schema version, replace-on-same-hash, transactions, concurrent writers, the queries, the export and
//! the report.

#![allow(clippy::unwrap_used, clippy::panic)]

mod common;

use common::{locations, run};
use truss_store::{SCHEMA_VERSION, Store, StoreError, TABLES, Value, WriteStep};

fn count(store: &mut Store, table: &str) -> i64 {
    store.count_rows(table).unwrap()
}

#[test]
fn a_new_store_has_every_table_at_the_newest_version() {
    for loc in locations("new") {
        let mut s = Store::open(&loc).unwrap();
        assert_eq!(s.schema_version().unwrap(), SCHEMA_VERSION, "{loc}");
        for (table, _) in TABLES {
            assert_eq!(
                count(&mut s, table),
                if table == "truss_schema" {
                    SCHEMA_VERSION
                } else {
                    0
                }
            );
        }
        drop(s);
        // Opening again applies nothing twice.
        let mut s = Store::open(&loc).unwrap();
        assert_eq!(count(&mut s, "truss_schema"), SCHEMA_VERSION);
    }
}

#[test]
fn re_adding_the_same_run_replaces_it() {
    for loc in locations("replace") {
        let mut s = Store::open(&loc).unwrap();
        let a = run("r1", "2026-05-01", 1);
        let b = run("r1", "2026-05-08", 2);
        let first = s.add_run(&a).unwrap();
        assert!(!first.replaced);
        s.add_run(&b).unwrap();
        let again = s.add_run(&a).unwrap();
        assert!(again.replaced, "{loc}");
        assert_eq!(count(&mut s, "runs"), 2);
        assert_eq!(count(&mut s, "trusses"), (a.tuples.len() + b.tuples.len()) as i64);
        assert_eq!(count(&mut s, "fruits"), (a.fruits.len() + b.fruits.len()) as i64);
        let hashes: Vec<String> = s.runs().unwrap().into_iter().map(|r| r.content_hash).collect();
        assert_eq!(hashes.len(), 2);
        assert!(hashes.contains(&a.content_hash) && hashes.contains(&b.content_hash));
        // The same count filed under another row moves there: still one run of that hash.
        let mut moved = a.clone();
        moved.meta.row = "r2".into();
        s.add_run(&moved).unwrap();
        let rows: Vec<String> = s.runs().unwrap().into_iter().map(|r| r.row).collect();
        assert_eq!(rows.len(), 2);
        assert!(rows.contains(&"r2".to_owned()), "{rows:?}");
    }
}

#[test]
fn a_failed_write_leaves_no_trace() {
    for loc in locations("rollback") {
        let mut s = Store::open(&loc).unwrap();
        let earlier = run("r1", "2026-05-01", 1);
        s.add_run(&earlier).unwrap();
        // Two trusses of one id: the trusses table's key refuses the second, after the run's row, its new
        // site and row and the first truss were written.
        let mut bad = run("new-row", "2026-05-02", 2);
        bad.meta.site = "new-site".into();
        let dup = bad.tuples[0];
        bad.tuples[1].id = dup.id;
        let mut steps = Vec::new();
        let e = s.add_run_observed(&bad, &mut |st| steps.push(st)).unwrap_err();
        assert!(matches!(e, StoreError::Database { .. }), "{e}");
        assert_eq!(
            steps,
            [WriteStep::Run],
            "the run's row was written before the failure"
        );
        assert_eq!(count(&mut s, "runs"), 1, "{loc}");
        assert_eq!(count(&mut s, "sites"), 1);
        assert_eq!(count(&mut s, "rows"), 1);
        assert_eq!(count(&mut s, "trusses"), earlier.tuples.len() as i64);
        assert_eq!(count(&mut s, "fruits"), earlier.fruits.len() as i64);
        // The store still takes writes.
        s.add_run(&run("r1", "2026-05-03", 3)).unwrap();
        assert_eq!(count(&mut s, "runs"), 2);
    }
}

#[test]
fn counts_that_disagree_with_their_summary_are_refused() {
    for loc in locations("disagree") {
        let mut s = Store::open(&loc).unwrap();
        let mut bad = run("r1", "2026-05-01", 1);
        bad.summary.mature += 1;
        let e = s.add_run(&bad).unwrap_err().to_string();
        assert!(e.contains("summary.json counts"), "{e}");
        assert_eq!(count(&mut s, "runs"), 0);
    }
}

#[test]
fn a_store_of_a_newer_schema_is_refused() {
    for loc in locations("newer") {
        let mut s = Store::open(&loc).unwrap();
        s.add_run(&run("r1", "2026-05-01", 1)).unwrap();
        s.query(
            "INSERT INTO truss_schema (version, applied_at) VALUES (?, ?)",
            &[
                Value::Int(SCHEMA_VERSION + 1),
                Value::from("2030-01-01T00:00:00Z"),
            ],
        )
        .unwrap();
        drop(s);
        let Err(e) = Store::open(&loc) else {
            panic!("{loc}: a newer store was opened");
        };
        assert!(
            matches!(e, StoreError::NewerSchema { found, .. } if found == SCHEMA_VERSION + 1),
            "{e}"
        );
        assert!(e.to_string().contains("upgrade truss"), "{e}");
    }
}

#[test]
fn a_corrupt_file_is_a_clear_error() {
    let dir = common::scratch("corrupt");
    // Not a database at all.
    let junk = dir.join("junk.db");
    std::fs::write(&junk, vec![0x5a_u8; 8192]).unwrap();
    let e = Store::open(junk.to_str().unwrap()).err().unwrap();
    assert!(matches!(e, StoreError::Corrupt { .. }), "{e}");
    assert!(
        e.to_string().contains("not a truss store or a damaged one"),
        "{e}"
    );
    // A store whose pages after the first are overwritten: every use fails with an error, none panics,
    // and the damage is named.
    let hurt = dir.join("hurt.db");
    let loc = hurt.to_str().unwrap();
    let mut s = Store::open(loc).unwrap();
    for seed in 0..20 {
        s.add_run(&run("r1", &format!("2026-05-{:02}", seed + 1), seed))
            .unwrap();
    }
    drop(s);
    let mut bytes = std::fs::read(&hurt).unwrap();
    assert!(bytes.len() > 3 * 4096, "{} bytes", bytes.len());
    for b in &mut bytes[4096..] {
        *b = 0xa5;
    }
    std::fs::write(&hurt, bytes).unwrap();
    let e = match Store::open(loc) {
        Err(e) => e,
        Ok(mut s) => s.runs().err().unwrap(),
    };
    assert!(matches!(e, StoreError::Corrupt { .. }), "{e}");
}

#[test]
fn concurrent_writers_all_land_once() {
    const WRITERS: u64 = 6;
    const RUNS: u64 = 8;
    for loc in locations("concurrent") {
        drop(Store::open(&loc).unwrap());
        let handles: Vec<_> = (0..WRITERS)
            .map(|w| {
                let loc = loc.clone();
                std::thread::spawn(move || {
                    let mut s = Store::open(&loc).unwrap();
                    let mut expected = (0, 0, 0);
                    for i in 0..RUNS {
                        let r = run(&format!("row-{w}"), &format!("2026-06-{:02}", i + 1), w * 100 + i);
                        s.add_run(&r).unwrap();
                        expected.0 += r.summary.trusses;
                        expected.1 += r.summary.mature;
                        expected.2 += r.summary.immature;
                    }
                    expected
                })
            })
            .collect();
        let mut expected = (0, 0, 0);
        for h in handles {
            let e = h.join().unwrap();
            expected = (expected.0 + e.0, expected.1 + e.1, expected.2 + e.2);
        }
        let mut s = Store::open(&loc).unwrap();
        let runs = s.runs().unwrap();
        assert_eq!(runs.len() as u64, WRITERS * RUNS, "{loc}");
        let days = s.row_days(None).unwrap();
        let sum = days.iter().fold((0, 0, 0), |a, d| {
            (a.0 + d.trusses, a.1 + d.mature, a.2 + d.immature)
        });
        let sum = (sum.0 as u64, sum.1 as u64, sum.2 as u64);
        assert_eq!(sum, expected);
        assert_eq!(count(&mut s, "trusses") as u64, expected.0);
    }
}

#[test]
fn row_days_keep_each_days_last_run_and_the_change() {
    for loc in locations("rowdays") {
        let mut s = Store::open(&loc).unwrap();
        let (a1, a2, a3, b2) = (
            run("a", "2026-05-01T09:00:00Z", 1),
            run("a", "2026-05-08T08:00:00Z", 2),
            run("a", "2026-05-08T15:00:00Z", 3),
            run("b", "2026-05-08T10:00:00Z", 4),
        );
        for r in [&a3, &b2, &a1, &a2] {
            s.add_run(r).unwrap();
        }
        let days = s.row_days(None).unwrap();
        let key: Vec<(&str, &str, i64)> = days
            .iter()
            .map(|d| (d.row.as_str(), d.date.as_str(), d.runs))
            .collect();
        assert_eq!(
            key,
            [
                ("a", "2026-05-01", 1),
                ("a", "2026-05-08", 2),
                ("b", "2026-05-08", 1)
            ],
            "{loc}"
        );
        let t = |r: &truss_store::RunRecord| r.summary.trusses as i64;
        let m = |r: &truss_store::RunRecord| r.summary.mature as i64;
        assert_eq!((days[0].trusses, days[0].change), (t(&a1), None));
        assert_eq!(days[1].trusses, t(&a3), "the day's later run");
        let c = days[1].change.unwrap();
        assert_eq!((c.trusses, c.mature), (t(&a3) - t(&a1), m(&a3) - m(&a1)));
        assert_eq!(days[1].previous_date.as_deref(), Some("2026-05-01"));
        assert_eq!((days[2].trusses, days[2].change), (t(&b2), None));
        let since = s.row_days(Some("2026-05-02")).unwrap();
        assert_eq!(since.len(), 2);
        assert_eq!(
            since[0].change, days[1].change,
            "the change still counts from before `since`"
        );
        assert!(s.row_days(Some("May")).is_err());
    }
}

#[test]
fn export_writes_every_table_as_csv_and_json_lines() {
    for loc in locations("export") {
        let mut s = Store::open(&loc).unwrap();
        let a = run("r1", "2026-05-01", 1);
        s.add_run(&a).unwrap();
        s.add_run(&run("r2", "2026-05-01", 2)).unwrap();
        let dir = common::scratch("export-out");
        let counts = s.export(&dir).unwrap();
        assert_eq!(counts.len(), TABLES.len());
        for (table, n) in counts {
            assert_eq!(n as i64, count(&mut s, table), "{table}");
            let csv = std::fs::read_to_string(dir.join(format!("{table}.csv"))).unwrap();
            let jsonl = std::fs::read_to_string(dir.join(format!("{table}.jsonl"))).unwrap();
            assert_eq!(jsonl.lines().count(), n);
            for line in jsonl.lines() {
                let v: serde_json::Value = serde_json::from_str(line).unwrap();
                assert!(v.is_object());
            }
            if table != "runs" {
                // runs holds JSON text with line-free quoting; the others are one line per row.
                assert_eq!(csv.lines().count(), n + 1, "{table}");
            }
        }
        let runs = std::fs::read_to_string(dir.join("runs.jsonl")).unwrap();
        let first: serde_json::Value = serde_json::from_str(runs.lines().next().unwrap()).unwrap();
        assert_eq!(first["trusses"], a.summary.trusses);
        assert_eq!(first["content_hash"], a.content_hash.as_str());
    }
}

#[test]
fn the_report_shows_every_row_and_date() {
    for loc in locations("report") {
        let mut s = Store::open(&loc).unwrap();
        let mut a = run("r1", "2026-05-01", 1);
        a.frame = Some(truss_store::FramePicture {
            caption: "frame 3".into(),
            png: b"\x89PNG fake".to_vec(),
        });
        s.add_run(&a).unwrap();
        s.add_run(&run("r1", "2026-05-08", 2)).unwrap();
        s.add_run(&run("r2", "2026-05-08", 3)).unwrap();
        let html = truss_store::report::html(&mut s, "now").unwrap();
        let days = s.row_days(None).unwrap();
        for d in &days {
            let row = format!(
                "<tr data-row=\"{}\" data-date=\"{}\"><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td>",
                d.row, d.date, d.row, d.date, d.runs, d.trusses, d.mature, d.immature
            );
            assert!(html.contains(&row), "{row}");
        }
        // Three charts, a point per row and date in each.
        assert_eq!(html.matches("<circle").count(), 3 * days.len());
        assert_eq!(html.matches("<section class=\"latest\"").count(), 2);
        // r1's latest run has no frame; the earlier one's is not shown.
        assert!(!html.contains("data:image/png"));
        assert!(!html.contains("id=\"growth\""));
        assert!(!html.contains("http"), "no network in the report");
        // The growth section is tested with real series in tests/growth.rs.
        // A frame of a latest run is inside the file.
        let mut b = run("r3", "2026-05-09", 9);
        b.frame = a.frame.clone();
        s.add_run(&b).unwrap();
        let html = truss_store::report::html(&mut s, "now").unwrap();
        assert!(
            html.contains("src=\"data:image/png;base64,iVBORyBmYWtl\""),
            "base64 of the PNG's bytes"
        );
    }
}

#[test]
fn the_load_bench_finds_every_run_once_with_its_totals() {
    for loc in locations("load") {
        let l = truss_store::load::load(&loc, 4, 3).unwrap();
        assert_eq!(
            (l.runs_expected, l.runs_found, l.duplicates),
            (12, 12, 0),
            "{loc}"
        );
        assert!(l.totals_match && l.runs_per_s > 0.0);
        // The bench needs an empty store: a second load would find the first one's runs.
        assert!(truss_store::load::load(&loc, 4, 3).is_err());
    }
}
