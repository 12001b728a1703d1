"""The flattened ODE of a py-pde PDE, as the implicit steppers need it.

Two kinds of PDE are accepted:

* a model of this package (it provides ``ode_functions(K)``, see
  :mod:`transient.models.base`): its right-hand side and its analytic block Jacobian
  (block-tridiagonal in load mode, dense where a load or a layer mass couples all cells),
  and its extra unknowns, tolerances, kinks and post-step bookkeeping;
* any other :class:`pde.PDEBase` that py-pde can compile: the right-hand side is py-pde's
  own compiled rate (``backend.make_pde_rhs``), and the Jacobian is a coloured
  finite-difference Jacobian on that rate, with the sparsity of the grid's stencil
  (:func:`stencil_sparsity`, :func:`colour_columns`).

Unknowns are flattened in py-pde's order (field by field, then the extra unknowns);
``nfields`` and ``ncells`` let a stepper interleave them cell by cell for a banded solve.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import scipy.sparse as sp


class UnsupportedPDE(ValueError):
    """The PDE cannot be integrated by these solvers (raised at set-up, with the reason)."""


@dataclass
class Problem:
    """y' = fun(t, y) with its Jacobian and what a stepper needs around it (SI throughout).

    fun(t, y) → rates (NaN where the evaluation failed); jac(t, y) → scipy.sparse matrix or
    dense array of ∂fun/∂y; ``sparsity``: the structural pattern of jac (None: dense);
    ``atol``: absolute tolerance per unknown; ``kinks``: times where the right-hand side
    has a kink (a stepper restarts there); ``nfields``/``ncells``: the layout of the field
    part (``nfields * ncells`` unknowns, field by field), followed by ``n_extra`` unknowns,
    of which the first ``cell_blocks * ncells`` are blocks of one value per cell (a stepper
    may interleave them with the fields).
    """

    fun: Callable
    jac: Callable
    shape: tuple
    nfields: int
    ncells: int
    n_extra: int
    atol: np.ndarray
    sparsity: object
    kinks: np.ndarray
    get_extra: Callable = lambda: np.empty(0)
    set_extra: Callable = lambda v: None
    describe: Callable = lambda t, y: ""
    names: tuple = ()
    analytic: bool = True
    cell_blocks: int = 0
    info: dict = field(default_factory=dict)
    #: state events of the model (:mod:`transient.models.base`): ``events(t, y)`` → array
    #: (an event is an upward zero crossing) or None; ``handle_event(t, y, k)`` → y
    events: Callable | None = None
    handle_event: Callable = lambda t, y, k: y
    #: ``begin_interval(t0, t1)``: the stepper starts a stretch without kinks from t0 to t1 (s)
    begin_interval: Callable = lambda t0, t1: None

    @property
    def nstate(self) -> int:
        return self.nfields * self.ncells

    def name_of(self, i: int) -> str:
        """Name of unknown i, for failure messages."""
        if i >= self.nstate:
            return self.names[i - self.nstate] if i - self.nstate < len(self.names) else f"extra unknown {i}"
        f, c = divmod(i, self.ncells)
        if self.analytic and self.nfields == 2:
            return f"{'u' if f == 0 else 'ln T'} in cell {c}"
        return f"field {f} at cell {c}"


def model_problem(pde, state, atol_fields) -> Problem:
    """The problem of a model of this package (``pde.ode_functions``); atol_fields: the
    absolute tolerance of each of its fields (u in m/s, ln T)."""
    shape = state.data.shape
    K = shape[1]
    fun, jac = pde.ode_functions(K)
    atol = np.concatenate([np.full(K, atol_fields[0]), np.full(K, atol_fields[1]),
                           np.atleast_1d(np.asarray(pde.extra_atol(), float))])
    n_extra = pde.n_extra
    sparsity = pde.jacobian_sparsity(K)
    return Problem(fun=fun, jac=jac, shape=shape, nfields=2, ncells=K, n_extra=n_extra, atol=atol,
                   sparsity=sparsity, kinks=np.asarray(pde.breakpoints(), float), get_extra=pde.get_extra,
                   set_extra=pde.set_extra, describe=pde.describe, names=tuple(pde.extra_names),
                   cell_blocks=int(getattr(pde, "cell_blocks", 0)), events=pde.event_functions(K),
                   handle_event=pde.handle_event, begin_interval=pde.begin_interval)


def check_generic(pde, state) -> None:
    """Raise :class:`UnsupportedPDE` for what the steppers cannot integrate."""
    if getattr(pde, "is_sde", False):
        raise UnsupportedPDE(f"{type(pde).__name__} is a stochastic PDE (noise ≠ 0); the implicit solvers "
                             f"integrate deterministic equations only: use py-pde's 'explicit' solver")
    if np.iscomplexobj(state.data):
        raise UnsupportedPDE(f"the state of {type(pde).__name__} is complex; the implicit solvers need real "
                             f"fields: split it into real and imaginary parts (two real fields)")
    if not np.issubdtype(state.data.dtype, np.floating):
        raise UnsupportedPDE(f"the state has dtype {state.data.dtype}; the implicit solvers need real floats")


def stencil_sparsity(rhs, y0: np.ndarray, shape: tuple, grid, rng=None) -> sp.csc_matrix:
    """Sparsity of ∂rhs/∂y of a PDE on ``grid`` from its stencil.

    The reach of the stencil (the largest index distance r along any axis through which a
    value influences a rate) is measured by perturbing single cells of a random state near
    y0 (in the interior, at both boundaries of each axis) and seeing which rates change; the
    pattern is then the box of half-width r around every cell, coupling every field to every
    field (conservative: a cross-coupling that vanishes at the probed state is kept), with
    periodic axes wrapped. A PDE whose rate at a cell depends on distant cells (an integral
    term) gets a dense pattern."""
    rng = np.random.default_rng(0) if rng is None else rng
    nfields = int(np.prod(shape[:len(shape) - grid.num_axes])) if len(shape) > grid.num_axes else 1
    gshape = tuple(grid.shape)
    ncells = int(np.prod(gshape))
    scale = max(float(np.max(np.abs(y0))) if y0.size else 0.0, 1.0)
    base = y0 + 1e-3 * scale * rng.uniform(-1, 1, y0.size)
    f0 = np.asarray(rhs(base.reshape(shape), 0.0), float).ravel()
    reach = 0
    probes = [tuple(s // 2 for s in gshape)]
    for ax, s in enumerate(gshape):
        for pos in (0, s - 1):
            c = list(probes[0])
            c[ax] = pos
            probes.append(tuple(c))
    coords = np.indices(gshape).reshape(len(gshape), -1)
    for cell in probes:
        ci = int(np.ravel_multi_index(cell, gshape))
        for fidx in range(nfields):
            y = base.copy()
            j = fidx * ncells + ci
            h = 1e-6 * max(abs(base[j]), scale)
            y[j] += h
            df = np.asarray(rhs(y.reshape(shape), 0.0), float).ravel() - f0
            # a change above the round-off of the rates (their largest magnitude)
            hit = np.abs(df) > 1e-12 * (np.max(np.abs(f0)) + 1e-300)
            if not np.all(np.isfinite(df)):
                hit = np.ones_like(hit)
            cells = np.unique(np.nonzero(hit)[0] % ncells)
            for c in cells:
                d = np.abs(coords[:, c] - np.asarray(cell))
                for ax, s in enumerate(gshape):
                    if grid.periodic[ax]:
                        d[ax] = min(d[ax], s - d[ax])
                reach = max(reach, int(np.max(d)) if d.size else 0)
    return box_pattern(gshape, grid.periodic, reach, nfields)


def box_pattern(gshape, periodic, reach: int, nfields: int) -> sp.csc_matrix:
    """Pattern coupling every cell to the cells within ``reach`` along each axis (periodic
    axes wrapped), every field to every field; field-major order."""
    ncells = int(np.prod(gshape))
    rows = np.arange(ncells)
    coords = np.array(np.unravel_index(rows, gshape))
    offs = np.array(np.meshgrid(*[np.arange(-reach, reach + 1)] * len(gshape), indexing="ij")).reshape(len(gshape), -1)
    R, C = [], []
    for o in offs.T:
        nb = coords + o[:, None]
        ok = np.ones(ncells, bool)
        for ax, s in enumerate(gshape):
            if periodic[ax]:
                nb[ax] %= s
            else:
                ok &= (nb[ax] >= 0) & (nb[ax] < s)
        cols = np.ravel_multi_index(nb[:, ok], gshape)
        R.append(rows[ok])
        C.append(cols)
    R = np.concatenate(R)
    C = np.concatenate(C)
    RR = np.concatenate([R + fi * ncells for fi in range(nfields) for _ in range(nfields)])
    CC = np.concatenate([C + fj * ncells for _ in range(nfields) for fj in range(nfields)])
    n = nfields * ncells
    m = sp.csc_matrix((np.ones(RR.size), (RR, CC)), shape=(n, n))
    m.data[:] = 1.0
    return m


def colour_columns(pattern: sp.csc_matrix) -> np.ndarray:
    """Colour of each column such that no two columns of one colour share a row (a greedy
    distance-2 colouring in natural order, the one scipy uses for ``jac_sparsity``). On the
    box stencil of a grid it finds the (2r + 1)^d × fields colours of the regular pattern
    in the interior; a Jacobian then costs one evaluation per colour."""
    A = sp.csc_matrix(pattern, dtype=bool)
    n = A.shape[1]
    G = (A.T @ A).tocsr()  # columns sharing a row
    colour = np.full(n, -1, int)
    for j in range(n):
        nb = G.indices[G.indptr[j]:G.indptr[j + 1]]
        used = colour[nb]
        used = used[used >= 0]
        c = 0
        if used.size:
            taken = np.zeros(used.max() + 2, bool)
            taken[used] = True
            c = int(np.argmin(taken))
        colour[j] = c
    return colour


def coloured_jacobian(fun, pattern: sp.csc_matrix, atol: np.ndarray):
    """jac(t, y, f0=None) → CSC matrix on ``pattern`` by forward differences, one
    evaluation of fun per colour of :func:`colour_columns`. Step h_j = √ε max(|y_j|,
    atol_j)·sign, rounded so that y_j + h_j − y_j is exact."""
    P = sp.csc_matrix(pattern)
    P.sort_indices()
    colour = colour_columns(P)
    ncol = int(colour.max()) + 1 if colour.size else 0
    groups = [np.nonzero(colour == c)[0] for c in range(ncol)]
    rows = P.indices
    colidx = np.repeat(np.arange(P.shape[1]), np.diff(P.indptr))
    sels = [np.nonzero(colour[colidx] == c)[0] for c in range(ncol)]
    eps = math.sqrt(np.finfo(float).eps)

    def jac(t, y, f0=None):
        y = np.asarray(y, float)
        if f0 is None:
            f0 = fun(t, y)
        h = eps * np.maximum(np.abs(y), atol)
        h = np.where(y >= 0, h, -h)
        yp = y + h
        h = yp - y
        data = np.empty(rows.size)
        yt = y.copy()
        for cols, sel in zip(groups, sels):
            yt[cols] = yp[cols]
            df = fun(t, yt) - f0
            yt[cols] = y[cols]
            data[sel] = df[rows[sel]] / h[colidx[sel]]
        return sp.csc_matrix((data, P.indices, P.indptr), shape=P.shape)

    jac.ncolours = ncol
    return jac


def generic_problem(pde, state, backend, atol: float) -> Problem:
    """The problem of any py-pde PDE: py-pde's compiled rate and a coloured
    finite-difference Jacobian on the grid's stencil (see module docstring)."""
    check_generic(pde, state)
    shape = state.data.shape
    try:
        rhs = backend.make_pde_rhs(pde, state)
    except NotImplementedError as e:
        raise UnsupportedPDE(f"py-pde cannot compile the rate of {type(pde).__name__} ({e})") from None
    grid = state.grid
    nfields = int(np.prod(shape[:len(shape) - grid.num_axes])) if len(shape) > grid.num_axes else 1
    ncells = int(np.prod(grid.shape))
    if nfields * ncells != state.data.size:  # vector/tensor fields: components count as fields
        raise UnsupportedPDE(f"state of shape {shape} does not fit the grid {tuple(grid.shape)}")

    def fun(t, y):
        return np.asarray(rhs(y.reshape(shape), t), float).ravel()

    y0 = np.ravel(state.data).astype(float)
    pattern = stencil_sparsity(rhs, y0, shape, grid)
    atol_v = np.full(y0.size, float(atol))
    jac = coloured_jacobian(fun, pattern, atol_v)
    return Problem(fun=fun, jac=jac, shape=shape, nfields=nfields, ncells=ncells, n_extra=0, atol=atol_v,
                   sparsity=pattern, kinks=np.empty(0), analytic=False,
                   info={"jacobian": "coloured differences", "colours": jac.ncolours})
