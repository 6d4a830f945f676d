//! Fuzzing the reader: a valid recording cut at every byte, bytes flipped, inserted and
//! removed at random, and foreign files. Every one must give a value or a typed error,
//! never a panic — and so must decoding and plotting-data extraction of whatever was
//! read. The files under `tests/corpus/` are kept as a test: `ok-*` must read whole,
//! `damaged-*` must read in part or fail as damaged, `foreign-*` must be named foreign.
//!
//! `BASEPUSH_WRITE_CORPUS=1 cargo test -p basepush-recording --test fuzz_reader
//! write_corpus` rewrites `ok-small-run.mcap` and the files derived from it.

mod common;

use std::path::{Path, PathBuf};

use basepush_ipc_types::{
    BridgeHeartbeat, ControllerStatus, LockstepTick, ObjectState, Plan, PushGoal, RobotState,
    SimTruth, WheelCommand,
};
use basepush_recording::plot::run::RunData;
use basepush_recording::{CycleRecord, ReadError, Recording, RecordingWriter, RunInfo};
use proptest::prelude::*;

fn corpus() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/corpus")
}

fn sample() -> Vec<u8> {
    std::fs::read(corpus().join("ok-small-run.mcap")).expect("the corpus sample is committed")
}

/// Reads and decodes everything; returns whether the read succeeded.
fn exercise(bytes: &[u8]) -> Result<Recording, ReadError> {
    let rec = Recording::from_bytes("fuzz.mcap", bytes)?;
    // Decoding may fail (a flipped byte inside JSON), but must not panic.
    let _ = rec.decode_all::<RobotState>();
    let _ = rec.decode_all::<ObjectState>();
    let _ = rec.decode_all::<PushGoal>();
    let _ = rec.decode_all::<WheelCommand>();
    let _ = rec.decode_all::<ControllerStatus>();
    let _ = rec.decode_all::<Plan>();
    let _ = rec.decode_all::<SimTruth>();
    let _ = rec.decode_all::<LockstepTick>();
    let _ = rec.decode_all::<BridgeHeartbeat>();
    let _ = rec.decode_all::<CycleRecord>();
    let _ = rec.decode_all::<RunInfo>();
    let _ = RunData::from_recording(&rec);
    Ok(rec)
}

#[test]
fn write_corpus() {
    if std::env::var_os("BASEPUSH_WRITE_CORPUS").is_none() {
        return;
    }
    let dir = corpus();
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("ok-small-run.mcap");
    // Small chunks so that the sample holds several of them.
    let mut w = RecordingWriter::with_chunk_size(&path, 1 << 30).unwrap();
    common::write_run(&mut w, 4, 1);
    w.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(
        dir.join("damaged-cut-in-half.mcap"),
        &bytes[..bytes.len() / 2],
    )
    .unwrap();
    let mut flipped = bytes.clone();
    let mid = flipped.len() / 3;
    flipped[mid] ^= 0x40;
    std::fs::write(dir.join("damaged-flipped-byte.mcap"), &flipped).unwrap();
    std::fs::write(
        dir.join("damaged-magic-only.mcap"),
        basepush_recording::MAGIC,
    )
    .unwrap();
    std::fs::write(dir.join("foreign-empty.mcap"), b"").unwrap();
    std::fs::write(dir.join("foreign-text.mcap"), "stamp_ns,x,y\n0,0.0,0.0\n").unwrap();
}

#[test]
fn the_sample_is_the_synthetic_run() {
    let rec = exercise(&sample()).unwrap();
    assert!(rec.damage().is_none());
    let cycles = rec.decode_all::<CycleRecord>().unwrap();
    assert_eq!(cycles.len(), 4);
    for (k, c) in cycles.iter().enumerate() {
        assert_eq!(c.msg, common::cycle_messages(k as u64).cycle);
    }
}

#[test]
fn corpus_files_read_or_fail_cleanly() {
    let mut seen = 0;
    let mut entries: Vec<_> = std::fs::read_dir(corpus())
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for path in entries {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let bytes = std::fs::read(&path).unwrap();
        let got = exercise(&bytes);
        if name.starts_with("ok-") {
            let rec = got.unwrap_or_else(|e| panic!("{name}: {e}"));
            assert!(rec.damage().is_none(), "{name}");
        } else if name.starts_with("damaged-") {
            match got {
                Ok(rec) => assert!(rec.damage().is_some(), "{name} read as whole"),
                Err(ReadError::Damaged { .. }) => {}
                Err(e) => panic!("{name}: unexpected error {e}"),
            }
        } else if name.starts_with("foreign-") {
            match got {
                Err(ReadError::Empty { .. } | ReadError::NotMcap { .. }) => {}
                other => panic!("{name}: {other:?}"),
            }
        } else {
            continue;
        }
        seen += 1;
    }
    assert!(seen >= 6, "corpus incomplete: {seen} files");
}

#[test]
fn a_png_is_foreign() {
    // A real PNG: the plots this crate writes.
    let dir = std::env::temp_dir().join(format!("basepush-fuzz-{}", std::process::id()));
    let t = basepush_recording::plot::Trajectories {
        title: "t".into(),
        robot: vec![basepush_ipc_types::Pose2::new(0.0, 0.0, 0.0)],
        ..Default::default()
    };
    let [_, png] = basepush_recording::plot::write_trajectory_plot(&t, &dir.join("t")).unwrap();
    let e = exercise(&std::fs::read(png).unwrap()).unwrap_err();
    assert!(
        matches!(
            e,
            ReadError::NotMcap {
                looks_like: "a PNG image",
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn truncation_at_every_byte() {
    let bytes = sample();
    let mut partial = 0;
    for cut in 0..bytes.len() {
        // Decoding what was read is slow next to reading; do it for every 7th cut.
        let got = if cut % 7 == 0 {
            exercise(&bytes[..cut])
        } else {
            Recording::from_bytes("cut.mcap", &bytes[..cut])
        };
        match got {
            Ok(rec) => {
                assert!(rec.damage().is_some(), "cut at {cut} read as a whole file");
                partial += 1;
            }
            Err(
                ReadError::Empty { .. } | ReadError::NotMcap { .. } | ReadError::Damaged { .. },
            ) => {}
            Err(e) => panic!("cut at {cut}: unexpected error {e}"),
        }
    }
    // Cuts after the first complete chunk keep its messages.
    assert!(partial > bytes.len() / 2, "{partial} of {}", bytes.len());
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 3000, ..ProptestConfig::default() })]

    #[test]
    fn flipped_bytes_never_panic(flips in prop::collection::vec((any::<prop::sample::Index>(), 1u8..=255), 1..8)) {
        let mut bytes = sample();
        for (i, x) in &flips {
            let i = i.index(bytes.len());
            bytes[i] ^= x;
        }
        let _ = exercise(&bytes);
    }

    #[test]
    fn inserted_and_removed_bytes_never_panic(
        at in any::<prop::sample::Index>(),
        remove in 0usize..64,
        insert in prop::collection::vec(any::<u8>(), 0..64),
    ) {
        let mut bytes = sample();
        let at = at.index(bytes.len());
        let end = (at + remove).min(bytes.len());
        bytes.splice(at..end, insert);
        let _ = exercise(&bytes);
    }
}
