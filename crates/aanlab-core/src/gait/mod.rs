//! Lower-limb gait trainer (Maggioni et al. 2018): leg, treadmill, virtual subject,
//! joint / end-point / hybrid impedance control and the joint and hybrid AAN laws.
//!
//! One file per idea:
//! - [`kinematics`]: forward kinematics, Jacobians, foot points (design.md 3.1)
//! - [`leg`]: anthropometry (Winter) and rigid-body dynamics of the two-link leg (3.2)
//! - [`contact`]: treadmill penalty contact, belt friction, body-weight support (3.2)
//! - [`reference`]: periodic reference gait (hip/knee mean and SD over the cycle)
//! - [`impedance`]: joint (L-Eq 1), end-point (L-Eq 2–3) and hybrid (L-Eq 7–12) controllers
//! - [`aggf`]: asymmetric generalised Gaussian deadbands (Elguebaly & Bouguila 2013)
//! - [`joint_aan`]: joint-space AAN (L-Eq 4–6)
//! - [`hybrid_aan`]: end-point stiffness-ellipse AAN (L-Eq 13–23)
//! - [`stability`]: variable-impedance stability guard (Kronander & Billard 2016)
//! - [`ellipse`]: stiffness-ellipse metrics and force fields (L-Appendix 1)
//! - [`subject`]: virtual subjects (design.md 3.3)
//! - [`device`]: the simulated gait trainer (leg + orthosis, treadmill, body-weight support,
//!   subject) behind the device seam [`crate::device::Device`]
//! - [`session`]: the closed loop that drives it, as named stages
pub mod aggf;
pub mod contact;
pub mod device;
pub mod ellipse;
pub mod hybrid_aan;
pub mod impedance;
pub mod joint_aan;
pub mod kinematics;
pub mod leg;
pub mod reference;
pub mod session;
pub mod stability;
pub mod subject;

/// `trunc(x)` clamped to `0..=last` (NaN → 0): the window index of a scaled phase, for the
/// per-tick window lookups ([`joint_aan::joint_window`], [`hybrid_aan::swing_window`]).
pub(crate) fn window_index(x: f64, last: u32) -> usize {
    // `as` saturates at the integer range and maps NaN to 0
    (x as i64).clamp(0, last as i64) as usize
}

#[cfg(test)]
mod tests {
    #[test]
    fn window_index_truncates_and_clamps() {
        for (x, last, want) in [(f64::NAN, 29, 0), (f64::NEG_INFINITY, 29, 0), (-0.5, 29, 0), (0.0, 29, 0), (0.999, 29, 0), (1.0, 29, 1), (7.99, 11, 7), (11.999, 11, 11), (12.0, 11, 11), (1e300, 29, 29), (f64::INFINITY, 0, 0)] {
            assert_eq!(super::window_index(x, last), want, "x = {x}, last = {last}");
        }
    }
}
