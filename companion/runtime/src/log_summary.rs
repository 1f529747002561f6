//! `companion log summary FILE`: per-channel counts, time span, rate and largest gap of an MCAP
//! flight log, and whether the file was finalised (has its summary section).
use crate::error::{Result, RuntimeError};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt;

#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct ChannelSummary {
    pub count: u64,
    pub first_s: f64,
    pub last_s: f64,
    pub rate_hz: f64,
    pub max_gap_s: f64,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct LogSummary {
    /// Summary section present (the writer finished the file).
    pub complete: bool,
    pub duration_s: f64,
    pub messages: u64,
    pub channels: BTreeMap<String, ChannelSummary>,
    /// Channels declared in the file (including those with no messages).
    pub declared: Vec<String>,
}

pub fn summarize(bytes: &[u8]) -> Result<LogSummary> {
    let err = |e: mcap::McapError| RuntimeError::Log(e.to_string());
    let summary = mcap::Summary::read(bytes).ok().flatten();
    let mut out = LogSummary { complete: summary.is_some(), ..Default::default() };
    if let Some(s) = &summary {
        let mut d: Vec<String> = s.channels.values().map(|c| c.topic.clone()).collect();
        d.sort();
        out.declared = d;
    }
    let mut times: BTreeMap<String, Vec<u64>> = BTreeMap::new();
    for m in mcap::MessageStream::new(bytes).map_err(err)? {
        match m {
            Ok(m) => times.entry(m.channel.topic.clone()).or_default().push(m.log_time),
            // An unfinished file ends mid-record: summarise what was flushed.
            Err(_) if !out.complete => break,
            Err(e) => return Err(err(e)),
        }
    }
    let (mut t0, mut t1) = (u64::MAX, 0u64);
    for (topic, mut ts) in times {
        ts.sort_unstable();
        let (first, last) = (ts[0], ts[ts.len() - 1]);
        t0 = t0.min(first);
        t1 = t1.max(last);
        let span = (last - first) as f64 * 1e-9;
        let max_gap = ts.windows(2).map(|w| w[1] - w[0]).max().unwrap_or(0) as f64 * 1e-9;
        let n = ts.len() as u64;
        out.messages += n;
        let rate = if span > 0.0 { (n - 1) as f64 / span } else { 0.0 };
        out.channels.insert(topic, ChannelSummary { count: n, first_s: first as f64 * 1e-9, last_s: last as f64 * 1e-9, rate_hz: rate, max_gap_s: max_gap });
    }
    if t1 >= t0 && t0 != u64::MAX {
        out.duration_s = (t1 - t0) as f64 * 1e-9;
    }
    Ok(out)
}

impl fmt::Display for LogSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "complete: {}   duration: {:.2} s   messages: {}", self.complete, self.duration_s, self.messages)?;
        writeln!(f, "{:<30} {:>8} {:>9} {:>10}", "channel", "count", "rate Hz", "max gap s")?;
        for (t, c) in &self.channels {
            writeln!(f, "{:<30} {:>8} {:>9.2} {:>10.3}", t, c.count, c.rate_hz, c.max_gap_s)?;
        }
        for d in self.declared.iter().filter(|d| !self.channels.contains_key(*d)) {
            writeln!(f, "{:<30} {:>8}", d, 0)?;
        }
        Ok(())
    }
}
