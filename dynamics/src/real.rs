//! The scalar type the model is written in.
//!
//! Every model function is generic over [`Real`], so the same code runs on `f64` in the
//! simulator and on forward-mode dual numbers (`num_dual::DualSVec64<N>`) when the MPC
//! needs Jacobians: derivatives come from the library, not from a second hand-written
//! copy of the model.

use num_dual::DualNum;

/// A real number or a dual number over `f64`.
pub trait Real: DualNum<Primitive = f64> + Copy {}

impl<T: DualNum<Primitive = f64> + Copy> Real for T {}

/// Lifts an `f64` constant into `T`.
#[inline(always)]
pub fn c<T: Real>(x: f64) -> T {
    T::from(x)
}
