//! Hostile samples for the daemon's input services (fault matrix row "hostile
//! publisher"): random bytes and adversarial values (NaN, ±inf, huge values, stamps in
//! the future, "negative" stamps, stamps of another clock, unknown codes), each with a
//! sequence number that rewinds, wraps or jumps. Every sample is invalid by its content
//! or its stamp alone, whatever the sequence guard says (a unit test checks 10⁵ of
//! each kind against `basepush_ipc_types::Validate`): a subnormal or a rewound `seq`
//! rides along with a defect, since on its own it is a legal value.

use basepush_ipc_types::{ObjectSource, ObjectState, Pose2, PushGoal, RobotSource, RobotState};

use crate::faults::Rng;

/// How far in the future a "future" stamp lies at least, ns (the daemon allows 50 ms).
pub const FUTURE_NS: u64 = 1_000_000_000;

/// The generator, seeded.
#[derive(Debug, Clone)]
pub struct Hostile {
    rng: Rng,
}

/// Values that break a field's range or finiteness.
const BAD_FLOATS: [f64; 6] = [
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    1e300,
    -1e300,
    1e6,
];

impl Hostile {
    /// A generator started at `seed`.
    pub fn new(seed: u64) -> Self {
        Self {
            rng: Rng::new(seed),
        }
    }

    fn pick<T: Copy>(&mut self, v: &[T]) -> T {
        v[(self.rng.next_u64() % v.len() as u64) as usize]
    }

    fn float(&mut self) -> f64 {
        f64::from_bits(self.rng.next_u64())
    }

    /// A sequence number that rewinds (0, 1), wraps (`u64::MAX`) or jumps.
    fn seq(&mut self) -> u64 {
        let r = self.rng.next_u64();
        self.pick(&[0, 1, u64::MAX, u64::MAX - 1, r])
    }

    /// A plausible value or a subnormal (legal on its own).
    fn benign(&mut self) -> f64 {
        let s = f64::from_bits(1 + self.rng.next_u64() % 1000);
        self.pick(&[0.0, 0.25, -0.5, s, -s])
    }

    /// A stamp the receiver at `now_ns` must refuse: in the future by ≥ 1 s, a
    /// "negative" i64 read as u64, or the realtime clock (decades ahead of the
    /// monotonic one).
    fn bad_stamp(&mut self, now_ns: u64) -> u64 {
        let ahead = FUTURE_NS + self.rng.next_u64() % (1 << 40);
        let realtime = nix::time::clock_gettime(nix::time::ClockId::CLOCK_REALTIME)
            .map(|t| t.tv_sec() as u64 * 1_000_000_000 + t.tv_nsec() as u64)
            .unwrap_or(u64::MAX);
        let negative = (-(1 + (self.rng.next_u64() % 1_000_000_000) as i64)) as u64;
        let realtime = if realtime > now_ns + FUTURE_NS {
            realtime
        } else {
            u64::MAX
        };
        self.pick(&[now_ns.saturating_add(ahead), negative, realtime, u64::MAX])
    }

    /// A hostile robot state for a receiver whose clock reads `now_ns`.
    pub fn robot(&mut self, now_ns: u64) -> RobotState {
        let mut s = RobotState {
            stamp_ns: now_ns,
            seq: self.seq(),
            pose: Pose2::new(self.benign(), self.benign(), self.benign()),
            v: self.benign(),
            omega: self.benign(),
            wheel_left: self.benign(),
            wheel_right: self.benign(),
            source: RobotSource::MotionCapture.code(),
            reserved: 0,
        };
        match self.rng.next_u64() % 5 {
            0 => {
                // Random bytes everywhere, then one defect that no chance can undo.
                s = RobotState {
                    stamp_ns: self.rng.next_u64(),
                    seq: self.rng.next_u64(),
                    pose: Pose2::new(self.float(), self.float(), self.float()),
                    v: self.float(),
                    omega: self.float(),
                    wheel_left: self.float(),
                    wheel_right: self.float(),
                    source: self.rng.next_u64() as u32,
                    reserved: self.rng.next_u64() as u32,
                };
                s.pose.x = f64::NAN;
            }
            1 => s.stamp_ns = self.bad_stamp(now_ns),
            2 => s.source = self.pick(&[0, 99, u32::MAX]),
            _ => {
                let bad = self.pick(&BAD_FLOATS);
                match self.rng.next_u64() % 7 {
                    0 => s.pose.x = bad,
                    1 => s.pose.y = bad,
                    2 => s.pose.theta = bad,
                    3 => s.v = bad,
                    4 => s.omega = bad,
                    5 => s.wheel_left = bad,
                    _ => s.wheel_right = bad,
                }
            }
        }
        s
    }

    /// A hostile object state for a receiver whose clock reads `now_ns`.
    pub fn object(&mut self, now_ns: u64) -> ObjectState {
        let mut s = ObjectState {
            stamp_ns: now_ns,
            seq: self.seq(),
            pose: Pose2::new(self.benign(), self.benign(), self.benign()),
            twist: basepush_ipc_types::Twist2 {
                vx: self.benign(),
                vy: self.benign(),
                omega: self.benign(),
            },
            valid: 1,
            source: ObjectSource::MotionCapture.code(),
        };
        match self.rng.next_u64() % 5 {
            0 => {
                s = ObjectState {
                    stamp_ns: self.rng.next_u64(),
                    seq: self.rng.next_u64(),
                    pose: Pose2::new(self.float(), self.float(), self.float()),
                    twist: basepush_ipc_types::Twist2 {
                        vx: self.float(),
                        vy: self.float(),
                        omega: self.float(),
                    },
                    valid: 1,
                    source: self.rng.next_u64() as u32,
                };
                s.twist.omega = f64::INFINITY;
            }
            1 => s.stamp_ns = self.bad_stamp(now_ns),
            2 => s.source = self.pick(&[0, 99, u32::MAX]),
            _ => {
                let bad = self.pick(&BAD_FLOATS);
                match self.rng.next_u64() % 6 {
                    0 => s.pose.x = bad,
                    1 => s.pose.y = bad,
                    2 => s.pose.theta = bad,
                    3 => s.twist.vx = bad,
                    4 => s.twist.vy = bad,
                    _ => s.twist.omega = bad,
                }
            }
        }
        s
    }

    /// A hostile goal for a receiver whose clock reads `now_ns`.
    pub fn goal(&mut self, now_ns: u64) -> PushGoal {
        let mut g = PushGoal {
            stamp_ns: now_ns,
            seq: self.seq(),
            id: self.rng.next_u64(),
            pose: Pose2::new(self.benign(), self.benign(), self.benign()),
            pos_tolerance: 0.05,
            yaw_tolerance: 0.1,
        };
        match self.rng.next_u64() % 5 {
            0 => {
                g = PushGoal {
                    stamp_ns: self.rng.next_u64(),
                    seq: self.rng.next_u64(),
                    id: self.rng.next_u64(),
                    pose: Pose2::new(self.float(), self.float(), self.float()),
                    pos_tolerance: self.float(),
                    yaw_tolerance: self.float(),
                };
                g.pos_tolerance = -1.0;
            }
            1 => g.stamp_ns = self.bad_stamp(now_ns),
            2 => {
                let t = self.pick(&[0.0, -0.1, 1e300, f64::NAN, f64::from_bits(1)]);
                if self.rng.next_u64().is_multiple_of(2) {
                    g.pos_tolerance = t;
                } else {
                    g.yaw_tolerance = t;
                }
            }
            _ => {
                let bad = self.pick(&BAD_FLOATS);
                match self.rng.next_u64() % 3 {
                    0 => g.pose.x = bad,
                    1 => g.pose.y = bad,
                    _ => g.pose.theta = bad,
                }
            }
        }
        g
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use basepush_ipc_types::{InputBounds, SeqGuard, StampCheck, Validate};

    /// Every generated sample fails validation with a fresh sequence guard (so that
    /// the sequence number cannot be what rejects it).
    fn all_invalid<T: Validate>(mut make: impl FnMut(u64) -> T) {
        let limits = InputBounds::default();
        let now = 5_000_000_000_000u64;
        let stamps = StampCheck {
            now_ns: now,
            max_age_ns: 1_000_000_000,
            max_future_ns: 50_000_000,
        };
        for i in 0..100_000 {
            let s = make(now);
            let mut guard = SeqGuard::default();
            assert!(
                s.validate_all(&limits, &stamps, &mut guard).is_err(),
                "sample {i} passed validation"
            );
        }
    }

    #[test]
    fn every_hostile_sample_is_invalid_on_its_own() {
        let mut h = Hostile::new(17);
        all_invalid(|now| h.robot(now));
        all_invalid(|now| h.object(now));
        all_invalid(|now| h.goal(now));
    }

    #[test]
    fn the_same_seed_gives_the_same_samples_but_for_realtime_stamps() {
        let (mut a, mut b) = (Hostile::new(3), Hostile::new(3));
        for _ in 0..100 {
            // Stamps of "another clock" read CLOCK_REALTIME: everything else repeats.
            let (mut x, mut y) = (a.robot(1), b.robot(1));
            (x.stamp_ns, y.stamp_ns) = (0, 0);
            assert_eq!(format!("{x:?}"), format!("{y:?}"));
        }
    }
}
