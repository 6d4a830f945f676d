//! Writing recordings.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use crate::error::WriteError;
use crate::messages::Payload;

/// `profile` field of the MCAP header: tells tools which conventions the file follows.
pub const PROFILE: &str = "basepush";

/// Default uncompressed chunk size. Small enough that a crash loses little even
/// without [`RecordingWriter::flush`], large enough for zstd to compress well.
pub const DEFAULT_CHUNK_SIZE: u64 = 256 * 1024;

/// A channel of a [`RecordingWriter`], as returned by [`RecordingWriter::channel`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChannelId {
    id: u16,
    schema: &'static str,
}

/// Writes an MCAP file: zstd-compressed chunks with CRCs, JSON messages with JSON
/// Schemas, message and chunk indexes, and a summary at the end.
///
/// A file whose writer was never finished (a crash, SIGKILL) is readable up to its last
/// complete chunk; [`RecordingWriter::flush`] closes the current chunk on demand, so a
/// caller that flushes every second loses at most a second. Dropping the writer
/// finishes the file, ignoring errors; call [`RecordingWriter::finish`] to see them.
pub struct RecordingWriter {
    inner: Option<mcap::Writer<BufWriter<File>>>,
    path: PathBuf,
    schemas: BTreeMap<&'static str, u16>,
    channels: BTreeMap<String, ChannelId>,
    sequences: BTreeMap<u16, u32>,
    messages: u64,
    buf: Vec<u8>,
}

impl std::fmt::Debug for RecordingWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RecordingWriter")
            .field("path", &self.path)
            .field("messages", &self.messages)
            .finish_non_exhaustive()
    }
}

impl RecordingWriter {
    /// Creates (or truncates) `path` with the default chunk size.
    pub fn create(path: impl AsRef<Path>) -> Result<Self, WriteError> {
        Self::with_chunk_size(path, DEFAULT_CHUNK_SIZE)
    }

    /// Creates (or truncates) `path`, closing a chunk whenever it holds about
    /// `chunk_size` bytes of messages.
    pub fn with_chunk_size(path: impl AsRef<Path>, chunk_size: u64) -> Result<Self, WriteError> {
        let path = path.as_ref().to_path_buf();
        let file = File::create(&path).map_err(|source| WriteError::Create {
            path: path.clone(),
            source,
        })?;
        // One compression thread: the writer may run beside the control thread, and
        // extra workers would compete with it for the second core.
        let inner = mcap::WriteOptions::new()
            .profile(PROFILE)
            .compression(Some(mcap::Compression::Zstd))
            .compression_threads(0)
            .chunk_size(Some(chunk_size.max(1)))
            .calculate_chunk_crcs(true)
            .create(BufWriter::new(file))?;
        Ok(Self {
            inner: Some(inner),
            path,
            schemas: BTreeMap::new(),
            channels: BTreeMap::new(),
            sequences: BTreeMap::new(),
            messages: 0,
            buf: Vec::with_capacity(16 * 1024),
        })
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Messages written so far.
    pub fn messages(&self) -> u64 {
        self.messages
    }

    fn writer(&mut self) -> Result<&mut mcap::Writer<BufWriter<File>>, WriteError> {
        self.inner.as_mut().ok_or(WriteError::Finished)
    }

    /// The channel for `topic` carrying `T`, added to the file on first use.
    pub fn channel<T: Payload>(&mut self, topic: &str) -> Result<ChannelId, WriteError> {
        if let Some(ch) = self.channels.get(topic) {
            return Ok(*ch);
        }
        let schema_id = match self.schemas.get(T::SCHEMA_NAME) {
            Some(id) => *id,
            None => {
                let data = serde_json::to_vec(&schema_document::<T>())
                    .map_err(|e| mcap::McapError::Io(e.into()))?;
                let id = self
                    .writer()?
                    .add_schema(T::SCHEMA_NAME, "jsonschema", &data)?;
                self.schemas.insert(T::SCHEMA_NAME, id);
                id
            }
        };
        let id = self
            .writer()?
            .add_channel(schema_id, topic, "json", &BTreeMap::new())?;
        let ch = ChannelId {
            id,
            schema: T::SCHEMA_NAME,
        };
        self.channels.insert(topic.to_owned(), ch);
        Ok(ch)
    }

    /// Writes `msg` on `channel`, received at `log_time_ns`; its own stamp becomes the
    /// MCAP `publish_time`.
    ///
    /// # Panics
    /// Never on data; a `channel` made for another payload type is a programming error
    /// and is reported as a debug assertion only.
    pub fn write<T: Payload>(
        &mut self,
        channel: ChannelId,
        log_time_ns: u64,
        msg: &T,
    ) -> Result<(), WriteError> {
        debug_assert_eq!(channel.schema, T::SCHEMA_NAME, "channel of another type");
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, &msg.to_json())
            .map_err(|e| mcap::McapError::Io(e.into()))?;
        let seq = self.sequences.entry(channel.id).or_insert(0);
        let header = mcap::records::MessageHeader {
            channel_id: channel.id,
            sequence: *seq,
            log_time: log_time_ns,
            publish_time: msg.stamp_ns(),
        };
        *seq = seq.wrapping_add(1);
        let inner = self.inner.as_mut().ok_or(WriteError::Finished)?;
        inner.write_to_known_channel(&header, &self.buf)?;
        self.messages += 1;
        Ok(())
    }

    /// [`RecordingWriter::channel`] then [`RecordingWriter::write`].
    pub fn write_to<T: Payload>(
        &mut self,
        topic: &str,
        log_time_ns: u64,
        msg: &T,
    ) -> Result<(), WriteError> {
        let ch = self.channel::<T>(topic)?;
        self.write(ch, log_time_ns, msg)
    }

    /// Closes the current chunk and flushes it to the file, so that everything written
    /// so far survives a crash.
    pub fn flush(&mut self) -> Result<(), WriteError> {
        self.writer()?.flush()?;
        Ok(())
    }

    /// Writes the summary and closes the file. Returns the number of messages.
    pub fn finish(mut self) -> Result<u64, WriteError> {
        let mut inner = self.inner.take().ok_or(WriteError::Finished)?;
        inner.finish()?;
        let mut file = inner.into_inner();
        std::io::Write::flush(&mut file).map_err(mcap::McapError::Io)?;
        file.get_ref().sync_all().map_err(mcap::McapError::Io)?;
        Ok(self.messages)
    }
}

/// The JSON Schema document of `T`, with the draft it follows.
pub fn schema_document<T: Payload>() -> serde_json::Value {
    let mut s = T::schema();
    if let Some(obj) = s.as_object_mut() {
        obj.insert(
            "$schema".to_owned(),
            serde_json::Value::String("https://json-schema.org/draft/2020-12/schema".to_owned()),
        );
    }
    s
}
