"""Generate the sin/cos table of ``src/elementary.rs``: [sin(k/32), cos(k/32)] for k = -128 ... 128,
correctly rounded (mpmath at 50 digits, then the nearest double).

Run: python3 crates/aanlab-core/tools/trig_table.py > /tmp/trig_table.rs
"""
import mpmath

mpmath.mp.dps = 50
print("/// `[sin(k/32), cos(k/32)]` for k = −128 … 128, correctly rounded (tools/trig_table.py).")
print("#[allow(clippy::approx_constant)]")
print("const TRIG_TABLE: [[f64; 2]; 257] = [")
for k in range(-128, 129):
    x = mpmath.mpf(k) / 32
    print(f"    [{float(mpmath.sin(x))!r}, {float(mpmath.cos(x))!r}],")
print("];")
