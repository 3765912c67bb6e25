//! Elementary functions for the 1 kHz loops: [`exp`], [`sin`], [`cos`] and [`sin_cos`].
//!
//! Why not `libm` alone: libm's routines (the fdlibm/musl algorithms) are accurate to < 1 ulp for
//! *every* double, and pay for it with a general argument reduction (`rem_pio2` for |x| > π/4) and
//! special-case branches — about 70 instructions per `exp`, 80 per `sin` and 110 per `sincos`
//! (callgrind), a fifth of the elbow loop. In the loops the arguments are joint angles and
//! exponents of order one, so these versions take a short path for them:
//!
//! - `exp`: x = (32k + j)·ln2/32 + r with |r| ≤ ln2/64 (Cody–Waite, ln2/32 split in two so that
//!   the reduction is exact), e^x = 2^k · 2^{j/32} · p(r) with a table of the 32 values 2^{j/32}
//!   (correctly rounded, generated with Python's `decimal` at 60 digits) and the degree-6 Taylor
//!   polynomial of e^r − 1 (truncation error < 4e-18). Outside (−708, 709) and for NaN: `libm::exp`.
//! - `sin`/`cos`: x = n·π/2 + r with |r| ≤ π/4 by a three-part Cody–Waite reduction (π/2 split into
//!   33-bit pieces, exact products for |n| < 2^20), then the fdlibm minimax kernels on [−π/4, π/4]
//!   (coefficients of Sun Microsystems' fdlibm `k_sin.c`/`k_cos.c`, error < 2^-58 relative) and the
//!   quadrant swap. For |x| ≥ 10^5 or non-finite x: `libm`.
//!
//! The tests measure the error against `libm` (itself < 1 ulp from the true value): at most
//! 1 ulp on dense samples of the loop ranges (exp on [−40, 40], sin/cos on [−100, 100] wherever
//! |f| > 1e-6; closer to a zero of sin/cos the error is ≤ 1e-22 absolute). Pure Rust arithmetic
//! (Rust never contracts to FMA): the results are bit-identical on std and no_std builds and on
//! every IEEE-754 platform, which the recordings' bit-identical re-runs rely on.

/// 2^{j/32}, j = 0..31, correctly rounded.
const EXP2_J32: [f64; 32] = [
    1.0,
    1.0218971486541166,
    1.0442737824274138,
    1.0671404006768237,
    1.0905077326652577,
    1.1143867425958924,
    1.1387886347566916,
    1.1637248587775775,
    1.189207115002721,
    1.215247359980469,
    1.241857812073484,
    1.2690509571917332,
    1.2968395546510096,
    1.3252366431597413,
    1.3542555469368927,
    1.383909881963832,
    1.4142135623730951,
    1.4451808069770467,
    1.4768261459394993,
    1.5091644275934228,
    1.5422108254079407,
    1.5759808451078865,
    1.6104903319492543,
    1.645755478153965,
    1.681792830507429,
    1.718619298122478,
    1.7562521603732995,
    1.7947090750031072,
    1.8340080864093424,
    1.8741676341103,
    1.9152065613971474,
    1.9571441241754002,
];
/// 32/ln 2.
const INV_LN2_32: f64 = 46.16624130844683;
/// ln2/32 = LN2_32_HI + LN2_32_LO; the high part has 33 significant bits, so n·LN2_32_HI is exact
/// for |n| < 2^20 (fdlibm's ln2_hi/ln2_lo divided by 32).
const LN2_32_HI: f64 = 0.02166084938653512;
const LN2_32_LO: f64 = 5.9631716539705866e-12;
/// 1.5·2^52: adding and subtracting it rounds a double of magnitude < 2^51 to the nearest integer.
const ROUND_SHIFT: f64 = 6755399441055744.0;

/// e^x (≤ 1 ulp from libm's in the tests; see the module docs).
#[inline]
pub fn exp(x: f64) -> f64 {
    if !(x > -708.0 && x < 709.0) {
        return libm::exp(x); // subnormal or infinite results, NaN
    }
    let nf = (x * INV_LN2_32 + ROUND_SHIFT) - ROUND_SHIFT;
    let n = (x * INV_LN2_32 + ROUND_SHIFT).to_bits() as i32; // low bits of the shifted sum = round(x·32/ln2)
    let r = (x - nf * LN2_32_HI) - nf * LN2_32_LO;
    // e^r − 1, Taylor to r⁶ (|r| ≤ 0.0109)
    let q = r + r * r * (0.5 + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0)))));
    let t = EXP2_J32[(n & 31) as usize];
    let k = n >> 5; // floor(n / 32), in [−1022, 1023] here
    let scale = f64::from_bits(((k + 1023) as u64) << 52);
    (t + t * q) * scale
}

/// 2/π.
const FRAC_2_PI: f64 = 6.36619772367581382433e-01;
/// π/2 in three 33-bit parts (fdlibm's pio2_1, pio2_2, pio2_3) and the tail of the third.
const PIO2_1: f64 = 1.57079632673412561417e+00;
const PIO2_2: f64 = 6.07710050630396597660e-11;
const PIO2_3: f64 = 2.02226624871116645580e-21;
const PIO2_3T: f64 = 8.47842766036889956997e-32;

/// fdlibm k_sin.c minimax coefficients of sin on [−π/4, π/4].
const S1: f64 = -1.66666666666666324348e-01;
const S2: f64 = 8.33333333332248946124e-03;
const S3: f64 = -1.98412698298579493134e-04;
const S4: f64 = 2.75573137070700676789e-06;
const S5: f64 = -2.50507602534068634195e-08;
const S6: f64 = 1.58969099521155010221e-10;
/// fdlibm k_cos.c minimax coefficients of cos on [−π/4, π/4].
const C1: f64 = 4.16666666666666019037e-02;
const C2: f64 = -1.38888888888741095749e-03;
const C3: f64 = 2.48015872894767294178e-05;
const C4: f64 = -2.75573143513906633035e-07;
const C5: f64 = 2.08757232129817482790e-09;
const C6: f64 = -1.13596475577881948265e-11;

/// (n mod 4, r, r²) with x = n·π/2 + r, |r| ≲ π/4.
#[inline(always)]
fn reduce(x: f64) -> (i32, f64, f64) {
    let nf = (x * FRAC_2_PI + ROUND_SHIFT) - ROUND_SHIFT;
    // x − n·P1 is exact (Sterbenz); the later terms carry the rest of π/2
    let r = ((x - nf * PIO2_1) - nf * PIO2_2) - nf * (PIO2_3 + PIO2_3T);
    ((nf as i32) & 3, r, r * r)
}

#[inline(always)]
fn kernel_sin(r: f64, z: f64) -> f64 {
    let p = S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)));
    r + z * r * (S1 + z * p)
}

#[inline(always)]
fn kernel_cos(z: f64) -> f64 {
    let zz = z * z;
    let p = z * (C1 + z * (C2 + z * C3)) + zz * zz * (C4 + z * (C5 + z * C6));
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    // (1 − w) − hz recovers the rounding error of w exactly
    w + (((1.0 - w) - hz) + z * p)
}

/// Whether the short path applies (finite and |x| < 10^5).
#[inline(always)]
fn short_trig(x: f64) -> bool {
    x > -1e5 && x < 1e5
}

/// sin x (see the module docs).
#[inline]
pub fn sin(x: f64) -> f64 {
    if !short_trig(x) {
        return libm::sin(x);
    }
    let (q, r, z) = reduce(x);
    match q {
        0 => kernel_sin(r, z),
        1 => kernel_cos(z),
        2 => -kernel_sin(r, z),
        _ => -kernel_cos(z),
    }
}

/// cos x (see the module docs).
#[inline]
pub fn cos(x: f64) -> f64 {
    if !short_trig(x) {
        return libm::cos(x);
    }
    let (q, r, z) = reduce(x);
    match q {
        0 => kernel_cos(z),
        1 => -kernel_sin(r, z),
        2 => -kernel_cos(z),
        _ => kernel_sin(r, z),
    }
}

/// (sin x, cos x) with one shared reduction (see the module docs); bit-identical to
/// `(sin(x), cos(x))` of this module.
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if !short_trig(x) {
        return libm::sincos(x);
    }
    let (q, r, z) = reduce(x);
    let (s, c) = (kernel_sin(r, z), kernel_cos(z));
    match q {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Distance in units in the last place (of the reference).
    fn ulps(a: f64, reference: f64) -> f64 {
        if a == reference {
            return 0.0;
        }
        let ulp = f64::from_bits(reference.abs().to_bits() + 1) - reference.abs();
        (a - reference).abs() / ulp
    }

    fn samples(lo: f64, hi: f64, n: usize) -> impl Iterator<Item = f64> {
        // a dense grid plus a deterministic irrational jitter, so the points do not align with
        // the reduction's breakpoints
        (0..=n).map(move |i| {
            let u = (i as f64 + 0.5 * ((i as f64 * 0.618_033_988_749_895) % 1.0)) / n as f64;
            lo + (hi - lo) * u.min(1.0)
        })
    }

    #[test]
    fn table_is_powers_of_two() {
        for (j, t) in EXP2_J32.iter().enumerate() {
            assert!(ulps(*t, libm::exp2(j as f64 / 32.0)) <= 1.0, "j {j}");
        }
        // the squares of the half-way entries are exact powers of two up to rounding
        assert!((EXP2_J32[16] * EXP2_J32[16] - 2.0).abs() < 4.5e-16);
    }

    #[test]
    fn exp_is_within_one_ulp_of_libm() {
        let mut worst: f64 = 0.0;
        for x in samples(-40.0, 40.0, 400_000).chain(samples(-1e-3, 1e-3, 20_000)).chain(samples(-700.0, 700.0, 20_000)) {
            worst = worst.max(ulps(exp(x), libm::exp(x)));
        }
        assert!(worst <= 1.0, "worst {worst} ulp");
    }

    #[test]
    fn exp_special_values() {
        assert_eq!(exp(0.0), 1.0);
        assert_eq!(exp(-0.0), 1.0);
        assert!(exp(f64::NAN).is_nan());
        assert_eq!(exp(f64::INFINITY), f64::INFINITY);
        assert_eq!(exp(f64::NEG_INFINITY), 0.0);
        assert_eq!(exp(1000.0), f64::INFINITY);
        assert_eq!(exp(-800.0), libm::exp(-800.0)); // subnormal range goes through libm
        assert_eq!(exp(-708.5), libm::exp(-708.5));
        // the boundaries of the short path are continuous
        assert!(ulps(exp(708.999_999), libm::exp(708.999_999)) <= 1.0);
        assert!(ulps(exp(-707.999_999), libm::exp(-707.999_999)) <= 1.0);
    }

    #[test]
    fn sin_cos_are_within_one_ulp_of_libm() {
        let (mut ws, mut wc, mut abs_near_zero): (f64, f64, f64) = (0.0, 0.0, 0.0);
        for x in samples(-100.0, 100.0, 400_000).chain(samples(-1e-4, 1e-4, 20_000)) {
            let (s, c) = sin_cos(x);
            assert_eq!(s.to_bits(), sin(x).to_bits());
            assert_eq!(c.to_bits(), cos(x).to_bits());
            let (ls, lc) = libm::sincos(x);
            if ls.abs() > 1e-6 { ws = ws.max(ulps(s, ls)); } else { abs_near_zero = abs_near_zero.max((s - ls).abs()); }
            if lc.abs() > 1e-6 { wc = wc.max(ulps(c, lc)); } else { abs_near_zero = abs_near_zero.max((c - lc).abs()); }
        }
        assert!(ws <= 1.0 && wc <= 1.0, "sin {ws} ulp, cos {wc} ulp");
        assert!(abs_near_zero <= 1e-22, "{abs_near_zero}");
    }

    #[test]
    fn trig_identities_and_special_values() {
        // odd/even symmetry is exact (the rounding of n is symmetric)
        for x in samples(0.0, 20.0, 10_000) {
            assert_eq!(sin(-x), -sin(x));
            assert_eq!(cos(-x), cos(x));
            let (s, c) = sin_cos(x);
            assert!((s * s + c * c - 1.0).abs() < 4.5e-16);
        }
        assert_eq!(sin(0.0).to_bits(), 0.0f64.to_bits());
        assert_eq!(sin(-0.0), 0.0); // the sign of a zero is not kept (see the module docs)
        assert_eq!(cos(0.0), 1.0);
        assert!(sin(f64::NAN).is_nan() && cos(f64::INFINITY).is_nan());
        let (s, c) = sin_cos(f64::NAN);
        assert!(s.is_nan() && c.is_nan());
        assert_eq!(sin(1e6), libm::sin(1e6)); // long path
        // exact multiples of π/2 in double precision: compare with libm
        for k in -8..=8 {
            let x = k as f64 * core::f64::consts::FRAC_PI_2;
            assert!((sin(x) - libm::sin(x)).abs() < 1e-22 || ulps(sin(x), libm::sin(x)) <= 1.0, "k {k}");
            assert!((cos(x) - libm::cos(x)).abs() < 1e-22 || ulps(cos(x), libm::cos(x)) <= 1.0, "k {k}");
        }
    }
}
