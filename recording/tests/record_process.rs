//! The recorder as a real process: publishers here, the recorder in a child process (this
//! test binary re-executed on `recorder_child`), SIGINT, and the file must read back
//! complete with exactly what was published, each with a receive time.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use basepush_ipc_types::clock::monotonic_ns;
use basepush_ipc_types::ipc::{self, Qos};
use basepush_ipc_types::{Plan, Pose2, RobotState, ServiceNames, WheelCommand};
use basepush_recording::live::{RecorderOptions, record};
use basepush_recording::{Recording, RecordingWriter};

const CHILD: &str = "BASEPUSH_RECORD_CHILD_OUT";
const CHILD_PREFIX: &str = "BASEPUSH_RECORD_CHILD_PREFIX";

/// Runs only when re-executed by the test below: records until SIGINT.
#[test]
fn recorder_child() {
    let (Some(out), Some(prefix)) = (std::env::var_os(CHILD), std::env::var(CHILD_PREFIX).ok())
    else {
        return;
    };
    let writer = RecordingWriter::create(out).unwrap();
    let opts = RecorderOptions {
        prefix,
        duration: Some(Duration::from_secs(60)),
        ..RecorderOptions::default()
    };
    let report = record(
        writer,
        &opts,
        &AtomicBool::new(false),
        &mut |r| {
            println!(
                "READY {} services, {} skipped",
                r.per_service.len(),
                r.skipped.len()
            )
        },
        &mut |_| {},
    )
    .unwrap();
    println!("ENDED {} {}", report.ended_by, report.total());
}

#[test]
fn sigint_closes_the_file_with_every_message() {
    let prefix = format!("rectest{}", std::process::id());
    let dir = std::env::temp_dir().join(format!("basepush-record-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("run.mcap");
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "recorder_child",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD, &out)
        .env(CHILD_PREFIX, &prefix)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let ready = lines
        .by_ref()
        .map(|l| l.unwrap())
        // libtest prints "test recorder_child ... " before the child's own output.
        .find_map(|l| l.find("READY").map(|i| l[i..].to_owned()))
        .expect("the recorder never became ready");
    assert!(ready.contains("0 skipped"), "{ready}");

    let names = ServiceNames::new(prefix.clone());
    let node = ipc::create_node(&format!("rectest-pub-{}", std::process::id()), false).unwrap();
    let robot_s =
        ipc::open_service::<RobotState>(&node, &names.robot_state(), Qos::Samples).unwrap();
    let cmd_s = ipc::open_service::<WheelCommand>(&node, &names.sim_wheel_command(), Qos::Commands)
        .unwrap();
    let plan_s = ipc::open_service::<Plan>(&node, &names.plan(), Qos::Samples).unwrap();
    let robot_p = ipc::publisher(&robot_s, "robot").unwrap();
    let cmd_p = ipc::publisher(&cmd_s, "cmd").unwrap();
    let plan_p = ipc::publisher(&plan_s, "plan").unwrap();

    const N: u64 = 40;
    for k in 0..N {
        let stamp = monotonic_ns();
        let robot = RobotState {
            stamp_ns: stamp,
            seq: k,
            pose: Pose2::new(0.01 * k as f64, -0.5, 1.0 / (k + 1) as f64),
            ..RobotState::default()
        };
        assert_eq!(
            ipc::send(&robot_p, robot).unwrap(),
            1,
            "the recorder is not subscribed"
        );
        let cmd = WheelCommand {
            stamp_ns: stamp,
            seq: k,
            left: k as f64,
            right: -(k as f64),
            ..WheelCommand::default()
        };
        ipc::send(&cmd_p, cmd).unwrap();
        if k % 4 == 0 {
            let mut plan = Plan {
                stamp_ns: stamp,
                seq: k / 4,
                len: 3,
                ..Plan::default()
            };
            plan.object[2] = Pose2::new(k as f64, 0.0, 0.0);
            ipc::send(&plan_p, plan).unwrap();
        }
        std::thread::sleep(Duration::from_millis(3));
    }
    // Let the recorder drain, then interrupt it as Ctrl-C would.
    std::thread::sleep(Duration::from_millis(300));
    let pid = i32::try_from(child.id()).unwrap();
    // SAFETY: sending a signal to our own child process.
    assert_eq!(unsafe { libc::kill(pid, libc::SIGINT) }, 0);
    let t0 = Instant::now();
    let ended = lines
        .by_ref()
        .map(|l| l.unwrap())
        .find_map(|l| l.find("ENDED").map(|i| l[i..].to_owned()))
        .expect("the recorder did not report its end");
    // Read the child's output to its end: a closed pipe would fail its last writes.
    lines.for_each(drop);
    let status = child.wait().unwrap();
    assert!(status.success(), "{status:?}");
    assert!(ended.starts_with("ENDED signal"), "{ended}");
    assert!(t0.elapsed() < Duration::from_secs(30));

    let rec = Recording::open(&out).unwrap();
    rec.require_complete().unwrap();
    let robot = rec.decode::<RobotState>(&names.robot_state()).unwrap();
    let cmds = rec
        .decode::<WheelCommand>(&names.sim_wheel_command())
        .unwrap();
    let plans = rec.decode::<Plan>(&names.plan()).unwrap();
    assert_eq!(robot.len() as u64, N);
    assert_eq!(cmds.len() as u64, N);
    assert_eq!(plans.len() as u64, N / 4);
    for (k, m) in robot.iter().enumerate() {
        assert_eq!(m.msg.seq, k as u64);
        assert_eq!(m.msg.pose.theta, 1.0 / (k + 1) as f64);
        assert_eq!(m.publish_time_ns, m.msg.stamp_ns);
        // Received after it was stamped, on the same clock, and not long after.
        assert!(m.log_time_ns >= m.msg.stamp_ns);
        assert!(m.log_time_ns - m.msg.stamp_ns < 5_000_000_000);
    }
    assert_eq!(cmds[7].msg.right, -7.0);
    assert_eq!(plans[3].msg.object[2].x, 12.0);
    assert_eq!(ended, format!("ENDED signal {}", 2 * N + N / 4));
}
