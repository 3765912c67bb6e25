//! Elbow exosuit + FES hybrid (the elbow thesis, "E-Eq n"): plant models and controller.
//!
//! - [`ding2007`]: FES-driven muscle force model (Ding et al. 2007) with the Ding 2003 fatigue states
pub mod ding2007;
/// Forearm + hand segment (E-Eq 2.2, 2.9), Winter anthropometry, damping, range-of-motion end-stops.
pub mod arm;
/// Cable-driven exosuit: AK60-6-class motor + velocity loop, Bowden cable, load cell, P(θ) (E-Eq 2.4).
pub mod exosuit;
/// Stochastic biceps sEMG and the stimulator's EMG channel (available ≈ 3 s after stimulation).
pub mod emg;
/// The six subjects of E-Table 3.1, relaxed tone, intention attempts, inter-subject variability.
pub mod subject;
/// The hybrid controller (E-Sec 2.2): state machine, Dynamic Arm Module, assistance split, PID admittance, safety.
pub mod controller;
/// FES charge module: PW–torque curve E-Eq 2.6–2.8, PW offset E-Eq 2.14, calibration sweep (E-Sec 2.2.5).
pub mod fes_charge;
/// Intention detection: EMG thresholds E-Eq 2.1 with the downward-trend trigger.
pub mod intention;
/// The simulated elbow device (arm + FES biceps + exosuit + EMG + subject) behind `crate::device`.
pub mod plant;
/// The closed elbow loop (device + controller) over the thesis protocol, with fault injection.
pub mod session;
/// What a session records (ticks, repetitions, events) and the sinks that receive it.
pub mod sinks;
/// The study preset (`aanlab elbow study`): muscle, controller limits, calibration timing, seeds.
pub mod study;
/// Gaussian noise of the per-tick plant streams (ziggurat method).
pub mod noise;
