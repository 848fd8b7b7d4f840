"""Numbers printed as the Rust program prints them, so that CSV files written from Python and by
``epithelium run`` can be compared byte for byte."""

from __future__ import annotations

import math
from decimal import Decimal


def rust_e(x: float) -> str:
    """``x`` as Rust's ``{:e}`` prints an f64: the shortest round-trip digits, ``d.ddde-N`` (``0e0``,
    ``1.5e-2``, ``8e1``, ``NaN``, ``inf``)."""
    x = float(x)
    if math.isnan(x):
        return "NaN"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    sign = "-" if math.copysign(1.0, x) < 0 else ""
    if x == 0:
        return f"{sign}0e0"
    t = Decimal(repr(abs(x))).as_tuple()  # repr is the shortest round-trip decimal
    digits, exp = list(t.digits), int(t.exponent)
    while len(digits) > 1 and digits[-1] == 0:
        digits.pop()
        exp += 1
    mantissa = str(digits[0]) + ("." + "".join(map(str, digits[1:])) if len(digits) > 1 else "")
    return f"{sign}{mantissa}e{exp + len(digits) - 1}"


def rust_display(x: float) -> str:
    """``x`` as Rust's ``{}`` prints an f64: the shortest round-trip digits without an exponent (``2``,
    ``0.01``, ``0.0000001``, ``NaN``, ``inf``)."""
    x = float(x)
    if math.isnan(x):
        return "NaN"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return format(Decimal(repr(x)).normalize(), "f")


def round_half_away(x: float) -> int:
    """Rust's ``f64::round`` (halves away from zero; Python's ``round`` rounds them to even) of a
    non-negative ``x``, as an integer."""
    f = math.floor(x)
    return int(f) + (1 if x - f >= 0.5 else 0)
