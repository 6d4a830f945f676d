//! Velocity from poses alone: a least-squares line fit over a sliding window.
//!
//! For each axis (x, y and the unwrapped heading θ) the filter fits `p(t) = a + b t`
//! to the samples of the last `window_s` seconds (at most [`MAX_SAMPLES`]) and reports
//! the slope `b = Σ(tᵢ − t̄)(pᵢ − p̄) / Σ(tᵢ − t̄)²`. Why this filter:
//!
//! - on a constant-velocity track it is exact (up to rounding), whatever the rate and
//!   the spacing of the samples, so it has no bias to tune away;
//! - white position noise σ gives a slope noise of about `σ / (T √(n/12))` for `n`
//!   samples spread over `T` seconds (30 Hz, 0.3 s, σ = 2 mm: ≈ 0.7 cm/s);
//! - the price is lag: under acceleration `a` the estimate is the velocity at the
//!   window's centre, `a T / 2` behind the newest sample (0.3 s at the base's
//!   0.5 m/s²: 7.5 cm/s). A shorter window trades that lag for noise.
//!
//! Headings are unwrapped sample to sample (steps taken within (−π, π]), so a track
//! through ±π has no jump. A sample not newer than the last one is refused; one after
//! a gap longer than the window restarts the fit. Fixed size: no allocation per sample.

/// Most samples the fit holds.
pub const MAX_SAMPLES: usize = 64;

/// A pose at a time: t in ns (any clock, increasing), x, y in m, θ in rad.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Point {
    t_ns: u64,
    x: f64,
    y: f64,
    theta: f64,
}

/// A world-frame velocity: ẋ, ẏ in m/s, θ̇ in rad/s.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Velocity {
    /// ẋ, m/s.
    pub vx: f64,
    /// ẏ, m/s.
    pub vy: f64,
    /// θ̇, rad/s.
    pub omega: f64,
}

/// Why a sample was not taken into the fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FilterError {
    /// Its stamp is not later than the previous sample's.
    #[error("stamp {stamp_ns} ns is not after the previous one ({previous_ns} ns)")]
    NotNewer {
        /// The refused stamp.
        stamp_ns: u64,
        /// The previous sample's stamp.
        previous_ns: u64,
    },
}

/// The sliding-window least-squares velocity estimator.
#[derive(Debug, Clone)]
pub struct VelocityFilter {
    window_ns: u64,
    capacity: usize,
    ring: [Point; MAX_SAMPLES],
    len: usize,
    /// Index of the newest sample.
    head: usize,
}

impl VelocityFilter {
    /// A filter over the last `window_s` seconds and at most `max_samples` samples
    /// (clamped to 2..=[`MAX_SAMPLES`]).
    pub fn new(window_s: f64, max_samples: usize) -> Self {
        Self {
            window_ns: (window_s.max(0.0) * 1e9) as u64,
            capacity: max_samples.clamp(2, MAX_SAMPLES),
            ring: [Point::default(); MAX_SAMPLES],
            len: 0,
            head: 0,
        }
    }

    /// Forgets every sample.
    pub fn reset(&mut self) {
        self.len = 0;
    }

    /// Samples in the fit.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the fit holds no sample.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    fn at(&self, age: usize) -> &Point {
        &self.ring[(self.head + self.capacity - age) % self.capacity]
    }

    /// Adds a pose measured at `t_ns`; returns the velocity estimate, `None` while the
    /// fit holds fewer than two samples.
    pub fn push(
        &mut self,
        t_ns: u64,
        x: f64,
        y: f64,
        theta: f64,
    ) -> Result<Option<Velocity>, FilterError> {
        let mut theta_unwrapped = theta;
        if self.len > 0 {
            let last = *self.at(0);
            if t_ns <= last.t_ns {
                return Err(FilterError::NotNewer {
                    stamp_ns: t_ns,
                    previous_ns: last.t_ns,
                });
            }
            if t_ns - last.t_ns > self.window_ns {
                self.len = 0;
            } else {
                theta_unwrapped = last.theta + wrap(theta - last.theta);
            }
        }
        self.head = if self.len == 0 {
            0
        } else {
            (self.head + 1) % self.capacity
        };
        self.ring[self.head] = Point {
            t_ns,
            x,
            y,
            theta: theta_unwrapped,
        };
        self.len = (self.len + 1).min(self.capacity);
        // Drop samples that fell out of the time window (the newest always stays).
        while self.len > 1 && t_ns - self.at(self.len - 1).t_ns > self.window_ns {
            self.len -= 1;
        }
        Ok(self.estimate())
    }

    /// The slope of the fit, `None` below two samples.
    fn estimate(&self) -> Option<Velocity> {
        if self.len < 2 {
            return None;
        }
        let newest = self.at(0).t_ns;
        // Times relative to the newest sample, in seconds: small numbers, no
        // cancellation in the sums.
        let n = self.len as f64;
        let (mut st, mut sx, mut sy, mut sth) = (0.0, 0.0, 0.0, 0.0);
        for age in 0..self.len {
            let p = self.at(age);
            st -= (newest - p.t_ns) as f64 * 1e-9;
            sx += p.x;
            sy += p.y;
            sth += p.theta;
        }
        let (tm, xm, ym, thm) = (st / n, sx / n, sy / n, sth / n);
        let (mut stt, mut stx, mut sty, mut stth) = (0.0, 0.0, 0.0, 0.0);
        for age in 0..self.len {
            let p = self.at(age);
            let dt = -((newest - p.t_ns) as f64 * 1e-9) - tm;
            stt += dt * dt;
            stx += dt * (p.x - xm);
            sty += dt * (p.y - ym);
            stth += dt * (p.theta - thm);
        }
        if stt <= 0.0 {
            return None;
        }
        Some(Velocity {
            vx: stx / stt,
            vy: sty / stt,
            omega: stth / stt,
        })
    }
}

/// `a` wrapped into (−π, π].
fn wrap(a: f64) -> f64 {
    let two_pi = 2.0 * std::f64::consts::PI;
    let r = a - two_pi * (a / two_pi).round();
    if r <= -std::f64::consts::PI {
        r + two_pi
    } else {
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_constant_velocity_track_gives_its_velocity() {
        let mut f = VelocityFilter::new(0.3, 64);
        let (vx, vy, w) = (0.4, -0.15, 0.3);
        let mut last = None;
        // 30 Hz with uneven spacing (±5 ms), starting near θ = π to cross the wrap.
        for i in 0..60u64 {
            let t = i as f64 / 30.0 + if i % 2 == 0 { 0.005 } else { -0.004 };
            let t_ns = 1_000_000_000 + (t * 1e9) as u64;
            let ts = t_ns as f64 * 1e-9 - 1.0;
            let th = wrap(3.0 + w * ts);
            last = f.push(t_ns, 1.0 + vx * ts, 2.0 + vy * ts, th).unwrap();
        }
        let v = last.unwrap();
        assert!((v.vx - vx).abs() < 1e-6, "{v:?}");
        assert!((v.vy - vy).abs() < 1e-6, "{v:?}");
        assert!((v.omega - w).abs() < 1e-6, "{v:?}");
        // The window keeps 0.3 s of 30 Hz samples: 9 or 10.
        assert!((9..=10).contains(&f.len()), "{}", f.len());
    }

    #[test]
    fn one_sample_gives_no_estimate_and_old_stamps_are_refused() {
        let mut f = VelocityFilter::new(0.3, 8);
        assert_eq!(f.push(100, 0.0, 0.0, 0.0), Ok(None));
        assert_eq!(
            f.push(100, 1.0, 0.0, 0.0),
            Err(FilterError::NotNewer {
                stamp_ns: 100,
                previous_ns: 100
            })
        );
        let v = f.push(100_000_100, 0.1, 0.0, 0.0).unwrap().unwrap();
        assert!((v.vx - 1.0).abs() < 1e-9, "{v:?}");
    }

    #[test]
    fn a_gap_longer_than_the_window_restarts_the_fit() {
        let mut f = VelocityFilter::new(0.2, 8);
        f.push(0, 0.0, 0.0, 0.0).unwrap();
        f.push(100_000_000, 0.1, 0.0, 0.0).unwrap();
        // 1 s later, 5 m away: not a 5 m/s motion, a new track.
        assert_eq!(f.push(1_100_000_000, 5.0, 0.0, 0.0), Ok(None));
        assert_eq!(f.len(), 1);
    }

    #[test]
    fn the_sample_cap_bounds_the_fit() {
        let mut f = VelocityFilter::new(10.0, 4);
        for i in 0..10u64 {
            f.push(i * 10_000_000, i as f64 * 0.01, 0.0, 0.0).unwrap();
        }
        assert_eq!(f.len(), 4);
    }

    #[test]
    fn wrap_is_in_minus_pi_to_pi() {
        use std::f64::consts::PI;
        assert!((wrap(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap(-PI) - PI).abs() < 1e-12);
        assert!((wrap(0.5) - 0.5).abs() < 1e-15);
    }
}
