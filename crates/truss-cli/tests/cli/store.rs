//! The season's record as a user meets it: `truss count --db`, `truss db add / runs / rows / export`,
//! concurrent writers on one SQLite file, `truss report` opened in a real headless Chromium (skipped with a
//! note where there is none), and the demo's store and report.

#![allow(clippy::unwrap_used, clippy::panic)] // test helpers fail loudly on broken fixtures

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use crate::common::{temp_dir, truss};

/// Chromium as Debian installs it; `TRUSS_CHROMIUM` names another.
const CHROMIUM: &str = "/usr/bin/chromium";
/// A phone's viewport width in CSS pixels (a common Android size) and a height that shows the charts.
const PHONE: &str = "412,1800";
/// Set to a `truss demo` output folder (CI sets it to its demo's): that report is checked in the browser too.
const DEMO_DIR_VAR: &str = "TRUSS_DEMO_DIR";

fn ok(o: &Output) -> String {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A small simulated row (0.8 m at 320x180) of `seed` in a scratch folder.
fn small_run(name: &str, seed: &str) -> PathBuf {
    let run = temp_dir(name);
    ok(&truss(&[
        "sim",
        "--seed",
        seed,
        "--length-m",
        "0.8",
        "--width",
        "320",
        "--height",
        "180",
        "--out",
        s(&run),
    ]));
    run
}

fn json(text: &str) -> serde_json::Value {
    serde_json::from_str(text).unwrap_or_else(|e| panic!("{e}: {text}"))
}

fn summary(count: &Path) -> serde_json::Value {
    json(&std::fs::read_to_string(count.join("summary.json")).unwrap())
}

#[test]
fn counts_go_into_the_store_and_the_db_commands_read_them() {
    let dir = temp_dir("store-cli");
    std::fs::create_dir_all(&dir).unwrap();
    let db = dir.join("truss.db");
    let (a, b) = (small_run("store-run-a", "5"), small_run("store-run-b", "6"));
    let (ca, cb) = (dir.join("count-a"), dir.join("count-b"));
    for (run, count, date) in [(&a, &ca, "2026-05-01"), (&b, &cb, "2026-05-08")] {
        let o = truss(&[
            "count",
            s(run),
            "--out",
            s(count),
            "--detector",
            "oracle",
            "--db",
            s(&db),
            "--row",
            "east-1",
            "--started-at",
            date,
            "--json",
        ]);
        let out = ok(&o);
        let _ = json(&out); // stdout stays the count's JSON
        assert!(String::from_utf8_lossy(&o.stderr).contains("stored run"));
    }
    // The same count again replaces its run.
    let o = truss(&[
        "db",
        "add",
        s(&cb),
        "--db",
        s(&db),
        "--row",
        "east-1",
        "--started-at",
        "2026-05-08",
    ]);
    ok(&o);
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("replaced run"),
        "{o:?}"
    );
    let runs = json(&ok(&truss(&["db", "runs", "--db", s(&db), "--json"])));
    assert_eq!(runs.as_array().unwrap().len(), 2, "{runs}");
    let rows = json(&ok(&truss(&["db", "rows", "--db", s(&db), "--json"])));
    let rows = rows.as_array().unwrap();
    assert_eq!(rows.len(), 2);
    let (sa, sb) = (summary(&ca), summary(&cb));
    for (r, sm, date) in [(&rows[0], &sa, "2026-05-01"), (&rows[1], &sb, "2026-05-08")] {
        assert_eq!(
            (r["row"].as_str(), r["date"].as_str()),
            (Some("east-1"), Some(date))
        );
        for key in ["trusses", "mature", "immature"] {
            assert_eq!(r[key], sm[key], "{key} of {date}");
        }
    }
    assert!(rows[0]["change_trusses"].is_null());
    let change = |k: &str| sb[k].as_i64().unwrap() - sa[k].as_i64().unwrap();
    assert_eq!(rows[1]["change_mature"].as_i64(), Some(change("mature")));
    assert_eq!(rows[1]["change_trusses"].as_i64(), Some(change("trusses")));
    let since = json(&ok(&truss(&[
        "db",
        "rows",
        "--db",
        s(&db),
        "--json",
        "--since",
        "2026-05-02",
    ])));
    assert_eq!(since.as_array().unwrap().len(), 1);
    let csv = ok(&truss(&["db", "rows", "--db", s(&db), "--csv"]));
    assert!(
        csv.starts_with("site,row,date,runs,run_id,trusses,mature,immature,"),
        "{csv}"
    );
    assert_eq!(csv.lines().count(), 3);
    let export = dir.join("export");
    ok(&truss(&["db", "export", "--db", s(&db), "--out", s(&export)]));
    let trusses = std::fs::read_to_string(export.join("trusses.jsonl")).unwrap();
    let expected = sa["trusses"].as_u64().unwrap() + sb["trusses"].as_u64().unwrap();
    assert_eq!(trusses.lines().count() as u64, expected);
    // Without --row, a run is filed under its run folder's name.
    let other = dir.join("other.db");
    ok(&truss(&["db", "add", s(&ca), "--db", s(&other)]));
    let runs = json(&ok(&truss(&["db", "runs", "--db", s(&other), "--json"])));
    let name = a.file_name().unwrap().to_str().unwrap();
    assert_eq!(runs[0]["row"].as_str(), Some(name), "{runs}");
    // A file that is not a store: a clear error, no panic.
    let junk = dir.join("junk.db");
    std::fs::write(
        &junk,
        "not a database, just text that is long enough to be read as a header".repeat(80),
    )
    .unwrap();
    let o = truss(&["db", "runs", "--db", s(&junk)]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("not a truss store"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    // Bad dates are refused before anything is written.
    let o = truss(&["db", "add", s(&ca), "--db", s(&db), "--started-at", "May 1st"]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("not a date"));
}

#[test]
fn concurrent_count_processes_on_one_sqlite_file_all_land() {
    const WRITERS: usize = 4;
    let run = small_run("store-conc-run", "8");
    let dir = temp_dir("store-conc");
    std::fs::create_dir_all(&dir).unwrap();
    let db = dir.join("shared.db");
    // Every writer started before any is waited for; a different oracle seed per writer gives different
    // counts, so different runs.
    let counting: Vec<_> = (0..WRITERS)
        .map(|i| {
            Command::new(env!("CARGO_BIN_EXE_truss"))
                .args([
                    "count",
                    s(&run),
                    "--out",
                    s(&dir.join(format!("count-{i}"))),
                    "--detector",
                    &format!("oracle:seed={}", i + 1),
                    "--db",
                    s(&db),
                    "--row",
                    &format!("row-{i}"),
                    "--json",
                ])
                .stdout(std::process::Stdio::piped())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .unwrap()
        })
        .collect();
    for c in counting {
        ok(&c.wait_with_output().unwrap());
    }
    // And the same folders added by as many `truss db add` at once into a second store.
    let spawned: Vec<_> = (0..WRITERS)
        .map(|i| {
            Command::new(env!("CARGO_BIN_EXE_truss"))
                .args([
                    "db",
                    "add",
                    s(&dir.join(format!("count-{i}"))),
                    "--db",
                    s(&dir.join("together.db")),
                    "--row",
                    &format!("row-{i}"),
                ])
                .stderr(std::process::Stdio::piped())
                .spawn()
                .unwrap()
        })
        .collect();
    for c in spawned {
        ok(&c.wait_with_output().unwrap());
    }
    for store in [&db, &dir.join("together.db")] {
        let runs = json(&ok(&truss(&["db", "runs", "--db", s(store), "--json"])));
        let runs = runs.as_array().unwrap();
        assert_eq!(runs.len(), WRITERS, "{}", s(store));
        let mut hashes: Vec<&str> = runs.iter().map(|r| r["content_hash"].as_str().unwrap()).collect();
        hashes.sort_unstable();
        hashes.dedup();
        assert_eq!(hashes.len(), WRITERS);
    }
}

/// The table cells of each `<tr data-row=...>` of the table `id` in an HTML text, tags stripped.
fn table_rows(html: &str, id: &str) -> Vec<Vec<String>> {
    let start = html
        .find(&format!("id=\"{id}\""))
        .unwrap_or_else(|| panic!("no #{id}"));
    let table = &html[start..start + html[start..].find("</table>").unwrap()];
    table
        .split("<tr data-row=")
        .skip(1)
        .map(|tr| {
            tr.split("<td>")
                .skip(1)
                .map(|td| {
                    let cell = &td[..td.find("</td>").unwrap()];
                    let mut text = String::new();
                    let mut in_tag = false;
                    for c in cell.chars() {
                        match c {
                            '<' => in_tag = true,
                            '>' => in_tag = false,
                            c if !in_tag => text.push(c),
                            _ => {}
                        }
                    }
                    text
                })
                .collect()
        })
        .collect()
}

/// Opens `html` in headless Chromium at a phone's width: the screenshot must show something (not one
/// colour) and the rendered DOM's totals table must be the store's `truss db rows`. Returns the DOM, or
/// `None` (with a note) where there is no Chromium.
fn browser_check(html: &Path, db: &Path) -> Option<String> {
    let chromium = std::env::var("TRUSS_CHROMIUM").unwrap_or_else(|_| CHROMIUM.to_owned());
    if !Path::new(&chromium).is_file() {
        eprintln!(
            "skipping the browser check: no Chromium at {chromium} (apt-get install chromium, or set TRUSS_CHROMIUM)"
        );
        return None;
    }
    let scratch = temp_dir(&format!(
        "chromium-{}",
        html.parent().unwrap().file_name().unwrap().to_string_lossy()
    ));
    std::fs::create_dir_all(&scratch).unwrap();
    let shot = scratch.join("shot.png");
    let url = format!("file://{}", std::fs::canonicalize(html).unwrap().display());
    let run = |extra: &[String]| {
        let mut c = Command::new(&chromium);
        c.args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
        ])
        .arg(format!("--user-data-dir={}", scratch.join("profile").display()))
        .args(extra)
        .arg(&url);
        c.output().unwrap()
    };
    let o = run(&[
        format!("--screenshot={}", shot.display()),
        format!("--window-size={PHONE}"),
    ]);
    assert!(
        shot.is_file(),
        "no screenshot: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let img = image::open(&shot).unwrap().to_rgb8();
    let mut counts = std::collections::HashMap::new();
    for p in img.pixels() {
        *counts.entry(p.0).or_insert(0usize) += 1;
    }
    let background = counts.values().copied().max().unwrap();
    let drawn = img.pixels().len() - background;
    assert!(
        drawn * 100 > img.pixels().len(),
        "the page looks empty: {drawn} pixels of {} drawn",
        img.pixels().len()
    );
    let dom = String::from_utf8_lossy(&run(&["--dump-dom".to_owned()]).stdout).into_owned();
    let rows = json(&ok(&truss(&["db", "rows", "--db", s(db), "--json"])));
    let rows = rows.as_array().unwrap();
    let cells = table_rows(&dom, "totals");
    assert_eq!(cells.len(), rows.len(), "{dom}");
    for (tr, r) in cells.iter().zip(rows) {
        let want = [
            r["row"].as_str().unwrap().to_owned(),
            r["date"].as_str().unwrap().to_owned(),
            r["runs"].to_string(),
            r["trusses"].to_string(),
            r["mature"].to_string(),
            r["immature"].to_string(),
        ];
        assert_eq!(tr[..6], want, "a totals row in the browser");
    }
    assert_eq!(
        dom.matches("<circle").count(),
        3 * rows.len(),
        "one point per row and date in each chart"
    );
    Some(dom)
}

#[test]
fn the_report_opens_in_a_browser_and_shows_the_stores_figures() {
    let dir = temp_dir("store-report");
    std::fs::create_dir_all(&dir).unwrap();
    let db = dir.join("truss.db");
    for (seed, row, date) in [
        ("5", "east-1", "2026-05-01"),
        ("6", "east-1", "2026-05-08"),
        ("7", "west-2", "2026-05-08"),
    ] {
        let run = small_run(&format!("store-report-run-{seed}"), seed);
        ok(&truss(&[
            "count",
            s(&run),
            "--out",
            s(&dir.join(format!("count-{seed}"))),
            "--detector",
            "oracle",
            "--db",
            s(&db),
            "--row",
            row,
            "--started-at",
            date,
        ]));
    }
    let html = dir.join("report.html");
    ok(&truss(&["report", "--db", s(&db), "--out", s(&html)]));
    let text = std::fs::read_to_string(&html).unwrap();
    assert!(!text.contains("http://") && !text.contains("https://") && !text.contains("<script"));
    browser_check(&html, &db);
}

/// Checks a demo folder: its store holds the demo's count, the report shows its table and frame.
fn check_demo(out: &Path) {
    let db = out.join("truss.db");
    let html = out.join("report.html");
    assert!(db.is_file() && html.is_file(), "{}", out.display());
    let rows = json(&ok(&truss(&["db", "rows", "--db", s(&db), "--json"])));
    let sm = summary(&out.join("count"));
    let last = rows.as_array().unwrap().last().unwrap().clone();
    for key in ["trusses", "mature", "immature"] {
        assert_eq!(last[key], sm[key], "{key}");
    }
    let text = std::fs::read_to_string(&html).unwrap();
    assert!(
        text.contains("src=\"data:image/png;base64,iVBORw0KGgo"),
        "the demo's frame is in the report"
    );
    if let Some(dom) = browser_check(&html, &db) {
        assert!(dom.contains("<img"), "the frame is shown");
    }
}

#[test]
fn the_demo_writes_a_store_and_a_report_that_opens_in_a_browser() {
    let out = temp_dir("store-demo");
    ok(&truss(&[
        "demo",
        "--length-m",
        "0.4",
        "--width",
        "640",
        "--height",
        "360",
        "--detector",
        "oracle",
        "--out",
        s(&out),
    ]));
    check_demo(&out);
    // The demo again into the same folder: the same count, replaced, not added twice.
    ok(&truss(&[
        "demo",
        "--length-m",
        "0.4",
        "--width",
        "640",
        "--height",
        "360",
        "--detector",
        "oracle",
        "--out",
        s(&out),
    ]));
    let runs = json(&ok(&truss(&[
        "db",
        "runs",
        "--db",
        s(&out.join("truss.db")),
        "--json",
    ])));
    assert_eq!(runs.as_array().unwrap().len(), 1);
    match std::env::var_os(DEMO_DIR_VAR) {
        Some(dir) => check_demo(Path::new(&dir)),
        None => eprintln!("note: {DEMO_DIR_VAR} not set: only this test's small demo is checked"),
    }
}
