//! # vbi-core
//!
//! What every crate of vbi-cosim shares and nothing more: the error type [`Error`] (with
//! [`Result`] and the parameter checks that name the field) and the uniform output time [`Grid`]
//! that the integrators and the co-simulation master sample on. It knows no physics, no solver and
//! no FMI.

pub mod error;
pub mod grid;

pub use error::{check_finite, check_non_negative, check_positive, Error, Result};
pub use grid::Grid;
