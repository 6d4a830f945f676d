//! Recording, reading and plotting basepush runs.
//!
//! A recording is an [MCAP](https://mcap.dev) file: one channel per iceoryx2 service
//! (topic = service name, schema = the payload's `type_name`), JSON messages with JSON
//! Schemas so that Foxglove opens and plots every field, zstd-compressed chunks with
//! CRCs, and a summary. The MCAP `log_time` is when the recorder received a message on
//! its monotonic clock, `publish_time` the producer's `stamp_ns`.
//!
//! `basepushd --record` adds a `<prefix>/basepushd/run_info` channel ([`RunInfo`]:
//! version and configuration) and a `<prefix>/basepushd/cycle` channel with one
//! [`CycleRecord`] per control cycle: the controller's inputs and clock, and its
//! outputs, which `basepush replay --check` reproduces bit for bit. The encoding is
//! lossless for that reason (see [`codec`]).
//!
//! Reading never panics on bad files: see [`Recording::open`] and [`ReadError`].

pub mod codec;
mod cycle;
mod daemon;
mod error;
pub mod live;

mod messages;
pub mod plot;

mod reader;
mod writer;

pub use cycle::{CycleRecord, InputRecord, OutputRecord, RunInfo, cycle_topic, run_info_topic};
pub use daemon::CycleRecorder;
pub use error::{Damage, DamageKind, DecodeError, PlotError, ReadError, WriteError};
pub use messages::{Payload, PayloadKind, ServiceSpec, all_services};
pub use reader::{ChannelInfo, MAGIC, RawMessage, Recording, Stamped};
pub use writer::{ChannelId, DEFAULT_CHUNK_SIZE, PROFILE, RecordingWriter, schema_document};
