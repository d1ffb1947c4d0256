//! Growth results: a `truss grow --out DIR` folder (grow.json, growth.csv, fruit_days.csv) read into a
//! [`GrowthRecord`] and written in one transaction that first removes any series of the same content
//! hash; and the per-row forecasts the report shows.

use std::path::Path;

use truss_io::{IoError, Table};

use crate::backend::Value;
use crate::ingest::{Added, RunMeta, content_hash};
use crate::{Store, StoreError, time};

/// `truss grow`'s summary of a series.
pub const GROW_SUMMARY_FILE: &str = "grow.json";
/// `truss grow`'s per-fruit curves.
pub const GROWTH_FILE: &str = "growth.csv";
/// `truss grow`'s per-fruit, per-day measurements.
pub const FRUIT_DAYS_FILE: &str = "fruit_days.csv";

/// One fruit's fitted curves (growth.csv); `None` where `truss grow` wrote NaN (too few days to fit).
#[derive(Debug, Clone, PartialEq)]
pub struct FruitCurve {
    /// The fruit's id within the series.
    pub fruit: i64,
    /// Days the fruit was seen on.
    pub days_seen: i64,
    /// Eq. 5's plateau A: the final transverse diameter, mm.
    pub a_mm: Option<f64>,
    /// Eq. 5's inflection day x0 (days after day 0).
    pub x0_day: Option<f64>,
    /// Eq. 5's rate d, per day.
    pub d_per_day: Option<f64>,
    /// The fastest growth, A·d/4 at x0, mm per day.
    pub g_max_mm_per_day: Option<f64>,
    /// The size fit's coefficient of determination.
    pub r2: Option<f64>,
    /// The day the size curve reaches 95 % of A.
    pub plateau_day: Option<f64>,
    /// The day the ripeness curve reaches the harvest stage.
    pub harvest_day: Option<f64>,
}

/// One fruit measured on one day (fruit_days.csv).
#[derive(Debug, Clone, PartialEq)]
pub struct FruitDay {
    /// The fruit's id within the series.
    pub fruit: i64,
    /// Days after day 0.
    pub day: i64,
    /// Transverse diameter, mm.
    pub transverse_mm: f64,
    /// Vertical diameter (along the fruit's axis), mm.
    pub vertical_mm: f64,
    /// Volume of the fitted ellipsoid, mm³.
    pub volume_mm3: f64,
    /// Ripening stage name (green … red).
    pub stage: String,
}

/// One growth series as the store keeps it.
#[derive(Debug, Clone, PartialEq)]
pub struct GrowthRecord {
    /// The row it belongs to; `started_at` is day 0's time.
    pub meta: RunMeta,
    /// grow.json as written.
    pub summary: serde_json::Value,
    /// The series folder `truss grow` read (grow.json's `series`).
    pub source: String,
    /// Which cloud of each day was read (grow.json's `cloud`).
    pub cloud: String,
    /// Days in the series.
    pub days: i64,
    /// growth.csv.
    pub curves: Vec<FruitCurve>,
    /// fruit_days.csv.
    pub fruit_days: Vec<FruitDay>,
    /// [`content_hash`] of the three files.
    pub content_hash: String,
}

fn read_text(path: &Path) -> Result<String, StoreError> {
    std::fs::read_to_string(path).map_err(|e| truss_io::IoError::os(path, e).into())
}

/// A malformed table as the store's refusal of the folder (a file it cannot read stays an I/O error).
fn refused(e: IoError) -> StoreError {
    match e {
        IoError::Malformed { path, line, message } => {
            StoreError::invalid(path.display(), format!("line {line}: {message}"))
        }
        other => other.into(),
    }
}

fn read_curves(path: &Path, text: &str) -> Result<Vec<FruitCurve>, IoError> {
    let t = Table::parse(path, text)?;
    (0..t.len())
        .map(|r| {
            Ok(FruitCurve {
                fruit: t.integer(r, "fruit")?,
                days_seen: t.integer(r, "days_seen")?,
                a_mm: t.optional(r, "a_mm")?,
                x0_day: t.optional(r, "x0_day")?,
                d_per_day: t.optional(r, "d_per_day")?,
                g_max_mm_per_day: t.optional(r, "g_max_mm_per_day")?,
                r2: t.optional(r, "r2")?,
                plateau_day: t.optional(r, "plateau95_day")?,
                harvest_day: t.optional(r, "harvest_day")?,
            })
        })
        .collect()
}

fn read_fruit_days(path: &Path, text: &str) -> Result<Vec<FruitDay>, IoError> {
    let t = Table::parse(path, text)?;
    (0..t.len())
        .map(|r| {
            Ok(FruitDay {
                fruit: t.integer(r, "fruit")?,
                day: t.integer(r, "day")?,
                transverse_mm: t.required(r, "transverse_mm")?,
                vertical_mm: t.required(r, "vertical_mm")?,
                volume_mm3: t.required(r, "volume_mm3")?,
                stage: t.text(r, "stage")?.to_owned(),
            })
        })
        .collect()
}

impl GrowthRecord {
    /// Reads a `truss grow --out DIR` folder: grow.json, growth.csv and fruit_days.csv (columns found by
    /// name, so added columns do no harm). The hash covers the three files.
    ///
    /// # Errors
    /// A missing or malformed file, or a summary whose counts disagree with the tables.
    pub fn from_grow_dir(dir: &Path, meta: RunMeta) -> Result<Self, StoreError> {
        let [summary_path, growth_path, days_path] =
            [GROW_SUMMARY_FILE, GROWTH_FILE, FRUIT_DAYS_FILE].map(|f| dir.join(f));
        let summary_text = read_text(&summary_path)?;
        let summary: serde_json::Value = serde_json::from_str(&summary_text)
            .map_err(|e| StoreError::invalid(summary_path.display(), e))?;
        let growth_text = read_text(&growth_path)?;
        let days_text = read_text(&days_path)?;
        let field = |name: &str| {
            summary
                .get(name)
                .cloned()
                .ok_or_else(|| StoreError::invalid(summary_path.display(), format!("no `{name}`")))
        };
        let days = field("days")?
            .as_i64()
            .ok_or_else(|| StoreError::invalid(summary_path.display(), "`days` is not a whole number"))?;
        let text_of = |v: serde_json::Value| v.as_str().map(str::to_owned).unwrap_or_default();
        let record = Self {
            meta,
            source: text_of(field("series")?),
            cloud: text_of(field("cloud")?),
            days,
            curves: read_curves(&growth_path, &growth_text).map_err(refused)?,
            fruit_days: read_fruit_days(&days_path, &days_text).map_err(refused)?,
            content_hash: content_hash(&[
                (GROW_SUMMARY_FILE, summary_text.as_bytes()),
                (GROWTH_FILE, growth_text.as_bytes()),
                (FRUIT_DAYS_FILE, days_text.as_bytes()),
            ]),
            summary,
        };
        record
            .validate()
            .map_err(|m| StoreError::invalid(dir.display(), m))?;
        Ok(record)
    }

    /// Checks that grow.json's fruit count is growth.csv's, that every measurement names a fruit of
    /// growth.csv on a day of the series, and that the metadata is usable.
    ///
    /// # Errors
    /// The first disagreement found.
    pub fn validate(&self) -> Result<(), String> {
        match self.summary.get("fruits").and_then(serde_json::Value::as_u64) {
            Some(n) if n == self.curves.len() as u64 => {}
            Some(n) => {
                return Err(format!(
                    "grow.json counts {n} fruit but growth.csv holds {}",
                    self.curves.len()
                ));
            }
            None => return Err("grow.json has no `fruits` count".to_owned()),
        }
        let known: std::collections::BTreeSet<i64> = self.curves.iter().map(|c| c.fruit).collect();
        if let Some(d) = self
            .fruit_days
            .iter()
            .find(|d| !known.contains(&d.fruit) || d.day < 0 || d.day >= self.days)
        {
            return Err(format!(
                "fruit_days.csv has fruit {} on day {}, not a fruit of growth.csv on a day of the {}-day series",
                d.fruit, d.day, self.days
            ));
        }
        if self.meta.row.trim().is_empty() || self.meta.site.trim().is_empty() {
            return Err("a series needs a site and a row name".to_owned());
        }
        time::parse_time(&self.meta.started_at).map_err(|e| e.to_string())?;
        Ok(())
    }
}

fn real(v: Option<f64>) -> Value {
    v.map_or(Value::Null, Value::Real)
}

/// A fruit's forecast as the report shows it: its curve with days turned into dates.
#[derive(Debug, Clone, PartialEq)]
pub struct FruitForecast {
    /// The fruit's id within its series.
    pub fruit: i64,
    /// Days it was seen on.
    pub days_seen: i64,
    /// Final transverse diameter, mm.
    pub a_mm: Option<f64>,
    /// Fastest growth, mm per day.
    pub g_max_mm_per_day: Option<f64>,
    /// Eq. 5's inflection day and rate, for drawing the curve.
    pub x0_day: Option<f64>,
    /// Eq. 5's rate, per day.
    pub d_per_day: Option<f64>,
    /// When the size plateau (95 % of A) is reached, a date (`YYYY-MM-DD`).
    pub plateau_date: Option<String>,
    /// When the harvest stage is reached, a date.
    pub harvest_date: Option<String>,
}

/// A row's latest growth series, with each fruit's forecast.
#[derive(Debug, Clone, PartialEq)]
pub struct SeriesForecast {
    /// Site name.
    pub site: String,
    /// Row name.
    pub row: String,
    /// Day 0's time.
    pub started_at: String,
    /// Days in the series.
    pub days: i64,
    /// Which cloud was read.
    pub cloud: String,
    /// One entry per fruit, by fruit id.
    pub fruits: Vec<FruitForecast>,
}

/// `day` days after `start` (a store time) as a date; `None` for a day beyond any calendar.
fn date_after(start: &str, day: f64) -> Option<String> {
    const SECONDS_PER_DAY: f64 = 86_400.0;
    let start_s = time::unix_seconds(start)?;
    #[allow(clippy::cast_possible_truncation)] // bounded just below
    let offset = (day * SECONDS_PER_DAY).round() as i64;
    (day.abs() < 1e6).then(|| time::date_of(&time::format_unix(start_s + offset)).to_owned())
}

impl Store {
    /// Writes `series` in one transaction, replacing a series of the same content hash.
    ///
    /// # Errors
    /// Files that disagree, or a statement the engine refuses; nothing of the series is stored then.
    pub fn add_growth(&mut self, series: &GrowthRecord) -> Result<Added, StoreError> {
        series
            .validate()
            .map_err(|m| StoreError::invalid(format!("growth series {}", series.source), m))?;
        self.transaction(|store| store.write_growth(series))
    }

    fn write_growth(&mut self, g: &GrowthRecord) -> Result<Added, StoreError> {
        // 1. An earlier series of the same hash goes, children first.
        let old = self.query_ints(
            "SELECT id FROM grow_series WHERE content_hash = ?",
            &[Value::from(g.content_hash.as_str())],
        )?;
        for id in &old {
            for table in ["fruit_days", "growth"] {
                self.db.execute(
                    &format!("DELETE FROM {table} WHERE series_id = ?"),
                    &[Value::Int(*id)],
                )?;
            }
            self.db
                .execute("DELETE FROM grow_series WHERE id = ?", &[Value::Int(*id)])?;
        }
        // 2. The row, created when new.
        let row = self.row_id(&g.meta.site, &g.meta.row)?;
        // 3. The series.
        let summary = serde_json::to_string(&g.summary).map_err(|e| StoreError::invalid("grow.json", e))?;
        let ids = self.query_ints(
            "INSERT INTO grow_series (row_id, content_hash, source, started_at, cloud, days, fruits, summary, \
             truss_version, ingested_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?) RETURNING id",
            &[
                Value::Int(row),
                Value::from(g.content_hash.as_str()),
                Value::from(g.source.as_str()),
                Value::Text(time::parse_time(&g.meta.started_at)?),
                Value::from(g.cloud.as_str()),
                Value::Int(g.days),
                Value::Int(i64::try_from(g.curves.len()).unwrap_or(i64::MAX)),
                Value::Text(summary),
                Value::from(env!("CARGO_PKG_VERSION")),
                Value::Text(time::now()),
            ],
        )?;
        let Some(&series_id) = ids.first() else {
            return Err(StoreError::db(
                &self.location,
                "INSERT ... RETURNING id gave no id",
            ));
        };
        // 4. Its curves and measurements.
        for c in &g.curves {
            self.db.execute(
                "INSERT INTO growth (series_id, fruit, days_seen, a_mm, x0_day, d_per_day, g_max_mm_per_day, r2, \
                 plateau_day, harvest_day) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                &[
                    Value::Int(series_id),
                    Value::Int(c.fruit),
                    Value::Int(c.days_seen),
                    real(c.a_mm),
                    real(c.x0_day),
                    real(c.d_per_day),
                    real(c.g_max_mm_per_day),
                    real(c.r2),
                    real(c.plateau_day),
                    real(c.harvest_day),
                ],
            )?;
        }
        for d in &g.fruit_days {
            self.db.execute(
                "INSERT INTO fruit_days (series_id, fruit, day, transverse_mm, vertical_mm, volume_mm3, stage) \
                 VALUES (?, ?, ?, ?, ?, ?, ?)",
                &[
                    Value::Int(series_id),
                    Value::Int(d.fruit),
                    Value::Int(d.day),
                    Value::Real(d.transverse_mm),
                    Value::Real(d.vertical_mm),
                    Value::Real(d.volume_mm3),
                    Value::from(d.stage.as_str()),
                ],
            )?;
        }
        Ok(Added {
            run_id: series_id,
            replaced: !old.is_empty(),
        })
    }

    /// Each row's latest growth series (by day 0), with its fruit's forecasts; rows in name order.
    ///
    /// # Errors
    /// The engine refuses a query.
    pub fn growth_forecasts(&mut self) -> Result<Vec<SeriesForecast>, StoreError> {
        let series = self.db.query(
            "SELECT s.id, sites.name, rows.name, s.started_at, s.days, s.cloud FROM grow_series s \
             JOIN rows ON rows.id = s.row_id JOIN sites ON sites.id = rows.site_id \
             WHERE s.id = (SELECT s2.id FROM grow_series s2 WHERE s2.row_id = s.row_id \
                           ORDER BY s2.started_at DESC, s2.id DESC LIMIT 1) \
             ORDER BY sites.name, rows.name",
            &[],
        )?;
        let mut out = Vec::with_capacity(series.rows.len());
        for r in &series.rows {
            let text = |i: usize| r[i].as_text().unwrap_or_default().to_owned();
            let id = r[0].as_int().unwrap_or_default();
            let started_at = text(3);
            let fruits = self.db.query(
                "SELECT fruit, days_seen, a_mm, g_max_mm_per_day, x0_day, d_per_day, plateau_day, harvest_day \
                 FROM growth WHERE series_id = ? ORDER BY fruit",
                &[Value::Int(id)],
            )?;
            let fruits = fruits
                .rows
                .iter()
                .map(|f| FruitForecast {
                    fruit: f[0].as_int().unwrap_or_default(),
                    days_seen: f[1].as_int().unwrap_or_default(),
                    a_mm: f[2].as_real(),
                    g_max_mm_per_day: f[3].as_real(),
                    x0_day: f[4].as_real(),
                    d_per_day: f[5].as_real(),
                    plateau_date: f[6].as_real().and_then(|d| date_after(&started_at, d)),
                    harvest_date: f[7].as_real().and_then(|d| date_after(&started_at, d)),
                })
                .collect();
            out.push(SeriesForecast {
                site: text(1),
                row: text(2),
                days: r[4].as_int().unwrap_or_default(),
                cloud: text(5),
                started_at,
                fruits,
            });
        }
        Ok(out)
    }
}
