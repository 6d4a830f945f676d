//! The command file (errors name line and field) and the trajectory file (exact header,
//! floats that parse back to the same bits).

use basepush_dynamics::scenario::{
    CommandSchedule, CommandsError, Setpoint, TRAJECTORY_HEADER, write_trajectory_header,
    write_trajectory_row,
};
use basepush_dynamics::world::WorldState;

fn err(text: &str) -> CommandsError {
    match CommandSchedule::parse(text, "c.csv") {
        Ok(s) => panic!("accepted {text:?}: {s:?}"),
        Err(e) => e,
    }
}

fn assert_line(e: &CommandsError, line: usize, field: &str, says: &str) {
    let shown = e.to_string();
    assert!(
        shown.starts_with(&format!("c.csv:{line}: {field}: ")),
        "{shown}"
    );
    assert!(shown.contains(says), "{shown}");
}

#[test]
fn a_command_file_parses_with_comments_blank_lines_and_crlf() {
    let text =
        "\u{feff}# a comment\r\n t , v , omega \r\n\r\n0,0.1,0\r\n# mid\r\n2.5, 0.3 ,-0.05\r\n";
    let s = CommandSchedule::parse(text, "c.csv").unwrap();
    assert_eq!(
        s.setpoints(),
        &[
            Setpoint {
                t: 0.0,
                v: 0.1,
                omega: 0.0
            },
            Setpoint {
                t: 2.5,
                v: 0.3,
                omega: -0.05
            },
        ]
    );
    assert_eq!(s.origin(), "c.csv");
    assert_eq!(s.last_time(), 2.5);
}

#[test]
fn the_shipped_command_file_parses() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../config/scenarios/tiago-box-commands.csv"
    );
    let s = CommandSchedule::load(path).unwrap();
    assert_eq!(s.setpoints()[0].t, 0.0);
    assert!((14.0..=16.0).contains(&s.last_time()), "{}", s.last_time());
}

#[test]
fn command_file_errors_name_line_and_field() {
    assert_line(&err(""), 1, "header", "empty file");
    assert_line(&err("# only a comment\n\n"), 1, "header", "empty file");
    assert_line(&err("t,v\n0,1\n"), 1, "header", "\"t,v,omega\"");
    assert_line(
        &err("\nt,omega,v\n0,1,0\n"),
        2,
        "header",
        "got \"t,omega,v\"",
    );
    assert_line(&err("t,v,omega\n"), 1, "row", "no set-points");
    assert_line(&err("t,v,omega\n0,0.1\n"), 2, "row", "expected 3 fields");
    assert_line(&err("t,v,omega\n0,0.1,0,4\n"), 2, "row", "got 4");
    assert_line(
        &err("t,v,omega\n0,fast,0\n"),
        2,
        "v",
        "not a number: \"fast\"",
    );
    assert_line(
        &err("t,v,omega\n0,0.1,\n"),
        2,
        "omega",
        "not a number: \"\"",
    );
    assert_line(&err("t,v,omega\n0,0.1,0\n# x\n1,NaN,0\n"), 4, "v", "finite");
    assert_line(&err("t,v,omega\n0,0.1,inf\n"), 2, "omega", "finite");
    assert_line(&err("t,v,omega\n-0.5,0.1,0\n"), 2, "t", "≥ 0 s, got -0.5");
    assert_line(
        &err("t,v,omega\n0,0.1,0\n1,0.2,0\n1,0.3,0\n"),
        4,
        "t",
        "must increase strictly: got 1 after 1",
    );
    assert_line(&err("t,v,omega\n2,0.1,0\n1,0.2,0\n"), 3, "t", "increase");
    let e = CommandSchedule::load("/nonexistent/c.csv").unwrap_err();
    assert!(matches!(e, CommandsError::Io { .. }));
    assert!(
        e.to_string().starts_with("/nonexistent/c.csv: cannot read"),
        "{e}"
    );
}

/// A state whose fields take awkward values for a decimal printer.
fn awkward(i: usize) -> WorldState {
    let pool = [
        0.0,
        -0.0,
        0.1 + 0.2,
        1.0 / 3.0,
        -2.5e-7,
        1e-300,
        f64::MIN_POSITIVE,
        5e-324,
        1.7976931348623157e308,
        -123456789.125,
        std::f64::consts::PI,
        1e21,
        0.001 * 7.0,
    ];
    let v = |k: usize| pool[(i * 5 + k * 3) % pool.len()];
    WorldState {
        t: 7.0 * 0.001 * i as f64,
        robot: [v(0), v(1), v(2)],
        v: v(3),
        omega: v(4),
        wheel_left: v(5),
        wheel_right: v(6),
        object: [v(7), v(8), v(9)],
        object_twist: [v(10), v(11), v(12)],
        push_force: v(13),
        in_contact: i.is_multiple_of(2),
    }
}

#[test]
fn trajectory_rows_round_trip_bit_for_bit() {
    let mut buf = Vec::new();
    write_trajectory_header(&mut buf).unwrap();
    let states: Vec<WorldState> = (0..40).map(awkward).collect();
    for s in &states {
        write_trajectory_row(&mut buf, s).unwrap();
    }
    let text = String::from_utf8(buf).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some(TRAJECTORY_HEADER));
    assert_eq!(
        TRAJECTORY_HEADER,
        "t,x_r,y_r,theta_r,v_r,omega_r,x_o,y_o,theta_o,vx_o,vy_o,omega_o,push_force,in_contact"
    );
    for (line, s) in lines.zip(&states) {
        let cells: Vec<&str> = line.split(',').collect();
        assert_eq!(cells.len(), 14, "{line}");
        let want = [
            s.t,
            s.robot[0],
            s.robot[1],
            s.robot[2],
            s.v,
            s.omega,
            s.object[0],
            s.object[1],
            s.object[2],
            s.object_twist[0],
            s.object_twist[1],
            s.object_twist[2],
            s.push_force,
        ];
        for (cell, w) in cells.iter().zip(want) {
            let got: f64 = cell.parse().unwrap();
            assert_eq!(got.to_bits(), w.to_bits(), "{cell} vs {w:e}");
            assert!(!cell.contains(['e', 'E']), "no exponent: {cell}");
        }
        assert_eq!(cells[13], if s.in_contact { "1" } else { "0" });
    }
    assert_eq!(text.lines().count(), states.len() + 1);
    assert!(text.ends_with('\n'));
}
