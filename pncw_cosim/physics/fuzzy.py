"""Mamdani fuzzy inference of the fuzzy sliding-mode controller (Section 4, Table 1, Fig. 7).

Two normalised inputs, e = Ge*S and de = Gv*dS/dt, one normalised output u_f; u_fuzzy =
Gu*u_f in volts. Seven labels NB NM NS ZE PS PM PB per variable, triangular membership
functions evenly spaced on [-1, 1] (peaks at -1, -2/3, ..., 1, half-width 1/3); on the inputs
the outer labels are shoulders that stay at 1 beyond +-1. AND = min, implication = min,
aggregation = max, defuzzification by the centroid of the aggregated output set over [-1, 1].
That set is piecewise linear; it can bend only at the triangles' vertices, at the corners
where a triangle meets its own firing level, and where two neighbouring clipped triangles
cross (an edge meets the other's level, or the two edges meet). The set is evaluated at all
those points and its centroid computed exactly from the polygon through them: no sampling
grid, no discretisation error.

The rule table (Table 1 is not in the transcription) is reconstructed from the reaching
condition (18), S*dS/dt < 0: u_fuzzy opposes S, and more strongly the faster S grows, so the
output label index is -(i + j) clipped to [-3, 3] for input label indices i, j in -3..3.
That table is non-increasing along both inputs, odd-symmetric and zero at (ZE, ZE).
"""

from __future__ import annotations

from collections.abc import Sequence

LABELS = ("NB", "NM", "NS", "ZE", "PS", "PM", "PB")
CENTRES = (-1.0, -2.0 / 3.0, -1.0 / 3.0, 0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0)  # mirror-exact
HALF_WIDTH = 1.0 / 3.0

#: RULES[i][j]: output label for S label i (rows, NB..PB) and dS/dt label j (columns).
RULES: tuple[tuple[str, ...], ...] = (
    # dS/dt:  NB    NM    NS    ZE    PS    PM    PB         S:
    ("PB", "PB", "PB", "PB", "PM", "PS", "ZE"),  # NB
    ("PB", "PB", "PB", "PM", "PS", "ZE", "NS"),  # NM
    ("PB", "PB", "PM", "PS", "ZE", "NS", "NM"),  # NS
    ("PB", "PM", "PS", "ZE", "NS", "NM", "NB"),  # ZE
    ("PM", "PS", "ZE", "NS", "NM", "NB", "NB"),  # PS
    ("PS", "ZE", "NS", "NM", "NB", "NB", "NB"),  # PM
    ("ZE", "NS", "NM", "NB", "NB", "NB", "NB"),  # PB
)  # fmt: skip

_RULE_INDEX = tuple(tuple(LABELS.index(out) for out in row) for row in RULES)

# The inference works on seven-element lists of plain floats: at this size numpy's per-call
# overhead would cost more than the arithmetic.


def input_memberships(x: float) -> list[float]:
    """Membership of a normalised input in the seven labels (outer labels are shoulders)."""
    x = min(max(x, -1.0), 1.0)
    return [max(0.0, 1.0 - abs(x - c) / HALF_WIDTH) for c in CENTRES]


def firing(e: float, de: float) -> list[float]:
    """Strength of each output label: max over its rules of min(mu_S, mu_dS)."""
    out = [0.0] * len(LABELS)
    mu_de = input_memberships(de)
    for i, a in enumerate(input_memberships(e)):
        if a > 0.0:
            for j, b in enumerate(mu_de):
                if b > 0.0:
                    k = _RULE_INDEX[i][j]
                    out[k] = max(out[k], min(a, b))
    return out


def breakpoints(w: Sequence[float]) -> list[float]:
    """Sorted points of [-1, 1] where the aggregated output set for the label strengths w
    can bend: the fired labels' vertices and clipping corners, and the crossings of
    neighbouring clipped triangles (the two edges meet, or an edge meets the other's
    level)."""
    points = {-1.0, 1.0}
    for k, (c, wk) in enumerate(zip(CENTRES, w, strict=True)):
        if wk <= 0.0:
            continue
        slack = (1.0 - wk) * HALF_WIDTH
        points.update((c - HALF_WIDTH, c - slack, c, c + slack, c + HALF_WIDTH))
        if k + 1 < len(w) and w[k + 1] > 0.0:
            points.update(
                (c + HALF_WIDTH / 2.0, c + (1.0 - w[k + 1]) * HALF_WIDTH, c + HALF_WIDTH - slack)
            )
    return sorted([y for y in points if -1.0 <= y <= 1.0])


def aggregated(y: float, fired: Sequence[tuple[float, float]]) -> float:
    """The aggregated output set at y: max over the fired labels (centre, strength) of
    min(strength, the label's triangle at y), 0 where none reaches."""
    best = 0.0
    for c, wk in fired:
        m = 1.0 - abs(y - c) / HALF_WIDTH
        m = wk if wk < m else m
        if m > best:
            best = m
    return best


def polygon_centroid(y: Sequence[float], mu: Sequence[float]) -> float:
    """Centroid of the piecewise-linear set through the samples (y, mu); 0 if it is empty."""
    area = moment = 0.0
    for y0, y1, m0, m1 in zip(y[:-1], y[1:], mu[:-1], mu[1:], strict=True):
        h = y1 - y0
        piece = h * (m0 + m1) / 2.0
        area += piece
        # about the piece's midpoint: mirror-image pieces cancel exactly (a symmetric set
        # has its centroid at exactly 0, so the rig at rest gets exactly 0 V)
        moment += piece * (y0 + y1) / 2.0 + h * h * (m1 - m0) / 12.0
    return float(moment / area) if area > 0.0 else 0.0


class FuzzyInference:
    """The controller's fuzzy rule base (Table 1 as reconstructed), exact defuzzification."""

    def __call__(self, e: float, de: float) -> float:
        """Normalised output u_f in [-1, 1] for normalised inputs e = Ge*S, de = Gv*dS/dt."""
        w = firing(e, de)
        y = breakpoints(w)
        fired = [(c, wk) for c, wk in zip(CENTRES, w, strict=True) if wk > 0.0]
        return polygon_centroid(y, [aggregated(x, fired) for x in y])


def rule_table_markdown() -> str:
    """Table 1 as reconstructed, for docs/controller.md."""
    lines = ["| S \\ dS/dt | " + " | ".join(LABELS) + " |", "|---" * (len(LABELS) + 1) + "|"]
    lines += [
        f"| **{label}** | " + " | ".join(row) + " |"
        for label, row in zip(LABELS, RULES, strict=True)
    ]
    return "\n".join(lines)
