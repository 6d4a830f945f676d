//! iceoryx2 plumbing shared by every basepush process and the tests: node
//! creation with dead-node clean-up, and one place that states each service's
//! quality of service, so that whichever process creates a service creates it the
//! same way.
//!
//! iceoryx2's defaults are too tight for us (2 publishers, 8 subscribers, a buffer of
//! 2, no history): a test, a plotter and the daemon may all listen to one stream, and a
//! lockstep tick delivers up to ten samples of one stream at once.

use core::fmt::Debug;

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::attribute::{AttributeKey, AttributeValue};
use iceoryx2::service::port_factory::PortFactory as _;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;

/// The iceoryx2 service flavour every basepush process uses (inter-process, one thread).
pub type IpcService = ipc::Service;
/// A node of [`IpcService`].
pub type IpcNode = Node<IpcService>;
/// A publisher of payload `T`.
pub type IpcPublisher<T> = Publisher<IpcService, T, ()>;
/// A subscriber of payload `T`.
pub type IpcSubscriber<T> = Subscriber<IpcService, T, ()>;
/// A publish-subscribe service of payload `T`.
pub type IpcPubSub<T> = PortFactory<IpcService, T, ()>;

/// Most publishers any one service admits (the goal service, [`Qos::Goals`]); the
/// daemon's per-publisher sequence guards hold this many.
pub const MAX_PUBLISHERS: usize = 4;
/// The key of the attribute every basepush service carries, whose value is
/// [`PROTOCOL_VERSION`].
pub const PROTOCOL_KEY: &str = "basepush.protocol";
/// The version of the meaning of basepush's payloads and services. iceoryx2 already
/// refuses a payload of another type name, size or alignment; this catches a change
/// of meaning with the same layout (a unit, a frame, a code). Bump it with such a
/// change: processes of two versions then refuse each other's services by name
/// instead of misreading them.
pub const PROTOCOL_VERSION: &str = "1";
/// Most subscribers one service admits.
pub const MAX_SUBSCRIBERS: usize = 16;
/// Most nodes that may hold one service open.
pub const MAX_NODES: usize = 32;

/// The quality of service of a stream, chosen by how it is consumed and who feeds it:
/// it fixes the subscriber buffer, the history and how many publishers its service
/// admits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Qos {
    /// Sensor samples and truth, read for their latest value: a buffer that takes one
    /// lockstep tick's burst (at 100 Hz and a 0.1 s period, ten samples) and a history
    /// of one so that a late subscriber sees the newest sample at once. One publisher:
    /// each such stream has one source (the simulator, the bridge, one perception
    /// process, the daemon), so a stray second publisher on the same prefix is refused
    /// at connection instead of feeding the controller.
    Samples,
    /// Push goals: as [`Qos::Samples`], but several operators' tools (`basepush goal`,
    /// a scenario, a task planner) may hold a publisher at once:
    /// [`MAX_PUBLISHERS`].
    Goals,
    /// Wheel commands: every one counts, none may come from before the subscriber
    /// existed (a restarted simulator must not act on a dead controller's command), so
    /// no history. One publisher: the one controller.
    Commands,
    /// Lockstep ticks: history one, so that a controller started after the simulator
    /// still sees the tick it is waited for. One publisher: the simulator.
    Ticks,
}

impl Qos {
    /// Subscriber buffer size of the service.
    pub const fn buffer_size(self) -> usize {
        match self {
            Qos::Samples | Qos::Goals => 64,
            Qos::Commands => 16,
            Qos::Ticks => 8,
        }
    }

    /// History size of the service.
    pub const fn history_size(self) -> usize {
        match self {
            Qos::Samples | Qos::Goals | Qos::Ticks => 1,
            Qos::Commands => 0,
        }
    }

    /// Publishers the service admits.
    pub const fn max_publishers(self) -> usize {
        match self {
            Qos::Goals => MAX_PUBLISHERS,
            Qos::Samples | Qos::Commands | Qos::Ticks => 1,
        }
    }
}

/// Failure to set up iceoryx2 resources. Variants keep iceoryx2's own error.
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    /// The iceoryx2 configuration file named by [`ICEORYX2_CONFIG_ENV`] could not be
    /// loaded.
    #[error(
        "cannot load the iceoryx2 configuration {path} (named by ${ICEORYX2_CONFIG_ENV}): {reason}"
    )]
    Config {
        /// The file.
        path: String,
        /// Why.
        reason: String,
    },
    /// A node or service name is not a valid iceoryx2 name.
    #[error("`{name}` is not a valid iceoryx2 name: {source:?}")]
    InvalidName {
        /// The rejected name.
        name: String,
        /// iceoryx2's reason.
        source: SemanticStringError,
    },
    /// A service name is not a valid iceoryx2 service name.
    #[error("`{name}` is not a valid iceoryx2 service name: {source:?}")]
    InvalidServiceName {
        /// The rejected name.
        name: String,
        /// iceoryx2's reason.
        source: iceoryx2::service::service_name::ServiceNameError,
    },
    /// The node could not be created.
    #[error("cannot create iceoryx2 node `{name}`: {source:?}")]
    Node {
        /// Node name.
        name: String,
        /// iceoryx2's reason.
        source: iceoryx2::node::NodeCreationFailure,
    },
    /// The service could not be opened or created (often: another process created it
    /// with other settings or payload type).
    #[error("cannot open or create service `{name}`: {source:?}")]
    Service {
        /// Service name.
        name: String,
        /// iceoryx2's reason.
        source: iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenOrCreateError,
    },
    /// The service exists with settings other than basepush's for its stream
    /// (created by another process with larger limits, another history, or without
    /// basepush's protocol attribute): refused rather than used with its values.
    #[error(
        "service `{name}` exists with {setting} = {found}, but basepush uses {expected} \
         (another process created it with other settings; stop that process, or give \
         basepush another service prefix)"
    )]
    Incompatible {
        /// Service name.
        name: String,
        /// Which setting differs.
        setting: &'static str,
        /// basepush's value.
        expected: usize,
        /// The existing service's value.
        found: usize,
    },
    /// basepush's protocol attribute could not be defined (never, with iceoryx2's
    /// limits: one short attribute).
    #[error("cannot define the `{PROTOCOL_KEY}` attribute: {source}")]
    Attribute {
        /// iceoryx2's reason.
        source: iceoryx2::service::attribute::AttributeDefinitionError,
    },
    /// An existing service could not be opened as it is.
    #[error("cannot open service `{name}`: {source:?}")]
    OpenExisting {
        /// Service name.
        name: String,
        /// iceoryx2's reason.
        source: iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError,
    },
    /// A publisher could not be created.
    #[error("cannot create a publisher on `{name}`: {source:?}")]
    Publisher {
        /// Service name.
        name: String,
        /// iceoryx2's reason.
        source: iceoryx2::port::publisher::PublisherCreateError,
    },
    /// A subscriber could not be created.
    #[error("cannot create a subscriber on `{name}`: {source:?}")]
    Subscriber {
        /// Service name.
        name: String,
        /// iceoryx2's reason.
        source: iceoryx2::port::subscriber::SubscriberCreateError,
    },
}

/// What the dead-node clean-up at start found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CleanupReport {
    /// Dead nodes whose resources were removed.
    pub removed: u64,
    /// Dead nodes that could not be removed (permissions, or another process is on it).
    pub failed: u64,
}

/// The environment variable that names an iceoryx2 configuration file for every
/// basepush process (e.g. another shared-memory root for a second installation).
pub const ICEORYX2_CONFIG_ENV: &str = "BASEPUSH_ICEORYX2_CONFIG";

/// The iceoryx2 configuration every basepush process uses: the file named by
/// [`ICEORYX2_CONFIG_ENV`] when it is set, else iceoryx2's built-in defaults, given
/// explicitly.
///
/// iceoryx2 would otherwise look for a file itself (`config/iceoryx2.toml` relative
/// to the working directory, then the user's and `/etc/iceoryx2/`) and, finding
/// none, open every process's output with a warning that a default config is used.
/// Choosing it explicitly means that every process of one installation (daemon,
/// simulator, bridge, perception publishers started from any directory) agrees on
/// the shared-memory root and naming, whatever file lies in its working directory:
/// give them all the same [`ICEORYX2_CONFIG_ENV`] (the systemd units' `Environment=`)
/// or none.
pub fn iceoryx2_config() -> Result<&'static Config, IpcError> {
    // (file, reason) of a failed load, kept so that every caller gets the error
    static CONFIG: std::sync::OnceLock<Result<Config, (String, String)>> =
        std::sync::OnceLock::new();
    let loaded = CONFIG.get_or_init(|| match std::env::var_os(ICEORYX2_CONFIG_ENV) {
        None => Ok(Config::default()),
        Some(path) => {
            let shown = path.to_string_lossy().into_owned();
            let file = FilePath::new(path.as_encoded_bytes())
                .map_err(|e| (shown.clone(), format!("not a usable file path: {e:?}")))?;
            Config::from_file(&file).map_err(|e| (shown, format!("{e:?}")))
        }
    });
    loaded.as_ref().map_err(|(path, reason)| IpcError::Config {
        path: path.clone(),
        reason: reason.clone(),
    })
}

/// Removes the resources of every node whose process died (SIGKILL, crash), so that a
/// restarted process opens its services as if nobody had died. iceoryx2 also does this
/// at node creation; calling it explicitly makes it visible and counted.
pub fn cleanup_dead_nodes() -> CleanupReport {
    let mut report = CleanupReport::default();
    let Ok(config) = iceoryx2_config() else {
        report.failed += 1;
        return report;
    };
    let listed = IpcNode::list(config, |state| {
        if let NodeState::Dead(view) = state {
            match view.try_remove_stale_resources() {
                Ok(()) => report.removed += 1,
                Err(_) => report.failed += 1,
            }
        }
        CallbackProgression::Continue
    });
    if listed.is_err() {
        report.failed += 1;
    }
    report
}

/// Creates a node named `name`. `handle_signals`: let iceoryx2 catch SIGINT/SIGTERM
/// (its `Node::wait` then reports them, once); a process that handles its own
/// signals, and any library, passes `false`.
pub fn create_node(name: &str, handle_signals: bool) -> Result<IpcNode, IpcError> {
    let node_name = NodeName::new(name).map_err(|source| IpcError::InvalidName {
        name: name.to_owned(),
        source,
    })?;
    let mode = if handle_signals {
        SignalHandlingMode::HandleTerminationRequests
    } else {
        SignalHandlingMode::Disabled
    };
    NodeBuilder::new()
        .config(iceoryx2_config()?)
        .name(&node_name)
        .signal_handling_mode(mode)
        .create::<IpcService>()
        .map_err(|source| IpcError::Node {
            name: name.to_owned(),
            source,
        })
}

fn service_name(name: &str) -> Result<ServiceName, IpcError> {
    ServiceName::new(name).map_err(|source| IpcError::InvalidServiceName {
        name: name.to_owned(),
        source,
    })
}

/// The attribute every basepush service carries: ([`PROTOCOL_KEY`],
/// [`PROTOCOL_VERSION`]) as iceoryx2 values (for tools that create a service
/// themselves, and for tests).
pub fn protocol_attribute() -> Result<(AttributeKey, AttributeValue), IpcError> {
    let invalid = |text: &'static str| {
        move |source| IpcError::InvalidName {
            name: text.to_owned(),
            source,
        }
    };
    let key = AttributeKey::new(PROTOCOL_KEY.as_bytes()).map_err(invalid(PROTOCOL_KEY))?;
    let value =
        AttributeValue::new(PROTOCOL_VERSION.as_bytes()).map_err(invalid(PROTOCOL_VERSION))?;
    Ok((key, value))
}

/// The attributes every basepush service is created with and required to have.
fn protocol_attributes() -> Result<AttributeVerifier, IpcError> {
    let (key, value) = protocol_attribute()?;
    AttributeVerifier::new()
        .require(&key, &value)
        .map_err(|source| IpcError::Attribute { source })
}

/// Opens, or creates, the publish-subscribe service `name` for payload `T` with the
/// quality of service `qos`.
///
/// A service that exists with other settings than `qos`'s (more publishers, another
/// buffer or history, another protocol version) is refused with
/// [`IpcError::Incompatible`] or [`IpcError::Service`]: iceoryx2 alone would open a
/// service with larger limits silently, and a stray process could then admit more
/// publishers than the stream has sources.
pub fn open_service<T>(node: &IpcNode, name: &str, qos: Qos) -> Result<IpcPubSub<T>, IpcError>
where
    T: Debug + ZeroCopySend + 'static,
{
    let service = node
        .service_builder(&service_name(name)?)
        .publish_subscribe::<T>()
        .max_publishers(qos.max_publishers())
        .max_subscribers(MAX_SUBSCRIBERS)
        .max_nodes(MAX_NODES)
        .subscriber_max_buffer_size(qos.buffer_size())
        .history_size(qos.history_size())
        .enable_safe_overflow(true)
        .open_or_create_with_attributes(&protocol_attributes()?)
        .map_err(|source| IpcError::Service {
            name: name.to_owned(),
            source,
        })?;
    let c = service.static_config();
    for (setting, expected, found) in [
        ("max_publishers", qos.max_publishers(), c.max_publishers()),
        ("max_subscribers", MAX_SUBSCRIBERS, c.max_subscribers()),
        ("max_nodes", MAX_NODES, c.max_nodes()),
        ("history_size", qos.history_size(), c.history_size()),
        (
            "subscriber_max_buffer_size",
            qos.buffer_size(),
            c.subscriber_max_buffer_size(),
        ),
    ] {
        if expected != found {
            return Err(IpcError::Incompatible {
                name: name.to_owned(),
                setting,
                expected,
                found,
            });
        }
    }
    Ok(service)
}

/// Opens the existing publish-subscribe service `name` for payload `T` with whatever
/// settings its creator gave it. For observers only (the recorder): a service that
/// [`open_service`] refuses was created by a process that does not use this module.
pub fn open_existing_service<T>(node: &IpcNode, name: &str) -> Result<IpcPubSub<T>, IpcError>
where
    T: Debug + ZeroCopySend + 'static,
{
    node.service_builder(&service_name(name)?)
        .publish_subscribe::<T>()
        .open()
        .map_err(|source| IpcError::OpenExisting {
            name: name.to_owned(),
            source,
        })
}

/// A publisher on a service opened with [`open_service`].
pub fn publisher<T>(service: &IpcPubSub<T>, name: &str) -> Result<IpcPublisher<T>, IpcError>
where
    T: Debug + ZeroCopySend + 'static,
{
    service
        .publisher_builder()
        .create()
        .map_err(|source| IpcError::Publisher {
            name: name.to_owned(),
            source,
        })
}

/// A subscriber on a service opened with [`open_service`], with the service's buffer.
pub fn subscriber<T>(service: &IpcPubSub<T>, name: &str) -> Result<IpcSubscriber<T>, IpcError>
where
    T: Debug + ZeroCopySend + 'static,
{
    service
        .subscriber_builder()
        .create()
        .map_err(|source| IpcError::Subscriber {
            name: name.to_owned(),
            source,
        })
}

/// Publishes one copy of `value`; returns the number of subscribers reached.
pub fn send<T>(publisher: &IpcPublisher<T>, value: T) -> Result<usize, iceoryx2::port::SendError>
where
    T: Debug + ZeroCopySend + 'static,
{
    publisher.send_copy(value)
}

/// Receives every pending sample and returns the newest (latest-value semantics).
pub fn receive_latest<T>(
    subscriber: &IpcSubscriber<T>,
) -> Result<Option<T>, iceoryx2::port::ReceiveError>
where
    T: Debug + ZeroCopySend + Copy + 'static,
{
    let mut latest = None;
    while let Some(sample) = subscriber.receive()? {
        latest = Some(*sample.payload());
    }
    Ok(latest)
}
