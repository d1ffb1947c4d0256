//! A writer killed with SIGKILL half way through its transaction leaves no trace of its run, and every
//! earlier run intact. The writer is this test binary run again as a child (`writer_child`), which stops
//! inside the transaction (after its trusses and fruit) and waits to be killed.

#![allow(clippy::unwrap_used, clippy::panic)]

mod common;

use std::process::Command;
use std::time::{Duration, Instant};

use truss_store::{Store, WriteStep};

/// The child's store; set only for the child.
const CHILD_DB: &str = "TRUSS_STORE_TEST_CHILD_DB";
/// The file the child creates once it is inside its transaction.
const CHILD_MARK: &str = "TRUSS_STORE_TEST_CHILD_MARK";
/// Longest wait for the child to reach its transaction (it opens a store and writes ~100 rows).
const CHILD_DEADLINE: Duration = Duration::from_secs(60);

/// The child's run: a new row, so that a trace of it would show in `rows` too.
fn child_run() -> truss_store::RunRecord {
    common::run("killed-row", "2026-05-20", 77)
}

#[test]
fn writer_child() {
    let Ok(loc) = std::env::var(CHILD_DB) else {
        return; // only a child does anything
    };
    let mark = std::env::var(CHILD_MARK).unwrap();
    let mut s = Store::open(&loc).unwrap();
    s.add_run_observed(&child_run(), &mut |step| {
        if step == WriteStep::Fruits {
            std::fs::write(&mark, "in the transaction").unwrap();
            std::thread::sleep(Duration::from_secs(600));
        }
    })
    .unwrap();
    panic!("the child was not killed");
}

#[test]
fn a_killed_writer_leaves_no_partial_run() {
    for loc in common::locations("killed") {
        let mut s = Store::open(&loc).unwrap();
        let earlier = [
            common::run("r1", "2026-05-01", 1),
            common::run("r2", "2026-05-02", 2),
        ];
        for r in &earlier {
            s.add_run(r).unwrap();
        }
        let before = (s.runs().unwrap(), s.row_days(None).unwrap());
        drop(s);
        let mark = common::scratch("killed-mark").join("mark");
        let mut child = Command::new(std::env::current_exe().unwrap())
            .args(["writer_child", "--exact", "--nocapture", "--test-threads=1"])
            .env(CHILD_DB, &loc)
            .env(CHILD_MARK, &mark)
            .spawn()
            .unwrap();
        let start = Instant::now();
        while !mark.exists() {
            if let Some(status) = child.try_wait().unwrap() {
                panic!("the child ended before its transaction: {status}");
            }
            assert!(
                start.elapsed() < CHILD_DEADLINE,
                "the child never reached its transaction"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        child.kill().unwrap(); // SIGKILL on Unix
        let status = child.wait().unwrap();
        assert!(!status.success());
        let mut s = Store::open(&loc).unwrap();
        assert_eq!((s.runs().unwrap(), s.row_days(None).unwrap()), before, "{loc}");
        let hash = child_run().content_hash;
        let n = s
            .query(
                "SELECT COUNT(*) FROM runs WHERE content_hash = ?",
                &[hash.as_str().into()],
            )
            .unwrap();
        assert_eq!(n.rows[0][0].as_int(), Some(0));
        for (table, expected) in [
            ("rows", 2),
            ("trusses", earlier.iter().map(|r| r.tuples.len()).sum::<usize>()),
            ("fruits", earlier.iter().map(|r| r.fruits.len()).sum::<usize>()),
        ] {
            assert_eq!(s.count_rows(table).unwrap(), expected as i64, "{table}");
        }
        if s.engine() == truss_store::Engine::Sqlite {
            let ok = s.query("PRAGMA integrity_check", &[]).unwrap();
            assert_eq!(ok.rows[0][0].as_text(), Some("ok"));
        }
        // And the store takes the run once its writer is back.
        s.add_run(&child_run()).unwrap();
        assert_eq!(s.runs().unwrap().len(), 3);
    }
}
