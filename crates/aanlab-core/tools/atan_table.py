"""Generate the arctangent table of ``src/elementary.rs``: atan(k/32) for k = 0 ... 32,
correctly rounded (mpmath at 50 digits, then the nearest double).

Run: python3 crates/aanlab-core/tools/atan_table.py > /tmp/atan_table.rs
"""
import mpmath

mpmath.mp.dps = 50
print("/// `atan(k/32)` for k = 0 … 32, correctly rounded (tools/atan_table.py).")
print("#[allow(clippy::approx_constant)]")
print("const ATAN_TABLE: [f64; 33] = [")
for k in range(0, 33):
    print(f"    {float(mpmath.atan(mpmath.mpf(k) / 32))!r},")
print("];")
