//! Scenario files, command files and trajectory files: the file formats of the
//! open-loop rollout (issue 2, item 4), shared with the simulator (issue 3).
//!
//! # The scenario file
//!
//! TOML with exactly the tables `[box] [friction] [robot] [initial] [sim]` and an
//! optional `[sensors]` (see [`sensors`]); SI units throughout. Every key is required
//! except `box.inertia` (default m (W_o² + L_o²) / 12), `friction.resolution` when
//! `model = "corners"`, and everything in `[sensors]`. An unknown key is an error.
//!
//! | key | meaning | allowed |
//! |---|---|---|
//! | `box.mass` | m, kg | > 0 |
//! | `box.depth` | W_o, along the box x axis (the push direction), m | > 0 |
//! | `box.width` | L_o, m | > 0 |
//! | `box.mu` | ground friction coefficient μ_g | ≥ 0 |
//! | `box.inertia` | about the centroid, kg m² (optional) | > 0 |
//! | `friction.law` | `"isotropic"` or `"componentwise"` | |
//! | `friction.k` | sigmoid steepness, s/m | > 0 |
//! | `friction.model` | `"patch"` or `"corners"` | |
//! | `friction.resolution` | patch quadrature points per side | integer ≥ 1 |
//! | `robot.radius` | r_r, m | > 0 |
//! | `robot.wheel_radius`, `robot.wheel_separation` | r_w, b, m | > 0 |
//! | `robot.wheel_lag` | first-order wheel-speed time constant, s | ≥ 0 |
//! | `robot.v_min`, `robot.v_max` | forward velocity range, m/s | v_min ≤ v_max |
//! | `robot.a_max` | \|forward acceleration\| limit, m/s² | > 0 |
//! | `robot.omega_max`, `robot.alpha_max` | yaw rate, rad/s, and acceleration, rad/s² | > 0 |
//! | `initial.robot`, `initial.box` | `[x, y, theta]`, m, m, rad | the robot's disk outside the box (touching allowed) |
//! | `sim.dt` | fixed step, s | > 0 |
//! | `sim.integrator` | `"rk4"` or `"semi-implicit-euler"` | |
//!
//! Integers are accepted where a float is expected (`mass = 2`); every number must be
//! finite. Every error names the file, the line and the key, e.g.
//! `config/scenarios/x.toml:7: box.mass: must be > 0 kg, got -1`.
//!
//! # The command file and the trajectory file
//!
//! See [`commands`] (`t,v,omega` set-points) and [`trajectory`] (one CSV row per step).

pub mod commands;
mod error;
pub mod sensors;
pub mod trajectory;

use std::path::Path;

use serde::Deserialize;
use toml::Spanned;

use crate::contact::Baumgarte;
use crate::geometry::{Footprint, Pose, disk_contact};
use crate::integrator::Integrator;
use crate::params::{BoxParams, FrictionLaw, FrictionModel, FrictionParams, RobotParams};
use crate::world::{TOUCH_TOLERANCE, WorldConfig};

pub use commands::{CommandSchedule, CommandsError, Setpoint};
pub use error::ScenarioError;
pub use sensors::{SensorStream, Sensors};
pub use trajectory::{TRAJECTORY_HEADER, write_trajectory_header, write_trajectory_row};

use error::Doc;

/// A parsed and checked scenario: the world's parameters, where the robot and the box
/// start, and what the sensors deliver.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Where the scenario came from (a path, or the label given to
    /// [`Scenario::from_str`]); error messages and summaries name it.
    pub origin: String,
    /// The box.
    pub body: BoxParams,
    /// The box's footprint, the `depth` × `width` rectangle.
    pub footprint: Footprint,
    /// The ground friction.
    pub friction: FrictionParams,
    /// The base.
    pub robot: RobotParams,
    /// The robot's initial pose `[x, y, θ]`, world frame.
    pub robot_pose: Pose,
    /// The box's initial pose `[x, y, θ]`, world frame.
    pub box_pose: Pose,
    /// Fixed simulation step, s.
    pub dt: f64,
    /// The box integrator.
    pub integrator: Integrator,
    /// The simulator's sensor streams (defaults when there is no `[sensors]` table).
    pub sensors: Sensors,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    #[serde(rename = "box")]
    body: RawBox,
    friction: Spanned<RawFriction>,
    robot: RawRobot,
    initial: RawInitial,
    sim: RawSim,
    sensors: Option<sensors::RawSensors>,
}

type Num = Spanned<f64>;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBox {
    mass: Num,
    depth: Num,
    width: Num,
    mu: Num,
    inertia: Option<Num>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFriction {
    law: Spanned<String>,
    k: Num,
    model: Spanned<String>,
    resolution: Option<Spanned<i64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRobot {
    radius: Num,
    wheel_radius: Num,
    wheel_separation: Num,
    wheel_lag: Num,
    v_min: Num,
    v_max: Num,
    a_max: Num,
    omega_max: Num,
    alpha_max: Num,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawInitial {
    robot: Spanned<[Num; 3]>,
    #[serde(rename = "box")]
    body: Spanned<[Num; 3]>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSim {
    dt: Num,
    integrator: Spanned<String>,
}

impl Doc<'_> {
    /// A finite number, > 0 when `positive`, else ≥ 0.
    fn num(&self, field: &str, unit: &str, v: &Num, positive: bool) -> Result<f64, ScenarioError> {
        let x = *v.get_ref();
        let ok = x.is_finite() && if positive { x > 0.0 } else { x >= 0.0 };
        if ok {
            return Ok(x);
        }
        let rel = if positive { ">" } else { "≥" };
        Err(self.field(v.span(), field, format!("must be {rel} 0{unit}, got {x}")))
    }

    /// Any finite number.
    fn finite(&self, field: &str, v: &Num) -> Result<f64, ScenarioError> {
        let x = *v.get_ref();
        if x.is_finite() {
            Ok(x)
        } else {
            Err(self.field(v.span(), field, format!("must be a finite number, got {x}")))
        }
    }

    /// One of the `names`, returning the matching value.
    fn choice<T: Copy>(
        &self,
        field: &str,
        v: &Spanned<String>,
        names: &[(&str, T)],
    ) -> Result<T, ScenarioError> {
        if let Some(&(_, t)) = names.iter().find(|(n, _)| *n == v.get_ref()) {
            return Ok(t);
        }
        let allowed: Vec<String> = names.iter().map(|(n, _)| format!("\"{n}\"")).collect();
        Err(self.field(
            v.span(),
            field,
            format!("must be {}, got \"{}\"", allowed.join(" or "), v.get_ref()),
        ))
    }

    fn pose(&self, field: &str, v: &Spanned<[Num; 3]>) -> Result<Pose, ScenarioError> {
        let [x, y, theta] = v.get_ref();
        Ok([
            self.finite(&format!("{field}[0] (x)"), x)?,
            self.finite(&format!("{field}[1] (y)"), y)?,
            self.finite(&format!("{field}[2] (theta)"), theta)?,
        ])
    }
}

impl Scenario {
    /// Parses and checks the scenario `text`; `origin` (a path or a label) is what
    /// error messages name as the file.
    pub fn from_str(text: &str, origin: &str) -> Result<Self, ScenarioError> {
        let doc = Doc { origin, text };
        let raw: RawScenario = toml::from_str(text).map_err(|e| doc.toml_error(e))?;
        Self::check(&doc, &raw)
    }

    /// Reads, parses and checks the scenario file at `path`.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ScenarioError> {
        let path = path.as_ref();
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError::Io {
            origin: origin.clone(),
            message: e.to_string(),
        })?;
        Self::from_str(&text, &origin)
    }

    /// The configuration of a [`crate::world::World`] for this scenario, with the
    /// default constraint-drift correction.
    pub fn world_config(&self) -> WorldConfig {
        WorldConfig {
            body: self.body,
            footprint: self.footprint.clone(),
            friction: self.friction,
            robot: self.robot,
            dt: self.dt,
            integrator: self.integrator,
            baumgarte: Baumgarte::default(),
        }
    }

    fn check(doc: &Doc<'_>, raw: &RawScenario) -> Result<Self, ScenarioError> {
        let b = &raw.body;
        let mass = doc.num("box.mass", " kg", &b.mass, true)?;
        let depth = doc.num("box.depth", " m", &b.depth, true)?;
        let width = doc.num("box.width", " m", &b.width, true)?;
        let mu = doc.num("box.mu", "", &b.mu, false)?;
        let mut body = BoxParams::uniform(mass, depth, width, mu);
        if let Some(i) = &b.inertia {
            body.inertia = doc.num("box.inertia", " kg m²", i, true)?;
        }
        let footprint = Footprint::rectangle(depth, width)
            .map_err(|e| doc.field(b.depth.span(), "box.depth", e.to_string()))?;

        let f = raw.friction.get_ref();
        let law = doc.choice(
            "friction.law",
            &f.law,
            &[
                ("isotropic", FrictionLaw::Isotropic),
                ("componentwise", FrictionLaw::Componentwise),
            ],
        )?;
        let k = doc.num("friction.k", " s/m", &f.k, true)?;
        #[derive(Clone, Copy)]
        enum Model {
            Patch,
            Corners,
        }
        let model = doc.choice(
            "friction.model",
            &f.model,
            &[("patch", Model::Patch), ("corners", Model::Corners)],
        )?;
        let resolution = match &f.resolution {
            Some(r) => {
                let n = *r.get_ref();
                if n < 1 {
                    return Err(doc.field(
                        r.span(),
                        "friction.resolution",
                        format!("must be an integer ≥ 1, got {n}"),
                    ));
                }
                usize::try_from(n).ok()
            }
            None => None,
        };
        let model = match (model, resolution) {
            (Model::Corners, _) => FrictionModel::Corners,
            (Model::Patch, Some(resolution)) => FrictionModel::Patch { resolution },
            (Model::Patch, None) => {
                return Err(doc.field(
                    raw.friction.span(),
                    "friction.resolution",
                    "missing key (required with model = \"patch\")",
                ));
            }
        };
        let friction = FrictionParams { law, k, model };

        let r = &raw.robot;
        let robot = RobotParams {
            radius: doc.num("robot.radius", " m", &r.radius, true)?,
            wheel_radius: doc.num("robot.wheel_radius", " m", &r.wheel_radius, true)?,
            wheel_separation: doc.num("robot.wheel_separation", " m", &r.wheel_separation, true)?,
            wheel_lag: doc.num("robot.wheel_lag", " s", &r.wheel_lag, false)?,
            v_min: doc.finite("robot.v_min", &r.v_min)?,
            v_max: doc.finite("robot.v_max", &r.v_max)?,
            a_max: doc.num("robot.a_max", " m/s²", &r.a_max, true)?,
            omega_max: doc.num("robot.omega_max", " rad/s", &r.omega_max, true)?,
            alpha_max: doc.num("robot.alpha_max", " rad/s²", &r.alpha_max, true)?,
        };
        if robot.v_min > robot.v_max {
            return Err(doc.field(
                r.v_max.span(),
                "robot.v_max",
                format!(
                    "must be ≥ robot.v_min = {} m/s, got {}",
                    robot.v_min, robot.v_max
                ),
            ));
        }

        let robot_pose = doc.pose("initial.robot", &raw.initial.robot)?;
        let box_pose = doc.pose("initial.box", &raw.initial.body)?;
        let contact = disk_contact(
            &footprint,
            box_pose,
            [robot_pose[0], robot_pose[1]],
            robot.radius,
        );
        if contact.gap < -TOUCH_TOLERANCE {
            return Err(doc.field(
                raw.initial.robot.span(),
                "initial.robot",
                format!(
                    "the robot's disk (robot.radius = {} m) starts {} m inside the box; \
                     it may touch the box but not overlap it",
                    robot.radius, -contact.gap
                ),
            ));
        }

        let dt = doc.num("sim.dt", " s", &raw.sim.dt, true)?;
        let integrator = doc.choice(
            "sim.integrator",
            &raw.sim.integrator,
            &[
                (Integrator::Rk4.name(), Integrator::Rk4),
                (
                    Integrator::SemiImplicitEuler.name(),
                    Integrator::SemiImplicitEuler,
                ),
            ],
        )?;
        let sensors = sensors::resolve(doc, raw.sensors.as_ref(), dt)?;

        Ok(Self {
            origin: doc.origin.to_owned(),
            body,
            footprint,
            friction,
            robot,
            robot_pose,
            box_pose,
            dt,
            integrator,
            sensors,
        })
    }
}
