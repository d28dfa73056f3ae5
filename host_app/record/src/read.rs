//! Reading a recording back, leniently: a file cut short (a killed process) is read up to
//! its last complete chunk and said to be truncated.

use std::collections::{BTreeMap, HashMap};
use std::io::Read;
use std::path::Path;

use mcap::records::Record;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

use super::topics::{
    BusStatus, Encoding, Estimates, Nodes, Posture, RecordedFrame, RecorderStatus, Topic,
    decode_can_frame, decode_cdr_message,
};

/// The 8 bytes every MCAP file starts with.
const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// Longest record read when the file's size is not known, bytes.
const DEFAULT_RECORD_LIMIT: usize = 64 << 20;

/// What can make a recording unreadable.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The file could not be opened or read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// The file is empty.
    #[error("{0} is empty, not an MCAP file")]
    Empty(String),
    /// The file does not start as an MCAP file does.
    #[error("{0} is not an MCAP file (it does not start with the MCAP magic bytes)")]
    NotMcap(String),
    /// One of our topics has a schema or encoding we do not read.
    #[error(
        "topic {topic} has schema {schema:?} ({schema_encoding}) and message encoding \
         {message_encoding:?}; this pamrig reads schema {:?} (ros2msg, cdr) or {:?} \
         (jsonschema, json)",
        .expected.schema_name(Encoding::Cdr),
        .expected.schema_name(Encoding::Json)
    )]
    UnknownSchema {
        /// The topic.
        topic: String,
        /// Its schema name in the file.
        schema: String,
        /// Its schema encoding in the file.
        schema_encoding: String,
        /// Its message encoding in the file.
        message_encoding: String,
        /// Our topic of that name, whose schemas this pamrig writes and reads.
        expected: Topic,
    },
    /// A message of one of our topics does not decode.
    #[error("message {sequence} on {topic} does not decode: {reason}")]
    BadMessage {
        /// The topic.
        topic: &'static str,
        /// The message's sequence number.
        sequence: u32,
        /// Why.
        reason: String,
    },
    /// A message refers to a channel the file has not defined.
    #[error("message {sequence} refers to channel {channel}, which the file does not define")]
    UnknownChannel {
        /// The channel id.
        channel: u16,
        /// The message's sequence number.
        sequence: u32,
    },
    /// The file has no metadata record of this name.
    #[error("{path} has no {name:?} metadata record; was it written by `pamrig run --log`?")]
    MissingMetadata {
        /// The file.
        path: String,
        /// The record's name.
        name: &'static str,
    },
}

/// One thing read from a recording, in file order.
#[derive(Clone, Debug, PartialEq)]
pub enum Entry {
    /// A metadata record.
    Metadata {
        /// Its name.
        name: String,
        /// Its keys and values.
        metadata: BTreeMap<String, String>,
    },
    /// A `/can/raw` message.
    Frame(RecordedFrame),
    /// A `/posture` message and its log time, ns.
    Posture(u64, Posture),
    /// A `/nodes` message and its log time, ns.
    Nodes(u64, Nodes),
    /// An `/estimates` message and its log time, ns.
    Estimates(u64, Estimates),
    /// A `/bus` message and its log time, ns.
    Bus(u64, BusStatus),
    /// A `/recorder` message and its log time, ns.
    Recorder(u64, RecorderStatus),
    /// A message on a topic this pamrig does not know; skipped.
    Other {
        /// The topic.
        topic: String,
    },
}

struct ChannelInfo {
    /// Our topic and the encoding its messages are in.
    topic: Option<(Topic, Encoding)>,
    name: String,
}

/// Reads a recording record by record. Iterating yields [`Entry`]s, or an error that ends
/// the iteration; a file that ends early or is damaged past some point ends the iteration
/// quietly there, and [`truncation`](Self::truncation) then says why.
pub struct RecordingReader<R> {
    source: R,
    name: String,
    reader: LinearReader,
    state: State,
    done: bool,
    truncation: Option<String>,
}

/// What has been read of the file so far.
#[derive(Default)]
struct State {
    schemas: HashMap<u16, (String, String)>,
    channels: HashMap<u16, ChannelInfo>,
    messages: u64,
}

impl RecordingReader<std::io::BufReader<std::fs::File>> {
    /// Opens the file at `path`.
    pub fn open(path: &Path) -> Result<Self, ReadError> {
        let name = path.display().to_string();
        let io = |source| ReadError::Io {
            path: name.clone(),
            source,
        };
        let file = std::fs::File::open(path).map_err(io)?;
        let len = file.metadata().map_err(io)?.len();
        let limit = usize::try_from(len).unwrap_or(usize::MAX);
        Self::with_limit(std::io::BufReader::new(file), &name, limit)
    }
}

impl<R: Read> RecordingReader<R> {
    /// Reads from `source`; `name` names it in errors.
    pub fn new(source: R, name: &str) -> Result<Self, ReadError> {
        Self::with_limit(source, name, DEFAULT_RECORD_LIMIT)
    }

    fn with_limit(mut source: R, name: &str, record_limit: usize) -> Result<Self, ReadError> {
        // Check the start here, so that "not MCAP" is an error and not a truncation.
        let mut head = [0u8; 8];
        let got = read_full(&mut source, &mut head).map_err(|source| ReadError::Io {
            path: name.to_owned(),
            source,
        })?;
        if got == 0 {
            return Err(ReadError::Empty(name.to_owned()));
        }
        if got < MAGIC.len() || &head != MAGIC {
            return Err(ReadError::NotMcap(name.to_owned()));
        }
        let options = LinearReaderOptions::default()
            .with_skip_start_magic(true)
            .with_emit_chunks(false)
            .with_record_length_limit(record_limit.max(1024));
        Ok(Self {
            source,
            name: name.to_owned(),
            reader: LinearReader::new_with_options(options),
            state: State::default(),
            done: false,
            truncation: None,
        })
    }

    /// Why reading stopped before the end of a complete file, if it did.
    pub fn truncation(&self) -> Option<&str> {
        self.truncation.as_deref()
    }

    /// Messages read so far, on all topics.
    pub fn messages(&self) -> u64 {
        self.state.messages
    }

    fn truncate(&mut self, reason: String) {
        self.done = true;
        self.truncation = Some(format!(
            "{} ends early or is damaged after {} messages ({reason}); read up to there",
            self.name, self.state.messages
        ));
    }

    /// Reads on until the next entry; `Ok(None)` at the end.
    fn advance(&mut self) -> Result<Option<Entry>, ReadError> {
        loop {
            if self.done {
                return Ok(None);
            }
            let request = match self.reader.next_event() {
                None => {
                    self.done = true;
                    return Ok(None);
                }
                Some(Err(e)) => {
                    self.truncate(e.to_string());
                    return Ok(None);
                }
                Some(Ok(LinearReadEvent::ReadRequest(n))) => n,
                Some(Ok(LinearReadEvent::Record { opcode, data })) => {
                    let parsed = mcap::parse_record(opcode, data)
                        .map_err(|e| e.to_string())
                        .map(|record| self.state.on_record(record));
                    let outcome = match parsed {
                        Ok(outcome) => outcome,
                        Err(reason) => {
                            self.truncate(reason);
                            return Ok(None);
                        }
                    };
                    match outcome {
                        Ok(Some(entry)) => return Ok(Some(entry)),
                        Ok(None) => continue,
                        Err(e) => {
                            self.done = true;
                            return Err(e);
                        }
                    }
                }
            };
            let buf = self.reader.insert(request);
            let read = match read_full(&mut self.source, buf) {
                Ok(n) => n,
                Err(source) => {
                    self.done = true;
                    return Err(ReadError::Io {
                        path: self.name.clone(),
                        source,
                    });
                }
            };
            self.reader.notify_read(read);
        }
    }
}

impl State {
    fn on_record(&mut self, record: Record<'_>) -> Result<Option<Entry>, ReadError> {
        match record {
            Record::Schema { header, data: _ } => {
                self.schemas
                    .insert(header.id, (header.name, header.encoding));
                Ok(None)
            }
            Record::Channel(ch) => {
                let topic = match Topic::from_name(&ch.topic) {
                    None => None,
                    Some(t) => {
                        let (schema, schema_encoding) =
                            self.schemas.get(&ch.schema_id).cloned().unwrap_or_default();
                        // The encoding whose schema and message encoding the channel has.
                        let encoding = Encoding::ALL.into_iter().find(|&e| {
                            schema == t.schema_name(e)
                                && schema_encoding == t.schema_encoding(e)
                                && ch.message_encoding == t.message_encoding(e)
                        });
                        let Some(encoding) = encoding else {
                            return Err(ReadError::UnknownSchema {
                                topic: ch.topic,
                                schema,
                                schema_encoding,
                                message_encoding: ch.message_encoding,
                                expected: t,
                            });
                        };
                        Some((t, encoding))
                    }
                };
                self.channels.insert(
                    ch.id,
                    ChannelInfo {
                        topic,
                        name: ch.topic,
                    },
                );
                Ok(None)
            }
            Record::Metadata(m) => Ok(Some(Entry::Metadata {
                name: m.name,
                metadata: m.metadata,
            })),
            Record::Message { header, data } => {
                let info =
                    self.channels
                        .get(&header.channel_id)
                        .ok_or(ReadError::UnknownChannel {
                            channel: header.channel_id,
                            sequence: header.sequence,
                        })?;
                self.messages += 1;
                let Some((topic, encoding)) = info.topic else {
                    return Ok(Some(Entry::Other {
                        topic: info.name.clone(),
                    }));
                };
                decode_message(topic, encoding, header.log_time, &data)
                    .map_err(|reason| ReadError::BadMessage {
                        topic: topic.name(),
                        sequence: header.sequence,
                        reason,
                    })
                    .map(Some)
            }
            _ => Ok(None),
        }
    }
}

impl<R: Read> Iterator for RecordingReader<R> {
    type Item = Result<Entry, ReadError>;

    fn next(&mut self) -> Option<Self::Item> {
        self.advance().transpose()
    }
}

/// Decodes a message of `topic` in `encoding`.
pub(crate) fn decode_message(
    topic: Topic,
    encoding: Encoding,
    log_time_ns: u64,
    data: &[u8],
) -> Result<Entry, String> {
    fn decode<T: serde::de::DeserializeOwned>(
        encoding: Encoding,
        data: &[u8],
    ) -> Result<T, String> {
        match encoding {
            Encoding::Cdr => decode_cdr_message(data),
            Encoding::Json => serde_json::from_slice(data).map_err(|e| e.to_string()),
        }
    }
    let t = log_time_ns;
    Ok(match topic {
        Topic::CanRaw => Entry::Frame(decode_can_frame(data).map_err(str::to_owned)?),
        Topic::Posture => Entry::Posture(t, decode(encoding, data)?),
        Topic::Nodes => Entry::Nodes(t, decode(encoding, data)?),
        Topic::Estimates => Entry::Estimates(t, decode(encoding, data)?),
        Topic::Bus => Entry::Bus(t, decode(encoding, data)?),
        Topic::Recorder => Entry::Recorder(t, decode(encoding, data)?),
    })
}

/// Reads until `buf` is full or the source ends; the bytes read.
fn read_full(source: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut filled = 0;
    while filled < buf.len() {
        match source.read(&mut buf[filled..]) {
            Ok(0) => break,
            Ok(n) => filled += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(filled)
}
