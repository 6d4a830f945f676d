//! The trajectory file: one CSV row per simulation step, written by `basepush rollout`
//! and by the simulator's `--truth-out`, so the two can be compared byte for byte.
//!
//! Columns ([`TRAJECTORY_HEADER`]), world frame, SI units: time; robot pose and body
//! velocities; box pose and world twist; the push force λ (0 while the contact is
//! open); `in_contact` 0 or 1.
//!
//! Floats are printed with Rust's `{}` for `f64`, which is the shortest text that
//! parses back to the same bits: no exponent (`0.0000001`, not `1e-7`), `-0` for
//! negative zero, integers without a fraction (`1`). Any CSV reader that parses
//! decimal floats correctly (Rust's `str::parse`, Python's `float`, numpy) recovers
//! the exact values.

use std::io::{self, Write};

use crate::world::WorldState;

/// The exact header line of a trajectory file (without the line end).
pub const TRAJECTORY_HEADER: &str =
    "t,x_r,y_r,theta_r,v_r,omega_r,x_o,y_o,theta_o,vx_o,vy_o,omega_o,push_force,in_contact";

/// Writes [`TRAJECTORY_HEADER`] and a line end.
pub fn write_trajectory_header<W: Write + ?Sized>(w: &mut W) -> io::Result<()> {
    writeln!(w, "{TRAJECTORY_HEADER}")
}

/// Writes the row of state `s`, its time taken from `s.t`, and a line end.
pub fn write_trajectory_row<W: Write + ?Sized>(w: &mut W, s: &WorldState) -> io::Result<()> {
    let [xr, yr, thr] = s.robot;
    let [xo, yo, tho] = s.object;
    let [vxo, vyo, wo] = s.object_twist;
    writeln!(
        w,
        "{},{xr},{yr},{thr},{},{},{xo},{yo},{tho},{vxo},{vyo},{wo},{},{}",
        s.t,
        s.v,
        s.omega,
        s.push_force,
        u8::from(s.in_contact)
    )
}
