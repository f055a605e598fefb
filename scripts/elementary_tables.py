"""Print the constant tables of pncw_cosim/physics/elementary.py, computed with ``decimal``.

Usage: python scripts/elementary_tables.py   (prints Python source to paste into the module)

tests/test_elementary.py imports :func:`tables` and checks that the module's constants are
these, so the tables are written once (here) and the module's copy cannot drift.
"""

from __future__ import annotations

from decimal import Decimal, localcontext

PRECISION = 60  # decimal digits: far beyond the 32 a double-double needs
EXP_BITS = 6  # exp: 2**(j/64), j = 0..63
LOG_CENTRES = range(45, 92)  # log: m in [sqrt(1/2), sqrt(2)) rounds to j/64, j = 45..91
INVC_SCALE = 1024  # log: 1/c is a multiple of 1/1024 (11 significant bits)
HI_BITS = 42  # ln2 and ln2/64 split so that (integer) * hi is exact


def _split(value: Decimal) -> tuple[float, float]:
    """(hi, lo): hi the double nearest value, lo the double nearest the rest."""
    hi = float(value)
    return hi, float(value - Decimal(hi))


def _short(value: Decimal, bits: int) -> tuple[float, float]:
    """(hi, lo) with hi = value rounded to a multiple of 2**-bits (its trailing bits zero)."""
    scale = Decimal(2) ** bits
    hi = float((value * scale).to_integral_value() / scale)
    return hi, float(value - Decimal(hi))


def tables() -> dict[str, object]:
    """Every constant of elementary.py that is not a plain literal fraction."""
    with localcontext() as ctx:
        ctx.prec = PRECISION
        ln2 = Decimal(2).ln()
        two_pi = 2 * Decimal("3.14159265358979323846264338327950288419716939937510582097494459")
        exp_table = [_split((ln2 * j / 2**EXP_BITS).exp()) for j in range(2**EXP_BITS)]
        invc = [
            float(Decimal(round(Decimal(INVC_SCALE * 64) / j)) / INVC_SCALE) for j in LOG_CENTRES
        ]
        log_table = [_split(-Decimal(c).ln()) for c in invc]
        factorial = 1
        cos_coefficients, sin_coefficients = [], []
        for n in range(1, 20):
            factorial *= n
            term = two_pi**n / factorial * (-1 if n % 4 in (2, 3) else 1)
            (sin_coefficients if n % 2 else cos_coefficients).append(float(term))
        return {
            "LN2_HI": _short(ln2, HI_BITS)[0],
            "LN2_LO": _short(ln2, HI_BITS)[1],
            "LN2_64_HI": _short(ln2 / 64, HI_BITS)[0],
            "LN2_64_LO": _short(ln2 / 64, HI_BITS)[1],
            "INV_LN2_64": float(64 / ln2),
            "TWO_PI_HI": _short(two_pi, 24)[0],  # 27 bits: times r's leading 26 is exact
            "TWO_PI_LO": _short(two_pi, 24)[1],
            "EXP_HI": tuple(hi for hi, _ in exp_table),
            "EXP_LO": tuple(lo for _, lo in exp_table),
            "LOG_INVC": tuple(invc),
            "LOG_HI": tuple(hi for hi, _ in log_table),
            "LOG_LO": tuple(lo for _, lo in log_table),
            "COS_TURNS": tuple(cos_coefficients[:8]),  # (2 pi)**2n / (2n)!, n = 1..8, signed
            "SIN_TURNS": tuple(sin_coefficients[:9]),  # (2 pi)**(2n+1) / (2n+1)!, n = 0..8
        }


def main() -> None:
    for name, value in tables().items():
        if isinstance(value, tuple):  # three a line, as the module's "# fmt: off" block has them
            print(f"{name} = (")
            for i in range(0, len(value), 3):
                print("    " + ", ".join(repr(item) for item in value[i : i + 3]) + ",")
            print(")")
        else:
            print(f"{name} = {value!r}")


if __name__ == "__main__":
    main()
