//! The service rules of `ipc::open_service` against real iceoryx2 services: a
//! one-source stream admits one publisher, and a service created by someone else with
//! other limits or without basepush's protocol attribute is refused by name.

use basepush_ipc_types::ipc::{self, IpcError, IpcNode, Qos};
use basepush_ipc_types::{PushGoal, RobotState};
use iceoryx2::prelude::*;

fn node(tag: &str) -> IpcNode {
    ipc::create_node(&format!("svc-test-{tag}"), false).unwrap()
}

/// A service name of its own per test and process, so tests never share `/dev/shm`.
fn name(tag: &str) -> String {
    format!("svctest{}/{tag}", std::process::id())
}

#[test]
fn a_one_source_stream_refuses_a_second_publisher() {
    let n = node("one");
    let s = name("robot");
    let service = ipc::open_service::<RobotState>(&n, &s, Qos::Samples).unwrap();
    let first = ipc::publisher(&service, &s).unwrap();
    let again = ipc::open_service::<RobotState>(&n, &s, Qos::Samples).unwrap();
    match ipc::publisher(&again, &s) {
        Err(IpcError::Publisher { name, .. }) => assert_eq!(name, s),
        other => panic!("a second publisher was admitted: {:?}", other.map(|_| ())),
    }
    drop(first);
    // the slot is free again once the first one left (a restarted source)
    ipc::publisher(&again, &s).unwrap();
}

#[test]
fn goals_admit_several_publishers() {
    let n = node("goals");
    let s = name("goal");
    let service = ipc::open_service::<PushGoal>(&n, &s, Qos::Goals).unwrap();
    let pubs: Vec<_> = (0..ipc::MAX_PUBLISHERS)
        .map(|_| ipc::publisher(&service, &s).unwrap())
        .collect();
    assert!(
        ipc::publisher(&service, &s).is_err(),
        "one more than admitted"
    );
    drop(pubs);
}

#[test]
fn a_service_created_with_larger_limits_is_refused_by_name() {
    let n = node("larger");
    let s = name("object");
    let (key, value) = ipc::protocol_attribute().unwrap();
    // another process's service: basepush's protocol, but eight publishers
    let _theirs = n
        .service_builder(&ServiceName::new(&s).unwrap())
        .publish_subscribe::<RobotState>()
        .max_publishers(8)
        .max_subscribers(ipc::MAX_SUBSCRIBERS)
        .max_nodes(ipc::MAX_NODES)
        .subscriber_max_buffer_size(Qos::Samples.buffer_size())
        .history_size(Qos::Samples.history_size())
        .enable_safe_overflow(true)
        .create_with_attributes(&AttributeSpecifier::new().define(&key, &value).unwrap())
        .unwrap();
    let e = ipc::open_service::<RobotState>(&n, &s, Qos::Samples)
        .map(|_| ())
        .unwrap_err();
    match &e {
        IpcError::Incompatible {
            name,
            setting,
            expected,
            found,
        } => assert_eq!(
            (name.as_str(), *setting, *expected, *found),
            (s.as_str(), "max_publishers", 1, 8)
        ),
        other => panic!("{other}"),
    }
    assert!(e.to_string().contains(&s), "{e}");
}

#[test]
fn a_service_without_the_protocol_attribute_is_refused() {
    let n = node("foreign");
    let s = name("foreign");
    // created by a process that is not basepush (iceoryx2's defaults, no attribute)
    let _theirs = n
        .service_builder(&ServiceName::new(&s).unwrap())
        .publish_subscribe::<RobotState>()
        .max_publishers(1)
        .max_subscribers(ipc::MAX_SUBSCRIBERS)
        .max_nodes(ipc::MAX_NODES)
        .subscriber_max_buffer_size(Qos::Samples.buffer_size())
        .history_size(Qos::Samples.history_size())
        .enable_safe_overflow(true)
        .create()
        .unwrap();
    let e = ipc::open_service::<RobotState>(&n, &s, Qos::Samples)
        .map(|_| ())
        .unwrap_err();
    assert!(matches!(e, IpcError::Service { .. }), "{e}");
    assert!(e.to_string().contains(&s), "{e}");
    // an observer still can open it as it is
    ipc::open_existing_service::<RobotState>(&n, &s).unwrap();
}

#[test]
fn basepush_services_open_each_other_and_carry_the_protocol() {
    let (a, b) = (node("a"), node("b"));
    let s = name("status");
    let mine = ipc::open_service::<RobotState>(&a, &s, Qos::Samples).unwrap();
    let theirs = ipc::open_service::<RobotState>(&b, &s, Qos::Samples).unwrap();
    let (key, _) = ipc::protocol_attribute().unwrap();
    let version = theirs
        .attributes()
        .key_value(&key, 0)
        .map(|v| v.to_string());
    assert_eq!(version.as_deref(), Some(ipc::PROTOCOL_VERSION));
    drop(mine);
}
