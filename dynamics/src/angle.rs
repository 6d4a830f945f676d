//! Angle wrapping: one convention, (−π, π], for every angle difference in basepush
//! (φ = θ_r − θ_o, heading and yaw errors, the MPC's heading reference).

use std::f64::consts::{PI, TAU};

/// `a` wrapped to (−π, π]: `a − 2πk` for the integer k that lands it there.
///
/// The remainder `a % 2π` is exact in floating point, so an angle already in range
/// comes back unchanged, bit for bit, and at most one rounding (the ± 2π) is added.
pub fn wrap_angle(a: f64) -> f64 {
    let r = a % TAU;
    if r <= -PI {
        r + TAU
    } else if r > PI {
        r - TAU
    } else {
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn wrap_is_half_open_at_minus_pi() {
        assert_eq!(wrap_angle(PI), PI);
        assert_eq!(wrap_angle(-PI), PI);
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-15);
        assert!((wrap_angle(3.0 * FRAC_PI_2) + FRAC_PI_2).abs() < 1e-12);
        assert!((wrap_angle(-3.0 * FRAC_PI_2) - FRAC_PI_2).abs() < 1e-12);
    }

    #[test]
    fn wrap_keeps_angles_in_range_exactly() {
        for a in [
            0.0,
            1e-300,
            -1e-300,
            1.0,
            -1.0,
            3.0,
            -3.0,
            PI - 1e-15,
            -PI + 1e-15,
        ] {
            assert_eq!(wrap_angle(a).to_bits(), a.to_bits(), "{a}");
        }
    }

    #[test]
    fn wrap_differs_from_its_input_by_whole_turns() {
        for k in -200..200 {
            let a = k as f64 * 0.37;
            let w = wrap_angle(a);
            assert!(w > -PI && w <= PI, "{a} → {w}");
            let turns = (a - w) / TAU;
            assert!((turns - turns.round()).abs() < 1e-9, "{a} → {w}");
        }
    }
}
