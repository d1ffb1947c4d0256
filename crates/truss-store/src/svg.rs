//! Charts for the report, written as inline SVG: no script, no fonts, no network.

use std::fmt::Write as _;

/// Colours of the series, in order (Okabe–Ito: told apart with every common colour blindness).
const PALETTE: [&str; 8] = [
    "#0072b2", "#e69f00", "#009e73", "#d55e00", "#cc79a7", "#56b4e9", "#f0e442", "#000000",
];

/// The chart's size in SVG units; it scales to the page's width (phones included) through `viewBox`.
const WIDTH: f64 = 480.0;
const HEIGHT: f64 = 270.0;
/// Room for the axes' labels: left, right, top, bottom.
const MARGIN: (f64, f64, f64, f64) = (64.0, 16.0, 12.0, 64.0);
/// Most date labels drawn under the x axis before only every n-th is.
const MAX_X_LABELS: usize = 8;

/// Text with `&`, `<`, `>` and quotes escaped for HTML and SVG.
pub(crate) fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// One line of a chart: its name and a value per date (`None` where the series has none).
pub(crate) struct Series {
    /// The legend's text.
    pub name: String,
    /// One value per date of the chart.
    pub values: Vec<Option<f64>>,
}

/// A step for the y axis near a quarter of `max`: 1, 2 or 5 times a power of ten.
fn nice_step(max: f64) -> f64 {
    let raw = (max / 4.0).max(1e-9);
    let p = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * p)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * p)
}

/// A line chart of `series` over `dates` (evenly spaced), y from 0; `percent` labels the y axis in %
/// of 1. Each point is a `<circle>` with `data-series`, `data-date` and `data-value`.
pub(crate) fn line_chart(
    id: &str,
    title: &str,
    dates: &[String],
    series: &[Series],
    percent: bool,
) -> String {
    let (ml, mr, mt, mb) = MARGIN;
    let (pw, ph) = (WIDTH - ml - mr, HEIGHT - mt - mb);
    let top = series
        .iter()
        .flat_map(|s| s.values.iter().flatten().copied())
        .fold(0.0, f64::max);
    let (step, y_max) = if percent {
        (0.25, 1.0)
    } else {
        let step = nice_step(top.max(1.0));
        (step, (top / step).ceil().max(1.0) * step)
    };
    let x = |i: usize| {
        if dates.len() <= 1 {
            ml + pw / 2.0
        } else {
            #[allow(clippy::cast_precision_loss)] // a season has far fewer than 2^53 dates
            let t = i as f64 / (dates.len() - 1) as f64;
            ml + t * pw
        }
    };
    let y = |v: f64| mt + ph * (1.0 - v / y_max);
    let mut s = String::new();
    let _ = write!(
        s,
        "<svg id=\"{id}\" class=\"chart\" viewBox=\"0 0 {WIDTH} {HEIGHT}\" role=\"img\" aria-label=\"{}\">",
        esc(title)
    );
    // Axes and the y grid.
    let mut v = 0.0;
    while v <= y_max + step * 1e-6 {
        let label = if percent {
            format!("{:.0}%", v * 100.0)
        } else {
            format!("{v}")
        };
        let _ = write!(
            s,
            "<line x1=\"{ml}\" x2=\"{}\" y1=\"{yy:.1}\" y2=\"{yy:.1}\" stroke=\"#ddd\"/>\
             <text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\" font-size=\"13\">{label}</text>",
            ml + pw,
            ml - 6.0,
            y(v) + 4.0,
            yy = y(v)
        );
        v += step;
    }
    let every = dates.len().div_ceil(MAX_X_LABELS).max(1);
    for (i, d) in dates.iter().enumerate().filter(|(i, _)| i % every == 0) {
        let _ = write!(
            s,
            "<text x=\"{:.1}\" y=\"{:.1}\" font-size=\"13\" text-anchor=\"end\" transform=\"rotate(-35 {:.1} {:.1})\">{}</text>",
            x(i),
            mt + ph + 16.0,
            x(i),
            mt + ph + 16.0,
            esc(d)
        );
    }
    // The lines, their points and the legend.
    for (k, ser) in series.iter().enumerate() {
        let colour = PALETTE[k % PALETTE.len()];
        let points: Vec<String> = ser
            .values
            .iter()
            .enumerate()
            .filter_map(|(i, v)| v.map(|v| format!("{:.1},{:.1}", x(i), y(v))))
            .collect();
        if points.len() > 1 {
            let _ = write!(
                s,
                "<polyline fill=\"none\" stroke=\"{colour}\" stroke-width=\"2\" points=\"{}\"/>",
                points.join(" ")
            );
        }
        for (i, v) in ser.values.iter().enumerate() {
            if let Some(v) = v {
                let _ = write!(
                    s,
                    "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"4\" fill=\"{colour}\" data-series=\"{}\" data-date=\"{}\" data-value=\"{v}\"/>",
                    x(i),
                    y(*v),
                    esc(&ser.name),
                    esc(&dates[i])
                );
            }
        }
    }
    s.push_str("</svg>");
    let mut legend = String::from("<p class=\"legend\">");
    for (k, ser) in series.iter().enumerate() {
        let _ = write!(
            legend,
            "<span><i style=\"background:{}\"></i>{}</span> ",
            PALETTE[k % PALETTE.len()],
            esc(&ser.name)
        );
    }
    legend.push_str("</p>");
    format!(
        "<figure><figcaption>{}</figcaption>{s}{legend}</figure>",
        esc(title)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_are_one_two_five_times_a_power_of_ten() {
        assert!((nice_step(40.0) - 10.0).abs() < 1e-9);
        assert!((nice_step(7.0) - 2.0).abs() < 1e-9);
        assert!((nice_step(130.0) - 50.0).abs() < 1e-9);
    }

    #[test]
    fn every_value_is_a_point_and_text_is_escaped() {
        let dates = vec!["2026-05-01".to_owned(), "2026-05-08".to_owned()];
        let series = [Series {
            name: "row <1>".into(),
            values: vec![Some(3.0), None],
        }];
        let svg = line_chart("c", "t & u", &dates, &series, false);
        assert_eq!(svg.matches("<circle").count(), 1);
        assert!(
            svg.contains("data-value=\"3\"") && svg.contains("row &lt;1&gt;") && svg.contains("t &amp; u")
        );
    }
}
