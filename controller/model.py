"""Discrete LTI models, zero-order-hold discretisation and the disturbance augmentation (Eq. 1-2).

``LTIModel`` is the plant model x+ = A x + B u, y = C x + D u with sample time ``dt``. ``augment``
builds the model of Eq. (2) with a disturbance d entering through Bd (state) and Cd (output), and
checks the offset-free condition rank [I - A, -Bd; C, Cd] = n + nd.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.signal
from numpy.typing import ArrayLike, NDArray

from .errors import ModelError, OffsetFreeError, SettingsError, ShapeError

__all__ = [
    "LTIModel",
    "AugmentedModel",
    "PAPER_MODEL",
    "augment",
    "as_matrix",
    "observability_matrix",
    "with_input_delay",
]


def _two_dimensional(arr: NDArray[np.float64], shape: tuple[int | None, int | None]) -> NDArray[np.float64]:
    """A scalar as 1 x 1; a 1-D value as a row when ``shape`` asks for one row, else as a column when
    it asks for one (or any number of) columns."""
    if arr.ndim == 0:
        return arr.reshape(1, 1)
    if arr.ndim == 1:
        as_column = shape[0] != 1 and shape[1] in (1, None)
        return arr.reshape(-1, 1) if as_column else arr.reshape(1, -1)
    return arr


def as_matrix(name: str, value: ArrayLike, shape: tuple[int | None, int | None]) -> NDArray[np.float64]:
    """``value`` as a read-only float 2-D array of ``shape`` (``None`` = any size), or a :class:`ShapeError`.

    A 1-D value is read as a row when ``shape`` asks for one row, else as a column when it asks for
    one (or any number of) columns, so that ``B = [0.0156, 0]`` works for a single-input model.
    """
    arr = _two_dimensional(np.array(value, dtype=float), shape)
    expected = tuple(arr.shape[i] if s is None else s for i, s in enumerate(shape))
    if arr.ndim == 2 and arr.shape != expected and all(s in (None, d) for s, d in zip(shape, arr.T.shape, strict=True)):
        expected = arr.T.shape  # most likely transposed: say which shape was meant
    if arr.ndim != 2 or arr.shape != expected:
        raise ShapeError(f"{name}: expected {expected} but found {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ShapeError(f"{name}: expected finite values but found {arr.tolist()}")
    arr.setflags(write=False)
    return arr


def observability_matrix(A: NDArray[np.float64], C: NDArray[np.float64]) -> NDArray[np.float64]:
    """[C; C A; ...; C A^(n-1)], shape (n p, n)."""
    n = A.shape[0]
    rows = [C]
    for _ in range(n - 1):
        rows.append(rows[-1] @ A)
    return np.vstack(rows)


def with_input_delay(model: LTIModel, samples: int) -> LTIModel:
    """``model`` whose input reaches it ``samples`` samples late, as an LTI model of its own: the inputs
    in flight are states, x~ = [x; u_(k-d); ..; u_(k-1)], x~+ = [A x + B u_(k-d); u_(k-d+1); ..; u_k]."""
    if samples == 0:
        return model
    n, m, d = model.n, model.m, samples
    A = np.zeros((n + d * m, n + d * m))
    A[:n, :n], A[:n, n : n + m] = model.A, model.B
    for i in range(d - 1):  # each input in flight moves one slot on
        A[n + i * m : n + (i + 1) * m, n + (i + 1) * m : n + (i + 2) * m] = np.eye(m)
    B = np.zeros((n + d * m, m))
    B[n + (d - 1) * m :] = np.eye(m)
    C = np.hstack([model.C, np.zeros((model.p, d * m))])
    return LTIModel(A, B, C, model.D, dt=model.dt)


@dataclass(frozen=True, eq=False, init=False)
class LTIModel:
    """Discrete LTI model x[k+1] = A x[k] + B u[k], y[k] = C x[k] + D u[k], sample time ``dt`` in s.

    Shapes are checked on construction (n states, m inputs, p outputs, derived from A, B and C;
    ``D = None``: zeros); the matrices are stored as read-only float arrays.
    """

    A: NDArray[np.float64]
    B: NDArray[np.float64]
    C: NDArray[np.float64]
    D: NDArray[np.float64]
    dt: float
    n: int = field(init=False)
    m: int = field(init=False)
    p: int = field(init=False)

    def __init__(self, A: ArrayLike, B: ArrayLike, C: ArrayLike, D: ArrayLike | None = None, dt: float = 0.01) -> None:
        A_arr = np.array(A, dtype=float)
        if A_arr.ndim != 2 or A_arr.shape[0] != A_arr.shape[1]:
            raise ShapeError(f"A: expected a square matrix but found shape {A_arr.shape}")
        n = A_arr.shape[0]
        A_arr = as_matrix("A", A_arr, (n, n))
        B_arr = as_matrix("B", B, (n, None))
        C_arr = as_matrix("C", C, (None, n))
        m, p = B_arr.shape[1], C_arr.shape[0]
        D_arr = as_matrix("D", np.zeros((p, m)) if D is None else D, (p, m))
        dt_s = float(dt)
        if not np.isfinite(dt_s) or dt_s <= 0.0:
            raise SettingsError(f"dt: expected a positive sample time in s but found {dt!r}")
        fields = (("A", A_arr), ("B", B_arr), ("C", C_arr), ("D", D_arr), ("dt", dt_s), ("n", n), ("m", m), ("p", p))
        for name, value in fields:
            object.__setattr__(self, name, value)

    @classmethod
    def from_continuous(
        cls, A: ArrayLike, B: ArrayLike, C: ArrayLike, dt: float, D: ArrayLike | None = None
    ) -> LTIModel:
        """Zero-order-hold discretisation of x' = A x + B u, y = C x + D u (scipy ``cont2discrete``)."""
        cont = LTIModel(A, B, C, D, dt=dt)  # reuse the shape checks
        Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete((cont.A, cont.B, cont.C, cont.D), cont.dt, method="zoh")
        return cls(Ad, Bd, Cd, Dd, dt=cont.dt)

    def __repr__(self) -> str:
        return f"LTIModel(n={self.n}, m={self.m}, p={self.p}, dt={self.dt})"


PAPER_MODEL = LTIModel(
    A=[[1.8311, -0.8311], [1.0, 0.0]],
    B=[[0.0156], [0.0]],
    C=[[0.0144, 0.0101]],
    dt=0.01,
)
"""The identified linear-motor model of the paper's Section V (current in A -> position in m, 100 Hz)."""


def _is_detectable(A: NDArray[np.float64], C: NDArray[np.float64], tol: float = 1e-9) -> bool:
    """PBH test: rank [lambda I - A; C] = n for every eigenvalue with |lambda| >= 1."""
    n = A.shape[0]
    for lam in np.linalg.eigvals(A):
        if abs(lam) >= 1.0 - tol and np.linalg.matrix_rank(np.vstack([lam * np.eye(n) - A, C.astype(complex)])) < n:
            return False
    return True


@dataclass(frozen=True, eq=False)
class AugmentedModel:
    """The augmented model of Eq. (2): x~ = [x; d], A~ = [[A, Bd], [0, I]], B~ = [B; 0], C~ = [C, Cd].

    With ``nd = 0`` it is the plant model itself (EOMPC).
    """

    plant: LTIModel
    """The plant model x+ = A x + B u, y = C x."""
    Bd: NDArray[np.float64]
    """Disturbance input matrix (n, nd)."""
    Cd: NDArray[np.float64]
    """Disturbance output matrix (p, nd)."""
    A: NDArray[np.float64]
    """A~ = [[A, Bd], [0, I]]."""
    B: NDArray[np.float64]
    """B~ = [B; 0]."""
    C: NDArray[np.float64]
    """C~ = [C, Cd]."""

    @property
    def n(self) -> int:
        """Number of plant states."""
        return self.plant.n

    @property
    def nd(self) -> int:
        """Number of disturbance states."""
        return int(self.Bd.shape[1])

    @property
    def na(self) -> int:
        """Number of augmented states n + nd."""
        return self.plant.n + self.nd


def augment(
    model: LTIModel, bd: ArrayLike | None = None, cd: ArrayLike | None = None, *, disturbance: bool = True
) -> AugmentedModel:
    """The augmented model of Eq. (2), with the checks offset-free control needs.

    ``bd`` (n x nd) and ``cd`` (p x nd) default to the input disturbance Bd = B, Cd = 0. With
    ``disturbance=False`` no disturbance state is added (nd = 0, EOMPC). Raises
    :class:`ModelError` when (C, A) is not detectable or the model has a feedthrough D, and
    :class:`OffsetFreeError` when rank [I - A, -Bd; C, Cd] < n + nd.
    """
    n, m, p = model.n, model.m, model.p
    if np.any(model.D != 0.0):
        raise ModelError(f"D: expected zeros (strictly proper model) but found {model.D.tolist()}")
    if not _is_detectable(model.A, model.C):
        raise ModelError("(C, A): expected a detectable pair but an unstable mode is unobservable")
    if disturbance:
        Bd = as_matrix("bd", model.B if bd is None else bd, (n, None))
        nd = Bd.shape[1]
        Cd = as_matrix("cd", np.zeros((p, nd)) if cd is None else cd, (p, nd))
        if nd > p:
            raise OffsetFreeError(f"nd: expected at most p = {p} disturbance states but found {nd}")
        M = np.block([[np.eye(n) - model.A, -Bd], [model.C, Cd]])
        rank = np.linalg.matrix_rank(M)
        if rank < n + nd:
            raise OffsetFreeError(
                f"rank [I - A, -Bd; C, Cd]: expected n + nd = {n + nd} but found {rank}; "
                "the disturbance is not observable from the output at steady state"
            )
    else:
        Bd, Cd = np.zeros((n, 0)), np.zeros((p, 0))
        nd = 0
    A = np.block([[model.A, Bd], [np.zeros((nd, n)), np.eye(nd)]])
    B = np.vstack([model.B, np.zeros((nd, m))])
    C = np.hstack([model.C, Cd])
    for arr in (Bd, Cd, A, B, C):
        arr.setflags(write=False)
    return AugmentedModel(plant=model, Bd=Bd, Cd=Cd, A=A, B=B, C=C)
