//! `u32` codes carried in payloads, with typed views that reject unknown values.

macro_rules! code_enum {
    ($(#[$meta:meta])* $name:ident { $($(#[$vmeta:meta])* $variant:ident = $val:expr),+ $(,)? }) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[repr(u32)]
        pub enum $name {
            $($(#[$vmeta])* $variant = $val),+
        }

        impl $name {
            /// Every variant, in code order.
            pub const ALL: &'static [$name] = &[$($name::$variant),+];

            /// The wire code of this variant.
            pub const fn code(self) -> u32 {
                self as u32
            }

            /// The variant for a wire code, `None` for an unknown code.
            pub const fn from_code(code: u32) -> Option<Self> {
                match code {
                    $($val => Some($name::$variant),)+
                    _ => None,
                }
            }

            /// A short lower-case name for logs and CLIs.
            pub const fn as_str(self) -> &'static str {
                match self {
                    $($name::$variant => stringify!($variant),)+
                }
            }
        }

        impl core::fmt::Display for $name {
            fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                f.write_str(self.as_str())
            }
        }
    };
}

code_enum! {
    /// Where a [`RobotState`](crate::RobotState) sample comes from.
    RobotSource {
        /// An external motion-capture system (or the simulator imitating one).
        MotionCapture = 1,
        /// Wheel odometry of the base controller.
        Odometry = 2,
        /// The simulator's ground truth (tests and plots only).
        GroundTruth = 3,
    }
}

code_enum! {
    /// Where an [`ObjectState`](crate::ObjectState) sample comes from.
    ObjectSource {
        /// An external motion-capture system (or the simulator imitating one).
        MotionCapture = 1,
        /// A vision pipeline.
        Vision = 2,
        /// The simulator's ground truth (tests and plots only).
        GroundTruth = 3,
    }
}

code_enum! {
    /// What a [`WheelCommand`](crate::WheelCommand) asks of the base.
    CommandMode {
        /// Track the given wheel velocities (within the base's limits).
        Drive = 0,
        /// Come to rest within the base's deceleration limits; the velocities are ignored.
        Stop = 1,
    }
}

code_enum! {
    /// The controller's task state machine (docs/design.md §5).
    TaskState {
        /// No goal, or goal reached and acknowledged; commands zero velocity.
        Idle = 0,
        /// Driving, without contact, to the pre-push pose behind the chosen face.
        Approach = 1,
        /// Moving forward slowly until contact is seen.
        Engage = 2,
        /// Pushing under the contact MPC.
        Push = 3,
        /// The box is within tolerance of the goal; holding zero velocity.
        Done = 4,
        /// Stopped because of stale input, a HAL fault, a solver failure or shutdown.
        SafeStop = 5,
        /// The push could not finish and was given up (the reason says why); holds
        /// still until a new goal.
        Failed = 6,
    }
}

code_enum! {
    /// Whether the controller believes the robot touches the box.
    ContactState {
        /// Not known (no object state yet).
        Unknown = 0,
        /// The robot is clear of the box.
        Open = 1,
        /// The robot touches the pushed face.
        Closed = 2,
    }
}

code_enum! {
    /// Why the controller is in [`TaskState::SafeStop`] or [`TaskState::Failed`].
    SafeStopReason {
        /// Not in safe stop.
        None = 0,
        /// The robot state is older than the configured age.
        StaleRobotState = 1,
        /// The object state is older than the configured age, or marked invalid.
        StaleObjectState = 2,
        /// Retired: a sample that fails validation is counted and dropped and never
        /// stops the base by itself (the stream's last valid sample is kept until it
        /// goes stale). Not produced since; the code stays readable in recordings.
        BadInput = 3,
        /// The hardware-abstraction layer reported a fault.
        HalFault = 4,
        /// The MPC failed and no usable fallback plan remained.
        SolverFailure = 5,
        /// Shutdown was requested (SIGTERM/SIGINT).
        Shutdown = 6,
        /// [`TaskState::Failed`]: the push stalled, made no progress or lost contact
        /// more often than the configured number of re-approaches allows.
        GaveUp = 7,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_round_trip_and_unknown_codes_are_rejected() {
        for s in TaskState::ALL {
            assert_eq!(TaskState::from_code(s.code()), Some(*s));
        }
        for s in SafeStopReason::ALL {
            assert_eq!(SafeStopReason::from_code(s.code()), Some(*s));
        }
        assert_eq!(TaskState::from_code(999), None);
        assert_eq!(CommandMode::from_code(7), None);
        assert_eq!(RobotSource::from_code(0), None);
        assert_eq!(TaskState::Push.to_string(), "Push");
    }
}
