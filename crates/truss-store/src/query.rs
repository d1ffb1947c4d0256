//! Reading the season: runs, per-row totals by date with the change since the row's previous date, a
//! run's trusses and its frame.

use crate::backend::Value;
use crate::{Store, StoreError, time};

/// One stored run, as `truss db runs` lists it.
#[derive(Debug, Clone, PartialEq)]
pub struct RunInfo {
    /// The run's id.
    pub id: i64,
    /// Its site.
    pub site: String,
    /// Its row.
    pub row: String,
    /// When it was recorded (store time).
    pub started_at: String,
    /// The robot, if known.
    pub robot: Option<String>,
    /// What was counted.
    pub source: String,
    /// The detector spec.
    pub detector: String,
    /// Frames read.
    pub frames: i64,
    /// Counted trusses.
    pub trusses: i64,
    /// Counted mature fruit.
    pub mature: i64,
    /// Counted immature fruit.
    pub immature: i64,
    /// The truss version that counted it.
    pub truss_version: String,
    /// The count's content hash.
    pub content_hash: String,
}

/// A change between two dates of one row.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Change {
    /// Trusses, this date less the previous.
    pub trusses: i64,
    /// Mature fruit.
    pub mature: i64,
    /// Immature fruit.
    pub immature: i64,
}

/// One row on one date: the counts of the row's last run that day.
#[derive(Debug, Clone, PartialEq)]
pub struct RowDay {
    /// The site.
    pub site: String,
    /// The row.
    pub row: String,
    /// The date, `YYYY-MM-DD` (UTC).
    pub date: String,
    /// Runs of the row that day (the figures are the last one's: a second pass sees the same fruit).
    pub runs: i64,
    /// The run whose figures these are.
    pub run_id: i64,
    /// Counted trusses.
    pub trusses: i64,
    /// Counted mature fruit.
    pub mature: i64,
    /// Counted immature fruit.
    pub immature: i64,
    /// The previous date the row was counted on, if any.
    pub previous_date: Option<String>,
    /// The change since that date.
    pub change: Option<Change>,
}

impl RowDay {
    /// The columns of [`RowDay::csv_line`], and the keys of [`RowDay::to_json`].
    pub const CSV_HEADER: &str = "site,row,date,runs,run_id,trusses,mature,immature,mature_share,previous_date,\
                                  change_trusses,change_mature,change_immature";

    /// The entry as one JSON object: `site`, `row`, `date`, `runs`, `run_id`, `trusses`, `mature`,
    /// `immature`, `mature_share` (0.001), `previous_date` and the `change_trusses`, `change_mature`,
    /// `change_immature` since it (null for a row's first date).
    #[must_use]
    pub fn to_json(&self) -> serde_json::Value {
        let c = self.change;
        serde_json::json!({
            "site": self.site,
            "row": self.row,
            "date": self.date,
            "runs": self.runs,
            "run_id": self.run_id,
            "trusses": self.trusses,
            "mature": self.mature,
            "immature": self.immature,
            "mature_share": truss_io::round_to(self.mature_share(), 3),
            "previous_date": self.previous_date,
            "change_trusses": c.map(|c| c.trusses),
            "change_mature": c.map(|c| c.mature),
            "change_immature": c.map(|c| c.immature),
        })
    }

    /// The entry as a CSV line of [`RowDay::CSV_HEADER`]'s columns (empty where there is no change).
    #[must_use]
    pub fn csv_line(&self) -> String {
        let c = self.change;
        let opt = |v: Option<i64>| v.map_or_else(String::new, |v| v.to_string());
        [
            crate::export::csv_field(&Value::from(self.site.as_str())),
            crate::export::csv_field(&Value::from(self.row.as_str())),
            self.date.clone(),
            self.runs.to_string(),
            self.run_id.to_string(),
            self.trusses.to_string(),
            self.mature.to_string(),
            self.immature.to_string(),
            format!("{:.3}", self.mature_share()),
            self.previous_date.clone().unwrap_or_default(),
            opt(c.map(|c| c.trusses)),
            opt(c.map(|c| c.mature)),
            opt(c.map(|c| c.immature)),
        ]
        .join(",")
    }

    /// Mature fruit as a share of all counted fruit (0 without fruit).
    #[must_use]
    pub fn mature_share(&self) -> f64 {
        let all = self.mature + self.immature;
        if all == 0 {
            0.0
        } else {
            #[allow(clippy::cast_precision_loss)] // fruit counts far below 2^53
            let share = self.mature as f64 / all as f64;
            share
        }
    }
}

/// One stored truss of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct StoredTruss {
    /// The truss's track id within its run.
    pub truss_id: i64,
    /// Where along the row, metres from the run's start (odometry plus camera x).
    pub position_m: f64,
    /// Height below the camera, metres.
    pub y_m: f64,
    /// Mean depth of its fruit, metres.
    pub depth_m: f64,
    /// Counted mature fruit.
    pub mature: i64,
    /// Counted immature fruit.
    pub immature: i64,
    /// Frames its track was reported in, if known.
    pub views: Option<i64>,
}

fn text(v: &Value) -> String {
    match v {
        Value::Text(s) => s.clone(),
        Value::Int(i) => i.to_string(),
        Value::Real(f) => f.to_string(),
        Value::Null => String::new(),
    }
}

fn int(v: &Value) -> i64 {
    v.as_int().unwrap_or(0)
}

fn real(v: &Value) -> f64 {
    v.as_real().unwrap_or(f64::NAN)
}

impl Store {
    /// Every run, oldest first.
    ///
    /// # Errors
    /// The engine refuses the query.
    pub fn runs(&mut self) -> Result<Vec<RunInfo>, StoreError> {
        let r = self.db.query(
            "SELECT runs.id, sites.name, rows.name, runs.started_at, runs.robot, runs.source, runs.detector, \
             runs.frames, runs.trusses, runs.mature, runs.immature, runs.truss_version, runs.content_hash \
             FROM runs JOIN rows ON rows.id = runs.row_id JOIN sites ON sites.id = rows.site_id \
             ORDER BY runs.started_at, runs.id",
            &[],
        )?;
        Ok(r.rows
            .iter()
            .map(|c| RunInfo {
                id: int(&c[0]),
                site: text(&c[1]),
                row: text(&c[2]),
                started_at: text(&c[3]),
                robot: c[4].as_text().map(str::to_owned),
                source: text(&c[5]),
                detector: text(&c[6]),
                frames: int(&c[7]),
                trusses: int(&c[8]),
                mature: int(&c[9]),
                immature: int(&c[10]),
                truss_version: text(&c[11]),
                content_hash: text(&c[12]),
            })
            .collect())
    }

    /// Per row and date (by site, row, date): the last run's counts that day and the change since the
    /// row's previous date. `since` (`YYYY-MM-DD`) keeps the dates from then on; their change is still
    /// against the date before.
    ///
    /// Steps: 1. every run with its row, in order of row and time; 2. one entry per row and date, the
    /// last run's figures; 3. each entry's change against the one before it of the same row; 4. the
    /// dates from `since`.
    ///
    /// # Errors
    /// A `since` that is not a date, or the engine refuses the query.
    pub fn row_days(&mut self, since: Option<&str>) -> Result<Vec<RowDay>, StoreError> {
        let since = since.map(time::parse_time).transpose()?;
        // 1. Every run, in order.
        let r = self.db.query(
            "SELECT sites.name, rows.name, runs.started_at, runs.id, runs.trusses, runs.mature, runs.immature \
             FROM runs JOIN rows ON rows.id = runs.row_id JOIN sites ON sites.id = rows.site_id \
             ORDER BY sites.name, rows.name, runs.started_at, runs.id",
            &[],
        )?;
        // 2. One entry per row and date.
        let mut days: Vec<RowDay> = Vec::new();
        for c in &r.rows {
            let (site, row, started) = (text(&c[0]), text(&c[1]), text(&c[2]));
            let date = time::date_of(&started).to_owned();
            let (run_id, trusses, mature, immature) = (int(&c[3]), int(&c[4]), int(&c[5]), int(&c[6]));
            if let Some(last) = days.last_mut()
                && (last.site == site && last.row == row && last.date == date)
            {
                last.runs += 1;
                (last.run_id, last.trusses, last.mature, last.immature) = (run_id, trusses, mature, immature);
                continue;
            }
            days.push(RowDay {
                site,
                row,
                date,
                runs: 1,
                run_id,
                trusses,
                mature,
                immature,
                previous_date: None,
                change: None,
            });
        }
        // 3. The change since the row's previous date.
        for i in 1..days.len() {
            let (before, after) = days.split_at_mut(i);
            let (prev, day) = (&before[i - 1], &mut after[0]);
            if prev.site == day.site && prev.row == day.row {
                day.previous_date = Some(prev.date.clone());
                day.change = Some(Change {
                    trusses: day.trusses - prev.trusses,
                    mature: day.mature - prev.mature,
                    immature: day.immature - prev.immature,
                });
            }
        }
        // 4. From `since` on.
        if let Some(since) = since {
            let from = time::date_of(&since).to_owned();
            days.retain(|d| d.date >= from);
        }
        Ok(days)
    }

    /// A run's trusses, along the row.
    ///
    /// # Errors
    /// The engine refuses the query.
    pub fn trusses(&mut self, run_id: i64) -> Result<Vec<StoredTruss>, StoreError> {
        let r = self.db.query(
            "SELECT truss_id, position_m, y_m, depth_m, mature, immature, views FROM trusses \
             WHERE run_id = ? ORDER BY position_m, truss_id",
            &[Value::Int(run_id)],
        )?;
        Ok(r.rows
            .iter()
            .map(|c| StoredTruss {
                truss_id: int(&c[0]),
                position_m: real(&c[1]),
                y_m: real(&c[2]),
                depth_m: real(&c[3]),
                mature: int(&c[4]),
                immature: int(&c[5]),
                views: c[6].as_int(),
            })
            .collect())
    }

    /// A run's frame: its caption and the PNG as base64, if it has one.
    ///
    /// # Errors
    /// The engine refuses the query.
    pub fn frame(&mut self, run_id: i64) -> Result<Option<(String, String)>, StoreError> {
        let r = self.db.query(
            "SELECT caption, png_base64 FROM frames WHERE run_id = ?",
            &[Value::Int(run_id)],
        )?;
        Ok(r.rows.first().map(|c| (text(&c[0]), text(&c[1]))))
    }
}
