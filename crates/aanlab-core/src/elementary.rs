//! Elementary functions for the 1 kHz loops: [`exp`], [`sin`], [`cos`], [`sin_cos`], the
//! two-angle [`sin_cos2`] and [`atan2`].
//!
//! Why not `libm` alone: libm's routines (the fdlibm/musl algorithms) are accurate to < 1 ulp for
//! *every* double, and pay for it with a general argument reduction (`rem_pio2` for |x| > π/4),
//! minimax kernels of degree 13/14 and special-case branches — about 70 instructions per `exp`,
//! 80 per `sin` and 110 per `sincos` (callgrind), a fifth of the elbow loop and a tenth of the
//! gait loop. In the loops the arguments are joint angles (|x| < 4 rad) and exponents of order
//! one, so these versions take a short path for them:
//!
//! - `exp`: x = (32k + j)·ln2/32 + r with |r| ≤ ln2/64 (Cody–Waite, ln2/32 split in two so that
//!   the reduction is exact), e^x = 2^k · 2^{j/32} · p(r) with a table of the 32 values 2^{j/32}
//!   (correctly rounded, generated with Python's `decimal` at 60 digits) and the degree-6 Taylor
//!   polynomial of e^r − 1 (truncation error < 4e-18). Outside (−708, 709) and for NaN: `libm::exp`.
//! - `sin`/`cos`: for |x| ≤ 4, x = k/32 + d with k = round(32x) (the round-to-integer trick; d is
//!   exact by Sterbenz' lemma) and |d| ≤ 1/64, then
//!   sin x = S_k + (S_k (cos d − 1) + C_k sin d), cos x = C_k + (C_k (cos d − 1) − S_k sin d) with
//!   the table S_k, C_k = sin, cos(k/32) (correctly rounded, `tools/trig_table.py`, mpmath at 50
//!   digits) and Taylor polynomials of degree 7 and 6 in d (next terms < 1e-20 relative). For
//!   |x| > 4 and non-finite x: `libm`. [`sin_cos2`] does two angles in two SIMD lanes with the
//!   same operations (same bits).
//! - `atan2`: octant reduction to t ∈ [0, 1], a table of atan(k/32) (`tools/atan_table.py`) and a
//!   degree-9 odd polynomial in d = (t − k/32)/(1 + t k/32), |d| ≤ 1/64; within 2 ulp of libm
//!   (tested). Zeros on both sides, ±∞ and NaN: `libm::atan2`.
//!
//! The tests measure the error against `libm` (itself < 1 ulp from the true value): exp within
//! 1 ulp on [−40, 40]; sin/cos on [−4, 4] within 2 ulp wherever |f| ≥ 0.01 and within 1e-17
//! absolute where |f| < 0.01 (near a zero of sin or cos the table sum cancels). sin(−0) is +0 (the sign of a zero is not kept). Pure IEEE arithmetic without FMA
//! (Rust never contracts): the results are bit-identical on std and no_std builds and on every
//! IEEE-754 platform, which the recordings' bit-identical re-runs rely on.
#![allow(clippy::neg_cmp_op_on_partial_ord)] // `!(|x| <= 4)` is also true for NaN, on purpose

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

/// `[sin(k/32), cos(k/32)]` for k = −128 … 128, correctly rounded (tools/trig_table.py).
#[allow(clippy::approx_constant)]
const TRIG_TABLE: [[f64; 2]; 257] = [
    [0.7568024953079282, -0.6536436208636119],
    [0.7360099542002259, -0.6769707137817569],
    [0.7144987118625367, -0.6996367562862716],
    [0.6922897736579516, -0.7216196153712994],
    [0.669404826237736, -0.7428978251479987],
    [0.6458662163646817, -0.7634506078056198],
    [0.621696929091873, -0.7832578939006837],
    [0.5969205653181726, -0.8023003419544537],
    [0.5715613187423437, -0.8205593573395608],
    [0.5456439522383145, -0.8380171104373418],
    [0.5191937736746512, -0.8546565540481598],
    [0.49223661120185463, -0.8704614400377044],
    [0.46479878803160896, -0.8854163352030204],
    [0.43690709673261263, -0.8995066363427673],
    [0.4085887730680895, -0.9127185845169985],
    [0.37987146940052824, -0.9250392784825321],
    [0.35078322768961984, -0.9364566872907963],
    [0.3213524521097596, -0.9469596620358465],
    [0.2916078813138529, -0.9565379467410825],
    [0.26157856037050853, -0.9651821883740356],
    [0.23129381240202182, -0.9728839459794464],
    [0.20078320995084364, -0.9796356989217142],
    [0.1700765461024943, -0.9854308542286699],
    [0.13920380539312127, -0.9902637530295018],
    [0.10819513453010837, -0.9941296760805463],
    [0.07708081295432778, -0.9970248483735498],
    [0.045891223272779696, -0.9989464428219001],
    [0.014656821590492326, -0.9998925830212285],
    [-0.016591892229347906, -0.9998623450816866],
    [-0.04782440434799511, -0.998855758530109],
    [-0.07901021674738969, -0.9968738062811815],
    [-0.11011887701095537, -0.9939184236776407],
    [-0.1411200080598672, -0.9899924966004454],
    [-0.17198333781575365, -0.9850998586507625],
    [-0.20267872876086712, -0.9792452874065205],
    [-0.23317620736685893, -0.9724344997571855],
    [-0.26344599336342084, -0.9646741463213163],
    [-0.2934585288182137, -0.9559718049523478],
    [-0.32318450699968687, -0.9463359733389455],
    [-0.3525949009946041, -0.9357760607071572],
    [-0.38166099205233167, -0.9243023786324636],
    [-0.41035439762821135, -0.9119261309706986],
    [-0.4386470990986331, -0.898659402917676],
    [-0.46651146912074587, -0.8845151492081995],
    [-0.4939202986100892, -0.8695071814659844],
    [-0.5208468233098019, -0.8536501547168418],
    [-0.5472647499254653, -0.8369595530782943],
    [-0.5731482818000584, -0.8194516746395976],
    [-0.5984721441039565, -0.8011436155469337],
    [-0.6232116085153726, -0.782053253309314],
    [-0.6473425173671444, -0.7621992293414946],
    [-0.6708413072362862, -0.7416009307609522],
    [-0.6936850319532718, -0.7202784714566918],
    [-0.7158513850085791, -0.6982526724483759],
    [-0.737318721334619, -0.6755450415549525],
    [-0.7580660784417752, -0.6521777523926343],
    [-0.7780731968879212, -0.6281736227227391],
    [-0.7973205400614205, -0.6035560921705327],
    [-0.815789313258297, -0.5783491993368335],
    [-0.8334614820349436, -0.5525775583247253],
    [-0.850319789818452, -0.5262663347043051],
    [-0.8663477747573614, -0.4994412209389292],
    [-0.8815297857963782, -0.4721284112969602],
    [-0.8958509979593657, -0.44435457627350766],
    [-0.9092974268256817, -0.4161468365471424],
    [-0.9218559421857278, -0.38753273649701414],
    [-0.9335142808623762, -0.3585402173062328],
    [-0.9442610586857545, -0.3291975896777772],
    [-0.9540857816096938, -0.29953350618957414],
    [-0.9629788559589872, -0.26957693331574223],
    [-0.9709315977974505, -0.2393571231413216],
    [-0.9779362414076386, -0.2089035847981091],
    [-0.9839859468739369, -0.17824605564949209],
    [-0.9890748067616226, -0.14741447225241752],
    [-0.9931978518853749, -0.11643894112485226],
    [-0.9963510561615996, -0.08534970934727917],
    [-0.9985313405398316, -0.05417713502693632],
    [-0.9997365760093756, -0.022951657653640416],
    [-0.9999655856782489, 0.008296231623858378],
    [-0.999218145922396, 0.03953601977196579],
    [-0.9974949866040544, 0.0707372016677029],
    [-0.9947977903590559, 0.10186930988644112],
    [-0.9911291909537616, 0.13290194445282522],
    [-0.9864927707132337, 0.16380480252583335],
    [-0.9808930570231557, 0.19454770798898718],
    [-0.9743355179089173, 0.22510064091681745],
    [-0.9668265566961802, 0.2554337668888117],
    [-0.9583735057581397, 0.28551746612221973],
    [-0.9489846193555862, 0.3153223623952687],
    [-0.9386690655767598, 0.34481935173254513],
    [-0.9274369173848677, 0.37397963082453317],
    [-0.9152991427820066, 0.40277472515355744],
    [-0.9022675940990952, 0.4311765167986662],
    [-0.888354996422273, 0.4591572718923041],
    [-0.8735749351670711, 0.4866896677019633],
    [-0.8579418428124834, 0.513746819310368],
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
    [0.8579418428124834, 0.513746819310368],
    [0.8735749351670711, 0.4866896677019633],
    [0.888354996422273, 0.4591572718923041],
    [0.9022675940990952, 0.4311765167986662],
    [0.9152991427820066, 0.40277472515355744],
    [0.9274369173848677, 0.37397963082453317],
    [0.9386690655767598, 0.34481935173254513],
    [0.9489846193555862, 0.3153223623952687],
    [0.9583735057581397, 0.28551746612221973],
    [0.9668265566961802, 0.2554337668888117],
    [0.9743355179089173, 0.22510064091681745],
    [0.9808930570231557, 0.19454770798898718],
    [0.9864927707132337, 0.16380480252583335],
    [0.9911291909537616, 0.13290194445282522],
    [0.9947977903590559, 0.10186930988644112],
    [0.9974949866040544, 0.0707372016677029],
    [0.999218145922396, 0.03953601977196579],
    [0.9999655856782489, 0.008296231623858378],
    [0.9997365760093756, -0.022951657653640416],
    [0.9985313405398316, -0.05417713502693632],
    [0.9963510561615996, -0.08534970934727917],
    [0.9931978518853749, -0.11643894112485226],
    [0.9890748067616226, -0.14741447225241752],
    [0.9839859468739369, -0.17824605564949209],
    [0.9779362414076386, -0.2089035847981091],
    [0.9709315977974505, -0.2393571231413216],
    [0.9629788559589872, -0.26957693331574223],
    [0.9540857816096938, -0.29953350618957414],
    [0.9442610586857545, -0.3291975896777772],
    [0.9335142808623762, -0.3585402173062328],
    [0.9218559421857278, -0.38753273649701414],
    [0.9092974268256817, -0.4161468365471424],
    [0.8958509979593657, -0.44435457627350766],
    [0.8815297857963782, -0.4721284112969602],
    [0.8663477747573614, -0.4994412209389292],
    [0.850319789818452, -0.5262663347043051],
    [0.8334614820349436, -0.5525775583247253],
    [0.815789313258297, -0.5783491993368335],
    [0.7973205400614205, -0.6035560921705327],
    [0.7780731968879212, -0.6281736227227391],
    [0.7580660784417752, -0.6521777523926343],
    [0.737318721334619, -0.6755450415549525],
    [0.7158513850085791, -0.6982526724483759],
    [0.6936850319532718, -0.7202784714566918],
    [0.6708413072362862, -0.7416009307609522],
    [0.6473425173671444, -0.7621992293414946],
    [0.6232116085153726, -0.782053253309314],
    [0.5984721441039565, -0.8011436155469337],
    [0.5731482818000584, -0.8194516746395976],
    [0.5472647499254653, -0.8369595530782943],
    [0.5208468233098019, -0.8536501547168418],
    [0.4939202986100892, -0.8695071814659844],
    [0.46651146912074587, -0.8845151492081995],
    [0.4386470990986331, -0.898659402917676],
    [0.41035439762821135, -0.9119261309706986],
    [0.38166099205233167, -0.9243023786324636],
    [0.3525949009946041, -0.9357760607071572],
    [0.32318450699968687, -0.9463359733389455],
    [0.2934585288182137, -0.9559718049523478],
    [0.26344599336342084, -0.9646741463213163],
    [0.23317620736685893, -0.9724344997571855],
    [0.20267872876086712, -0.9792452874065205],
    [0.17198333781575365, -0.9850998586507625],
    [0.1411200080598672, -0.9899924966004454],
    [0.11011887701095537, -0.9939184236776407],
    [0.07901021674738969, -0.9968738062811815],
    [0.04782440434799511, -0.998855758530109],
    [0.016591892229347906, -0.9998623450816866],
    [-0.014656821590492326, -0.9998925830212285],
    [-0.045891223272779696, -0.9989464428219001],
    [-0.07708081295432778, -0.9970248483735498],
    [-0.10819513453010837, -0.9941296760805463],
    [-0.13920380539312127, -0.9902637530295018],
    [-0.1700765461024943, -0.9854308542286699],
    [-0.20078320995084364, -0.9796356989217142],
    [-0.23129381240202182, -0.9728839459794464],
    [-0.26157856037050853, -0.9651821883740356],
    [-0.2916078813138529, -0.9565379467410825],
    [-0.3213524521097596, -0.9469596620358465],
    [-0.35078322768961984, -0.9364566872907963],
    [-0.37987146940052824, -0.9250392784825321],
    [-0.4085887730680895, -0.9127185845169985],
    [-0.43690709673261263, -0.8995066363427673],
    [-0.46479878803160896, -0.8854163352030204],
    [-0.49223661120185463, -0.8704614400377044],
    [-0.5191937736746512, -0.8546565540481598],
    [-0.5456439522383145, -0.8380171104373418],
    [-0.5715613187423437, -0.8205593573395608],
    [-0.5969205653181726, -0.8023003419544537],
    [-0.621696929091873, -0.7832578939006837],
    [-0.6458662163646817, -0.7634506078056198],
    [-0.669404826237736, -0.7428978251479987],
    [-0.6922897736579516, -0.7216196153712994],
    [-0.7144987118625367, -0.6996367562862716],
    [-0.7360099542002259, -0.6769707137817569],
    [-0.7568024953079282, -0.6536436208636119],
];

const TRIG_TABLE_HALF: i64 = 128;
/// |x| up to which the table path applies, rad.
const TRIG_TABLE_MAX: f64 = 4.0;
const SIN3: f64 = -1.0 / 6.0;
const SIN5: f64 = 1.0 / 120.0;
const SIN7: f64 = -1.0 / 5040.0;
const COS2: f64 = -0.5;
const COS4: f64 = 1.0 / 24.0;
const COS6: f64 = -1.0 / 720.0;

/// Table index and offset: `(k + 128, d)` with `x = k/32 + d`, for |x| ≤ 4.
#[inline(always)]
fn split(x: f64) -> (usize, f64) {
    let t = x * 32.0 + ROUND_SHIFT;
    let k = t - ROUND_SHIFT;
    // the low bits of t hold k (t's ulp is 1)
    let idx = (t.to_bits().wrapping_sub(ROUND_SHIFT.to_bits()) as i64 + TRIG_TABLE_HALF) as usize;
    (idx, x - k * (1.0 / 32.0))
}

/// (sin x, cos x) (see the module docs); `libm::sincos` for |x| > 4 and non-finite x.
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if !(libm::fabs(x) <= TRIG_TABLE_MAX) {
        return libm::sincos(x);
    }
    let (i, d) = split(x);
    let [s, c] = TRIG_TABLE[i];
    let d2 = d * d;
    let sd = d + d * d2 * (SIN3 + d2 * (SIN5 + d2 * SIN7));
    let cm1 = d2 * (COS2 + d2 * (COS4 + d2 * COS6));
    (s + (s * cm1 + c * sd), c + (c * cm1 - s * sd))
}

/// sin x: `sin_cos(x).0` (see the module docs).
#[inline]
pub fn sin(x: f64) -> f64 {
    if !(libm::fabs(x) <= TRIG_TABLE_MAX) {
        return libm::sin(x);
    }
    sin_cos(x).0
}

/// cos x: `sin_cos(x).1` (see the module docs).
#[inline]
pub fn cos(x: f64) -> f64 {
    if !(libm::fabs(x) <= TRIG_TABLE_MAX) {
        return libm::cos(x);
    }
    sin_cos(x).1
}

/// `atan(k/32)` for k = 0 … 32, correctly rounded (tools/atan_table.py).
#[allow(clippy::approx_constant)]
const ATAN_TABLE: [f64; 33] = [
    0.0,
    0.031239833430268277,
    0.06241880999595735,
    0.09347678115858947,
    0.12435499454676144,
    0.15499674192394097,
    0.18534794999569476,
    0.21535769969773805,
    0.24497866312686414,
    0.2741674511196588,
    0.3028848683749714,
    0.3310960767041321,
    0.35877067027057225,
    0.38588266939807375,
    0.4124104415973873,
    0.43833655985795783,
    0.4636476090008061,
    0.48833395105640554,
    0.5123894603107377,
    0.5358112379604637,
    0.5585993153435624,
    0.5807563535676704,
    0.6022873461349642,
    0.6231993299340659,
    0.6435011087932844,
    0.6632029927060933,
    0.6823165548747481,
    0.7008544078844502,
    0.7188299996216245,
    0.7362574289814281,
    0.7531512809621944,
    0.7695264804056583,
    0.7853981633974483,
];

/// π/2 and π split into a double and the rest (for the quadrant corrections of [`atan2`]).
const PIO2_HI: f64 = 1.5707963267948966;
const PIO2_LO: f64 = 6.123233995736766e-17;
const PI_HI: f64 = 3.141592653589793;
const PI_LO: f64 = 1.2246467991473532e-16;

/// atan2(y, x) (rad, in [−π, π]). For finite arguments not both zero: t = min/max of |y|, |x|
/// ∈ [0, 1], k = round(32t), atan t = atan(k/32) + atan d with d = (t − k/32)/(1 + t·k/32),
/// |d| ≤ 1/64 (t − k/32 is exact by Sterbenz' lemma), the table [`ATAN_TABLE`] (correctly
/// rounded, `tools/atan_table.py`) and the odd Taylor polynomial of degree 9 in d (next term
/// < 1e-19 relative); then the octant and quadrant by π/2 − r, π − r (split constants) and the
/// sign of y. ≈ 35 instructions instead of ≈ 110 for `libm::atan2`; within 2 ulp of libm
/// (tested). Zeros on both sides, ±∞ and NaN: `libm::atan2`. Why: the gait subject's intended
/// path needs two per plan node (hip→ankle angle and hip angle).
#[inline]
pub fn atan2(y: f64, x: f64) -> f64 {
    let (ax, ay) = (libm::fabs(x), libm::fabs(y));
    let swap = ay > ax;
    let (num, den) = if swap { (ax, ay) } else { (ay, ax) };
    // also false for NaN (then swap is false and den or num is the NaN)
    if !(den > 0.0 && den <= f64::MAX && num <= f64::MAX) {
        return libm::atan2(y, x);
    }
    let t = num / den;
    // k = round(32t) ∈ 0..=32 by the round-to-integer trick (a saturating `as usize` costs
    // a dozen instructions more)
    let v = t * 32.0 + ROUND_SHIFT;
    let k = (v.to_bits().wrapping_sub(ROUND_SHIFT.to_bits()) as usize).min(32);
    let tk = (v - ROUND_SHIFT) * (1.0 / 32.0);
    let d = (t - tk) / (1.0 + t * tk);
    let d2 = d * d;
    let mut r = ATAN_TABLE[k] + (d + d * d2 * (-1.0 / 3.0 + d2 * (1.0 / 5.0 + d2 * (-1.0 / 7.0 + d2 * (1.0 / 9.0)))));
    if swap {
        r = (PIO2_HI - r) + PIO2_LO;
    }
    if x < 0.0 {
        r = (PI_HI - r) + PI_LO;
    }
    if y.is_sign_negative() { -r } else { r }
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
/// The gait leg's pose needs q1 and φ = q1 − q2 every tick; the polynomial and combination steps
/// are the same operation sequence for both, so one lane each halves their instruction count.
#[inline(always)]
pub fn sin_cos2(a: f64, b: f64) -> ((f64, f64), (f64, f64)) {
    if !(libm::fabs(a) <= TRIG_TABLE_MAX && libm::fabs(b) <= TRIG_TABLE_MAX) {
        return (sin_cos(a), sin_cos(b));
    }
    let (ia, da) = split(a);
    let (ib, db) = split(b);
    let ([sa, ca], [sb, cb]) = (TRIG_TABLE[ia], TRIG_TABLE[ib]);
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
    fn atan2_within_two_ulp_of_libm() {
        let mut worst: f64 = 0.0;
        // all directions, radii from 1e-3 to 1e3, and the special values
        for (i, a) in samples(-3.2, 3.2, 200_000).enumerate() {
            let r = libm::pow(10.0, ((i % 7) as f64 - 3.0) * 1.0);
            let (y, x) = (r * libm::sin(a), r * libm::cos(a));
            let (f, g) = (atan2(y, x), libm::atan2(y, x));
            worst = worst.max(ulps(f, g));
        }
        assert!(worst <= 2.0, "worst {worst} ulp");
        for (y, x) in [(0.0, 0.0), (-0.0, 0.0), (0.0, -0.0), (-0.0, -0.0), (1.0, 0.0), (-1.0, 0.0), (0.0, -1.0), (-0.0, -1.0),
            (0.0, 1.0), (-0.0, 1.0), (f64::INFINITY, 1.0), (1.0, f64::NEG_INFINITY), (f64::NAN, 1.0), (1.0, f64::NAN),
            (f64::INFINITY, f64::INFINITY), (1e-310, 1.0), (1.0, 1e-310), (1e300, -1e-300), (f64::MAX, f64::MAX)] {
            let (f, g) = (atan2(y, x), libm::atan2(y, x));
            assert!(f.to_bits() == g.to_bits() || ulps(f, g) <= 2.0, "atan2({y}, {x}) = {f} vs {g}");
        }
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
    fn trig_table_is_sin_cos_of_multiples_of_one_32nd() {
        for (i, [s, c]) in TRIG_TABLE.iter().enumerate() {
            let x = (i as f64 - 128.0) / 32.0;
            let (s0, c0) = libm::sincos(x);
            // libm is within 1 ulp of the truth, the table correctly rounded
            assert!(ulps(*s, s0) <= 1.0 && ulps(*c, c0) <= 1.0, "k = {}", i as i64 - 128);
        }
        assert_eq!(split(4.0).0, 256);
        assert_eq!(split(-4.0).0, 0);
        assert_eq!(split(0.0), (128, 0.0));
        // ties round to even: 32·(1/64) = 0.5 → k = 0, 32·(3/64) = 1.5 → k = 2
        assert_eq!(split(1.0 / 64.0), (128, 1.0 / 64.0));
        assert_eq!(split(3.0 / 64.0), (130, -1.0 / 64.0));
    }

    #[test]
    fn sin_cos_accuracy_against_libm() {
        // second method: libm (< 1 ulp from the truth): on [−4, 4] ≤ 2 ulp where |f| ≥ 0.01 and
        // ≤ 1e-17 absolute where |f| < 0.01 (cancellation near the zeros of sin and cos). Not ≤ 1 ulp:
        // e.g. sin(0.021640105258064146) is 1.5 ulp from the truth (mpmath), libm's 0.5 ulp.
        let (mut worst, mut abs_err): (f64, f64) = (0.0, 0.0);
        for x in samples(-4.0, 4.0, 800_000).chain(samples(-1e-4, 1e-4, 20_000)) {
            let (s, c) = sin_cos(x);
            assert_eq!(s.to_bits(), sin(x).to_bits());
            assert_eq!(c.to_bits(), cos(x).to_bits());
            let (ls, lc) = libm::sincos(x);
            for (v, r) in [(s, ls), (c, lc)] {
                if r.abs() >= 0.01 {
                    worst = worst.max(ulps(v, r));
                } else {
                    abs_err = abs_err.max((v - r).abs());
                }
            }
        }
        assert!(worst <= 2.0, "|f| >= 0.01: {worst} ulp");
        assert!(abs_err <= 1e-17, "absolute {abs_err}");
    }

    #[test]
    fn pairs_give_the_scalar_bits_and_long_arguments_go_to_libm() {
        let mut rng = crate::rng::Rng::new(77);
        let check = |x: f64, y: f64| {
            let (s, c) = sin_cos(x);
            if !(x.abs() <= 4.0) {
                let (s0, c0) = libm::sincos(x);
                assert!(s.to_bits() == s0.to_bits() || (s.is_nan() && s0.is_nan()));
                assert!(c.to_bits() == c0.to_bits() || (c.is_nan() && c0.is_nan()));
            }
            let ((sa, ca), (sb, cb)) = sin_cos2(x, y);
            let (sy, cy) = sin_cos(y);
            for (u, v) in [(sa, s), (ca, c), (sb, sy), (cb, cy)] {
                assert!(u.to_bits() == v.to_bits() || (u.is_nan() && v.is_nan()), "pair ({x:e}, {y:e})");
            }
        };
        for &scale in &[1e-300, 1e-9, 1e-3, 0.1, 0.5, 1.0, 1.2, 4.0, 4.5, 1e3] {
            for _ in 0..20_000 {
                let x = scale * (2.0 * rng.uniform() - 1.0);
                let y = 4.0 * (2.0 * rng.uniform() - 1.0);
                check(x, y);
                check(y, x);
            }
        }
        for &x in &[0.0, -0.0, 1e-310, f64::MIN_POSITIVE, 4.0, -4.0, 4.000000000000001, f64::MAX, f64::INFINITY, f64::NEG_INFINITY, f64::NAN] {
            check(x, 0.1);
            check(0.1, x);
        }
    }

    #[test]
    fn trig_identities_and_special_values() {
        // odd/even symmetry is exact (the table and the rounding of k are symmetric)
        for x in samples(0.0, 4.0, 10_000) {
            assert_eq!(sin(-x), -sin(x));
            assert_eq!(cos(-x), cos(x));
            let (s, c) = sin_cos(x);
            assert!((s * s + c * c - 1.0).abs() < 4.5e-16);
        }
        assert_eq!(sin(-0.0), 0.0); // the sign of a zero is not kept (see the module docs)
        assert_eq!(cos(0.0), 1.0);
        assert!(sin(f64::NAN).is_nan() && cos(f64::INFINITY).is_nan());
        assert_eq!(sin(1e6), libm::sin(1e6)); // long path
    }
}
