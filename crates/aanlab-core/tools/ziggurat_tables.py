"""Generate the 128-layer ziggurat tables of ``src/elbow/noise.rs`` (standard normal).

Construction of Marsaglia & Tsang 2000 ("The ziggurat method for generating random variables",
J Stat Softw 5(8)) in the form of Doornik 2005 ("An improved ziggurat method to generate normal
random samples"): 128 layers of equal area V under f(x) = exp(-x^2/2); x[0] = V/f(R) is the width
of the base layer including the tail beyond R, x[1] = R, x[i+1] = f^-1(V/x[i] + f(x[i])),
x[128] = 0. R and V are the published 128-layer constants; the recursion is run in 50-digit
decimal arithmetic and printed with 17 significant digits, with f(x_i).

Run: python3 crates/aanlab-core/tools/ziggurat_tables.py > /tmp/tables.rs
"""
from decimal import Decimal, getcontext

getcontext().prec = 50
R = Decimal("3.442619855899")
V = Decimal("9.91256303526217e-3")


def f(x: Decimal) -> Decimal:
    return (-(x * x) / 2).exp()


x = [V / f(R), R]
for i in range(1, 127):
    y = V / x[i] + f(x[i])
    x.append((-2 * y.ln()).sqrt())
x.append(Decimal(0))
assert len(x) == 129
print("/// x_i of the 128 layers (x_0: base-layer width V/f(R), x_1 = R, x_128 = 0).")
print("const ZIG_X: [f64; 129] = [")
for v in x:
    print(f"    {float(v)!r},")
print("];")
print("/// f(x_i) = exp(-x_i^2/2).")
print("const ZIG_F: [f64; 129] = [")
for v in x:
    print(f"    {float(f(v))!r},")
print("];")
