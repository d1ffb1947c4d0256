//! Growth series (`truss grow --out DIR` folders) in the store, on every engine available: read,
//! replaced on the same hash, refused when the files disagree, turned into dated forecasts and shown in
//! the report. The folders are written here by hand, so every figure is known.

#![allow(clippy::unwrap_used, clippy::panic)]

mod common;

use std::path::{Path, PathBuf};

use common::{locations, meta, scratch};
use truss_store::{GrowthRecord, Store, StoreError};

const GROWTH_HEADER: &str = "fruit,days_seen,good_days,a_mm,x0_day,d_per_day,g_max_mm_per_day,r2,plateau95_day,\
ripen_a,ripen_x0_day,ripen_d_per_day,ripen_g_max,ripen_r2,harvest_day";
const DAYS_HEADER: &str = "fruit,day,points,transverse_mm,vertical_mm,volume_mm3,extra,stage";

/// A grow folder of `days` days with the given growth.csv and fruit_days.csv bodies.
fn grow_dir(name: &str, days: u32, fruits: usize, growth: &str, fruit_days: &str) -> PathBuf {
    let dir = scratch(name).join("grow");
    std::fs::create_dir_all(&dir).unwrap();
    let summary = format!(
        "{{\"cloud\": \"fused\", \"days\": {days}, \"fruits\": {fruits}, \"series\": \"/data/season-a\"}}"
    );
    std::fs::write(dir.join("grow.json"), summary).unwrap();
    std::fs::write(dir.join("growth.csv"), format!("{GROWTH_HEADER}\n{growth}")).unwrap();
    std::fs::write(dir.join("fruit_days.csv"), format!("{DAYS_HEADER}\n{fruit_days}")).unwrap();
    dir
}

/// Two fruit over 30 days: fruit 0 fitted (plateau on day 29.4, harvest on day 35.6), fruit 1 seen on
/// too few days to fit (NaN).
fn season(name: &str) -> PathBuf {
    grow_dir(
        name,
        30,
        2,
        "0,20,20,42.5,14.0,0.21,2.23125,0.998,29.4,1,20,0.3,0.07,0.99,35.6\n\
         1,3,3,NaN,NaN,NaN,NaN,NaN,NaN,NaN,NaN,NaN,NaN,NaN,NaN\n",
        "0,3,120,12.5,11.0,900.0,x,green\n0,4,130,14.0,12.2,1250.5,x,green\n1,4,40,9.0,8.1,350.0,x,green\n",
    )
}

fn record(dir: &Path) -> GrowthRecord {
    GrowthRecord::from_grow_dir(dir, meta("12-east", "2026-05-01")).unwrap()
}

#[test]
fn a_series_is_read_stored_once_and_forecast_in_dates() {
    for loc in locations("growth") {
        let g = record(&season("growth"));
        assert_eq!((g.days, g.curves.len(), g.fruit_days.len()), (30, 2, 3));
        assert_eq!(g.curves[0].a_mm, Some(42.5));
        assert_eq!(g.curves[1].a_mm, None, "NaN is no value");
        assert_eq!(g.fruit_days[1].volume_mm3, 1250.5);
        let mut s = Store::open(&loc).unwrap();
        let first = s.add_growth(&g).unwrap();
        let again = s.add_growth(&g).unwrap();
        assert!(!first.replaced && again.replaced, "{loc}");
        assert_eq!(s.count_rows("grow_series").unwrap(), 1, "{loc}");
        assert_eq!(s.count_rows("growth").unwrap(), 2, "{loc}");
        assert_eq!(s.count_rows("fruit_days").unwrap(), 3, "{loc}");
        let f = s.growth_forecasts().unwrap();
        assert_eq!(f.len(), 1, "{loc}");
        assert_eq!((f[0].row.as_str(), f[0].days), ("12-east", 30));
        // Day 0 is 2026-05-01: 29.4 days later is 2026-05-30 09:36, 35.6 days later 2026-06-05 14:24.
        assert_eq!(
            f[0].fruits[0].plateau_date.as_deref(),
            Some("2026-05-30"),
            "{loc}"
        );
        assert_eq!(
            f[0].fruits[0].harvest_date.as_deref(),
            Some("2026-06-05"),
            "{loc}"
        );
        assert_eq!(f[0].fruits[1].plateau_date, None, "{loc}");
        let html = truss_store::report::html(&mut s, "now").unwrap();
        assert!(html.contains("<h2 id=\"growth\">"), "{loc}");
        assert!(
            html.contains("<tr><td>0</td><td>20</td><td>42.5</td><td>2.23</td><td>2026-05-30</td><td>2026-06-05</td></tr>"),
            "{html}"
        );
        // The harvest falls in the sixth week from day 0 (days 35 to 41), which starts on 2026-06-05.
        assert!(
            html.contains("<tr><td>2026-06-05</td><td data-fruit=\"1\">1</td></tr>"),
            "{html}"
        );
    }
}

#[test]
fn the_latest_series_of_a_row_is_the_one_forecast() {
    for loc in locations("growth_latest") {
        let mut s = Store::open(&loc).unwrap();
        let early = GrowthRecord::from_grow_dir(&season("growth-early"), meta("r", "2026-03-01")).unwrap();
        let late_dir = grow_dir(
            "growth-late",
            10,
            1,
            "7,10,10,30,5,0.4,3,0.99,12,NaN,NaN,NaN,NaN,NaN,NaN\n",
            "7,9,50,20,18,4000,x,breaker\n",
        );
        let late = GrowthRecord::from_grow_dir(&late_dir, meta("r", "2026-04-01")).unwrap();
        s.add_growth(&late).unwrap();
        s.add_growth(&early).unwrap();
        let f = s.growth_forecasts().unwrap();
        assert_eq!(f.len(), 1, "{loc}");
        assert_eq!(f[0].fruits.len(), 1, "{loc}");
        assert_eq!(f[0].fruits[0].fruit, 7, "{loc}");
        assert_eq!(
            f[0].fruits[0].plateau_date.as_deref(),
            Some("2026-04-13"),
            "{loc}"
        );
    }
}

fn refused(dir: &Path) -> String {
    match GrowthRecord::from_grow_dir(dir, meta("r", "2026-05-01")) {
        Err(e @ StoreError::Invalid { .. }) => e.to_string(),
        other => panic!("expected a refusal, got {other:?}"),
    }
}

#[test]
fn files_that_disagree_are_refused_with_what_is_wrong() {
    let e = refused(&grow_dir(
        "g-count",
        30,
        3,
        "0,1,1,NaN,NaN,NaN,NaN,NaN,NaN,NaN,NaN,NaN,NaN,NaN,NaN\n",
        "",
    ));
    assert!(
        e.contains("grow.json counts 3 fruit but growth.csv holds 1"),
        "{e}"
    );
    let e = refused(&grow_dir(
        "g-stranger",
        30,
        1,
        "0,1,1,NaN,NaN,NaN,NaN,NaN,NaN,NaN,NaN,NaN,NaN,NaN,NaN\n",
        "5,2,10,1,1,1,x,green\n",
    ));
    assert!(e.contains("fruit 5 on day 2"), "{e}");
    let e = refused(&grow_dir(
        "g-day",
        30,
        1,
        "0,1,1,NaN,NaN,NaN,NaN,NaN,NaN,NaN,NaN,NaN,NaN,NaN,NaN\n",
        "0,30,10,1,1,1,x,green\n",
    ));
    assert!(e.contains("on day 30"), "{e}");
    let e = refused(&grow_dir("g-fields", 30, 1, "0,1,1\n", ""));
    assert!(e.contains("line 2: 3 fields, the header has 15"), "{e}");
    let e = refused(&grow_dir(
        "g-number",
        30,
        1,
        "0,1,1,big,NaN,NaN,NaN,NaN,NaN,NaN,NaN,NaN,NaN,NaN,NaN\n",
        "",
    ));
    assert!(e.contains("`big` is not a number"), "{e}");
    let dir = season("g-missing");
    std::fs::remove_file(dir.join("fruit_days.csv")).unwrap();
    let e = GrowthRecord::from_grow_dir(&dir, meta("r", "2026-05-01"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("fruit_days.csv"), "{e}");
}
