//! C API for perception processes written in C or C++: open a client on a service
//! prefix, publish the box's or the robot's state with its stamp, read the
//! controller's status (and the simulator's truth), close. The header is
//! `capi/include/basepush.h`; `capi/examples/sim_perception.c` is a complete
//! perception process for `basepush-sim --no-object-state`.
//!
//! Every entry point returns a status code, checks its pointers, and catches panics
//! at the boundary (unwinding into C is undefined behaviour), so a bad argument gives
//! an error code, never a crash. The payload structs are the Rust ones
//! ([`basepush_ipc_types`]); the header declares them field for field and a test
//! compares the two layouts.

use core::ffi::{CStr, c_char, c_int};
use std::panic::{AssertUnwindSafe, catch_unwind};

use basepush_ipc_types::ipc::{self, IpcNode, IpcPubSub, IpcPublisher, IpcSubscriber, Qos};
use basepush_ipc_types::{
    ControllerStatus, InputBounds, ObjectState, RobotState, ServiceNames, SimTruth, Validate,
};
use iceoryx2::prelude::ZeroCopySend;

/// Success.
pub const BP_OK: c_int = 0;
/// A required pointer was NULL.
pub const BP_ERR_NULL: c_int = 1;
/// The prefix or node name is not valid UTF-8, empty, or not a valid iceoryx2 name.
pub const BP_ERR_NAME: c_int = 2;
/// iceoryx2 could not create the node, service or port.
pub const BP_ERR_IPC: c_int = 3;
/// Publishing failed.
pub const BP_ERR_SEND: c_int = 4;
/// The sample fails the daemon's content checks.
pub const BP_ERR_INVALID: c_int = 5;
/// Nothing new to read.
pub const BP_NO_DATA: c_int = 6;
/// A panic was caught at the boundary.
pub const BP_ERR_INTERNAL: c_int = 7;

/// A publisher with the service that holds it open.
struct Port<T: core::fmt::Debug + ZeroCopySend + 'static> {
    publisher: IpcPublisher<T>,
    _service: IpcPubSub<T>,
    seq: u64,
}

/// A subscriber with its service.
struct Reader<T: core::fmt::Debug + ZeroCopySend + 'static> {
    subscriber: IpcSubscriber<T>,
    _service: IpcPubSub<T>,
}

/// The opaque `bp_client`. Fields drop in order: ports first, then the node.
pub struct Client {
    object: Option<Port<ObjectState>>,
    robot: Option<Port<RobotState>>,
    status: Option<Reader<ControllerStatus>>,
    truth: Option<Reader<SimTruth>>,
    names: ServiceNames,
    node: IpcNode,
}

/// Runs `f`, turning a panic into [`BP_ERR_INTERNAL`].
fn guarded(f: impl FnOnce() -> c_int) -> c_int {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or(BP_ERR_INTERNAL)
}

/// A valid UTF-8 name from a C string, else `None`.
///
/// # Safety
/// `s` is NULL or a NUL-terminated string.
unsafe fn name(s: *const c_char) -> Option<String> {
    if s.is_null() {
        return None;
    }
    // SAFETY: non-null and NUL-terminated by the caller's contract.
    let s = unsafe { CStr::from_ptr(s) }.to_str().ok()?;
    let ok = !s.is_empty() && !s.ends_with('/') && !s.contains(char::is_whitespace);
    ok.then(|| s.to_owned())
}

fn report(what: &str, e: impl core::fmt::Display) -> c_int {
    // The C caller has no other channel for iceoryx2's reason; one line on stderr.
    eprintln!("basepush_capi: {what}: {e}");
    BP_ERR_IPC
}

/// Opens a client on the services under `prefix`; `node_name` may be NULL.
///
/// # Safety
/// `prefix` and `node_name` are NULL or NUL-terminated strings; `out` is NULL or
/// points to writable storage for one pointer.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn bp_open(
    prefix: *const c_char,
    node_name: *const c_char,
    out: *mut *mut Client,
) -> c_int {
    guarded(|| {
        if prefix.is_null() || out.is_null() {
            return BP_ERR_NULL;
        }
        // SAFETY: the caller's contract.
        let Some(prefix) = (unsafe { name(prefix) }) else {
            return BP_ERR_NAME;
        };
        let node_name = if node_name.is_null() {
            format!("basepush-c-{}", std::process::id())
        } else {
            // SAFETY: the caller's contract.
            match unsafe { name(node_name) } {
                Some(n) => n,
                None => return BP_ERR_NAME,
            }
        };
        // An invalid service name would only show at the first publish: check now.
        let names = ServiceNames::new(prefix);
        if iceoryx2::prelude::ServiceName::new(&names.object_state()).is_err() {
            return BP_ERR_NAME;
        }
        let node = match ipc::create_node(&node_name, false) {
            Ok(n) => n,
            Err(e @ ipc::IpcError::InvalidName { .. }) => {
                eprintln!("basepush_capi: {e}");
                return BP_ERR_NAME;
            }
            Err(e) => return report("bp_open", e),
        };
        let client = Box::new(Client {
            object: None,
            robot: None,
            status: None,
            truth: None,
            names,
            node,
        });
        // SAFETY: `out` is non-null and writable by the caller's contract.
        unsafe { out.write(Box::into_raw(client)) };
        BP_OK
    })
}

fn open_port<T: core::fmt::Debug + ZeroCopySend + 'static>(
    node: &IpcNode,
    name: &str,
) -> Result<Port<T>, ipc::IpcError> {
    let service = ipc::open_service::<T>(node, name, Qos::Samples)?;
    let publisher = ipc::publisher(&service, name)?;
    Ok(Port {
        publisher,
        _service: service,
        seq: 0,
    })
}

fn open_reader<T: core::fmt::Debug + ZeroCopySend + 'static>(
    node: &IpcNode,
    name: &str,
) -> Result<Reader<T>, ipc::IpcError> {
    let service = ipc::open_service::<T>(node, name, Qos::Samples)?;
    let subscriber = ipc::subscriber(&service, name)?;
    Ok(Reader {
        subscriber,
        _service: service,
    })
}

/// Publishes `value` (seq 0 → the port's next number) on the lazily opened `port`.
fn publish<T>(
    port: &mut Option<Port<T>>,
    node: &IpcNode,
    name: &str,
    mut value: T,
    seq: impl Fn(&mut T) -> &mut u64,
) -> c_int
where
    T: core::fmt::Debug + ZeroCopySend + Copy + 'static,
{
    if port.is_none() {
        match open_port::<T>(node, name) {
            Ok(p) => *port = Some(p),
            Err(e) => return report("opening a publisher", e),
        }
    }
    let Some(p) = port.as_mut() else {
        return BP_ERR_INTERNAL;
    };
    let s = seq(&mut value);
    if *s == 0 {
        *s = p.seq + 1;
    }
    p.seq = *s;
    match ipc::send(&p.publisher, value) {
        Ok(_) => BP_OK,
        Err(e) => {
            eprintln!("basepush_capi: publishing on {name}: {e:?}");
            BP_ERR_SEND
        }
    }
}

/// Publishes the box's state on `<prefix>/object_state`.
///
/// # Safety
/// `client` is NULL or a live handle from [`bp_open`]; `state` is NULL or points to a
/// `bp_object_state`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn bp_publish_object(
    client: *mut Client,
    state: *const ObjectState,
) -> c_int {
    guarded(|| {
        // SAFETY: the caller's contract; both checked for NULL.
        let (Some(c), Some(s)) = (unsafe { client.as_mut() }, unsafe { state.as_ref() }) else {
            return BP_ERR_NULL;
        };
        let name = c.names.object_state();
        publish(&mut c.object, &c.node, &name, *s, |v| &mut v.seq)
    })
}

/// Publishes the robot's state on `<prefix>/robot_state`.
///
/// # Safety
/// As [`bp_publish_object`], with a `bp_robot_state`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn bp_publish_robot(client: *mut Client, state: *const RobotState) -> c_int {
    guarded(|| {
        // SAFETY: the caller's contract; both checked for NULL.
        let (Some(c), Some(s)) = (unsafe { client.as_mut() }, unsafe { state.as_ref() }) else {
            return BP_ERR_NULL;
        };
        let name = c.names.robot_state();
        publish(&mut c.robot, &c.node, &name, *s, |v| &mut v.seq)
    })
}

fn check<T: Validate>(state: Option<&T>) -> c_int {
    match state {
        None => BP_ERR_NULL,
        Some(s) => match s.validate(&InputBounds::default()) {
            Ok(()) => BP_OK,
            Err(_) => BP_ERR_INVALID,
        },
    }
}

/// The daemon's content checks of a box state, with its default limits.
///
/// # Safety
/// `state` is NULL or points to a `bp_object_state`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn bp_check_object(state: *const ObjectState) -> c_int {
    // SAFETY: the caller's contract.
    guarded(|| check(unsafe { state.as_ref() }))
}

/// The daemon's content checks of a robot state, with its default limits.
///
/// # Safety
/// `state` is NULL or points to a `bp_robot_state`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn bp_check_robot(state: *const RobotState) -> c_int {
    // SAFETY: the caller's contract.
    guarded(|| check(unsafe { state.as_ref() }))
}

/// The newest sample of the lazily opened `reader` into `out`.
fn read<T>(reader: &mut Option<Reader<T>>, node: &IpcNode, name: &str, out: &mut T) -> c_int
where
    T: core::fmt::Debug + ZeroCopySend + Copy + 'static,
{
    if reader.is_none() {
        match open_reader::<T>(node, name) {
            Ok(r) => *reader = Some(r),
            Err(e) => return report("opening a subscriber", e),
        }
    }
    let Some(r) = reader.as_ref() else {
        return BP_ERR_INTERNAL;
    };
    match ipc::receive_latest(&r.subscriber) {
        Ok(Some(v)) => {
            *out = v;
            BP_OK
        }
        Ok(None) => BP_NO_DATA,
        Err(e) => report("receiving", format!("{e:?}")),
    }
}

/// The newest ControllerStatus since the last call.
///
/// # Safety
/// `client` is NULL or a live handle; `out` is NULL or points to writable storage
/// for a `bp_controller_status`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn bp_read_status(client: *mut Client, out: *mut ControllerStatus) -> c_int {
    guarded(|| {
        // SAFETY: the caller's contract; both checked for NULL.
        let (Some(c), Some(o)) = (unsafe { client.as_mut() }, unsafe { out.as_mut() }) else {
            return BP_ERR_NULL;
        };
        let name = c.names.controller_status();
        read(&mut c.status, &c.node, &name, o)
    })
}

/// The newest SimTruth since the last call.
///
/// # Safety
/// As [`bp_read_status`], with a `bp_sim_truth`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn bp_read_truth(client: *mut Client, out: *mut SimTruth) -> c_int {
    guarded(|| {
        // SAFETY: the caller's contract; both checked for NULL.
        let (Some(c), Some(o)) = (unsafe { client.as_mut() }, unsafe { out.as_mut() }) else {
            return BP_ERR_NULL;
        };
        let name = c.names.sim_truth();
        read(&mut c.truth, &c.node, &name, o)
    })
}

/// Closes a client; NULL is ignored.
///
/// # Safety
/// `client` is NULL or a handle from [`bp_open`] not closed before.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn bp_close(client: *mut Client) {
    if client.is_null() {
        return;
    }
    // SAFETY: a handle from bp_open (Box::into_raw), closed once by the contract.
    let b = unsafe { Box::from_raw(client) };
    // Dropping iceoryx2 ports does not panic in practice; never unwind into C.
    let _ = catch_unwind(AssertUnwindSafe(move || drop(b)));
}

/// `CLOCK_MONOTONIC` now, ns: the clock the daemon judges stamps on (realtime).
#[unsafe(no_mangle)]
pub extern "C" fn bp_monotonic_ns() -> u64 {
    basepush_ipc_types::clock::monotonic_ns()
}

/// A static, NUL-terminated description of a status code.
#[unsafe(no_mangle)]
pub extern "C" fn bp_status_str(status: c_int) -> *const c_char {
    let s: &'static CStr = match status {
        BP_OK => c"ok",
        BP_ERR_NULL => c"a required pointer is NULL",
        BP_ERR_NAME => c"invalid prefix or node name",
        BP_ERR_IPC => c"iceoryx2 could not set up the port",
        BP_ERR_SEND => c"publishing failed",
        BP_ERR_INVALID => c"the sample fails the daemon's content checks",
        BP_NO_DATA => c"no new sample",
        BP_ERR_INTERNAL => c"internal error",
        _ => c"unknown status code",
    };
    s.as_ptr()
}

#[cfg(test)]
mod tests {
    use super::*;
    use basepush_ipc_types::Pose2;

    #[test]
    fn bad_arguments_give_error_codes() {
        let mut c: *mut Client = std::ptr::null_mut();
        unsafe {
            assert_eq!(
                bp_open(std::ptr::null(), std::ptr::null(), &mut c),
                BP_ERR_NULL
            );
            assert_eq!(
                bp_open(c"p".as_ptr(), std::ptr::null(), std::ptr::null_mut()),
                BP_ERR_NULL
            );
            assert_eq!(bp_open(c"".as_ptr(), std::ptr::null(), &mut c), BP_ERR_NAME);
            assert_eq!(
                bp_open(c"a b".as_ptr(), std::ptr::null(), &mut c),
                BP_ERR_NAME
            );
            assert_eq!(
                bp_open(c"trail/".as_ptr(), std::ptr::null(), &mut c),
                BP_ERR_NAME
            );
            let bad_utf8 = [0xffu8, 0xfe, 0];
            assert_eq!(
                bp_open(bad_utf8.as_ptr().cast(), std::ptr::null(), &mut c),
                BP_ERR_NAME
            );
            assert!(c.is_null());
            let s = ObjectState::default();
            assert_eq!(bp_publish_object(std::ptr::null_mut(), &s), BP_ERR_NULL);
            assert_eq!(bp_check_object(std::ptr::null()), BP_ERR_NULL);
            assert_eq!(
                bp_read_status(std::ptr::null_mut(), std::ptr::null_mut()),
                BP_ERR_NULL
            );
            bp_close(std::ptr::null_mut());
        }
    }

    #[test]
    fn check_applies_the_daemons_content_rules() {
        let good = ObjectState {
            pose: Pose2::new(1.0, 0.0, 0.0),
            valid: 1,
            source: 2,
            ..Default::default()
        };
        let nan = ObjectState {
            pose: Pose2::new(f64::NAN, 0.0, 0.0),
            ..good
        };
        let far = ObjectState {
            pose: Pose2::new(1e6, 0.0, 0.0),
            ..good
        };
        unsafe {
            assert_eq!(bp_check_object(&good), BP_OK);
            assert_eq!(bp_check_object(&nan), BP_ERR_INVALID);
            assert_eq!(bp_check_object(&far), BP_ERR_INVALID);
        }
    }

    #[test]
    fn a_client_publishes_and_numbers_its_samples() {
        let prefix = format!("capi_unit_{}", std::process::id());
        let cprefix = std::ffi::CString::new(prefix.clone()).unwrap();
        let node = ipc::create_node("capi-unit-reader", false).unwrap();
        let names = ServiceNames::new(prefix);
        let svc =
            ipc::open_service::<ObjectState>(&node, &names.object_state(), Qos::Samples).unwrap();
        let sub = ipc::subscriber(&svc, "object").unwrap();
        let mut c: *mut Client = std::ptr::null_mut();
        unsafe {
            assert_eq!(
                bp_open(cprefix.as_ptr(), c"capi-unit".as_ptr(), &mut c),
                BP_OK
            );
            let s = ObjectState {
                stamp_ns: 5,
                pose: Pose2::new(1.0, 2.0, 0.5),
                valid: 1,
                source: 2,
                ..Default::default()
            };
            assert_eq!(bp_publish_object(c, &s), BP_OK);
            assert_eq!(bp_publish_object(c, &s), BP_OK);
            let mut st = ControllerStatus::default();
            assert_eq!(bp_read_status(c, &mut st), BP_NO_DATA);
        }
        // Received before the close: a publisher's samples go with it.
        let mut got = Vec::new();
        while let Some(x) = sub.receive().unwrap() {
            got.push(*x.payload());
        }
        unsafe { bp_close(c) };
        assert_eq!(got.iter().map(|s| s.seq).collect::<Vec<_>>(), [1, 2]);
        assert_eq!(got[0].pose, Pose2::new(1.0, 2.0, 0.5));
        let msg = unsafe { CStr::from_ptr(bp_status_str(BP_NO_DATA)) };
        assert_eq!(msg.to_str().unwrap(), "no new sample");
    }
}
