"""Fixed-step implicit integration for the FMUs' internal states.

The chamber pressure is stiff near the tank pressure (the orifice's laminar region makes the
tank branch a fast first-order lag) and so is the friction's stick band; an explicit method
would need microsecond steps. :func:`sdirk2_step` is the two-stage, L-stable, second-order
singly diagonally implicit Runge-Kutta method (Alexander 1977; gamma = 1 - 1/sqrt(2)), each
stage solved by a simplified Newton iteration (finite-difference Jacobian) that stops on an
error estimate from its contraction rate. :class:`ReusingStepper` splits a communication
step into equal substeps, keeps the iteration matrix across substeps while Newton converges
with it, and retries a failed substep with halved steps.

The systems are tiny (3 or 4 states) and stepped every millisecond, so the arithmetic is
plain Python floats and lists (numpy's per-call overhead would dominate it), written out
element by element for the three-state plant.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from operator import mul, sub, truediv

GAMMA = 1.0 - 1.0 / math.sqrt(2.0)
NEWTON_TOL = 1e-10  # on the stage values, relative to the state scale
NEWTON_MAX_ITER = 12
SLOW_CONTRACTION = 0.9  # a Newton iteration contracting more slowly than this has failed
FIRST_ITERATION_ACCEPT = 0.1  # a first correction this small (in tolerances) is converged
MAX_HALVINGS = 6
MATRIX_REUSE = 10  # substeps of one size that share an iteration matrix
MAX_SUBSTEPS = 10_000  # per call of advance: bounded work (10 s at h_max = 1 ms)
Vector = list[float]
Matrix = list[Vector]
RightHandSide = Callable[[Vector], Vector]  # dx/dt = f(x), the inputs held
Validity = Callable[[Vector], bool]  # a physical-range check of a state


class Rate:
    """A right-hand side as an object: calling it is :meth:`rate` (compiled, the Newton
    iteration calls that method directly, a C call, where a plain function is a Python one)."""

    def __call__(self, x: Sequence[float]) -> Vector:
        return self.rate(x)

    def rate(self, x: Sequence[float]) -> Vector:
        raise NotImplementedError


class IntegrationError(RuntimeError):
    """A step that could not be completed (Newton did not converge or the state blew up)."""


def jacobian(
    f: RightHandSide, x: Sequence[float], fx: Sequence[float], scale: Sequence[float]
) -> Matrix:
    """Forward-difference Jacobian J[i][j] = d f_i / d x_j, perturbations scaled by scale."""
    n = len(x)
    J = [[0.0] * n for _ in range(n)]
    for j in range(n):
        dx = 1e-7 * scale[j]
        xp = list(x)
        xp[j] += dx
        fp = f(xp)
        for i in range(n):
            J[i][j] = (fp[i] - fx[i]) / dx
    return J


def inverse(A: list[Vector]) -> list[Vector]:
    """Inverse of a small square matrix by Gauss-Jordan elimination with partial pivoting."""
    n = len(A)
    M = [list(row) + [1.0 if i == j else 0.0 for j in range(n)] for i, row in enumerate(A)]
    for c in range(n):
        pivot = max(range(c, n), key=lambda r: abs(M[r][c]))
        if M[pivot][c] == 0.0 or not math.isfinite(M[pivot][c]):
            raise IntegrationError("singular iteration matrix")
        M[c], M[pivot] = M[pivot], M[c]
        inv_p = 1.0 / M[c][c]
        M[c] = [v * inv_p for v in M[c]]
        for r in range(n):
            if r != c and M[r][c] != 0.0:
                factor = M[r][c]
                M[r] = [a - factor * b for a, b in zip(M[r], M[c], strict=True)]
    return [row[n:] for row in M]


def _verdict(size: float, previous: float) -> bool:
    """Whether a simplified-Newton iteration has converged, from the size of its last
    correction and of the one before (0 on the first iteration), both in tolerances.

    It has when the error estimate from the observed contraction rate theta,
    theta/(1 - theta)*size (Hairer & Wanner, Solving ODEs II, IV.8), is within tolerance;
    it has failed when theta exceeds SLOW_CONTRACTION: there a small correction does not
    mean a small error (an end stop or the stick band entered within the step, a stale
    iteration matrix).
    """
    if previous == 0.0:
        return size <= FIRST_ITERATION_ACCEPT
    theta = size / previous
    if theta >= SLOW_CONTRACTION:
        raise IntegrationError(
            f"Newton iteration of an implicit stage contracts too slowly (rate {theta:.2f})"
        )
    return theta / (1.0 - theta) * size <= 1.0


def _solve_stage(
    f: RightHandSide, base: Vector, gh: float, Y: Vector, Minv: Matrix, tol: Vector
) -> Vector:
    """The stage value Y = base + gh*f(Y) by simplified Newton from the guess Y;
    ``tol[i]`` bounds the error of Y[i]."""
    previous = 0.0
    for _ in range(NEWTON_MAX_ITER):
        fY = f(Y)
        residual = [y - b - gh * w for y, b, w in zip(Y, base, fY, strict=True)]
        delta = [sum(map(mul, row, residual)) for row in Minv]
        Y = list(map(sub, Y, delta))
        size = max(map(truediv, map(abs, delta), tol))
        if _verdict(size, previous):
            return Y
        previous = size
    raise IntegrationError("Newton iteration of an implicit stage did not converge")


def _solve_stage3(
    f: RightHandSide, base: Vector, gh: float, Y: Vector, Minv: Matrix, tol: Vector
) -> Vector:
    """:func:`_solve_stage` written out for three states (the plant with an ideal tank):
    the same arithmetic in the same order without the per-element list overhead, which
    dominates the cost of so small a system."""
    b0, b1, b2 = base
    y0, y1, y2 = Y
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = Minv
    t0, t1, t2 = tol
    system = f if isinstance(f, Rate) else None
    previous = 0.0
    for _ in range(NEWTON_MAX_ITER):
        w0, w1, w2 = f([y0, y1, y2]) if system is None else system.rate([y0, y1, y2])
        r0, r1, r2 = y0 - b0 - gh * w0, y1 - b1 - gh * w1, y2 - b2 - gh * w2
        d0 = m00 * r0 + m01 * r1 + m02 * r2
        d1 = m10 * r0 + m11 * r1 + m12 * r2
        d2 = m20 * r0 + m21 * r1 + m22 * r2
        y0, y1, y2 = y0 - d0, y1 - d1, y2 - d2
        size = max(abs(d0) / t0, abs(d1) / t1, abs(d2) / t2)
        if _verdict(size, previous):
            return [y0, y1, y2]
        previous = size
    raise IntegrationError("Newton iteration of an implicit stage did not converge")


def iteration_matrix_inverse(
    f: RightHandSide, x: Vector, fx: Vector, h: float, scale: Sequence[float]
) -> Matrix:
    """(I - gamma*h*J)^-1 with J the finite-difference Jacobian of f at x."""
    n = len(x)
    J = jacobian(f, x, fx, scale)
    gh = GAMMA * h
    return inverse([[(1.0 if i == j else 0.0) - gh * J[i][j] for j in range(n)] for i in range(n)])


def sdirk2_step(
    f: RightHandSide,
    x: Sequence[float],
    h: float,
    scale: Sequence[float],
    valid: Validity | None = None,
    Minv: Matrix | None = None,
    slope: Vector | None = None,
) -> tuple[Vector, Vector]:
    """One L-stable SDIRK2 step of dx/dt = f(x) (autonomous: inputs held) of size h.

    Returns the new state and the slope of its last stage, an estimate of dx/dt there.
    ``valid(x)`` may reject a physically impossible result (a negative pressure): the step
    then fails like a Newton failure. ``Minv``, the inverse iteration matrix, is computed
    here unless given (a caller may reuse one: the Newton iteration then converges to the
    same solution, in more iterations if the Jacobian has changed). ``slope`` predicts the
    first stage (the last stage's slope of the step before saves evaluating f(x)); without
    it the prediction is f(x).
    """
    x = list(x)
    if slope is None or Minv is None:
        slope = f(x)
        if Minv is None:
            Minv = iteration_matrix_inverse(f, x, slope, h, scale)
    tol = [NEWTON_TOL * s for s in scale]
    if len(x) == 3:
        x_new, k2 = _stages3(f, x, GAMMA * h, slope, Minv, tol)
    else:
        x_new, k2 = _stages(f, x, GAMMA * h, slope, Minv, tol)
    if not math.isfinite(sum(x_new)):  # finite terms have a finite sum, barring overflow
        raise IntegrationError("the state became non-finite")
    if valid is not None and not valid(x_new):
        raise IntegrationError(f"the state left its physical range: {x_new}")
    return x_new, k2


def _stages(
    f: RightHandSide, x: Vector, gh: float, slope: Vector, Minv: Matrix, tol: Vector
) -> tuple[Vector, Vector]:
    """The two stages of a step from x: (x_new, the last stage's slope).

    Stage values Y_i = base_i + gamma*h*k_i; the method is stiffly accurate, x_new = Y_2.
    """
    Y1 = _solve_stage(f, x, gh, [a + gh * b for a, b in zip(x, slope, strict=True)], Minv, tol)
    c = (1.0 - GAMMA) / GAMMA
    base = [a + c * (y - a) for a, y in zip(x, Y1, strict=True)]  # x + (1 - gamma)*h*k_1
    guess = [b + y - a for a, b, y in zip(x, base, Y1, strict=True)]  # k_2 = k_1
    x_new = _solve_stage(f, base, gh, guess, Minv, tol)
    return x_new, [(y - b) / gh for y, b in zip(x_new, base, strict=True)]


def _stages3(
    f: RightHandSide, x: Vector, gh: float, slope: Vector, Minv: Matrix, tol: Vector
) -> tuple[Vector, Vector]:
    """:func:`_stages` written out for three states, as :func:`_solve_stage3`."""
    x0, x1, x2 = x
    s0, s1, s2 = slope
    y0, y1, y2 = _solve_stage3(f, x, gh, [x0 + gh * s0, x1 + gh * s1, x2 + gh * s2], Minv, tol)
    c = (1.0 - GAMMA) / GAMMA
    b0, b1, b2 = x0 + c * (y0 - x0), x1 + c * (y1 - x1), x2 + c * (y2 - x2)
    guess = [b0 + y0 - x0, b1 + y1 - x1, b2 + y2 - x2]
    x_new = _solve_stage3(f, [b0, b1, b2], gh, guess, Minv, tol)
    z0, z1, z2 = x_new
    return x_new, [(z0 - b0) / gh, (z1 - b1) / gh, (z2 - b2) / gh]


def _substep(
    f: RightHandSide,
    x: Vector,
    h: float,
    scale: Sequence[float],
    valid: Validity | None,
    halvings_left: int,
) -> tuple[Vector, Vector]:
    """One substep with a fresh iteration matrix; on failure two halves, recursively."""
    try:
        return sdirk2_step(f, x, h, scale, valid)
    except (IntegrationError, OverflowError, ZeroDivisionError) as exc:
        if halvings_left == 0:
            raise IntegrationError(f"no valid step down to substeps of {h:.3g} s: {exc}") from None
        half, _ = _substep(f, x, h / 2, scale, valid, halvings_left - 1)
        return _substep(f, half, h / 2, scale, valid, halvings_left - 1)


class ReusingStepper:
    """SDIRK2 substeps that keep the iteration matrix for up to ``reuse`` substeps of the same
    size, refreshing it at once when a Newton iteration fails, and predict each substep's
    first stage from the last stage of the one before. Its memory (matrix, size, age and
    slope) is part of the integrator's state: :meth:`get_state` / :meth:`set_state`."""

    def __init__(
        self,
        scale: Sequence[float],
        h_max: float,
        valid: Validity | None = None,
        reuse: int = MATRIX_REUSE,
    ):
        self.scale, self.h_max, self.valid, self.reuse = scale, h_max, valid, reuse
        self.Minv: Matrix | None = None
        self.h_used, self.age = 0.0, 0
        self.slope: Vector | None = None

    def advance(self, f: RightHandSide, x: Sequence[float], h: float) -> Vector:
        n = max(1, math.ceil(h / self.h_max - 1e-9))
        if n > MAX_SUBSTEPS:
            raise IntegrationError(
                f"a step of {h!r} s needs {n} substeps of h_max = {self.h_max!r} s: at most "
                f"{MAX_SUBSTEPS} ({MAX_SUBSTEPS * self.h_max:g} s) per communication step"
            )
        state = list(x)
        for _ in range(n):
            state, self.slope = self._substep(f, state, h / n)
        return state

    def _substep(self, f: RightHandSide, x: Vector, h: float) -> tuple[Vector, Vector]:
        if self.Minv is not None and self.h_used == h and self.age < self.reuse:
            try:
                done = sdirk2_step(f, x, h, self.scale, self.valid, self.Minv, self.slope)
                self.age += 1
                return done
            except (IntegrationError, OverflowError, ZeroDivisionError):
                pass  # a stale matrix: refresh it below
        fx = f(list(x))
        try:
            self.Minv = iteration_matrix_inverse(f, list(x), fx, h, self.scale)
        except (IntegrationError, OverflowError, ZeroDivisionError):
            self.Minv = None
            return _substep(f, x, h, self.scale, self.valid, MAX_HALVINGS)
        self.h_used, self.age = h, 1
        try:
            return sdirk2_step(f, x, h, self.scale, self.valid, self.Minv, fx)
        except (IntegrationError, OverflowError, ZeroDivisionError):
            self.Minv = None
            return _substep(f, x, h, self.scale, self.valid, MAX_HALVINGS)

    def get_state(self) -> dict:
        return {"Minv": self.Minv, "h_used": self.h_used, "age": self.age, "slope": self.slope}

    def set_state(self, state: dict) -> None:
        self.Minv, self.h_used, self.age = state["Minv"], state["h_used"], state["age"]
        self.slope = state["slope"]
