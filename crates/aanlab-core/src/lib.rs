//! # aanlab-core
//!
//! Everything that runs inside the 1 kHz control loop of the aanlab toolkit: kinematics,
//! plant and subject models, impedance and assist-as-needed (AAN) controllers, the safety
//! supervisor, and the session loops that step them together.
//!
//! Conventions (see `docs/design.md` of the project):
//! - SI units everywhere (rad, m, s, N, N·m). Degrees appear only in names ending in `_deg`.
//! - Parameters (`XxxParams`) are immutable and validated on construction; state (`XxxState`)
//!   is small and `Copy`; `step` functions never allocate.
//! - Equation references: "L-Eq n" is the lower-limb paper (Maggioni et al. 2018, Front. Robot.
//!   AI 5:104), "E-Eq n" the elbow exosuit/FES thesis.
//!
//! The crate is `no_std` when built with `--no-default-features` (maths through `libm`).
#![cfg_attr(not(feature = "std"), no_std)]
#![warn(missing_docs)]

pub mod device;
pub mod elbow;
pub mod error;
pub mod gait;
pub mod math;
pub mod rng;
pub mod safety;

pub use error::ParamError;
