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

/// Most publishers one service admits.
pub const MAX_PUBLISHERS: usize = 4;
/// Most subscribers one service admits.
pub const MAX_SUBSCRIBERS: usize = 16;
/// Most nodes that may hold one service open.
pub const MAX_NODES: usize = 32;

/// The quality of service of a stream, chosen by how it is consumed: it fixes the
/// subscriber buffer and the history of its service (port counts are the same for all).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Qos {
    /// Sensor samples and truth, read for their latest value: a buffer that takes one
    /// lockstep tick's burst (at 100 Hz and a 0.1 s period, ten samples) and a history
    /// of one so that a late subscriber sees the newest sample at once.
    Samples,
    /// Wheel commands: every one counts, none may come from before the subscriber
    /// existed (a restarted simulator must not act on a dead controller's command), so
    /// no history.
    Commands,
    /// Lockstep ticks: history one, so that a controller started after the simulator
    /// still sees the tick it is waited for.
    Ticks,
}

impl Qos {
    /// Subscriber buffer size of the service.
    pub const fn buffer_size(self) -> usize {
        match self {
            Qos::Samples => 64,
            Qos::Commands => 16,
            Qos::Ticks => 8,
        }
    }

    /// History size of the service.
    pub const fn history_size(self) -> usize {
        match self {
            Qos::Samples | Qos::Ticks => 1,
            Qos::Commands => 0,
        }
    }
}

/// Failure to set up iceoryx2 resources. Variants keep iceoryx2's own error.
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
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

/// Removes the resources of every node whose process died (SIGKILL, crash), so that a
/// restarted process opens its services as if nobody had died. iceoryx2 also does this
/// at node creation; calling it explicitly makes it visible and counted.
pub fn cleanup_dead_nodes() -> CleanupReport {
    let mut report = CleanupReport::default();
    let listed = IpcNode::list(Config::global_config(), |state| {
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
        .name(&node_name)
        .signal_handling_mode(mode)
        .create::<IpcService>()
        .map_err(|source| IpcError::Node {
            name: name.to_owned(),
            source,
        })
}

/// Opens, or creates, the publish-subscribe service `name` for payload `T` with the
/// quality of service `qos`.
pub fn open_service<T>(node: &IpcNode, name: &str, qos: Qos) -> Result<IpcPubSub<T>, IpcError>
where
    T: Debug + ZeroCopySend + 'static,
{
    let service_name = ServiceName::new(name).map_err(|source| IpcError::InvalidServiceName {
        name: name.to_owned(),
        source,
    })?;
    node.service_builder(&service_name)
        .publish_subscribe::<T>()
        .max_publishers(MAX_PUBLISHERS)
        .max_subscribers(MAX_SUBSCRIBERS)
        .max_nodes(MAX_NODES)
        .subscriber_max_buffer_size(qos.buffer_size())
        .history_size(qos.history_size())
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|source| IpcError::Service {
            name: name.to_owned(),
            source,
        })
}

/// Opens the existing publish-subscribe service `name` for payload `T` with whatever
/// settings its creator gave it. For observers only (the recorder): a service that
/// [`open_service`] refuses was created by a process that does not use this module.
pub fn open_existing_service<T>(node: &IpcNode, name: &str) -> Result<IpcPubSub<T>, IpcError>
where
    T: Debug + ZeroCopySend + 'static,
{
    let service_name = ServiceName::new(name).map_err(|source| IpcError::InvalidServiceName {
        name: name.to_owned(),
        source,
    })?;
    node.service_builder(&service_name)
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
