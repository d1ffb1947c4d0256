//! What a recording holds (`truss info`): per topic its type, message count, time span and rate; and a
//! recording written out as a run directory (`truss import`).

use std::path::Path;

use truss_io::{FrameSource, RunWriter};

use crate::{Recording, RecordingSource, RosError, SourceStats};

/// One topic's messages.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TopicSurvey {
    /// Topic name.
    pub topic: String,
    /// Message type.
    pub msgtype: String,
    /// Messages on the topic.
    pub count: u64,
    /// First log time, seconds since the epoch.
    pub first_s: Option<f64>,
    /// Last log time, seconds since the epoch.
    pub last_s: Option<f64>,
    /// Messages per second over the topic's span (`(count − 1) / span`).
    pub rate_hz: Option<f64>,
    /// Whether truss can decode it (its definition is known).
    pub decodable: bool,
}

/// The whole recording.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Survey {
    /// Container.
    pub format: String,
    /// Topics in the container's order.
    pub topics: Vec<TopicSurvey>,
    /// Messages in all.
    pub messages: u64,
    /// From the first to the last message, seconds.
    pub duration_s: f64,
}

impl Survey {
    /// Its topics as a Markdown table (topic, type, messages, rate, decodable), as `truss info` prints.
    #[must_use]
    pub fn topic_table(&self) -> String {
        let mut out =
            String::from("| topic | type | messages | rate (Hz) | decodable |\n|---|---|---:|---:|---|\n");
        for t in &self.topics {
            let rate = t.rate_hz.map_or_else(|| "-".to_owned(), |r| format!("{r:.2}"));
            let decodable = if t.decodable { "yes" } else { "no" };
            out += &format!(
                "| {} | {} | {} | {rate} | {decodable} |\n",
                t.topic, t.msgtype, t.count
            );
        }
        out
    }
}

/// Reads every message once (without decoding) for counts, spans and rates; `progress(read, total)` in
/// bytes.
///
/// # Errors
/// A broken container.
pub fn survey(rec: &mut Recording, progress: &mut dyn FnMut(u64, u64)) -> Result<Survey, RosError> {
    let n = rec.connections().len();
    let mut counts = vec![0u64; n];
    let mut spans: Vec<Option<(u64, u64)>> = vec![None; n];
    while let Some((m, _)) = rec.next_message()? {
        counts[m.connection] += 1;
        let t = m.log_time_ns;
        spans[m.connection] = Some(spans[m.connection].map_or((t, t), |(a, b)| (a.min(t), b.max(t))));
        let (read, total) = rec.progress();
        progress(read, total);
    }
    let secs = |ns: u64| ns as f64 * 1e-9;
    let topics = rec
        .connections()
        .iter()
        .map(|c| {
            let span = spans[c.id];
            let count = counts[c.id];
            TopicSurvey {
                topic: c.topic.clone(),
                msgtype: c.msgtype.clone(),
                count,
                first_s: span.map(|(a, _)| secs(a)),
                last_s: span.map(|(_, b)| secs(b)),
                rate_hz: span
                    .filter(|(a, b)| b > a && count > 1)
                    .map(|(a, b)| (count - 1) as f64 / secs(b - a)),
                decodable: rec.decodable(c.id),
            }
        })
        .collect();
    let first = spans.iter().flatten().map(|s| s.0).min();
    let last = spans.iter().flatten().map(|s| s.1).max();
    Ok(Survey {
        format: rec.format().to_string(),
        topics,
        messages: counts.iter().sum(),
        duration_s: first.zip(last).map_or(0.0, |(a, b)| secs(b - a)),
    })
}

/// Writes a recording's frames as a run directory (`camera.yaml`, `frames.csv`, `rgb/`, `depth/`); calls
/// `progress` once per frame. Returns what the source skipped.
///
/// # Errors
/// A broken recording or a run directory that cannot be written.
pub fn import(
    source: &mut RecordingSource,
    out: &Path,
    progress: &mut dyn FnMut(),
) -> Result<SourceStats, RosError> {
    let mut writer: Option<RunWriter> = None;
    while let Some(frame) = source.read_frame()? {
        // The camera's depth scale is known once the stream's options have arrived: at the first frame.
        let w = match &mut writer {
            Some(w) => w,
            None => writer.insert(RunWriter::create(out, source.camera())?),
        };
        w.write_frame(&frame)?;
        progress();
    }
    match writer {
        Some(w) => w.finish()?,
        None => RunWriter::create(out, source.camera())?.finish()?,
    }
    Ok(source.stats().clone())
}
