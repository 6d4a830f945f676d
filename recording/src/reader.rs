//! Reading recordings, including damaged ones, without ever panicking.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::codec::JsonField;
use crate::error::{Damage, DamageKind, DecodeError, ReadError};
use crate::messages::Payload;

/// Longest record, and largest decompressed chunk, the reader accepts. basepush writes
/// chunks of about [`DEFAULT_CHUNK_SIZE`](crate::DEFAULT_CHUNK_SIZE); a foreign file with
/// larger ones is refused as "too large" rather than read with unbounded allocations.
pub const MAX_RECORD_BYTES: usize = 64 << 20;

/// The MCAP magic bytes that open (and close) every file.
pub const MAGIC: &[u8] = mcap::MAGIC;

/// One channel of a recording.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelInfo {
    /// Topic, e.g. `basepush/robot_state`.
    pub topic: String,
    /// Schema name, e.g. `basepush::RobotState` (empty when the channel has none).
    pub schema: String,
    /// Message encoding, `json` for basepush channels.
    pub message_encoding: String,
}

/// One message, not yet decoded.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawMessage {
    /// Index into [`Recording::channels`].
    pub channel: usize,
    /// Per-channel sequence number the writer gave it.
    pub sequence: u32,
    /// When it was received (recorder's monotonic clock), ns.
    pub log_time_ns: u64,
    /// The producer's stamp, ns.
    pub publish_time_ns: u64,
    /// The encoded message.
    pub data: Vec<u8>,
}

/// A decoded message with its times.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stamped<T> {
    /// When it was received, ns.
    pub log_time_ns: u64,
    /// The producer's stamp, ns.
    pub publish_time_ns: u64,
    /// The message.
    pub msg: T,
}

/// A whole recording in memory, in file order.
#[derive(Debug, Clone)]
pub struct Recording {
    path: PathBuf,
    channels: Vec<ChannelInfo>,
    messages: Vec<RawMessage>,
    damage: Option<Damage>,
}

impl Recording {
    /// Reads `path`. A file cut short or corrupted after at least one complete chunk
    /// opens with [`Recording::damage`] set and every message before the damage; one
    /// with nothing readable, or that is no MCAP file, is an error.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, ReadError> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|source| ReadError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_bytes(path, &bytes)
    }

    /// Like [`Recording::open`], from bytes in memory; `path` only names them in errors.
    pub fn from_bytes(path: impl AsRef<Path>, bytes: &[u8]) -> Result<Self, ReadError> {
        let path = path.as_ref().to_path_buf();
        if bytes.is_empty() {
            return Err(ReadError::Empty { path });
        }
        if !bytes.starts_with(MAGIC) {
            return Err(ReadError::NotMcap {
                path,
                looks_like: sniff(bytes),
            });
        }
        let mut rec = Recording {
            path,
            channels: Vec::new(),
            messages: Vec::new(),
            damage: None,
        };
        // The sans-io reader with a record length limit: the plain `MessageStream` sets
        // none, and a corrupt length inside a chunk then makes it allocate whatever the
        // length says (found by the fuzz test: an abort, not even a panic). Chunks are
        // decompressed whole and their CRC checked before any record in them is parsed.
        let options = mcap::sans_io::LinearReaderOptions::default()
            .with_skip_end_magic(true)
            .with_validate_chunk_crcs(true)
            .with_prevalidate_chunk_crcs(true)
            .with_validate_data_section_crc(true)
            .with_record_length_limit(MAX_RECORD_BYTES);
        let mut reader = mcap::sans_io::MessageReader::new_with_options(options);
        let mut rest = bytes;
        let mut ids: BTreeMap<u16, usize> = BTreeMap::new();
        while let Some(event) = reader.next_event() {
            match event {
                Ok(mcap::sans_io::MessageReadEvent::ReadRequest(need)) => {
                    let n = need.min(rest.len());
                    reader.insert(n).copy_from_slice(&rest[..n]);
                    reader.notify_read(n);
                    rest = &rest[n..];
                }
                Ok(mcap::sans_io::MessageReadEvent::Message(m)) => {
                    let channel = *ids.entry(m.channel.id).or_insert_with(|| {
                        rec.channels.push(ChannelInfo {
                            topic: m.channel.topic.clone(),
                            schema: m
                                .channel
                                .schema
                                .as_ref()
                                .map(|s| s.name.clone())
                                .unwrap_or_default(),
                            message_encoding: m.channel.message_encoding.clone(),
                        });
                        rec.channels.len() - 1
                    });
                    rec.messages.push(RawMessage {
                        channel,
                        sequence: m.sequence,
                        log_time_ns: m.log_time,
                        publish_time_ns: m.publish_time,
                        data: m.data.into_owned(),
                    });
                }
                Err(e) => {
                    rec.damage = Some(Damage {
                        kind: classify(&e),
                        messages_read: rec.messages.len(),
                        detail: e.to_string(),
                    });
                    break;
                }
            }
        }
        if rec.damage.is_none() && mcap::read::footer(bytes).is_err() {
            rec.damage = Some(Damage {
                kind: DamageKind::Truncated,
                messages_read: rec.messages.len(),
                detail: "the file ends before its summary and closing magic bytes".to_owned(),
            });
        }
        if rec.messages.is_empty()
            && let Some(d) = rec.damage.take()
        {
            return Err(ReadError::Damaged {
                path: rec.path,
                damage: d,
            });
        }
        Ok(rec)
    }

    /// The file this was read from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The damage found, if the file was not read to its end.
    pub fn damage(&self) -> Option<&Damage> {
        self.damage.as_ref()
    }

    /// An error when the file is damaged, for callers that need all of it.
    pub fn require_complete(&self) -> Result<(), ReadError> {
        match &self.damage {
            Some(d) => Err(ReadError::Damaged {
                path: self.path.clone(),
                damage: d.clone(),
            }),
            None => Ok(()),
        }
    }

    /// The channels that carried at least one message, in order of first message.
    pub fn channels(&self) -> &[ChannelInfo] {
        &self.channels
    }

    /// Every message, in file order.
    pub fn messages(&self) -> &[RawMessage] {
        &self.messages
    }

    /// Topics whose schema is `T`'s, in order of first message.
    pub fn topics_of<T: Payload>(&self) -> Vec<&str> {
        self.channels
            .iter()
            .filter(|c| c.schema == T::SCHEMA_NAME)
            .map(|c| c.topic.as_str())
            .collect()
    }

    /// The messages on `topic`, decoded as `T`. A topic absent from the file, or one
    /// whose schema is not `T`'s, is [`ReadError::MissingChannel`].
    pub fn decode<T: Payload>(&self, topic: &str) -> Result<Vec<Stamped<T>>, ReadError> {
        let Some(ch) = self
            .channels
            .iter()
            .position(|c| c.topic == topic && c.schema == T::SCHEMA_NAME)
        else {
            return Err(ReadError::MissingChannel {
                path: self.path.clone(),
                topic: topic.to_owned(),
                schema: T::SCHEMA_NAME.to_owned(),
            });
        };
        self.decode_where::<T>(|c| c == ch)
    }

    /// The messages of every channel whose schema is `T`'s, decoded, in file order
    /// (empty when there is none).
    pub fn decode_all<T: Payload>(&self) -> Result<Vec<Stamped<T>>, ReadError> {
        let wanted: Vec<bool> = self
            .channels
            .iter()
            .map(|c| c.schema == T::SCHEMA_NAME)
            .collect();
        self.decode_where::<T>(|c| wanted[c])
    }

    fn decode_where<T: Payload>(
        &self,
        keep: impl Fn(usize) -> bool,
    ) -> Result<Vec<Stamped<T>>, ReadError> {
        let mut out = Vec::new();
        for (index, m) in self.messages.iter().enumerate() {
            if !keep(m.channel) {
                continue;
            }
            let ch = &self.channels[m.channel];
            let msg = decode_one::<T>(ch, &m.data).map_err(|source| ReadError::Decode {
                path: self.path.clone(),
                topic: ch.topic.clone(),
                index,
                source,
            })?;
            out.push(Stamped {
                log_time_ns: m.log_time_ns,
                publish_time_ns: m.publish_time_ns,
                msg,
            });
        }
        Ok(out)
    }
}

fn decode_one<T: JsonField>(ch: &ChannelInfo, data: &[u8]) -> Result<T, DecodeError> {
    if ch.message_encoding != "json" {
        return Err(DecodeError::expected(&format!(
            "JSON messages, but the channel's encoding is {:?}",
            ch.message_encoding
        )));
    }
    let v: serde_json::Value = serde_json::from_slice(data)
        .map_err(|e| DecodeError::expected(&format!("valid JSON ({e})")))?;
    T::from_json(&v)
}

fn classify(e: &mcap::McapError) -> DamageKind {
    use mcap::McapError as E;
    match e {
        E::UnexpectedEof | E::UnexpectedEoc => DamageKind::Truncated,
        E::Io(io) if io.kind() == std::io::ErrorKind::UnexpectedEof => DamageKind::Truncated,
        _ => DamageKind::Corrupt,
    }
}

/// A guess at what a file that is not MCAP holds, for the error message.
fn sniff(bytes: &[u8]) -> &'static str {
    const PNG: &[u8] = b"\x89PNG\r\n\x1a\n";
    if bytes.starts_with(PNG) {
        "a PNG image"
    } else if bytes.starts_with(b"<svg") || bytes.starts_with(b"<?xml") {
        "an SVG/XML document"
    } else if bytes.starts_with(b"#ROSBAG") {
        "a ROS 1 bag"
    } else if bytes.starts_with(b"SQLite format 3") {
        "an SQLite database (a ROS 2 bag?)"
    } else if bytes.starts_with(b"\x1f\x8b") {
        "a gzip archive"
    } else if bytes.starts_with(b"\x7fELF") {
        "an executable"
    } else if looks_like_text(&bytes[..bytes.len().min(4096)]) {
        "text"
    } else {
        "binary data of an unknown kind"
    }
}

fn looks_like_text(head: &[u8]) -> bool {
    match std::str::from_utf8(head) {
        Ok(_) => true,
        // A character cut by the 4 KiB window is still text.
        Err(e) => e.error_len().is_none(),
    }
}
