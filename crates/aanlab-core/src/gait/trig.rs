//! `sin`/`cos` for the gait loops: a table of `sin`, `cos` at multiples of 1/32 rad plus short
//! Taylor polynomials, two angles at a time in SIMD lanes.
//!
//! Why: the 1 kHz gait loop evaluates the trigonometry of the pose (q1 and the absolute shank
//! angle φ = q1 − q2, [`crate::gait::leg::LegTrig`]) every tick, and `libm::sincos` spends ≈ 60
//! instructions per angle on its degree-13/14 minimax kernels (callgrind), about a tenth of the
//! tick. Joint angles stay within ±1 rad, where a table does with polynomials of degree 7 and 6.
//!
//! For |x| ≤ 1: `x = k/32 + d` with `k = round(32x)` (exact: the round-to-integer trick
//! `32x + 1.5·2⁵²`, and `d = x − k/32` is exact by Sterbenz' lemma) and |d| ≤ 1/64, then
//!
//! ```text
//! sin x = S_k + (S_k·(cos d − 1) + C_k·sin d),   cos x = C_k + (C_k·(cos d − 1) − S_k·sin d)
//! sin d = d + d³(−1/6 + d²(1/120 − d²/5040)),     cos d − 1 = d²(−1/2 + d²(1/24 − d²/720))
//! ```
//!
//! with `S_k`, `C_k` the correctly rounded `sin(k/32)`, `cos(k/32)` ([`TABLE`], generated with
//! Python's `decimal` at 60 digits). The truncation errors are below 1e-19 relative (next terms
//! d⁹/9!, d⁸/8! at |d| = 1/64), so the result is within about one ulp of the true value (the
//! tests bound it against `libm::sincos`: ≤ 1 ulp on dense samples of [−1, 1]). Outside ±1 rad and
//! for non-finite arguments: `libm::sincos`.
//!
//! The pose trigonometry of the gait modules (leg, kinematics, contact through `LegTrig`, the
//! subject's intended path) comes from here, so the shared-trigonometry paths of the loop keep
//! giving the same bits as the modules' own evaluations (the session's tests check it). Pure IEEE arithmetic without FMA, identical on std and no_std builds; the
//! two-lane [`sin_cos2`] does the scalar [`sin_cos`]'s operations lane by lane (same bits, tested).
#![allow(clippy::neg_cmp_op_on_partial_ord)] // `!(|x| <= 1)` is also true for NaN, on purpose

/// `[sin(k/32), cos(k/32)]` for k = −32 … 32, correctly rounded.
#[allow(clippy::approx_constant)]
const TABLE: [[f64; 2]; 65] = [
    [-0.8414709848078965, 0.5403023058681398],
    [-0.8241784446666367, 0.5663301963933087],
    [-0.806081108260693, 0.5918050750924775],
    [-0.7871966473319489, 0.616702066178912],
    [-0.7675435022360271, 0.6409968581633251],
    [-0.7471408639355942, 0.6646657275936333],
    [-0.7260086552607126, 0.6876855622205048],
    [-0.7041675114545337, 0.7100338835660797],
    [-0.6816387600233341, 0.7316888688738209],
    [-0.6584443999105676, 0.7526293724180665],
    [-0.6346070800152693, 0.7728349461524715],
    [-0.6101500770757914, 0.7922858596771786],
    [-0.5850972729404622, 0.8109631195052179],
    [-0.5594731312473669, 0.8288484876093257],
    [-0.5333026735360201, 0.8459244992310679],
    [-0.5066114548142574, 0.8621744799348805],
    [-0.479425538604203, 0.8775825618903728],
    [-0.4517714714916838, 0.8921336993669944],
    [-0.42367625720393803, 0.9058136834259364],
    [-0.39516733024093426, 0.9186091557949183],
    [-0.36627252908604757, 0.9305076219123143],
    [-0.33702006902225307, 0.9414974631278811],
    [-0.30743851458038085, 0.9515679480481722],
    [-0.2775567516463363, 0.9607092430155619],
    [-0.24740395925452294, 0.9689124217106447],
    [-0.21700958109501015, 0.9761694738686353],
    [-0.18640329676226988, 0.9824733131012553],
    [-0.15561499277355603, 0.9878177838164719],
    [-0.12467473338522769, 0.992197667229329],
    [-0.09361273123551289, 0.9956086864580017],
    [-0.0624593178423802, 0.9980475107000991],
    [-0.03124491398532608, 0.9995117584851364],
    [0.0, 1.0],
    [0.03124491398532608, 0.9995117584851364],
    [0.0624593178423802, 0.9980475107000991],
    [0.09361273123551289, 0.9956086864580017],
    [0.12467473338522769, 0.992197667229329],
    [0.15561499277355603, 0.9878177838164719],
    [0.18640329676226988, 0.9824733131012553],
    [0.21700958109501015, 0.9761694738686353],
    [0.24740395925452294, 0.9689124217106447],
    [0.2775567516463363, 0.9607092430155619],
    [0.30743851458038085, 0.9515679480481722],
    [0.33702006902225307, 0.9414974631278811],
    [0.36627252908604757, 0.9305076219123143],
    [0.39516733024093426, 0.9186091557949183],
    [0.42367625720393803, 0.9058136834259364],
    [0.4517714714916838, 0.8921336993669944],
    [0.479425538604203, 0.8775825618903728],
    [0.5066114548142574, 0.8621744799348805],
    [0.5333026735360201, 0.8459244992310679],
    [0.5594731312473669, 0.8288484876093257],
    [0.5850972729404622, 0.8109631195052179],
    [0.6101500770757914, 0.7922858596771786],
    [0.6346070800152693, 0.7728349461524715],
    [0.6584443999105676, 0.7526293724180665],
    [0.6816387600233341, 0.7316888688738209],
    [0.7041675114545337, 0.7100338835660797],
    [0.7260086552607126, 0.6876855622205048],
    [0.7471408639355942, 0.6646657275936333],
    [0.7675435022360271, 0.6409968581633251],
    [0.7871966473319489, 0.616702066178912],
    [0.806081108260693, 0.5918050750924775],
    [0.8241784446666367, 0.5663301963933087],
    [0.8414709848078965, 0.5403023058681398],
];

/// 1.5·2⁵²: adding it rounds a double of magnitude < 2⁵¹ to an integer (ties to even).
const TO_INT: f64 = 6755399441055744.0;
const SIN3: f64 = -1.0 / 6.0;
const SIN5: f64 = 1.0 / 120.0;
const SIN7: f64 = -1.0 / 5040.0;
const COS2: f64 = -0.5;
const COS4: f64 = 1.0 / 24.0;
const COS6: f64 = -1.0 / 720.0;

/// Table index and offset: `(k + 32, d)` with `x = k/32 + d`, for |x| ≤ 1.
#[inline(always)]
fn split(x: f64) -> (usize, f64) {
    let t = x * 32.0 + TO_INT;
    let k = t - TO_INT;
    // the low bits of t hold k (t's ulp is 1)
    let idx = (t.to_bits().wrapping_sub(TO_INT.to_bits()) as i64 + 32) as usize;
    (idx, x - k * (1.0 / 32.0))
}

/// `(sin x, cos x)` within about one ulp (module docs); `libm::sincos` outside ±1 rad.
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if !(x.abs() <= 1.0) {
        return libm::sincos(x);
    }
    let (i, d) = split(x);
    let [s, c] = TABLE[i];
    let d2 = d * d;
    let sd = d + d * d2 * (SIN3 + d2 * (SIN5 + d2 * SIN7));
    let cm1 = d2 * (COS2 + d2 * (COS4 + d2 * COS6));
    (s + (s * cm1 + c * sd), c + (c * cm1 - s * sd))
}

/// Two f64 lanes: SSE2 registers on x86-64 (baseline there), plain pairs elsewhere. Each lane
/// is ordinary IEEE arithmetic, so the lanes give the bits of the scalar expressions.
#[cfg(target_arch = "x86_64")]
mod lanes {
    #![allow(unused_unsafe)] // SSE2 intrinsics are safe to call from Rust 1.87 on (x86-64 baseline)
    use core::arch::x86_64::{__m128d, _mm_add_pd, _mm_mul_pd, _mm_set1_pd, _mm_set_pd, _mm_storeu_pd, _mm_sub_pd};

    #[derive(Clone, Copy)]
    pub struct F2(__m128d);

    impl F2 {
        #[inline(always)]
        pub fn new(a: f64, b: f64) -> Self {
            F2(unsafe { _mm_set_pd(b, a) })
        }
        #[inline(always)]
        pub fn splat(c: f64) -> Self {
            F2(unsafe { _mm_set1_pd(c) })
        }
        #[inline(always)]
        pub fn get(self) -> [f64; 2] {
            let mut o = [0.0; 2];
            // SAFETY: two f64 writable at o.as_mut_ptr(); unaligned store
            unsafe { _mm_storeu_pd(o.as_mut_ptr(), self.0) };
            o
        }
    }
    impl core::ops::Add for F2 {
        type Output = F2;
        #[inline(always)]
        fn add(self, o: F2) -> F2 {
            F2(unsafe { _mm_add_pd(self.0, o.0) })
        }
    }
    impl core::ops::Sub for F2 {
        type Output = F2;
        #[inline(always)]
        fn sub(self, o: F2) -> F2 {
            F2(unsafe { _mm_sub_pd(self.0, o.0) })
        }
    }
    impl core::ops::Mul for F2 {
        type Output = F2;
        #[inline(always)]
        fn mul(self, o: F2) -> F2 {
            F2(unsafe { _mm_mul_pd(self.0, o.0) })
        }
    }
}

#[cfg(not(target_arch = "x86_64"))]
mod lanes {
    #[derive(Clone, Copy)]
    pub struct F2([f64; 2]);

    impl F2 {
        #[inline(always)]
        pub fn new(a: f64, b: f64) -> Self {
            F2([a, b])
        }
        #[inline(always)]
        pub fn splat(c: f64) -> Self {
            F2([c, c])
        }
        #[inline(always)]
        pub fn get(self) -> [f64; 2] {
            self.0
        }
    }
    impl core::ops::Add for F2 {
        type Output = F2;
        #[inline(always)]
        fn add(self, o: F2) -> F2 {
            F2([self.0[0] + o.0[0], self.0[1] + o.0[1]])
        }
    }
    impl core::ops::Sub for F2 {
        type Output = F2;
        #[inline(always)]
        fn sub(self, o: F2) -> F2 {
            F2([self.0[0] - o.0[0], self.0[1] - o.0[1]])
        }
    }
    impl core::ops::Mul for F2 {
        type Output = F2;
        #[inline(always)]
        fn mul(self, o: F2) -> F2 {
            F2([self.0[0] * o.0[0], self.0[1] * o.0[1]])
        }
    }
}

use lanes::F2;

/// `((sin a, cos a), (sin b, cos b))`: [`sin_cos`] of two angles in two SIMD lanes (same bits).
///
/// The leg's pose needs q1 and φ = q1 − q2 every tick; the polynomial and combination steps are
/// the same operation sequence for both, so one lane each halves their instruction count.
#[inline(always)]
pub fn sin_cos2(a: f64, b: f64) -> ((f64, f64), (f64, f64)) {
    if !(a.abs() <= 1.0 && b.abs() <= 1.0) {
        return (sin_cos(a), sin_cos(b));
    }
    let (ia, da) = split(a);
    let (ib, db) = split(b);
    let ([sa, ca], [sb, cb]) = (TABLE[ia], TABLE[ib]);
    let k = F2::splat;
    let (s, c, d) = (F2::new(sa, sb), F2::new(ca, cb), F2::new(da, db));
    let d2 = d * d;
    let sd = d + d * d2 * (k(SIN3) + d2 * (k(SIN5) + d2 * k(SIN7)));
    let cm1 = d2 * (k(COS2) + d2 * (k(COS4) + d2 * k(COS6)));
    let sin = (s + (s * cm1 + c * sd)).get();
    let cos = (c + (c * cm1 - s * sd)).get();
    ((sin[0], cos[0]), (sin[1], cos[1]))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Distance in ulps of `v` from the reference `r` (in units of r's ulp, ≥ the subnormal ulp).
    fn ulps(v: f64, r: f64) -> f64 {
        let ulp = (f64::from_bits(r.abs().to_bits() + 1) - r.abs()).max(f64::from_bits(1));
        (v - r).abs() / ulp
    }

    #[test]
    fn table_is_sin_cos_of_multiples_of_one_32nd() {
        for (i, [s, c]) in TABLE.iter().enumerate() {
            let x = (i as f64 - 32.0) / 32.0;
            let (s0, c0) = libm::sincos(x);
            // libm is within 1 ulp of the truth, the table correctly rounded
            assert!(ulps(*s, s0) <= 1.0 && ulps(*c, c0) <= 1.0, "k = {}", i as i64 - 32);
        }
        assert_eq!(split(1.0).0, 64);
        assert_eq!(split(-1.0).0, 0);
        // ties round to even: 32·(1/64) = 0.5 → k = 0, 32·(3/64) = 1.5 → k = 2
        assert_eq!(split(1.0 / 64.0), (32, 1.0 / 64.0));
        assert_eq!(split(3.0 / 64.0), (34, -1.0 / 64.0));
    }

    #[test]
    fn within_one_ulp_of_libm_and_pairs_give_the_same_bits() {
        // second method: libm::sincos (< 1 ulp from the truth); dense pseudo-random samples over
        // [−1, 1] (the table range) and beyond (libm itself), plus the grid points and half-grid ties
        let mut rng = crate::rng::Rng::new(77);
        let mut worst: f64 = 0.0;
        let mut check = |x: f64, y: f64| {
            let (s, c) = sin_cos(x);
            let (s0, c0) = libm::sincos(x);
            if x.abs() > 1.0 || !x.is_finite() {
                assert!(s.to_bits() == s0.to_bits() || (s.is_nan() && s0.is_nan()));
                assert!(c.to_bits() == c0.to_bits() || (c.is_nan() && c0.is_nan()));
            } else {
                worst = worst.max(ulps(s, s0)).max(ulps(c, c0));
            }
            let ((sa, ca), (sb, cb)) = sin_cos2(x, y);
            let (sy, cy) = sin_cos(y);
            for (u, v) in [(sa, s), (ca, c), (sb, sy), (cb, cy)] {
                assert!(u.to_bits() == v.to_bits() || (u.is_nan() && v.is_nan()), "pair ({x:e}, {y:e})");
            }
        };
        for &scale in &[1e-300, 1e-9, 1e-3, 0.1, 0.5, 1.0, 1.2, 4.0, 1e3] {
            for _ in 0..50_000 {
                let x = scale * (2.0 * rng.uniform() - 1.0);
                let y = 2.0 * rng.uniform() - 1.0;
                check(x, y);
                check(y, x);
            }
        }
        for k in -64..=64 {
            let x = k as f64 / 64.0;
            for dd in [-2i64, -1, 0, 1, 2] {
                let v = f64::from_bits((x.to_bits() as i64 + dd) as u64);
                check(v, 0.3);
                check(-v, -0.7);
            }
        }
        for &x in &[0.0, -0.0, 1e-310, f64::MIN_POSITIVE, f64::MAX, f64::INFINITY, f64::NEG_INFINITY, f64::NAN] {
            check(x, 0.1);
            check(0.1, x);
        }
        assert!(worst <= 1.0, "worst {worst} ulp");
    }
}
