//! The sensor model: what motion capture and wheel odometry make of the world's truth.
//!
//! Each stream measures at its own rate on the simulation clock (at the end of the
//! first step that reaches the next measurement instant; with rates that divide 1/dt,
//! at the instant itself), adds independent Gaussian noise to each coordinate, loses a
//! sample with its dropout probability, and delivers it `latency` later through a
//! delay line of fixed capacity. A sample is stamped with the instant it was measured;
//! its `seq` is the measurement index, so a dropped sample leaves a gap in `seq`, as a
//! real stream's sequence does.
//!
//! Every stream draws from its own ChaCha8 generator (the run's seed, stream number =
//! the stream's index), and every measurement draws the same numbers whatever the
//! noise levels and whether it is dropped, so one stream's settings never change
//! another stream's noise, and a run is a pure function of seed and scenario.
//!
//! The odometry is modelled like the motion capture: noise on each sample around the
//! truth. The drift of real dead reckoning is not modelled.

use basepush_dynamics::RobotParams;
use basepush_dynamics::scenario::SensorStream;
use basepush_dynamics::world::WorldState;
use basepush_ipc_types::{ObjectSource, ObjectState, Pose2, RobotSource, RobotState, Twist2};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use super::ring::Ring;

/// Seconds to whole nanoseconds, rounded to nearest.
pub(crate) fn to_ns(seconds: f64) -> u64 {
    (seconds * 1e9).round() as u64
}

/// Counters of one sensor stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StreamCounters {
    /// Measurements taken.
    pub measured: u64,
    /// Measurements lost to dropout.
    pub dropped: u64,
    /// Samples delivered.
    pub delivered: u64,
    /// Samples lost because the delay line was full (a sizing bug if ever non-zero).
    pub overflowed: u64,
}

/// The three streams; the discriminant is the generator's stream number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Kind {
    RobotMocap = 1,
    Odometry = 2,
    ObjectMocap = 3,
}

#[derive(Debug, Clone, Copy, Default)]
struct Pending<T: Copy + Default> {
    available_ns: u64,
    sample: T,
}

/// Gaussian noise of one stream for one measurement.
pub(crate) struct Noise<'a> {
    rng: &'a mut ChaCha8Rng,
    params: &'a SensorStream,
    on: bool,
}

impl Noise<'_> {
    fn add(&mut self, x: f64, sigma: f64) -> f64 {
        // Drawn even when off, so that the stream's sequence of numbers is fixed.
        let z: f64 = self.rng.sample(StandardNormal);
        if self.on { x + sigma * z } else { x }
    }
    fn position(&mut self, x: f64) -> f64 {
        self.add(x, self.params.position_noise)
    }
    fn heading(&mut self, x: f64) -> f64 {
        self.add(x, self.params.heading_noise)
    }
    fn velocity(&mut self, x: f64) -> f64 {
        self.add(x, self.params.velocity_noise)
    }
    fn yaw_rate(&mut self, x: f64) -> f64 {
        self.add(x, self.params.yaw_rate_noise)
    }
}

/// One sensor stream delivering payload `T`.
#[derive(Debug, Clone)]
pub(crate) struct Stream<T: Copy + Default> {
    params: SensorStream,
    noisy: bool,
    sample_ns: u64,
    latency_ns: u64,
    next_ns: u64,
    seq: u64,
    rng: ChaCha8Rng,
    line: Ring<Pending<T>>,
    counters: StreamCounters,
}

impl<T: Copy + Default> Stream<T> {
    /// A stream with `params`, delivering at ticks `tick_ns` apart. `noisy = false`
    /// removes noise and dropout (not latency).
    pub(crate) fn new(
        kind: Kind,
        params: SensorStream,
        noisy: bool,
        seed: u64,
        tick_ns: u64,
    ) -> Self {
        let sample_ns = to_ns(params.period()).max(1);
        let latency_ns = to_ns(params.latency);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(kind as u64);
        // In flight at a delivery: the samples measured within one latency plus one
        // tick before it, plus the one measured on the delivery instant itself.
        let capacity = ((latency_ns + tick_ns) / sample_ns + 2) as usize;
        Self {
            params,
            noisy,
            sample_ns,
            latency_ns,
            next_ns: 0,
            seq: 0,
            rng,
            line: Ring::with_capacity(capacity),
            counters: StreamCounters::default(),
        }
    }

    /// Most samples one delivery returns.
    pub(crate) fn max_burst(&self) -> usize {
        self.line.capacity()
    }

    /// Whether a measurement is due at a step ending at `end_ns`.
    pub(crate) fn due(&self, end_ns: u64) -> bool {
        end_ns >= self.next_ns
    }

    /// Takes the measurement stamped `stamp_ns` (call when [`Stream::due`]); `make`
    /// builds the sample from the noise source and the sequence number.
    pub(crate) fn measure(&mut self, stamp_ns: u64, make: impl FnOnce(&mut Noise<'_>, u64) -> T) {
        while self.next_ns <= stamp_ns {
            self.next_ns += self.sample_ns;
        }
        let seq = self.seq;
        self.seq += 1;
        self.counters.measured += 1;
        let u: f64 = self.rng.random();
        let lost = self.noisy && u < self.params.dropout;
        let mut noise = Noise {
            rng: &mut self.rng,
            params: &self.params,
            on: self.noisy,
        };
        let sample = make(&mut noise, seq);
        if lost {
            self.counters.dropped += 1;
            return;
        }
        let pending = Pending {
            available_ns: stamp_ns + self.latency_ns,
            sample,
        };
        if self.line.push(pending) {
            self.counters.overflowed += 1;
        }
    }

    /// Moves every sample available at `now_ns` into `out` (oldest first). `out` must
    /// have room for [`Stream::max_burst`] samples to stay free of allocation.
    pub(crate) fn deliver(&mut self, now_ns: u64, out: &mut Vec<T>) {
        while let Some(p) = self.line.front() {
            if p.available_ns > now_ns {
                break;
            }
            out.push(p.sample);
            self.line.pop();
            self.counters.delivered += 1;
        }
    }

    /// Counters since start.
    pub(crate) fn counters(&self) -> StreamCounters {
        self.counters
    }
}

/// A robot-state measurement of `s` (motion capture or odometry): noisy pose and body
/// velocities; wheel speeds consistent with the noisy velocities.
pub(crate) fn robot_sample(
    noise: &mut Noise<'_>,
    robot: &RobotParams,
    s: &WorldState,
    stamp_ns: u64,
    seq: u64,
    source: RobotSource,
) -> RobotState {
    let pose = Pose2::new(
        noise.position(s.robot[0]),
        noise.position(s.robot[1]),
        noise.heading(s.robot[2]),
    );
    let v = noise.velocity(s.v);
    let omega = noise.yaw_rate(s.omega);
    let (wheel_left, wheel_right) = if noise.on {
        robot.wheels_from_body(v, omega)
    } else {
        (s.wheel_left, s.wheel_right)
    };
    RobotState {
        stamp_ns,
        seq,
        pose,
        v,
        omega,
        wheel_left,
        wheel_right,
        source: source.code(),
        reserved: 0,
    }
}

/// A motion-capture measurement of the box in `s`.
pub(crate) fn object_sample(
    noise: &mut Noise<'_>,
    s: &WorldState,
    stamp_ns: u64,
    seq: u64,
) -> ObjectState {
    let pose = Pose2::new(
        noise.position(s.object[0]),
        noise.position(s.object[1]),
        noise.heading(s.object[2]),
    );
    let twist = Twist2 {
        vx: noise.velocity(s.object_twist[0]),
        vy: noise.velocity(s.object_twist[1]),
        omega: noise.yaw_rate(s.object_twist[2]),
    };
    ObjectState {
        stamp_ns,
        seq,
        pose,
        twist,
        valid: 1,
        source: ObjectSource::MotionCapture.code(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn stream(params: SensorStream, noisy: bool, seed: u64) -> Stream<u64> {
        Stream::new(Kind::RobotMocap, params, noisy, seed, 100 * MS)
    }

    /// Measures every `dt` for `ticks` ticks of 100 ms; returns (measured stamp,
    /// delivery time) pairs.
    fn run(s: &mut Stream<u64>, ticks: u64) -> Vec<(u64, u64)> {
        let mut out = Vec::with_capacity(s.max_burst());
        let mut got = Vec::new();
        s.measure(0, |_, _| 0);
        for k in 0..ticks {
            for i in 1..=100 {
                let t = k * 100 * MS + i * MS;
                if s.due(t) {
                    s.measure(t, |_, _| t);
                }
            }
            out.clear();
            s.deliver((k + 1) * 100 * MS, &mut out);
            assert!(out.len() <= s.max_burst());
            got.extend(out.iter().map(|&m| (m, (k + 1) * 100 * MS)));
        }
        got
    }

    #[test]
    fn samples_arrive_after_their_latency_at_their_rate() {
        let mut p = SensorStream::robot_mocap().ideal();
        p.latency = 0.035;
        let mut s = stream(p, true, 1);
        let got = run(&mut s, 10);
        // 100 Hz from t = 0 on; a sample is delivered at the first tick ≥ stamp + 35 ms.
        for (m, d) in &got {
            assert_eq!(m % (10 * MS), 0);
            assert!(*d >= m + 35 * MS && *d < m + 35 * MS + 100 * MS, "{m} {d}");
        }
        // The last 35 ms of measurements are still in flight.
        let last = got.last().unwrap().0;
        assert_eq!(last, 1_000 * MS - 40 * MS);
        assert_eq!(s.counters().overflowed, 0);
        assert_eq!(s.counters().delivered, got.len() as u64);
    }

    #[test]
    fn dropout_rate_matches_its_probability() {
        let mut p = SensorStream::robot_mocap().ideal();
        p.dropout = 0.1;
        let mut s = stream(p, true, 7);
        let got = run(&mut s, 2_000);
        let c = s.counters();
        assert_eq!(c.measured, 20_001);
        let rate = c.dropped as f64 / c.measured as f64;
        // Binomial std-dev sqrt(0.09 / 20000) = 0.0021: 5 sigma.
        assert!((rate - 0.1).abs() < 0.011, "{rate}");
        assert_eq!(got.len() as u64 + c.dropped, c.measured);
        // Without noise nothing is dropped.
        let mut s = stream(p, false, 7);
        run(&mut s, 100);
        assert_eq!(s.counters().dropped, 0);
    }

    #[test]
    fn noise_has_the_configured_mean_and_deviation() {
        let mut p = SensorStream::robot_mocap();
        p.position_noise = 0.01;
        p.heading_noise = 0.1;
        let mut s: Stream<RobotState> = Stream::new(Kind::RobotMocap, p, true, 3, 100 * MS);
        let robot = RobotParams::pmb2();
        let truth = WorldState {
            t: 0.0,
            robot: [1.0, 2.0, 0.5],
            v: 0.3,
            omega: 0.0,
            wheel_left: 0.0,
            wheel_right: 0.0,
            object: [0.0; 3],
            object_twist: [0.0; 3],
            push_force: 0.0,
            in_contact: false,
        };
        let n = 20_000;
        let mut out = Vec::with_capacity(s.max_burst());
        let (mut sx, mut sxx, mut st, mut stt) = (0.0, 0.0, 0.0, 0.0);
        let mut count = 0;
        for k in 0..n {
            let t = k * 10 * MS;
            s.measure(t, |noise, seq| {
                robot_sample(noise, &robot, &truth, t, seq, RobotSource::MotionCapture)
            });
            out.clear();
            s.deliver(t + 100 * MS, &mut out);
            for r in &out {
                let dx = r.pose.x - 1.0;
                let dt = r.pose.theta - 0.5;
                sx += dx;
                sxx += dx * dx;
                st += dt;
                stt += dt * dt;
                count += 1;
            }
        }
        let c = count as f64;
        let (mx, sdx) = (sx / c, (sxx / c - (sx / c).powi(2)).sqrt());
        let (mt, sdt) = (st / c, (stt / c - (st / c).powi(2)).sqrt());
        // Mean within 5 standard errors, deviation within 3 %.
        assert!(mx.abs() < 5.0 * 0.01 / c.sqrt(), "{mx}");
        assert!((sdx / 0.01 - 1.0).abs() < 0.03, "{sdx}");
        assert!(mt.abs() < 5.0 * 0.1 / c.sqrt(), "{mt}");
        assert!((sdt / 0.1 - 1.0).abs() < 0.03, "{sdt}");
    }

    #[test]
    fn same_seed_same_samples_other_seed_other_samples() {
        let p = SensorStream::object_mocap();
        let truth = WorldState {
            t: 0.0,
            robot: [0.0; 3],
            v: 0.0,
            omega: 0.0,
            wheel_left: 0.0,
            wheel_right: 0.0,
            object: [0.2, 0.1, 0.0],
            object_twist: [0.1, 0.0, 0.0],
            push_force: 0.0,
            in_contact: false,
        };
        let take = |seed: u64| {
            let mut s: Stream<ObjectState> =
                Stream::new(Kind::ObjectMocap, p, true, seed, 100 * MS);
            let mut out = Vec::with_capacity(1_000);
            for k in 0..500 {
                let t = k * 10 * MS;
                s.measure(t, |noise, seq| object_sample(noise, &truth, t, seq));
                s.deliver(t, &mut out);
            }
            out
        };
        let a = take(5);
        assert_eq!(a, take(5));
        assert_ne!(a, take(6));
    }
}
