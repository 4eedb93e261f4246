//! One MCAP file: written channel by channel as the tape comes, read back message by message
//! (also while it is still being written: up to its last complete chunk).
//!
//! ```text
//!  RunWriter::create ─▶ header, schemas, channels, metadata "featherlift" ─▶ write(record)…
//!     ─▶ flush (the chunk so far is readable) ─▶ finish (summary, footer)
//!  read(bytes) ─▶ metadata + [(topic, log time, data)] in file order
//! ```

use super::channels::{self, SessionMark};
use featherlift_cell::control::tape::{TapeEntry, TapeRecord};
use featherlift_cell::driver::RobotState;
use mcap::records::{MessageHeader, Metadata, Record};
use std::collections::BTreeMap;
use std::collections::HashMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

/// The metadata record's name.
pub const METADATA_NAME: &str = "featherlift";

/// Why a recording could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// The file.
    #[error("recording {path}: {message}")]
    File {
        /// Which.
        path: String,
        /// Why.
        message: String,
    },
    /// The MCAP format.
    #[error("MCAP: {0}")]
    Mcap(#[from] mcap::McapError),
    /// A message's JSON.
    #[error("message on {topic}: {message}")]
    Message {
        /// Its channel.
        topic: String,
        /// Why.
        message: String,
    },
}

/// An MCAP file being written.
pub struct RunWriter<W: std::io::Write + std::io::Seek> {
    writer: mcap::Writer<W>,
    channels: HashMap<&'static str, u16>,
    sequences: HashMap<u16, u32>,
    last_state: Option<RobotState>,
    /// Messages written.
    pub messages: u64,
}

impl<W: std::io::Write + std::io::Seek> std::fmt::Debug for RunWriter<W> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RunWriter")
            .field("messages", &self.messages)
            .finish_non_exhaustive()
    }
}

/// Creates `path` (its folder too) for writing.
pub fn create_file(
    path: &Path,
    metadata: BTreeMap<String, String>,
) -> Result<RunWriter<BufWriter<File>>, RecordingError> {
    let file_error = |e: std::io::Error| RecordingError::File {
        path: path.display().to_string(),
        message: e.to_string(),
    };
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(file_error)?;
    }
    let file = File::create(path).map_err(file_error)?;
    RunWriter::new(BufWriter::new(file), metadata)
}

impl<W: std::io::Write + std::io::Seek> RunWriter<W> {
    /// Starts an MCAP stream on `out`: zstd chunks, every channel and its schema, `metadata`.
    pub fn new(out: W, metadata: BTreeMap<String, String>) -> Result<Self, RecordingError> {
        let options = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .profile("")
            .library(concat!("featherlift ", env!("CARGO_PKG_VERSION")));
        let mut writer = options.create(out)?;
        let mut channel_ids = HashMap::new();
        for topic in channels::TOPICS {
            let schema = channels::schema(topic).unwrap_or_default().to_string();
            let schema_id = writer.add_schema(topic, "jsonschema", schema.as_bytes())?;
            let id = writer.add_channel(schema_id, topic, "json", &BTreeMap::new())?;
            channel_ids.insert(topic, id);
        }
        writer.write_metadata(&Metadata {
            name: METADATA_NAME.into(),
            metadata,
        })?;
        Ok(Self {
            writer,
            channels: channel_ids,
            sequences: HashMap::new(),
            last_state: None,
            messages: 0,
        })
    }

    /// Writes one tape entry.
    pub fn write(&mut self, record: &TapeRecord) -> Result<(), RecordingError> {
        let (topic, log_time, value) = channels::encode(record, self.last_state.as_ref());
        if let TapeEntry::State(state) = record.entry {
            self.last_state = Some(state);
        }
        self.put(topic, log_time, &value)
    }

    /// Writes a session mark at the newest robot state's time.
    pub fn mark(&mut self, mark: &SessionMark) -> Result<(), RecordingError> {
        let at_ns = self.last_state.map_or(0, |s| s.timestamp_ns);
        self.put(channels::EVENT, at_ns, &channels::encode_mark(mark))
    }

    fn put(
        &mut self,
        topic: &'static str,
        log_time: u64,
        value: &serde_json::Value,
    ) -> Result<(), RecordingError> {
        let data = serde_json::to_vec(value).map_err(|e| RecordingError::Message {
            topic: topic.into(),
            message: e.to_string(),
        })?;
        self.put_raw(topic, log_time, &data)
    }

    /// Writes a message's JSON bytes as they are on `topic` (one of [`channels::TOPICS`]).
    pub fn put_raw(
        &mut self,
        topic: &str,
        log_time: u64,
        data: &[u8],
    ) -> Result<(), RecordingError> {
        let channel_id =
            self.channels
                .get(topic)
                .copied()
                .ok_or_else(|| RecordingError::Message {
                    topic: topic.into(),
                    message: "not a recording channel".into(),
                })?;
        let sequence = self.sequences.entry(channel_id).or_default();
        *sequence = sequence.wrapping_add(1);
        let header = MessageHeader {
            channel_id,
            sequence: *sequence,
            log_time,
            publish_time: log_time,
        };
        self.writer.write_to_known_channel(&header, data)?;
        self.messages += 1;
        Ok(())
    }

    /// Ends the current chunk: everything so far can be read.
    pub fn flush(&mut self) -> Result<(), RecordingError> {
        Ok(self.writer.flush()?)
    }

    /// Writes the summary and footer; the file is complete.
    pub fn finish(mut self) -> Result<W, RecordingError> {
        self.writer.finish()?;
        Ok(self.writer.into_inner())
    }
}

/// One message as a reader visits it.
#[derive(Debug, Clone, Copy)]
pub struct Visited<'a> {
    /// Its channel's topic.
    pub topic: &'a str,
    /// Its log time, ns (the cell clock).
    pub log_time: u64,
    /// Its JSON.
    pub data: &'a [u8],
}

/// What a visit saw besides the messages.
#[derive(Debug, Default)]
pub struct Visit {
    /// The `featherlift` metadata.
    pub metadata: BTreeMap<String, String>,
    /// Messages visited.
    pub messages: u64,
    /// False when the file ended early (it is still being written, or was cut).
    pub complete: bool,
}

/// Reads an MCAP stream from `input` record by record (memory: one chunk), handing each message
/// to `on` in file order until it returns false; an unfinished file is read up to its last
/// complete record.
pub fn visit<R: std::io::Read>(
    mut input: R,
    mut on: impl FnMut(&Visit, Visited<'_>) -> Result<bool, RecordingError>,
) -> Result<Visit, RecordingError> {
    use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
    let options = LinearReaderOptions::default().with_skip_end_magic(true);
    let mut reader = LinearReader::new_with_options(options);
    let mut topics: HashMap<u16, String> = HashMap::new();
    let mut out = Visit::default();
    while let Some(event) = reader.next_event() {
        let (opcode, data) = match event {
            Ok(LinearReadEvent::ReadRequest(need)) => {
                let read = input
                    .read(reader.insert(need))
                    .map_err(|e| RecordingError::File {
                        path: "recording".into(),
                        message: e.to_string(),
                    })?;
                reader.notify_read(read);
                continue;
            }
            Ok(LinearReadEvent::Record { data, opcode }) => (opcode, data),
            // An unfinished file ends in a partial chunk: what came before it stands.
            Err(_) => return Ok(out),
        };
        match mcap::parse_record(opcode, data)? {
            Record::Channel(c) => {
                topics.insert(c.id, c.topic);
            }
            Record::Message { header, data } => {
                let topic = topics.get(&header.channel_id).map_or("", String::as_str);
                let message = Visited {
                    topic,
                    log_time: header.log_time,
                    data: &data,
                };
                let go_on = on(&out, message)?;
                out.messages += 1;
                if !go_on {
                    return Ok(out);
                }
            }
            Record::Metadata(m) if m.name == METADATA_NAME => out.metadata = m.metadata,
            Record::Footer(_) | Record::DataEnd(_) => out.complete = true,
            _ => {}
        }
    }
    Ok(out)
}
