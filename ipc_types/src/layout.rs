//! The payloads' memory layout as data: size, alignment, iceoryx2 type name and every
//! field's offset, size and kind. Publishers written in other languages (the Python
//! package in `python/`, the C API in `capi/`) declare the same structs by hand; their
//! tests compare them against this description, generated from the Rust definitions
//! with `size_of` / `offset_of!`, so that a payload changed here and not there fails.
//!
//! Nested structs ([`Pose2`], [`Twist2`], [`LatencyStats`]) are flattened into dotted
//! field names (`pose.x`) with offsets from the start of the payload.

use core::mem::{align_of, offset_of, size_of};

use iceoryx2::prelude::ZeroCopySend;

use crate::ipc::{self, Qos};
use crate::{
    BridgeHeartbeat, ControllerStatus, LatencyStats, LockstepTick, ObjectState, Pose2, PushGoal,
    RobotState, SimTruth, Twist2, WheelCommand,
};
use crate::{CommandMode, ContactState, ObjectSource, RobotSource, SafeStopReason, TaskState};

/// The primitive type of one (flattened) field.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FieldKind {
    /// `u64` / `uint64_t` / `ctypes.c_uint64`.
    U64,
    /// `u32` / `uint32_t` / `ctypes.c_uint32`.
    U32,
    /// `f64` / `double` / `ctypes.c_double`.
    F64,
}

impl FieldKind {
    /// The Rust name of the primitive.
    pub const fn as_str(self) -> &'static str {
        match self {
            FieldKind::U64 => "u64",
            FieldKind::U32 => "u32",
            FieldKind::F64 => "f64",
        }
    }
}

/// One flattened field of a payload.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldLayout {
    /// Dotted name, e.g. `pose.theta`.
    pub name: String,
    /// Offset from the start of the payload, bytes.
    pub offset: usize,
    /// Size, bytes.
    pub size: usize,
    /// Primitive type.
    pub kind: FieldKind,
}

/// The layout of one payload type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PayloadLayout {
    /// The Rust struct's name, e.g. `ObjectState`.
    pub rust_name: &'static str,
    /// The name iceoryx2 matches services by (`#[type_name]`), e.g. `basepush::ObjectState`.
    pub type_name: &'static str,
    /// `size_of`, bytes.
    pub size: usize,
    /// `align_of`, bytes.
    pub align: usize,
    /// Every primitive field, in memory order.
    pub fields: Vec<FieldLayout>,
}

/// Collects the fields of one payload.
struct Fields(Vec<FieldLayout>);

impl Fields {
    fn push(&mut self, name: &str, offset: usize, kind: FieldKind) {
        let size = match kind {
            FieldKind::U64 | FieldKind::F64 => 8,
            FieldKind::U32 => 4,
        };
        self.0.push(FieldLayout {
            name: name.to_owned(),
            offset,
            size,
            kind,
        });
    }

    /// A [`Pose2`] at `offset`.
    fn pose(&mut self, name: &str, offset: usize) {
        self.push(
            &format!("{name}.x"),
            offset + offset_of!(Pose2, x),
            FieldKind::F64,
        );
        self.push(
            &format!("{name}.y"),
            offset + offset_of!(Pose2, y),
            FieldKind::F64,
        );
        let theta = offset + offset_of!(Pose2, theta);
        self.push(&format!("{name}.theta"), theta, FieldKind::F64);
    }

    /// A [`Twist2`] at `offset`.
    fn twist(&mut self, name: &str, offset: usize) {
        self.push(
            &format!("{name}.vx"),
            offset + offset_of!(Twist2, vx),
            FieldKind::F64,
        );
        self.push(
            &format!("{name}.vy"),
            offset + offset_of!(Twist2, vy),
            FieldKind::F64,
        );
        let omega = offset + offset_of!(Twist2, omega);
        self.push(&format!("{name}.omega"), omega, FieldKind::F64);
    }

    /// A [`LatencyStats`] at `offset`.
    fn stats(&mut self, name: &str, offset: usize) {
        let f = |n: &str| format!("{name}.{n}");
        self.push(
            &f("p50_ns"),
            offset + offset_of!(LatencyStats, p50_ns),
            FieldKind::U64,
        );
        self.push(
            &f("p99_ns"),
            offset + offset_of!(LatencyStats, p99_ns),
            FieldKind::U64,
        );
        self.push(
            &f("max_ns"),
            offset + offset_of!(LatencyStats, max_ns),
            FieldKind::U64,
        );
    }
}

/// A payload's layout from its fields.
fn layout<T: ZeroCopySend>(rust_name: &'static str, fields: Fields) -> PayloadLayout {
    PayloadLayout {
        rust_name,
        // SAFETY: `type_name` is unsafe only because a wrong override would let two
        // different types connect; reading it has no precondition.
        type_name: unsafe { <T as ZeroCopySend>::type_name() },
        size: size_of::<T>(),
        align: align_of::<T>(),
        fields: fields.0,
    }
}

/// Pushes `name`'s offset in `$ty` with kind `$kind` (a field of the payload itself).
macro_rules! field {
    ($f:ident, $ty:ty, $name:ident, $kind:ident) => {
        $f.push(stringify!($name), offset_of!($ty, $name), FieldKind::$kind)
    };
}

fn robot_state() -> PayloadLayout {
    let mut f = Fields(Vec::new());
    field!(f, RobotState, stamp_ns, U64);
    field!(f, RobotState, seq, U64);
    f.pose("pose", offset_of!(RobotState, pose));
    field!(f, RobotState, v, F64);
    field!(f, RobotState, omega, F64);
    field!(f, RobotState, wheel_left, F64);
    field!(f, RobotState, wheel_right, F64);
    field!(f, RobotState, source, U32);
    field!(f, RobotState, reserved, U32);
    layout::<RobotState>("RobotState", f)
}

fn object_state() -> PayloadLayout {
    let mut f = Fields(Vec::new());
    field!(f, ObjectState, stamp_ns, U64);
    field!(f, ObjectState, seq, U64);
    f.pose("pose", offset_of!(ObjectState, pose));
    f.twist("twist", offset_of!(ObjectState, twist));
    field!(f, ObjectState, valid, U32);
    field!(f, ObjectState, source, U32);
    layout::<ObjectState>("ObjectState", f)
}

fn push_goal() -> PayloadLayout {
    let mut f = Fields(Vec::new());
    field!(f, PushGoal, stamp_ns, U64);
    field!(f, PushGoal, seq, U64);
    field!(f, PushGoal, id, U64);
    f.pose("pose", offset_of!(PushGoal, pose));
    field!(f, PushGoal, pos_tolerance, F64);
    field!(f, PushGoal, yaw_tolerance, F64);
    layout::<PushGoal>("PushGoal", f)
}

fn controller_status() -> PayloadLayout {
    let mut f = Fields(Vec::new());
    field!(f, ControllerStatus, stamp_ns, U64);
    field!(f, ControllerStatus, seq, U64);
    field!(f, ControllerStatus, cycle, U64);
    field!(f, ControllerStatus, goal_id, U64);
    field!(f, ControllerStatus, cancelled_goal_id, U64);
    field!(f, ControllerStatus, task_state, U32);
    field!(f, ControllerStatus, contact_state, U32);
    field!(f, ControllerStatus, safe_stop_reason, U32);
    field!(f, ControllerStatus, qp_iterations, U32);
    field!(f, ControllerStatus, last_solve_ns, U64);
    field!(f, ControllerStatus, deadline_misses, U64);
    field!(f, ControllerStatus, rejected_inputs, U64);
    field!(f, ControllerStatus, rejected_robot, U64);
    field!(f, ControllerStatus, rejected_object, U64);
    field!(f, ControllerStatus, rejected_goal, U64);
    field!(f, ControllerStatus, rejected_marked_invalid, U64);
    field!(f, ControllerStatus, rejected_stamp, U64);
    field!(f, ControllerStatus, rejected_seq, U64);
    field!(f, ControllerStatus, rejected_content, U64);
    field!(f, ControllerStatus, contact_losses, U64);
    field!(f, ControllerStatus, receive_errors, U64);
    field!(f, ControllerStatus, hal_errors, U64);
    field!(f, ControllerStatus, clamped_commands, U64);
    field!(f, ControllerStatus, cost, F64);
    field!(f, ControllerStatus, distance_to_goal, F64);
    field!(f, ControllerStatus, yaw_error, F64);
    f.stats("lateness", offset_of!(ControllerStatus, lateness));
    f.stats("compute", offset_of!(ControllerStatus, compute));
    f.stats("solve", offset_of!(ControllerStatus, solve));
    layout::<ControllerStatus>("ControllerStatus", f)
}

fn sim_truth() -> PayloadLayout {
    let mut f = Fields(Vec::new());
    field!(f, SimTruth, stamp_ns, U64);
    field!(f, SimTruth, seq, U64);
    f.pose("robot", offset_of!(SimTruth, robot));
    field!(f, SimTruth, v, F64);
    field!(f, SimTruth, omega, F64);
    f.pose("object", offset_of!(SimTruth, object));
    f.twist("object_twist", offset_of!(SimTruth, object_twist));
    field!(f, SimTruth, push_force, F64);
    field!(f, SimTruth, in_contact, U32);
    field!(f, SimTruth, reserved, U32);
    layout::<SimTruth>("SimTruth", f)
}

fn lockstep_tick() -> PayloadLayout {
    let mut f = Fields(Vec::new());
    field!(f, LockstepTick, stamp_ns, U64);
    field!(f, LockstepTick, seq, U64);
    field!(f, LockstepTick, period_ns, U64);
    field!(f, LockstepTick, last, U32);
    field!(f, LockstepTick, reserved, U32);
    layout::<LockstepTick>("LockstepTick", f)
}

/// The payloads an external perception or operator process uses: the inputs it
/// publishes (robot and object state, goal), what it reads (controller status, the
/// simulator's truth and lockstep tick), and, for completeness of the check, the wheel
/// command and the bridge heartbeat.
pub fn payload_layouts() -> Vec<PayloadLayout> {
    vec![
        robot_state(),
        object_state(),
        push_goal(),
        controller_status(),
        sim_truth(),
        lockstep_tick(),
        wheel_command(),
        bridge_heartbeat_header(),
    ]
}

fn wheel_command() -> PayloadLayout {
    let mut f = Fields(Vec::new());
    field!(f, WheelCommand, stamp_ns, U64);
    field!(f, WheelCommand, seq, U64);
    field!(f, WheelCommand, left, F64);
    field!(f, WheelCommand, right, F64);
    field!(f, WheelCommand, mode, U32);
    field!(f, WheelCommand, reserved, U32);
    layout::<WheelCommand>("WheelCommand", f)
}

/// The heartbeat's size, alignment and type name only (no SDK writes it).
fn bridge_heartbeat_header() -> PayloadLayout {
    layout::<BridgeHeartbeat>("BridgeHeartbeat", Fields(Vec::new()))
}

/// The `u32` codes other languages mirror: (enum name, [(variant, code)]).
pub fn codes() -> Vec<(&'static str, Vec<(&'static str, u32)>)> {
    fn all<T: Copy>(
        v: &[T],
        name: fn(T) -> &'static str,
        code: fn(T) -> u32,
    ) -> Vec<(&'static str, u32)> {
        v.iter().map(|c| (name(*c), code(*c))).collect()
    }
    vec![
        (
            "RobotSource",
            all(RobotSource::ALL, RobotSource::as_str, RobotSource::code),
        ),
        (
            "ObjectSource",
            all(ObjectSource::ALL, ObjectSource::as_str, ObjectSource::code),
        ),
        (
            "CommandMode",
            all(CommandMode::ALL, CommandMode::as_str, CommandMode::code),
        ),
        (
            "TaskState",
            all(TaskState::ALL, TaskState::as_str, TaskState::code),
        ),
        (
            "ContactState",
            all(ContactState::ALL, ContactState::as_str, ContactState::code),
        ),
        (
            "SafeStopReason",
            all(
                SafeStopReason::ALL,
                SafeStopReason::as_str,
                SafeStopReason::code,
            ),
        ),
    ]
}

/// Every [`Qos`], by the name other languages use for it (an exhaustive match: a new
/// stream kind must be named here, and then in the Python package).
pub fn qos_name(q: Qos) -> &'static str {
    match q {
        Qos::Samples => "samples",
        Qos::Goals => "goals",
        Qos::Commands => "commands",
        Qos::Ticks => "ticks",
    }
}

/// The stream kinds, in [`qos_name`] order.
pub const QOS_ALL: [Qos; 4] = [Qos::Samples, Qos::Goals, Qos::Commands, Qos::Ticks];

/// The services' settings as JSON (what `ipc::open_service` creates and requires):
/// `{"protocol": {"key", "version"}, "qos": {"samples": {"buffer", "history",
/// "max_publishers"}, …, "max_subscribers", "max_nodes"}}` without the outer braces.
fn services_json() -> String {
    let kinds: Vec<String> = QOS_ALL
        .iter()
        .map(|&q| {
            format!(
                "\"{}\": {{\"buffer\": {}, \"history\": {}, \"max_publishers\": {}}}",
                qos_name(q),
                q.buffer_size(),
                q.history_size(),
                q.max_publishers()
            )
        })
        .collect();
    format!(
        "\"protocol\": {{\"key\": \"{}\", \"version\": \"{}\"}},\n\"qos\": {{{}, \
         \"max_subscribers\": {}, \"max_nodes\": {}}}",
        ipc::PROTOCOL_KEY,
        ipc::PROTOCOL_VERSION,
        kinds.join(", "),
        ipc::MAX_SUBSCRIBERS,
        ipc::MAX_NODES
    )
}

/// [`payload_layouts`], [`codes`] and the services' settings as JSON: `{"payloads":
/// [{"rust_name", "type_name", "size", "align", "fields": [{"name", "offset", "size",
/// "kind"}]}], "codes": {"TaskState": {"Idle": 0, …}, …}, "protocol": {…}, "qos":
/// {…}}`.
pub fn layouts_json() -> String {
    let payloads: Vec<String> = payload_layouts()
        .iter()
        .map(|p| {
            let fields: Vec<String> = p
                .fields
                .iter()
                .map(|f| {
                    format!(
                        "{{\"name\": \"{}\", \"offset\": {}, \"size\": {}, \"kind\": \"{}\"}}",
                        f.name,
                        f.offset,
                        f.size,
                        f.kind.as_str()
                    )
                })
                .collect();
            format!(
                "{{\"rust_name\": \"{}\", \"type_name\": \"{}\", \"size\": {}, \"align\": {}, \
                 \"fields\": [{}]}}",
                p.rust_name,
                p.type_name,
                p.size,
                p.align,
                fields.join(", ")
            )
        })
        .collect();
    let codes: Vec<String> = codes()
        .iter()
        .map(|(name, variants)| {
            let v: Vec<String> = variants
                .iter()
                .map(|(n, c)| format!("\"{n}\": {c}"))
                .collect();
            format!("\"{name}\": {{{}}}", v.join(", "))
        })
        .collect();
    format!(
        "{{\"payloads\": [\n{}\n],\n\"codes\": {{{}}},\n{}}}\n",
        payloads.join(",\n"),
        codes.join(", "),
        services_json()
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The flattened fields tile each payload exactly: no gap, no overlap, nothing
    /// past the end. A field added to a Rust payload and not here fails this test.
    #[test]
    fn fields_cover_each_payload_without_gaps() {
        for p in payload_layouts() {
            if p.fields.is_empty() {
                continue;
            }
            let mut end = 0;
            for f in &p.fields {
                assert_eq!(
                    f.offset, end,
                    "{}: gap or overlap before {}",
                    p.rust_name, f.name
                );
                end = f.offset + f.size;
            }
            assert_eq!(end, p.size, "{}: fields end at {end}", p.rust_name);
        }
    }

    #[test]
    fn type_names_are_the_services_names() {
        let l = payload_layouts();
        let names: Vec<_> = l.iter().map(|p| p.type_name).collect();
        assert!(names.contains(&"basepush::ObjectState"), "{names:?}");
        assert!(names.contains(&"basepush::RobotState"), "{names:?}");
        assert!(
            names.iter().all(|n| n.starts_with("basepush::")),
            "{names:?}"
        );
    }

    #[test]
    fn json_names_every_payload() {
        let j = layouts_json();
        for p in payload_layouts() {
            assert!(j.contains(&format!("\"type_name\": \"{}\"", p.type_name)));
        }
        assert!(
            j.contains("\"name\": \"pose.theta\", \"offset\": 32"),
            "{j}"
        );
        assert!(
            j.contains("\"samples\": {\"buffer\": 64, \"history\": 1, \"max_publishers\": 1}"),
            "{j}"
        );
        assert!(j.contains("\"key\": \"basepush.protocol\""), "{j}");
    }
}
