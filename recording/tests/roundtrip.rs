//! Writing and reading recordings: every channel round trips, a file cut short reads
//! up to its last complete chunk, foreign files are named, and the plots get written.

mod common;

use basepush_ipc_types::{ControllerStatus, Plan, RobotState, ServiceNames, SimTruth};
use basepush_recording::plot::run::{RunPlotOptions, plot_recording};
use basepush_recording::{
    CycleRecord, DamageKind, ReadError, Recording, RecordingWriter, RunInfo, cycle_topic,
    run_info_topic,
};
use common::*;

fn tmp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("basepush-recording-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn every_channel_round_trips_with_its_times() {
    let path = tmp("full.mcap");
    let mut w = RecordingWriter::create(&path).unwrap();
    write_run(&mut w, 30, 0);
    assert_eq!(
        w.finish().unwrap() as usize,
        HEADER_MESSAGES + 30 * PER_CYCLE
    );

    let rec = Recording::open(&path).unwrap();
    assert!(rec.damage().is_none());
    rec.require_complete().unwrap();
    assert_eq!(rec.messages().len(), HEADER_MESSAGES + 30 * PER_CYCLE);
    let names = ServiceNames::new(PREFIX);

    let robot = rec.decode::<RobotState>(&names.robot_state()).unwrap();
    let truth = rec.decode::<SimTruth>(&names.sim_truth()).unwrap();
    let plans = rec.decode::<Plan>(&names.plan()).unwrap();
    let status = rec
        .decode::<ControllerStatus>(&names.controller_status())
        .unwrap();
    let cycles = rec.decode::<CycleRecord>(&cycle_topic(PREFIX)).unwrap();
    let info = rec.decode::<RunInfo>(&run_info_topic(PREFIX)).unwrap();
    assert_eq!(info.len(), 1);
    assert_eq!(info[0].msg, run_info());
    assert_eq!(cycles.len(), 30);
    for k in 0..30usize {
        let m = cycle_messages(k as u64);
        assert_eq!(robot[k].msg, m.robot);
        assert_eq!(robot[k].log_time_ns, m.log_ns);
        assert_eq!(robot[k].publish_time_ns, m.robot.stamp_ns);
        assert_eq!(truth[k].msg, m.truth);
        assert_eq!(plans[k].msg, m.plan);
        assert_eq!(status[k].msg, m.status);
        assert_eq!(cycles[k].msg, m.cycle);
        assert_eq!(cycles[k].log_time_ns, m.log_ns + 30);
    }

    // Asking for a channel under the wrong type is a named error, not garbage.
    let e = rec.decode::<Plan>(&names.robot_state()).unwrap_err();
    assert!(matches!(e, ReadError::MissingChannel { .. }), "{e}");
    assert!(rec.topics_of::<RobotState>() == vec![names.robot_state().as_str()]);
    // Schemas are JSON Schema documents naming their fields.
    let schema_names: Vec<_> = rec.channels().iter().map(|c| c.schema.as_str()).collect();
    assert!(schema_names.contains(&"basepush::CycleRecord"));
    assert!(rec.channels().iter().all(|c| c.message_encoding == "json"));
}

#[test]
fn an_unfinished_file_reads_up_to_its_last_flushed_chunk() {
    let path = tmp("crash.mcap");
    let mut w = RecordingWriter::with_chunk_size(&path, 1 << 30).unwrap();
    write_run(&mut w, 10, 5);
    // Cycles 10..12 are only in the open chunk when the "crash" happens.
    for k in 10..12 {
        let m = cycle_messages(k);
        w.write_to(&ServiceNames::new(PREFIX).robot_state(), m.log_ns, &m.robot)
            .unwrap();
    }
    let bytes = std::fs::read(&path).unwrap();
    let rec = Recording::from_bytes(&path, &bytes).unwrap();
    let damage = rec.damage().expect("an unfinished file is damaged");
    assert_eq!(damage.kind, DamageKind::Truncated);
    assert_eq!(rec.messages().len(), HEADER_MESSAGES + 10 * PER_CYCLE);
    assert!(rec.require_complete().is_err());
    let cycles = rec.decode::<CycleRecord>(&cycle_topic(PREFIX)).unwrap();
    assert_eq!(cycles.len(), 10);
    assert_eq!(cycles[9].msg, cycle_messages(9).cycle);
    drop(w);
    // Dropping the writer finishes the file.
    let rec = Recording::open(&path).unwrap();
    assert!(rec.damage().is_none());
    assert_eq!(rec.messages().len(), HEADER_MESSAGES + 10 * PER_CYCLE + 2);
}

#[test]
fn cutting_a_file_keeps_exactly_the_complete_chunks() {
    let path = tmp("cut.mcap");
    let mut w = RecordingWriter::with_chunk_size(&path, 1 << 30).unwrap();
    write_run(&mut w, 12, 3);
    w.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let full = Recording::from_bytes(&path, &bytes).unwrap();
    let mut last = usize::MAX;
    let mut seen = std::collections::BTreeSet::new();
    for cut in (9..bytes.len()).step_by(97) {
        match Recording::from_bytes(&path, &bytes[..cut]) {
            Ok(r) => {
                let n = r.messages().len();
                assert!(r.damage().is_some());
                // Whole chunks only: the first chunk holds the header messages and 3 cycles.
                assert_eq!((n - HEADER_MESSAGES) % (3 * PER_CYCLE), 0, "cut {cut}: {n}");
                assert_eq!(r.messages(), &full.messages()[..n]);
                seen.insert(n);
                assert!(last == usize::MAX || n >= last);
                last = n;
            }
            Err(e) => {
                assert!(matches!(e, ReadError::Damaged { .. }), "cut {cut}: {e}");
                assert_eq!(
                    last,
                    usize::MAX,
                    "an error after a readable prefix at {cut}"
                );
            }
        }
    }
    assert!(seen.len() >= 3, "{seen:?}");
}

#[test]
fn foreign_files_are_named() {
    let png = tmp("x.png");
    std::fs::write(&png, b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR").unwrap();
    let e = Recording::open(&png).unwrap_err();
    assert!(
        e.to_string()
            .contains("not an MCAP recording (it looks like a PNG image)"),
        "{e}"
    );
    let txt = tmp("x.txt");
    std::fs::write(&txt, "time,x,y\n0,1,2\n").unwrap();
    let e = Recording::open(&txt).unwrap_err();
    assert!(e.to_string().contains("looks like text"), "{e}");
    let empty = tmp("empty.mcap");
    std::fs::write(&empty, b"").unwrap();
    assert!(matches!(
        Recording::open(&empty),
        Err(ReadError::Empty { .. })
    ));
    let missing = tmp("does-not-exist.mcap");
    let e = Recording::open(&missing).unwrap_err();
    assert!(matches!(e, ReadError::Io { .. }) && e.to_string().contains("does-not-exist"));
    let magic_only = tmp("magic.mcap");
    std::fs::write(&magic_only, basepush_recording::MAGIC).unwrap();
    assert!(matches!(
        Recording::open(&magic_only),
        Err(ReadError::Damaged { .. })
    ));
}

#[test]
fn a_recording_plots_as_svg_and_png() {
    let path = tmp("plot.mcap");
    let mut w = RecordingWriter::create(&path).unwrap();
    write_run(&mut w, 60, 0);
    w.finish().unwrap();
    let rec = Recording::open(&path).unwrap();
    let out = tmp("plots");
    let mut started = Vec::new();
    let files = plot_recording(&rec, &RunPlotOptions::default(), &out, &mut |s| {
        started.push(s.to_owned())
    })
    .unwrap();
    assert_eq!(
        started,
        ["trajectory", "contact", "contact geometry", "solve time"]
    );
    let names: Vec<String> = files
        .iter()
        .map(|f| f.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    for stem in ["trajectory", "contact", "contact_geometry", "solve_time"] {
        assert!(names.contains(&format!("{stem}.svg")), "{names:?}");
        assert!(names.contains(&format!("{stem}.png")), "{names:?}");
    }
    for f in &files {
        let bytes = std::fs::read(f).unwrap();
        if f.extension().unwrap() == "png" {
            assert!(bytes.starts_with(b"\x89PNG"));
            // A PNG a PNG reader rejects would show as an error here.
            let e = Recording::from_bytes(f, &bytes).unwrap_err();
            assert!(e.to_string().contains("PNG image"));
        } else {
            let text = String::from_utf8(bytes).unwrap();
            assert!(text.starts_with("<svg"));
            // Text is laid out with the shipped font: titles and labels are there.
            assert!(text.contains("<text"), "{f:?}");
        }
    }
    let svg = std::fs::read_to_string(out.join("trajectory.svg")).unwrap();
    assert!(svg.contains("goal") && svg.contains("predicted plans") && svg.contains("box path"));
    let svg = std::fs::read_to_string(out.join("solve_time.svg")).unwrap();
    assert!(
        svg.contains("deadline (period 100.0 ms)"),
        "deadline line missing"
    );
}
