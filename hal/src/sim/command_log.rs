//! The command-log format that `basepush-sim --commands-out` and `basepush eval
//! --commands-out` share, so that a process run and an in-process episode compare with
//! `diff`: a `#` header, then one line per command, `seq stamp_ns mode left_bits
//! right_bits left right`, the bits as 16 hex digits of the IEEE-754 doubles (the
//! comparison is bit for bit; the decimal values are for people).

use std::fmt;

use basepush_ipc_types::WheelCommand;

/// The header line (without its newline).
pub const COMMAND_LOG_HEADER: &str = "# seq stamp_ns mode left_bits right_bits left right";

/// One command as a log line (without its newline).
#[derive(Debug, Clone, Copy)]
pub struct CommandLine<'a>(pub &'a WheelCommand);

impl fmt::Display for CommandLine<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let c = self.0;
        write!(
            f,
            "{} {} {} {:016x} {:016x} {:e} {:e}",
            c.seq,
            c.stamp_ns,
            c.mode,
            c.left.to_bits(),
            c.right.to_bits(),
            c.left,
            c.right
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_line_carries_the_exact_bits() {
        let c = WheelCommand {
            stamp_ns: 100,
            seq: 3,
            left: 0.1,
            right: -2.5,
            mode: 1,
            reserved: 0,
        };
        let line = CommandLine(&c).to_string();
        assert_eq!(
            line,
            format!(
                "3 100 1 {:016x} {:016x} 1e-1 -2.5e0",
                0.1f64.to_bits(),
                (-2.5f64).to_bits()
            )
        );
    }
}
