//! The hardware-abstraction trait the daemon writes wheel commands through, its
//! configuration and its typed errors (one error enum per operation).

use basepush_dynamics::RobotParams;
use basepush_ipc_types::{CommandMode, DEFAULT_PREFIX, RobotState};

use crate::limits::{ClampCounters, ClampReport};
use basepush_ipc_types::ipc::IpcError;

/// A body-velocity command for the base, as the controller computes it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BaseCommand {
    /// The cycle's time on the injected clock, ns (the tick's time in lockstep).
    pub stamp_ns: u64,
    /// Sequence number; strictly increasing; in lockstep the tick it answers.
    pub seq: u64,
    /// Forward velocity, m/s.
    pub v: f64,
    /// Yaw rate, rad/s.
    pub omega: f64,
    /// Drive, or stop within the base's deceleration limits.
    pub mode: CommandMode,
}

/// What [`Hal::send`] did with one command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SendReport {
    /// The limits applied (request, result, limits hit).
    pub clamp: ClampReport,
    /// Receivers the command reached (0: nobody listens, e.g. the simulator is not up).
    pub receivers: usize,
}

/// Health of the link to the base.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HalHealth {
    /// Feedback is fresh and commands go out.
    Ok,
    /// No feedback has arrived yet (start-up).
    NoFeedback,
    /// The newest feedback is older than the configured timeout.
    StaleFeedback {
        /// Its age, ns.
        age_ns: u64,
    },
    /// The newest feedback is stamped further ahead of now than the feedback
    /// timeout: its clock is off or the stamp forged; it does not count as fresh.
    FutureFeedback {
        /// How far ahead, ns.
        ahead_ns: u64,
    },
    /// The last command could not be delivered.
    SendFailed,
}

impl HalHealth {
    /// True for states the controller must treat as a fault (→ safe stop).
    pub const fn is_fault(&self) -> bool {
        !matches!(self, HalHealth::Ok)
    }
}

/// Counters of one HAL since start.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct HalStats {
    /// The limiter's counters (commands, clamps per limit).
    pub clamps: ClampCounters,
    /// Commands that could not be delivered.
    pub send_failures: u64,
    /// Commands refused before sending (non-finite, sequence not increasing).
    pub refused: u64,
    /// Feedback samples accepted.
    pub feedback_samples: u64,
    /// Feedback samples refused: implausible content, a publisher other than the one
    /// followed, or a sequence number that did not increase.
    pub feedback_rejected: u64,
}

/// Why [`Hal::send`] failed. On every error the command was not sent.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum SendError {
    /// `v` or `ω` is NaN or infinite.
    #[error("command field `{field}` is not finite ({value})")]
    NonFinite {
        /// `"v"` or `"omega"`.
        field: &'static str,
        /// The value.
        value: f64,
    },
    /// The sequence number did not increase.
    #[error("command sequence number went from {previous} to {got}")]
    SeqNotIncreasing {
        /// The last sent one.
        previous: u64,
        /// The refused one.
        got: u64,
    },
    /// The transport refused the sample (shared memory exhausted, broken connection).
    #[error("the command could not be published: {0:?}")]
    Transport(iceoryx2::port::SendError),
}

/// Why [`Hal::stop`] failed.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum StopError {
    /// The sequence number did not increase.
    #[error("stop sequence number went from {previous} to {got}")]
    SeqNotIncreasing {
        /// The last sent one.
        previous: u64,
        /// The refused one.
        got: u64,
    },
    /// The transport refused the sample.
    #[error("the stop command could not be published: {0:?}")]
    Transport(iceoryx2::port::SendError),
}

/// Why [`Hal::feedback`] failed.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum FeedbackError {
    /// The transport failed to deliver samples.
    #[error("feedback could not be received: {0:?}")]
    Transport(iceoryx2::port::ReceiveError),
}

/// Why [`open`] failed.
#[derive(Debug, thiserror::Error)]
pub enum OpenError {
    /// The backend exists in the configuration but not in this build.
    #[error("HAL backend `{backend}` is not available in this build: {reason}")]
    BackendNotAvailable {
        /// Backend name.
        backend: &'static str,
        /// What is missing.
        reason: &'static str,
    },
    /// A configuration value is out of range.
    #[error("HAL configuration `{key}` = {value} is invalid: {allowed}")]
    InvalidConfig {
        /// The key.
        key: &'static str,
        /// Its value, printed.
        value: String,
        /// What is allowed.
        allowed: &'static str,
    },
    /// iceoryx2 resources could not be set up.
    #[error(transparent)]
    Ipc(#[from] IpcError),
}

/// The interface the daemon drives the base through.
///
/// Every call is non-blocking, and after [`open`] none allocates: they run on the
/// real-time thread.
pub trait Hal {
    /// Limits `cmd` to the base's velocity and acceleration limits, converts it to
    /// wheel speeds and sends it. The report says what the limits changed.
    fn send(&mut self, cmd: &BaseCommand) -> Result<SendReport, SendError>;

    /// Asks the base to come to rest within its deceleration limits.
    fn stop(&mut self, stamp_ns: u64, seq: u64) -> Result<SendReport, StopError>;

    /// The newest feedback (wheel odometry) since the previous call, if any.
    fn feedback(&mut self) -> Result<Option<RobotState>, FeedbackError>;

    /// Health at `now_ns` (same clock as the feedback stamps).
    fn health(&self, now_ns: u64) -> HalHealth;

    /// Counters since start.
    fn stats(&self) -> HalStats;

    /// The backend's name, for logs.
    fn backend(&self) -> HalBackend;
}

/// Which base the HAL talks to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum HalBackend {
    /// `basepush-sim` over iceoryx2.
    #[default]
    Sim,
    /// `basepush-tiago-bridge` over iceoryx2 ([`crate::tiago`]).
    Tiago,
}

impl HalBackend {
    /// The name used in configuration files.
    pub const fn as_str(self) -> &'static str {
        match self {
            HalBackend::Sim => "sim",
            HalBackend::Tiago => "tiago",
        }
    }
}

impl core::fmt::Display for HalBackend {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl core::str::FromStr for HalBackend {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "sim" => Ok(HalBackend::Sim),
            "tiago" => Ok(HalBackend::Tiago),
            other => Err(format!(
                "unknown HAL backend `{other}` (allowed: sim, tiago)"
            )),
        }
    }
}

/// Configuration of the HAL.
#[derive(Debug, Clone, PartialEq)]
pub struct HalConfig {
    /// The backend.
    pub backend: HalBackend,
    /// Service-name prefix (see [`basepush_ipc_types::ServiceNames`]).
    pub prefix: String,
    /// The base's geometry and limits.
    pub robot: RobotParams,
    /// Control period, s: the nominal time between commands.
    pub period: f64,
    /// Feedback older than this is a fault, ns.
    pub feedback_timeout_ns: u64,
    /// Name of the HAL's own iceoryx2 node.
    pub node_name: String,
}

impl Default for HalConfig {
    fn default() -> Self {
        Self {
            backend: HalBackend::Sim,
            prefix: DEFAULT_PREFIX.to_owned(),
            robot: RobotParams::pmb2(),
            period: 0.1,
            feedback_timeout_ns: 500_000_000,
            node_name: "basepush-hal".to_owned(),
        }
    }
}

/// Opens the configured backend. The HAL owns an iceoryx2 node of its own, created
/// without signal handlers (the daemon handles its signals); create the HAL on the
/// thread that uses it, since iceoryx2's inter-process ports are not `Send`.
pub fn open(config: &HalConfig) -> Result<Box<dyn Hal>, OpenError> {
    if !(config.period.is_finite() && config.period > 0.0) {
        return Err(OpenError::InvalidConfig {
            key: "period",
            value: config.period.to_string(),
            allowed: "a finite number of seconds > 0",
        });
    }
    match config.backend {
        HalBackend::Sim => Ok(Box::new(crate::sim_backend::SimHal::open(config)?)),
        HalBackend::Tiago => Ok(Box::new(crate::tiago::TiagoHal::open(config)?)),
    }
}
