"""Self-contained C of the transcendental functions an exported compensator needs (no libm).

A microcontroller build often links no libm, or one whose ``atanh`` is slow or inexact in
single precision. The generated code therefore carries its own :math:`\\mathrm{atanh}`, in the
selected type (``float`` arithmetic only in a float build: a single-precision FPU never falls
back to software double), from IEEE-754 bit manipulation (``memcpy`` into an unsigned integer
of the same width, ``<stdint.h>`` and ``<string.h>``) and one series.

Equations (the argument reduction of the classical fdlibm log, written anew here):

* :math:`\\log x`, :math:`x = 2^k m` with :math:`m \\in [\\sqrt{1/2}, \\sqrt 2)` (exponent and
  mantissa fields of the bits), :math:`f = m - 1` (exact), :math:`s = f/(2 + f)`, so that
  :math:`\\log(1 + f) = 2\\,\\mathrm{atanh}(s) = f - (h - s(h + R))` with :math:`h = f^2/2`,
  :math:`R = 2 z Q(z)`, :math:`z = s^2`, and :math:`\\log x = k \\ln 2 + \\log(1 + f)` with
  :math:`\\ln 2` split into a head with trailing zero bits (:math:`k \\ln 2_{hi}` exact) and a
  tail;
* :math:`Q(z) = \\sum_{j<J} z^j/(2j + 3)`, the Taylor series of
  :math:`(\\mathrm{atanh}(s) - s)/s^3`, truncated where the remainder is below 1/16 ulp for
  :math:`|s| \\le 3 - 2\\sqrt 2` (:func:`series_terms`);
* :math:`\\mathrm{atanh}(a) = a + a z Q(z)`, :math:`z = a^2`, for :math:`|a| \\le 3 - 2\\sqrt 2`;
  otherwise :math:`\\mathrm{atanh}(a) = \\tfrac12\\bigl(\\log n - \\log d + e_n/n - e_d/d\\bigr)`
  with :math:`n + e_n = 1 + a` and :math:`d + e_d = 1 - a` split exactly (Fast2Sum,
  :math:`1 \\ge a`): no division of the two, so no rounding of their ratio enters, and the two
  logarithms have opposite signs (no cancellation). Odd symmetry for :math:`t < 0`.

The domain is :math:`|t| < 1` with :math:`1 - |t|` a normal number, which the caller ensures.
The accuracy against Python's ``math.atanh`` is measured in ``tests/test_export_families.py``.
"""

from __future__ import annotations

import math

from .c import CContext, Operations

__all__ = ["series_terms", "atanh_code", "SMALL"]

#: :math:`3 - 2\sqrt 2`: the bound of :math:`|s|` after the reduction, and the small-argument
#: branch of atanh.
SMALL = 3.0 - 2.0 * math.sqrt(2.0)
_UNIT = {"double": 2.0 ** -53, "float": 2.0 ** -24}
# IEEE layout per precision: unsigned type, exponent shift, bias, mantissa mask, the bits of 1.0,
# and ln 2 split with a head of trailing zero bits (so k * head is exact): the head is ln 2 with
# its last bits cleared, the tail ln 2 - head
_LAYOUT = {
    "double": ("uint64_t", 52, 1023, "UINT64_C(0x000fffffffffffff)",
               "UINT64_C(0x3ff0000000000000)", 0x3FE62E42FEE00000),
    "float": ("uint32_t", 23, 127, "UINT32_C(0x007fffff)", "UINT32_C(0x3f800000)", 0x3F317180),
}


def series_terms(precision: str) -> int:
    """Terms J of Q: the first J with :math:`z^{J+1}/(2J + 3) \\le u/16`, z = (3 - 2 sqrt 2)^2.

    The remainder of Q after J terms is below :math:`z^J/(2J + 3)` (times
    :math:`1/(1 - z) < 1.04`) and enters the result multiplied by :math:`z` relative to it.
    """
    z, j = SMALL * SMALL, 1
    while z ** (j + 1) / (2 * j + 3) * 1.04 > _UNIT[precision] / 16:
        j += 1
    return j


def _ln2_split(precision: str, head_bits: int) -> tuple[float, float]:
    import numpy as np

    if precision == "double":
        head = float(np.array(head_bits, dtype=np.uint64).view(np.float64))
    else:
        head = float(np.array(head_bits, dtype=np.uint32).view(np.float32))
    return head, math.log(2.0) - head


def atanh_code(ctx: CContext) -> tuple[str, Operations, tuple[str, ...]]:
    """The C functions ``${P}atanh_poly``, ``${P}log`` and ``${P}atanh`` (a Template like a
    family's ``functions``), the floating-point operations of one ``${P}atanh`` call on its
    longer path, and the headers they need."""
    lit = ctx.literal
    utype, shift, bias, mask, one_bits, head_bits = _LAYOUT[ctx.precision]
    head, tail = _ln2_split(ctx.precision, head_bits)
    j = series_terms(ctx.precision)
    coeffs = [lit(1.0 / (2 * i + 3)) for i in range(j)]
    horner = coeffs[-1]
    for c in reversed(coeffs[:-1]):
        horner = f"{c} + z * ({horner})"
    one, two, half = lit(1.0), lit(2.0), lit(0.5)
    code = f"""\
/* Q(z) = sum_j<{j} z^j / (2j + 3): (atanh(s) - s) / s^3 for s^2 = z <= (3 - 2 sqrt 2)^2 */
static $real ${{P}}atanh_poly($real z) {{ return {horner}; }}

/* log(x) for a positive normal x (no libm): x = 2^k m, m in [sqrt(1/2), sqrt 2), f = m - 1,
   s = f / (2 + f), log(1 + f) = f - (h - s (h + 2 z Q(z))), h = f^2 / 2, z = s^2 */
static $real ${{P}}log($real x)
{{
    {utype} bits;
    $real m, f, s, z, h, r;
    int k;
    memcpy(&bits, &x, sizeof bits);
    k = (int)(bits >> {shift}) - {bias};
    bits = (bits & {mask}) | {one_bits};
    memcpy(&m, &bits, sizeof m);
    if (m > {lit(math.sqrt(2.0))}) {{
        m = {half} * m;
        ++k;
    }}
    f = m - {one};
    s = f / ({two} + f);
    z = s * s;
    r = (z + z) * ${{P}}atanh_poly(z);
    h = {half} * f * f;
    return ($real)k * {lit(head)} - ((h - (s * (h + r) + ($real)k * {lit(tail)})) - f);
}}

/* atanh(t) for |t| < 1, generated instead of calling libm: nothing to link, and the
   arithmetic stays in {ctx.precision} (a single-precision FPU never falls back to software
   double); within 2 ulp of the true value (tests/test_export_families.py).
   a + a z Q(z) for a = |t| <= 3 - 2 sqrt 2, else (log n - log d + en / n - ed / d) / 2 with
   n + en = 1 + a, d + ed = 1 - a exactly */
static $real ${{P}}atanh($real t)
{{
    const $real a = t < {lit(0.0)} ? -t : t;
    $real r;
    if (a <= {lit(SMALL)}) {{
        const $real z = a * a;
        r = a + a * (z * ${{P}}atanh_poly(z));
    }} else {{
        const $real n = {one} + a, d = {one} - a;
        const $real en = a - (n - {one}), ed = ({one} - d) - a;
        r = {half} * ((${{P}}log(n) - ${{P}}log(d)) + (en / n - ed / d));
    }}
    return t < {lit(0.0)} ? -r : r;
}}"""
    # log: m > sqrt 2; half * m, m - 1, 2 + f, s / (), s * s; Q: j - 1 mul and add (Horner);
    # z + z, * Q; h: 2 mul; h + r, s *, k * tail, +, h -, - f, k * head, -
    log = Operations(add=(j - 1) + 8, mul=(j - 1) + 8, div=1, compare=1)
    # atanh, longer path: t < 0, -t, a <= small; 1 + a, 1 - a; en: 2, ed: 2; two logs;
    # log n - log d, en / n, ed / d, -, +, half *; t < 0, -r
    ops = Operations(add=1 + 2 + 4 + 3 + 1, mul=1, div=2, compare=3) + log + log
    return code, ops, ("stdint.h", "string.h")
