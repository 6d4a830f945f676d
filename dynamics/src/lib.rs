//! The pushing model of Tang & Wisse, *Pushing manipulation with a nonholonomic mobile
//! base*, as a library (docs/design.md §4).
//!
//! * [`geometry`]: the box footprint (convex polygon), the robot's disk, contact on any
//!   face or corner;
//! * [`friction`]: the regularised Coulomb ground friction of Eq. 2, componentwise or
//!   isotropic, integrated over the footprint or summed at its corners;
//! * [`contact`]: the contact constraint and the KKT solve of Eq. 5 for the push force;
//! * [`wrap_angle`]: the one angle-wrapping convention, (−π, π];
//!
//! Frames follow docs/design.md §3: world W, object O (origin at the footprint centroid, x
//! along the depth W_o, pushed face x = −W_o/2), robot R (x forward).

mod angle;
pub mod contact;
pub mod friction;
pub mod geometry;
pub mod integrator;
pub mod params;
pub mod prediction;
pub mod real;
pub mod robot;
pub mod scenario;
pub mod world;

pub use angle::wrap_angle;
pub use integrator::Integrator;
pub use params::{BoxParams, FrictionLaw, FrictionModel, FrictionParams, GRAVITY, RobotParams};
pub use prediction::{Linearisation, PredictionConfig, PredictionError, PredictionModel, Scheme};
pub use robot::{Robot, RobotKinematics, RobotStep};
pub use world::{World, WorldConfig, WorldError, WorldState};
