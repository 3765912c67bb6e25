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
//! - [`session`]: the closed loop that steps them together
pub mod aggf;
pub mod contact;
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

/// `trunc(x)` clamped to `0..=last` (NaN → 0): the value of `(x as isize).clamp(0, last)`, in a
/// few instructions instead of about fifteen — clamped in floating point first, the conversion
/// needs none of the saturation and NaN handling of `as`. For the per-tick window lookups
/// ([`joint_aan::joint_window`], [`hybrid_aan::swing_window`]); `last` ≤ `u32::MAX`.
#[inline(always)]
pub(crate) fn window_index(x: f64, last: u32) -> usize {
    let c = if x >= 0.0 { x.min(last as f64) } else { 0.0 };
    // SAFETY: c is finite and in [0, last], so its truncation fits a u32
    unsafe { c.to_int_unchecked::<u32>() as usize }
}

#[cfg(test)]
mod tests {
    #[test]
    fn window_index_is_the_clamped_truncation() {
        let xs = [f64::NAN, f64::NEG_INFINITY, -1e300, -3.5, -1.0, -0.5, -0.0, 0.0, 1e-300, 0.5, 0.999, 1.0, 7.99, 8.0, 11.0, 11.999_999, 12.0, 12.5, 29.0, 29.999, 30.0, 31.0, 1e300, f64::INFINITY];
        for last in [0u32, 1, 11, 29, 31] {
            for &x in &xs {
                let want = (x as isize).clamp(0, last as isize) as usize;
                assert_eq!(super::window_index(x, last), want, "x = {x}, last = {last}");
            }
        }
    }
}
