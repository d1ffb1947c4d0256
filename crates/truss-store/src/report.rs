//! `truss report`: the season in one self-contained HTML file a phone can show — totals per row and
//! date, the mature share over the season, each row's latest run (its annotated frame and per-truss
//! table), and the growth section once growth results are in the store. No script, no fonts, no network:
//! the charts are inline SVG and the frames are PNGs inside the file.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use crate::svg::{Series, esc, line_chart};
use crate::{RowDay, SeriesForecast, Store, StoreError};

/// The table of the growth pipeline's curves (`truss grow`); the report's growth section appears when it
/// holds rows.
pub const GROWTH_TABLE: &str = "growth";

const STYLE: &str = "body{font-family:system-ui,-apple-system,'Segoe UI',Roboto,sans-serif;margin:0 auto;\
max-width:960px;padding:12px;color:#222;line-height:1.4}h1{font-size:1.5em}h2{font-size:1.2em;margin-top:1.6em}\
.scroll{overflow-x:auto}table{border-collapse:collapse;font-size:14px;width:100%}th,td{padding:4px 8px;\
border-bottom:1px solid #ddd;text-align:right;white-space:nowrap}th:first-child,td:first-child{text-align:left}\
.chart{width:100%;height:auto}figure{margin:0 0 1em}figcaption{font-weight:600}.legend span{margin-right:1em}\
.legend i{display:inline-block;width:12px;height:12px;margin-right:4px;vertical-align:middle}\
img{max-width:100%;height:auto}.up{color:#00794f}.down{color:#b3261e}.note{color:#555;font-size:14px;overflow-wrap:anywhere}";

fn signed(v: Option<i64>) -> String {
    match v {
        None => "–".to_owned(),
        Some(v) if v > 0 => format!("<span class=\"up\">+{v}</span>"),
        Some(v) if v < 0 => format!("<span class=\"down\">{v}</span>"),
        Some(_) => "0".to_owned(),
    }
}

/// How a row is named on the page: its name, with the site when the store holds more than one.
fn row_label(day: &RowDay, many_sites: bool) -> String {
    if many_sites {
        format!("{} / {}", day.site, day.row)
    } else {
        day.row.clone()
    }
}

/// Fruit whose fitted size curves one chart draws (more would not read on a phone).
const MAX_CURVES: usize = 8;

/// Days a chart runs past the series' last day, so that the forecast part of each curve shows.
const FORECAST_DAYS: i64 = 14;

/// Days in a harvest-forecast bucket.
const DAYS_PER_WEEK: f64 = 7.0;

fn cell(v: Option<f64>, decimals: usize) -> String {
    v.map_or_else(|| "–".to_owned(), |v| format!("{v:.decimals$}"))
}

/// One row's latest growth series: its fitted size curves, each fruit's forecast, and the fruit
/// reaching the harvest stage per week.
fn growth_section(g: &SeriesForecast, many_sites: bool) -> String {
    let name = if many_sites {
        format!("{} / {}", g.site, g.row)
    } else {
        g.row.clone()
    };
    let fitted: Vec<_> = g
        .fruits
        .iter()
        .filter(|f| f.a_mm.is_some() && f.x0_day.is_some() && f.d_per_day.is_some())
        .collect();
    let mut out = String::new();
    let _ = write!(
        out,
        "<section class=\"growth\" data-row=\"{}\"><h3>{}</h3><p class=\"note\">{}-day series from {} ({} clouds): \
         {} fruit, {} with a fitted curve.</p>",
        esc(&g.row),
        esc(&name),
        g.days,
        crate::date_of(&g.started_at),
        esc(&g.cloud),
        g.fruits.len(),
        fitted.len()
    );
    // 1. The fitted size curves over the series and a little past it (eq. 5).
    let last_day = g.days - 1 + FORECAST_DAYS;
    let start = crate::unix_seconds(&g.started_at).unwrap_or_default();
    let dates: Vec<String> = (0..=last_day)
        .map(|d| crate::date_of(&crate::format_unix(start + d * 86_400)).to_owned())
        .collect();
    #[allow(clippy::cast_precision_loss)] // days of a season
    let series: Vec<Series> = fitted
        .iter()
        .take(MAX_CURVES)
        .map(|f| {
            let (a, x0, d) = (
                f.a_mm.unwrap_or(0.0),
                f.x0_day.unwrap_or(0.0),
                f.d_per_day.unwrap_or(0.0),
            );
            Series {
                name: format!("fruit {}", f.fruit),
                values: (0..=last_day)
                    .map(|t| Some(a / (1.0 + (-d * (t as f64 - x0)).exp())))
                    .collect(),
            }
        })
        .collect();
    if !series.is_empty() {
        out.push_str(&line_chart(
            &format!("growth-{}", esc(&g.row)),
            &format!("Fitted transverse diameter (mm), {name}"),
            &dates,
            &series,
            false,
        ));
    }
    // 2. Each fruit's forecast.
    out.push_str(
        "<div class=\"scroll\"><table class=\"forecast\"><thead><tr><th>fruit</th><th>days seen</th>\
         <th>final diameter (mm)</th><th>fastest growth (mm/day)</th><th>size plateau</th><th>harvest</th></tr></thead><tbody>",
    );
    for f in &g.fruits {
        let _ = write!(
            out,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            f.fruit,
            f.days_seen,
            cell(f.a_mm, 1),
            cell(f.g_max_mm_per_day, 2),
            f.plateau_date.as_deref().unwrap_or("–"),
            f.harvest_date.as_deref().unwrap_or("–")
        );
    }
    out.push_str("</tbody></table></div>");
    // 3. Fruit reaching the harvest stage, per week from day 0.
    let mut weeks: BTreeMap<i64, usize> = BTreeMap::new();
    for f in &g.fruits {
        if let Some(d) = f.harvest_date.as_deref().and_then(crate::unix_seconds) {
            #[allow(clippy::cast_possible_truncation, clippy::cast_precision_loss)] // days of a season
            let week = ((d - start) as f64 / 86_400.0 / DAYS_PER_WEEK).floor() as i64;
            *weeks.entry(week).or_default() += 1;
        }
    }
    if !weeks.is_empty() {
        out.push_str(
            "<div class=\"scroll\"><table class=\"harvest\"><thead><tr><th>week from</th><th>fruit reaching harvest</th>\
             </tr></thead><tbody>",
        );
        for (week, n) in weeks {
            let from = crate::date_of(&crate::format_unix(start + week * 7 * 86_400)).to_owned();
            let _ = write!(out, "<tr><td>{from}</td><td data-fruit=\"{n}\">{n}</td></tr>");
        }
        out.push_str("</tbody></table></div>");
    }
    out.push_str("</section>");
    out
}

/// The report of everything in `store`, as one HTML document; `generated` is the time it names.
///
/// Steps: 1. per row and date; 2. the totals table; 3. the charts over the season; 4. each row's latest
/// run; 5. growth, when there is any.
///
/// # Errors
/// The engine refuses a query.
pub fn html(store: &mut Store, generated: &str) -> Result<String, StoreError> {
    // 1. Per row and date.
    let days = store.row_days(None)?;
    let runs = store.runs()?;
    let many_sites = days.iter().any(|d| d.site != days[0].site);
    let mut out = String::new();
    let _ = write!(
        out,
        "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\
         <title>truss: the season's record</title><style>{STYLE}</style></head><body>\
         <h1>The season's record</h1><p class=\"note\">{} runs of {} rows in <code>{}</code>; generated {}.</p>",
        runs.len(),
        days.iter()
            .map(|d| (&d.site, &d.row))
            .collect::<std::collections::BTreeSet<_>>()
            .len(),
        esc(store.location()),
        esc(generated)
    );
    let has_growth = store.count_rows(GROWTH_TABLE)? > 0;
    if days.is_empty() && !has_growth {
        out.push_str(
            "<p id=\"empty\">The store holds no runs yet: <code>truss count RUN --out DIR --db truss.db --row R</code> \
             or <code>truss db add COUNT_DIR</code> adds one.</p></body></html>\n",
        );
        return Ok(out);
    }
    if !days.is_empty() {
        counts(store, &days, &runs, many_sites, &mut out)?;
    }
    // 5. Growth and harvest forecasts, once the growth pipeline writes its table.
    if has_growth {
        out.push_str("<h2 id=\"growth\">Growth and harvest forecast</h2>");
        for series in store.growth_forecasts()? {
            out.push_str(&growth_section(&series, many_sites));
        }
    }
    out.push_str("</body></html>\n");
    Ok(out)
}

/// Steps 2–4 of [`html`]: the totals table, the charts over the season, each row's latest run.
fn counts(
    store: &mut Store,
    days: &[RowDay],
    runs: &[crate::RunInfo],
    many_sites: bool,
    out: &mut String,
) -> Result<(), StoreError> {
    // 2. Totals per row and date.
    out.push_str(
        "<h2>Totals per row and date</h2><div class=\"scroll\"><table id=\"totals\"><thead><tr><th>row</th>\
         <th>date</th><th>runs</th><th>trusses</th><th>mature</th><th>immature</th><th>mature share</th>\
         <th>Δ trusses</th><th>Δ mature</th><th>Δ immature</th></tr></thead><tbody>",
    );
    for d in days {
        let _ = write!(
            out,
            "<tr data-row=\"{}\" data-date=\"{}\"><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td>\
             <td>{:.0}%</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            esc(&d.row),
            esc(&d.date),
            esc(&row_label(d, many_sites)),
            esc(&d.date),
            d.runs,
            d.trusses,
            d.mature,
            d.immature,
            d.mature_share() * 100.0,
            signed(d.change.map(|c| c.trusses)),
            signed(d.change.map(|c| c.mature)),
            signed(d.change.map(|c| c.immature)),
        );
    }
    out.push_str("</tbody></table></div>");
    // 3. The season, one line per row.
    let dates: Vec<String> = days
        .iter()
        .map(|d| d.date.clone())
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    let mut by_row: BTreeMap<String, Vec<&RowDay>> = BTreeMap::new();
    for d in days {
        by_row.entry(row_label(d, many_sites)).or_default().push(d);
    }
    let series = |f: &dyn Fn(&RowDay) -> f64| -> Vec<Series> {
        by_row
            .iter()
            .map(|(name, ds)| Series {
                name: name.clone(),
                values: dates
                    .iter()
                    .map(|date| ds.iter().find(|d| &d.date == date).map(|d| f(d)))
                    .collect(),
            })
            .collect()
    };
    #[allow(clippy::cast_precision_loss)] // counts far below 2^53
    let (trusses, mature) = (series(&|d| d.trusses as f64), series(&|d| d.mature as f64));
    out.push_str("<h2>Over the season</h2>");
    out.push_str(&line_chart(
        "chart-trusses",
        "Trusses per row",
        &dates,
        &trusses,
        false,
    ));
    out.push_str(&line_chart(
        "chart-mature",
        "Mature fruit per row",
        &dates,
        &mature,
        false,
    ));
    out.push_str(&line_chart(
        "chart-share",
        "Mature share of counted fruit",
        &dates,
        &series(&RowDay::mature_share),
        true,
    ));
    // 4. Each row's latest run.
    out.push_str("<h2>Latest run per row</h2>");
    for (k, (name, ds)) in by_row.iter().enumerate() {
        let Some(last) = ds.last() else { continue };
        let Some(run) = runs.iter().find(|r| r.id == last.run_id) else {
            continue;
        };
        let _ = write!(
            out,
            "<section class=\"latest\" id=\"latest-{k}\" data-row=\"{}\" data-run=\"{}\"><h3>{} — {}</h3>\
             <p class=\"note\">run {} of <code>{}</code>{}, detector <code>{}</code>, {} frames, truss {}.</p>",
            esc(&last.row),
            run.id,
            esc(name),
            esc(&run.started_at),
            run.id,
            esc(&run.source),
            run.robot
                .as_deref()
                .map_or_else(String::new, |r| format!(" by {}", esc(r))),
            esc(&run.detector),
            run.frames,
            esc(&run.truss_version),
        );
        if let Some((caption, png)) = store.frame(run.id)? {
            let _ = write!(
                out,
                "<figure><img alt=\"annotated frame of run {}\" src=\"data:image/png;base64,{png}\">\
                 <figcaption class=\"note\">{}</figcaption></figure>",
                run.id,
                esc(&caption)
            );
        }
        out.push_str(
            "<div class=\"scroll\"><table class=\"trusses\"><thead><tr><th>truss</th><th>along the row (m)</th>\
             <th>height (m)</th><th>depth (m)</th><th>mature</th><th>immature</th><th>views</th></tr></thead><tbody>",
        );
        for t in store.trusses(run.id)? {
            let _ = write!(
                out,
                "<tr><td>{}</td><td>{:.2}</td><td>{:.2}</td><td>{:.3}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                t.truss_id,
                t.position_m,
                t.y_m,
                t.depth_m,
                t.mature,
                t.immature,
                t.views.map_or_else(|| "–".to_owned(), |v| v.to_string())
            );
        }
        out.push_str("</tbody></table></div></section>");
    }
    Ok(())
}
