//! MCAP flight log on its own thread: every input, plan, setpoint, vehicle message, status and
//! event, on channels with schemas (protobuf Foxglove schemas or JSON Schema) so the file opens in
//! Foxglove with no setup. Chunked; a chunk is closed and written to the file at most `flush_s`
//! after its first message, so a killed process loses at most that much (see [`start`]);
//! [`LogHandle::finish`] writes the summary/footer.
use crate::clock::UnixClock;
use crate::config::LogCfg;
use crate::error::{Result, RuntimeError};
use foxglove::Encode;
use mcap::records::MessageHeader;
use mcap::{WriteOptions, Writer};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::sync::mpsc::{channel, RecvTimeoutError, Sender};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Every channel of the flight log.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Topic {
    TargetTrack,
    Lidar,
    Plan,
    Setpoint,
    Status,
    Heartbeat,
    LocalPosition,
    Attitude,
    CommandAck,
    Events,
}

pub const TOPICS: [Topic; 10] = [
    Topic::TargetTrack,
    Topic::Lidar,
    Topic::Plan,
    Topic::Setpoint,
    Topic::Status,
    Topic::Heartbeat,
    Topic::LocalPosition,
    Topic::Attitude,
    Topic::CommandAck,
    Topic::Events,
];

impl Topic {
    pub fn name(&self) -> &'static str {
        match self {
            Topic::TargetTrack => "/input/target_track",
            Topic::Lidar => "/input/lidar",
            Topic::Plan => "/plan",
            Topic::Setpoint => "/setpoint",
            Topic::Status => "/status",
            Topic::Heartbeat => "/vehicle/heartbeat",
            Topic::LocalPosition => "/vehicle/local_position_ned",
            Topic::Attitude => "/vehicle/attitude",
            Topic::CommandAck => "/vehicle/command_ack",
            Topic::Events => "/events",
        }
    }

    pub fn from_vehicle_kind(kind: &str) -> Option<Topic> {
        match kind {
            "heartbeat" => Some(Topic::Heartbeat),
            "local_position_ned" => Some(Topic::LocalPosition),
            "attitude" => Some(Topic::Attitude),
            "command_ack" => Some(Topic::CommandAck),
            _ => None,
        }
    }

    /// (schema name, schema encoding, schema data, message encoding).
    fn schema(&self) -> (String, &'static str, Vec<u8>, &'static str) {
        let proto = |s: Option<foxglove::Schema>| match s {
            Some(s) => (s.name, "protobuf", s.data.into_owned(), "protobuf"),
            None => (String::new(), "", vec![], "protobuf"),
        };
        match self {
            Topic::Lidar => proto(foxglove::messages::PointCloud::get_schema()),
            Topic::Plan => proto(foxglove::messages::PosesInFrame::get_schema()),
            _ => {
                let name = format!("fafp{}", self.name().replace('/', "."));
                let schema = serde_json::json!({"type": "object", "title": name});
                (name, "jsonschema", schema.to_string().into_bytes(), "json")
            }
        }
    }
}

enum Cmd {
    Record { topic: Topic, log_time: u64, publish_time: u64, data: Vec<u8> },
    Finish,
}

/// Cheap, cloneable, never blocks: a no-op when logging is off.
#[derive(Clone)]
pub struct LogSender(Option<Sender<Cmd>>);

impl LogSender {
    pub fn disabled() -> Self {
        LogSender(None)
    }

    /// Log `data` on `topic`; `log_time`/`publish_time` in Unix seconds (publish = measurement time).
    pub fn log(&self, topic: Topic, log_time: f64, publish_time: f64, data: Vec<u8>) {
        if let Some(tx) = &self.0 {
            let _ = tx.send(Cmd::Record { topic, log_time: UnixClock::ns(log_time), publish_time: UnixClock::ns(publish_time), data });
        }
    }

    pub fn log_json(&self, topic: Topic, now: f64, value: &serde_json::Value) {
        if self.0.is_some() {
            self.log(topic, now, now, value.to_string().into_bytes());
        }
    }
}

/// Message counts per topic name, as written.
pub type LogCounts = BTreeMap<&'static str, u64>;

pub struct LogHandle {
    tx: Option<Sender<Cmd>>,
    thread: Option<JoinHandle<Result<LogCounts>>>,
}

impl LogHandle {
    /// Finish the file (summary + footer) and return what was written.
    pub fn finish(mut self) -> Result<LogCounts> {
        if let Some(tx) = self.tx.take() {
            let _ = tx.send(Cmd::Finish);
        }
        match self.thread.take().map(|t| t.join()) {
            Some(Ok(r)) => r,
            Some(Err(_)) => Err(RuntimeError::Log("logger thread panicked".into())),
            None => Ok(LogCounts::new()),
        }
    }
}

/// Start the logger thread writing `cfg.path`.
///
/// Crash safety (docs/RELIABILITY.md): chunks are built in memory (`disable_seeking`: the writer
/// never goes back to patch a chunk header on disk) and written whole when closed — by size
/// (`chunk_bytes`) or at the latest `flush_s` after the oldest unflushed message. So the file on
/// disk is always the header, schemas, channels and complete chunks (plus, at worst, one chunk cut
/// by the kill itself): a streaming reader recovers everything up to the last flush. With
/// `fsync`, each flush is followed by `fdatasync` (power loss too, not only a killed process).
pub fn start(cfg: &LogCfg) -> Result<(LogSender, LogHandle)> {
    let file = File::create(&cfg.path).map_err(|e| RuntimeError::Log(format!("{}: {e}", cfg.path)))?;
    let sync_handle = if cfg.fsync { Some(file.try_clone()?) } else { None };
    let opts = WriteOptions::new()
        .compression(None)
        .chunk_size(Some(cfg.chunk_bytes))
        .disable_seeking(true)
        .profile("fafp")
        .library("fafp-runtime");
    let mut w = Writer::with_options(BufWriter::new(file), opts).map_err(|e| RuntimeError::Log(e.to_string()))?;
    let mut ids = BTreeMap::new();
    for t in TOPICS {
        let (sname, senc, sdata, menc) = t.schema();
        let schema_id = w.add_schema(&sname, senc, &sdata).map_err(|e| RuntimeError::Log(e.to_string()))?;
        let id = w.add_channel(schema_id, t.name(), menc, &BTreeMap::new()).map_err(|e| RuntimeError::Log(e.to_string()))?;
        ids.insert(t, id);
    }
    // Header, schemas and channels reach the file before the first message: a file cut at any
    // point after this is readable.
    w.flush().map_err(|e| RuntimeError::Log(e.to_string()))?;
    let (tx, rx) = channel::<Cmd>();
    let flush_every = Duration::from_secs_f64(cfg.flush_s);
    let thread = std::thread::Builder::new().name("mcap-log".into()).spawn(move || -> Result<LogCounts> {
        let err = |e: mcap::McapError| RuntimeError::Log(e.to_string());
        let sync = |f: &Option<File>| -> Result<()> {
            match f {
                Some(f) => f.sync_data().map_err(|e| RuntimeError::Log(format!("fdatasync: {e}"))),
                None => Ok(()),
            }
        };
        let mut counts = LogCounts::new();
        let mut seq: BTreeMap<Topic, u32> = BTreeMap::new();
        // Deadline of the open chunk: flush_s after its first message.
        let mut deadline: Option<Instant> = None;
        loop {
            let wait = match deadline {
                Some(d) => d.saturating_duration_since(Instant::now()),
                None => Duration::from_secs(3600),
            };
            match rx.recv_timeout(wait) {
                Ok(Cmd::Record { topic, log_time, publish_time, data }) => {
                    let s = seq.entry(topic).or_insert(0);
                    *s += 1;
                    let h = MessageHeader { channel_id: ids[&topic], sequence: *s, log_time, publish_time };
                    w.write_to_known_channel(&h, &data).map_err(err)?;
                    *counts.entry(topic.name()).or_insert(0) += 1;
                    deadline.get_or_insert_with(|| Instant::now() + flush_every);
                }
                Ok(Cmd::Finish) | Err(RecvTimeoutError::Disconnected) => break,
                Err(RecvTimeoutError::Timeout) => {}
            }
            if deadline.is_some_and(|d| Instant::now() >= d) {
                w.flush().map_err(err)?;
                sync(&sync_handle)?;
                deadline = None;
            }
        }
        w.finish().map_err(err)?;
        drop(w);
        sync(&sync_handle)?;
        Ok(counts)
    })?;
    Ok((LogSender(Some(tx.clone())), LogHandle { tx: Some(tx), thread: Some(thread) }))
}
