//! The optional `[sensors]` table: what the simulator's motion capture and wheel
//! odometry deliver (issue 3).
//!
//! ```toml
//! [sensors]
//! noise = true        # false: no Gaussian noise on any stream
//! latency = true      # false: every stream delivers without delay
//! dropout = true      # false: no sample is ever lost
//! [sensors.robot_mocap]   # robot pose + velocities as a motion-capture system sees them
//! rate = 100.0            # Hz
//! latency = 0.008         # s, from the instant measured to the sample's availability
//! position_noise = 0.0005 # m, std-dev per axis
//! heading_noise = 0.002   # rad
//! velocity_noise = 0.01   # m/s, per axis (velocities are differentiated poses)
//! yaw_rate_noise = 0.02   # rad/s
//! dropout = 0.002         # probability that one sample is lost
//! [sensors.odometry]      # wheel odometry of the base controller
//! # … same keys …
//! [sensors.object_mocap]  # the box's pose and twist from motion capture
//! # … same keys …
//! ```
//!
//! Every key is optional; a stream that is not written keeps its defaults
//! ([`SensorStream::robot_mocap`], [`SensorStream::odometry`],
//! [`SensorStream::object_mocap`]), which are those of a typical optical motion-capture
//! system and of the PMB2's wheel odometry. The three switches turn one kind of
//! imperfection off on every stream at once (`noise = false` for a noise-free run that
//! still has realistic delays), and they win over the per-stream values.

use std::ops::Range;

use serde::Deserialize;
use toml::Spanned;

use super::error::{Doc, ScenarioError};

/// One sensor stream: its rate, delay, noise and losses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorStream {
    /// Publication rate, Hz (> 0).
    pub rate: f64,
    /// Delay from the measured instant to the sample's publication, s (≥ 0).
    pub latency: f64,
    /// Standard deviation of the Gaussian noise on each position coordinate, m.
    pub position_noise: f64,
    /// Standard deviation of the Gaussian noise on the heading, rad.
    pub heading_noise: f64,
    /// Standard deviation of the Gaussian noise on each linear velocity component, m/s.
    pub velocity_noise: f64,
    /// Standard deviation of the Gaussian noise on the yaw rate, rad/s.
    pub yaw_rate_noise: f64,
    /// Probability in [0, 1) that a sample is lost.
    pub dropout: f64,
}

impl SensorStream {
    /// Motion capture of the robot: 100 Hz, 8 ms latency, sub-millimetre poses; the
    /// velocities are differentiated poses and so an order of magnitude noisier.
    pub const fn robot_mocap() -> Self {
        Self {
            rate: 100.0,
            latency: 0.008,
            position_noise: 0.0005,
            heading_noise: 0.002,
            velocity_noise: 0.01,
            yaw_rate_noise: 0.02,
            dropout: 0.002,
        }
    }

    /// The PMB2's wheel odometry: 50 Hz, 20 ms latency, encoder-grade velocities.
    pub const fn odometry() -> Self {
        Self {
            rate: 50.0,
            latency: 0.02,
            position_noise: 0.001,
            heading_noise: 0.003,
            velocity_noise: 0.005,
            yaw_rate_noise: 0.01,
            dropout: 0.001,
        }
    }

    /// Motion capture of the box: 100 Hz, 10 ms latency; markers on a large box and
    /// occlusion by the robot make it noisier and lossier than the robot's stream.
    pub const fn object_mocap() -> Self {
        Self {
            rate: 100.0,
            latency: 0.01,
            position_noise: 0.001,
            heading_noise: 0.003,
            velocity_noise: 0.015,
            yaw_rate_noise: 0.03,
            dropout: 0.005,
        }
    }

    /// The same rate without noise, latency or losses.
    pub const fn ideal(self) -> Self {
        Self {
            rate: self.rate,
            latency: 0.0,
            position_noise: 0.0,
            heading_noise: 0.0,
            velocity_noise: 0.0,
            yaw_rate_noise: 0.0,
            dropout: 0.0,
        }
    }

    /// The sample period 1 / rate, s.
    pub fn period(&self) -> f64 {
        1.0 / self.rate
    }

    fn without_noise(mut self) -> Self {
        self.position_noise = 0.0;
        self.heading_noise = 0.0;
        self.velocity_noise = 0.0;
        self.yaw_rate_noise = 0.0;
        self
    }
}

/// The three sensor streams the simulator publishes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensors {
    /// Robot pose and velocities from motion capture.
    pub robot_mocap: SensorStream,
    /// Robot pose and velocities from the wheel odometry.
    pub odometry: SensorStream,
    /// Box pose and twist from motion capture.
    pub object_mocap: SensorStream,
}

impl Default for Sensors {
    /// Realistic streams: see [`SensorStream::robot_mocap`], [`SensorStream::odometry`]
    /// and [`SensorStream::object_mocap`].
    fn default() -> Self {
        Self {
            robot_mocap: SensorStream::robot_mocap(),
            odometry: SensorStream::odometry(),
            object_mocap: SensorStream::object_mocap(),
        }
    }
}

impl Sensors {
    /// The default rates with perfect sensors: no noise, latency or losses.
    pub fn ideal() -> Self {
        let d = Self::default();
        Self {
            robot_mocap: d.robot_mocap.ideal(),
            odometry: d.odometry.ideal(),
            object_mocap: d.object_mocap.ideal(),
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawSensors {
    noise: Option<bool>,
    latency: Option<bool>,
    dropout: Option<bool>,
    robot_mocap: Option<RawStream>,
    odometry: Option<RawStream>,
    object_mocap: Option<RawStream>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawStream {
    rate: Option<Num>,
    latency: Option<Num>,
    position_noise: Option<Num>,
    heading_noise: Option<Num>,
    velocity_noise: Option<Num>,
    yaw_rate_noise: Option<Num>,
    dropout: Option<Num>,
}

type Num = Spanned<f64>;

/// What a value must satisfy.
#[derive(Clone, Copy)]
enum Rule {
    Positive,
    NonNegative,
    Probability,
}

fn check(
    doc: &Doc<'_>,
    field: &str,
    unit: &str,
    rule: Rule,
    v: &Spanned<f64>,
) -> Result<f64, ScenarioError> {
    let x = *v.get_ref();
    let span: Range<usize> = v.span();
    let (ok, what) = match rule {
        Rule::Positive => (x.is_finite() && x > 0.0, format!("must be > 0{unit}")),
        Rule::NonNegative => (x.is_finite() && x >= 0.0, format!("must be ≥ 0{unit}")),
        Rule::Probability => (
            x.is_finite() && (0.0..1.0).contains(&x),
            "must be a probability in [0, 1)".to_owned(),
        ),
    };
    if ok {
        Ok(x)
    } else {
        Err(doc.field(span, field, format!("{what}, got {x}")))
    }
}

fn resolve_stream(
    doc: &Doc<'_>,
    name: &str,
    raw: Option<&RawStream>,
    default: SensorStream,
    max_rate: f64,
) -> Result<SensorStream, ScenarioError> {
    let Some(raw) = raw else {
        return Ok(default);
    };
    let mut s = default;
    let key = |k: &str| format!("sensors.{name}.{k}");
    let set = |slot: &mut f64, k: &str, unit: &str, rule: Rule, value: &Option<Num>| {
        if let Some(v) = value {
            *slot = check(doc, &key(k), unit, rule, v)?;
        }
        Ok::<(), ScenarioError>(())
    };
    use Rule::{NonNegative, Positive, Probability};
    set(&mut s.rate, "rate", " Hz", Positive, &raw.rate)?;
    set(&mut s.latency, "latency", " s", NonNegative, &raw.latency)?;
    let p = &raw.position_noise;
    set(
        &mut s.position_noise,
        "position_noise",
        " m",
        NonNegative,
        p,
    )?;
    let h = &raw.heading_noise;
    set(
        &mut s.heading_noise,
        "heading_noise",
        " rad",
        NonNegative,
        h,
    )?;
    let v = &raw.velocity_noise;
    set(
        &mut s.velocity_noise,
        "velocity_noise",
        " m/s",
        NonNegative,
        v,
    )?;
    let w = &raw.yaw_rate_noise;
    set(
        &mut s.yaw_rate_noise,
        "yaw_rate_noise",
        " rad/s",
        NonNegative,
        w,
    )?;
    set(&mut s.dropout, "dropout", "", Probability, &raw.dropout)?;
    if let Some(r) = &raw.rate
        && s.rate > max_rate
    {
        return Err(doc.field(
            r.span(),
            &key("rate"),
            format!(
                "must be ≤ 1/sim.dt = {max_rate} Hz (one sample per step at most), got {}",
                s.rate
            ),
        ));
    }
    Ok(s)
}

/// The streams of a `[sensors]` table (or the defaults without one), with the
/// switches applied. `dt` bounds the rates: at most one sample per simulation step.
pub(crate) fn resolve(
    doc: &Doc<'_>,
    raw: Option<&RawSensors>,
    dt: f64,
) -> Result<Sensors, ScenarioError> {
    let d = Sensors::default();
    let Some(raw) = raw else {
        return Ok(d);
    };
    let max_rate = 1.0 / dt;
    let mut streams = [
        resolve_stream(
            doc,
            "robot_mocap",
            raw.robot_mocap.as_ref(),
            d.robot_mocap,
            max_rate,
        )?,
        resolve_stream(doc, "odometry", raw.odometry.as_ref(), d.odometry, max_rate)?,
        resolve_stream(
            doc,
            "object_mocap",
            raw.object_mocap.as_ref(),
            d.object_mocap,
            max_rate,
        )?,
    ];
    for s in &mut streams {
        if raw.noise == Some(false) {
            *s = s.without_noise();
        }
        if raw.latency == Some(false) {
            s.latency = 0.0;
        }
        if raw.dropout == Some(false) {
            s.dropout = 0.0;
        }
    }
    let [robot_mocap, odometry, object_mocap] = streams;
    Ok(Sensors {
        robot_mocap,
        odometry,
        object_mocap,
    })
}
