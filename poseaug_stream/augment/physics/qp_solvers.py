"""Dense QP solvers for the per-frame force QP of stage 2, behind one small interface.

Every solver minimises ``1/2 x'Hx + g'x`` subject to ``l <= C x <= u`` (general rows; ``l`` may
be -inf) and, optionally, ``lb <= x <= ub`` (box; +-inf where unbounded). One solver object
lives for a whole sequence: the rows' pattern is fixed at construction, ``H``, ``g``, the box
and (for the "power" support form) ``C`` change every frame. Consecutive frames are close, so
the solvers that can warm start do: DAQP keeps its working set (the active set of the previous
frame), ProxQP ("proxqp_warm") restarts from its previous primal, dual and proximal state.

Solvers (``PhysicsConfig.qp_solver``):

- ``daqp``: dual active-set (DAQP, Arnstrom et al. 2022), persistent ``daqp.Model``, warm
  started from the previous frame's active set. The default: fastest here (see BENCHMARKS.md)
  and exact up to its primal tolerance.
- ``proxqp``: ProxQP dense, persistent object, its equality-constrained initial guess every
  frame (optionally the previous primal, ``warm_start``): stage 2 as it was before DAQP.
- ``proxqp_warm``: ProxQP dense, persistent object, ``WARM_START_WITH_PREVIOUS_RESULT`` (its
  whole previous state; ``solve(x, y, z)`` with the previous iterates fails on most frames).
- ``quadprog``: Goldfarb-Idnani dual active set, no state (no warm start in its API).
- ``piqp``: PIQP dense interior point, persistent object (interior points do not warm start).

Packages other than proxsuite are imported on first use; a missing one raises
:class:`~poseaug_stream.errors.MissingExtraError` naming the ``physics`` extra.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from poseaug_stream.augment.physics.config import QP_SOLVERS
from poseaug_stream.errors import MissingExtraError

SOLVER_PACKAGES = {"daqp": "daqp", "proxqp": "proxsuite", "proxqp_warm": "proxsuite", "quadprog": "quadprog",
                   "piqp": "piqp"}
_PROXQP_INF = 1e20             # ProxQP's "no bound"


@dataclass
class QPResult:
    """x, whether the solver reports an optimum, its iteration count."""

    x: np.ndarray
    solved: bool
    iterations: int


def _import(package: str):
    import importlib

    try:
        return importlib.import_module(package)
    except ImportError as exc:
        raise MissingExtraError(package, "physics") from exc


def solver_available(name: str) -> bool:
    """Whether the package behind solver ``name`` can be imported."""
    try:
        _import(SOLVER_PACKAGES[name])
    except MissingExtraError:
        return False
    return True


class QPSolver(ABC):
    """Interface: ``solve(H, g, C, lb, ub) -> QPResult``; ``C`` is None when the rows did not
    change since the previous call, ``lb``/``ub`` None without a box. ``reset()`` forgets every
    warm start (the next solve starts cold)."""

    name = ""

    def __init__(self, C: np.ndarray, l: np.ndarray, u: np.ndarray, box: bool, eps_abs: float, max_iter: int,
                 bounded: np.ndarray | None = None):
        self.bounded = bounded        # variables whose box bounds may be finite (None: any)
        self.C = np.array(C, dtype=np.float64)
        self.l = np.asarray(l, dtype=np.float64)
        self.u = np.asarray(u, dtype=np.float64)
        self.box = bool(box)
        self.eps_abs = float(eps_abs)
        self.max_iter = int(max_iter)
        self.n = self.C.shape[1]

    @abstractmethod
    def solve(self, H, g, C, lb, ub) -> QPResult:
        """Solve this frame's QP (the arrays are not kept: the caller may overwrite them)."""

    def solve_factored(self, R, w, C, lb, ub) -> QPResult:
        """The same QP given as H = R R' and g = R w, R (n, n) lower triangular with a zero
        strict upper triangle (what the force QP's Cholesky gives). Solvers that take H itself
        get it formed here."""
        R = np.asarray(R)
        return self.solve(R @ R.T, R @ w, C, lb, ub)

    def reset(self) -> None:
        pass


def _kron_block(C: np.ndarray) -> np.ndarray | None:
    """B when ``C == kron(I_k, B)`` for some k > 1 (the same rows for every block of variables,
    like the friction pyramid of every contact), else None."""
    m, n = C.shape
    for c in range(1, n):
        k = n // c
        if n % c or k < 2 or m % k:
            continue
        B = C[:m // k, :c]
        if np.array_equal(C, np.kron(np.eye(k), B)):
            return B.copy()
    return None


class DaqpSolver(QPSolver):
    """DAQP through a persistent ``daqp.Model``, given the problem with an identity Hessian.

    With H = L L', g = L w and z = L'x the QP is min 1/2 |z|^2 + w'z s.t. l <= (A L^-T) z <= u
    (A = the general rows and the bounded variables' unit rows), x = L^-T z. The Hessian DAQP
    sees is then always the identity: ``update`` only replaces the rows, the linear term and
    the bounds (updating H makes DAQP re-factorise and re-form every row itself, ~4x the cost
    of the whole solve), and without ``sense`` it keeps the working set of the previous solve,
    i.e. warm starts from the previous frame's active set. When the rows are fixed (``C``
    None), A L^-T is gathered from the few non-zeros of each row (one batched product when
    they are the same block per contact) instead of a dense product. ``solve_factored`` takes
    L and w as they come out of the force QP's Cholesky."""

    name = "daqp"

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._daqp = _import("daqp")
        self._model = None
        bounded = np.arange(self.n) if self.bounded is None else np.asarray(self.bounded)
        self._bounded = bounded if self.box else np.zeros(0, dtype=np.int64)
        nb = len(self._bounded)
        self._l_rows = np.concatenate([np.full(nb, -np.inf), np.where(self.l <= -_PROXQP_INF, -np.inf, self.l)])
        self._u_rows = np.concatenate([np.full(nb, np.inf), np.where(self.u >= _PROXQP_INF, np.inf, self.u)])
        # Row r of A as sum_k coef[r, k] e_{cols[r, k]} (unit rows of the bounded variables first).
        A = np.concatenate([np.eye(self.n)[self._bounded], self.C])
        width = max(1, int((A != 0).sum(axis=1).max()))
        order = np.argsort(A == 0, axis=1, kind="stable")[:, :width]
        coef = np.take_along_axis(A, order, axis=1)
        self._gather = [(order[:, k].copy(), coef[:, k, None].copy()) for k in range(width)]
        self._A = A
        self._kron = _kron_block(self.C)
        from scipy.linalg import blas, lapack

        self._lapack = lapack
        self._blas = blas
        self._Ri = np.zeros((self.n, self.n), order="F")     # its strict upper triangle stays zero
        self._eye = np.eye(self.n)
        self._zero = np.zeros(self.n)
        # Per-frame buffers: DAQP's rows, linear term and bounds (DAQP keeps pointers to the
        # arrays it was last given, so these are overwritten only between solves), the gather's
        # scratch.
        self._M = np.empty((len(A), self.n))
        self._tmp = np.empty((len(A), self.n))
        self._f = np.empty(self.n)

    def solve(self, H, g, C, lb, ub) -> QPResult:
        L, info = self._lapack.dpotrf(H, lower=1, clean=1)
        if info != 0:
            return QPResult(np.full(self.n, np.nan), False, 0)
        return self.solve_factored(L, self._lapack.dtrtrs(L, g, lower=1)[0], C, lb, ub)

    def solve_factored(self, R, w, C, lb, ub) -> QPResult:
        # With H = R R' and g = R w: y = R'x + w, x = R^-T (y - w), x0 = -R^-T w.
        Ri = self._lower_inverse(R)
        if Ri is None:
            return QPResult(np.full(self.n, np.nan), False, 0)
        Lt = Ri.T                             # row k: e_k' R^-T (Fortran Ri: C-contiguous rows)
        M = self._M
        if C is not None:
            self.C = C
            self._A[len(self._bounded):] = C
            np.matmul(self._A, Lt, out=M)
        elif self._kron is not None:
            # The rows are kron(I, B) (one block B per contact): A L^-T is B times each block
            # of rows of L^-T, one batched product; the bounded variables' rows are rows of L^-T.
            nb = len(self._bounded)
            if nb:
                Lt.take(self._bounded, axis=0, out=M[:nb])
            B = self._kron
            np.matmul(B, Lt.reshape(-1, B.shape[1], self.n), out=M[nb:].reshape(-1, B.shape[0], self.n))
        else:
            tmp = self._tmp
            for k, (cols, coef) in enumerate(self._gather):
                out = M if k == 0 else tmp
                np.take(Lt, cols, axis=0, out=out)
                out *= coef
                if k:
                    M += tmp
        # In z = R'x the QP is min 1/2 |z|^2 + w'z s.t. l <= M z <= u: DAQP's Hessian is the
        # identity, its linear term w, and only the bounded variables' bounds change.
        nb = len(self._bounded)
        bu, bl = self._u_rows, self._l_rows
        if nb:
            bu[:nb], bl[:nb] = ub[self._bounded], lb[self._bounded]
        f = self._f
        f[:] = w
        if self._model is None:
            self._model = self._daqp.Model()
            s = self._model.settings
            s["primal_tol"] = self.eps_abs
            s["iter_limit"] = self.max_iter
            self._model.settings = s
            flag, _ = self._model.setup(self._eye, f, M, bu, bl)
            if flag < 0:
                self._model = None
                return QPResult(np.full(self.n, np.nan), False, 0)
        else:
            self._model.update(f=f, A=M, bupper=bu, blower=bl)
        z, _, flag, info = self._model.solve()
        return QPResult(Lt @ z, bool(flag > 0), int(info["iterations"]))

    def _lower_inverse(self, R):
        """R^-1 of a lower triangular R (Fortran order), None when singular. In two halves,
        [[A, 0], [C, D]]^-1 = [[A^-1, 0], [-D^-1 C A^-1, D^-1]]: LAPACK's dtrtri is unblocked
        (matrix-vector steps) below its block size, so two half-size inversions and two matrix
        products take ~0.6x the time of one dtrtri at this size."""
        n = R.shape[0]
        k = n // 2
        lapack = self._lapack
        if k < 8:
            Ri, info = lapack.dtrtri(R, lower=1)
            return Ri if info == 0 else None
        Ai, info_a = lapack.dtrtri(R[:k, :k], lower=1)
        Di, info_d = lapack.dtrtri(R[k:, k:], lower=1)
        if info_a != 0 or info_d != 0:
            return None
        out = self._Ri
        out[:k, :k] = Ai
        out[k:, k:] = Di
        out[k:, :k] = self._blas.dgemm(-1.0, Di, self._blas.dgemm(1.0, R[k:, :k], Ai))
        return out

    def reset(self) -> None:
        self._model = None


class ProxQPSolver(QPSolver):
    """ProxQP dense with one persistent object. ``warm`` False: ProxQP's equality-constrained
    initial guess every frame, or the previous primal when ``primal_warm_start`` (today's
    default and option). ``warm`` True: ProxQP's previous result (primal, duals, penalties)."""

    name = "proxqp"

    def __init__(self, *args, mu_in: float = 1e-2, primal_warm_start: bool = False, warm: bool = False, **kwargs):
        super().__init__(*args, **kwargs)
        import proxsuite

        self._px = proxsuite
        self.warm = bool(warm)
        self.primal_warm_start = bool(primal_warm_start)
        self.name = "proxqp_warm" if warm else "proxqp"
        self.mu_in = mu_in
        self.qp = make_dense_qp(self.n, 0, self.C.shape[0], box_constraints=self.box)[0]
        self._A, self._b = pad_equalities(None, None, self.n)
        self._configure()
        self._initialised = False
        self._prev: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def _configure(self) -> None:
        s = self.qp.settings
        s.eps_abs = self.eps_abs
        s.eps_rel = 0.0
        s.max_iter = self.max_iter
        s.default_mu_in = self.mu_in
        s.verbose = False

    def _init(self, H, g, lb, ub) -> None:
        if self.box:
            self.qp.init(H, g, self._A, self._b, self.C, self.l, self.u, lb, ub)
        else:
            self.qp.init(H, g, self._A, self._b, self.C, self.l, self.u)
        self._initialised = True

    def _run(self) -> bool:
        guess = self._px.proxqp.InitialGuess
        s = self.qp.settings
        if self._prev is not None and self.warm:
            # ProxQP's whole previous state (primal, duals, proximal parameters). Passing the
            # previous (x, y, z) to solve() with WARM_START instead fails on nearly every frame
            # here (max_iter, then stuck at mu_in ~1e-8).
            s.initial_guess = guess.WARM_START_WITH_PREVIOUS_RESULT
            self.qp.solve()
        elif self._prev is not None and self.primal_warm_start:
            s.initial_guess = guess.WARM_START
            self.qp.solve(self._prev[0], None, None)
        else:
            # Nothing to start from (first frame, after a failure): ProxQP's own initial guess.
            s.initial_guess = guess.EQUALITY_CONSTRAINED_INITIAL_GUESS
            self.qp.solve()
        return self.qp.results.info.status == self._px.proxqp.QPSolverOutput.PROXQP_SOLVED

    def solve(self, H, g, C, lb, ub) -> QPResult:
        if C is not None:
            self.C = C
        if not self._initialised:
            self._init(H, g, lb, ub)
        elif self.box:
            self.qp.update(H=H, g=g, C=C, l_box=lb, u_box=ub)
        else:
            self.qp.update(H=H, g=g, C=C)
        solved = self._run()
        res = self.qp.results
        # ProxQP's warm start takes the duals of the general rows only (z also holds the box's).
        self._prev = (res.x.copy(), res.y.copy(), res.z[:self.C.shape[0]].copy()) if solved else None
        return QPResult(res.x.copy(), bool(solved), int(res.info.iter))

    def reset(self) -> None:
        self._initialised = False
        self._prev = None
        if self.warm:
            # A failed warm-started solve leaves its penalties (mu_in ~1e-8) in the results,
            # and init() keeps them: only a new object starts afresh.
            self.qp = make_dense_qp(self.n, 0, self.C.shape[0], box_constraints=self.box)[0]
            self._configure()


class QuadprogSolver(QPSolver):
    """quadprog (Goldfarb-Idnani): stateless, ``C^T x >= b`` form with only the finite rows."""

    name = "quadprog"

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._qp = _import("quadprog")

    def solve(self, H, g, C, lb, ub) -> QPResult:
        C = self.C if C is None else C
        blocks, rhs = [], []
        up = self.u < _PROXQP_INF
        lo = self.l > -_PROXQP_INF
        blocks.append(-C[up]); rhs.append(-self.u[up])
        if lo.any():
            blocks.append(C[lo]); rhs.append(self.l[lo])
        if self.box:
            eye = np.eye(self.n)
            bu, bl = ub < _PROXQP_INF, lb > -_PROXQP_INF
            blocks.append(-eye[bu]); rhs.append(-ub[bu])
            if bl.any():
                blocks.append(eye[bl]); rhs.append(lb[bl])
        A = np.concatenate(blocks)
        try:
            x, _, _, it, _, _ = self._qp.solve_qp(np.ascontiguousarray(H), -np.asarray(g, dtype=np.float64),
                                                  np.ascontiguousarray(A.T), np.concatenate(rhs), 0)
        except ValueError:             # "constraints are inconsistent" / "matrix G is not positive definite"
            return QPResult(np.full(self.n, np.nan), False, 0)
        return QPResult(np.asarray(x, dtype=np.float64), True, int(it[0]))


class PiqpSolver(QPSolver):
    """PIQP dense interior point with a persistent solver object (``setup`` once, ``update``)."""

    name = "piqp"

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._piqp = _import("piqp")
        self._solver = None
        self._hl = np.where(self.l <= -_PROXQP_INF, -np.inf, self.l)
        self._hu = np.where(self.u >= _PROXQP_INF, np.inf, self.u)

    @staticmethod
    def _inf(x, sign):
        return None if x is None else np.where(np.abs(x) >= _PROXQP_INF, sign * np.inf, x)

    def solve(self, H, g, C, lb, ub) -> QPResult:
        if C is not None:
            self.C = C
        P = np.asfortranarray(H)
        xl, xu = (self._inf(lb, -1.0), self._inf(ub, 1.0)) if self.box else (None, None)
        if self._solver is None:
            self._solver = self._piqp.DenseSolver()
            s = self._solver.settings
            s.eps_abs = self.eps_abs
            s.eps_rel = 0.0
            s.max_iter = self.max_iter
            s.verbose = False
            self._solver.setup(P, g, None, None, np.asfortranarray(self.C), self._hl, self._hu, xl, xu)
        elif C is not None:
            self._solver.update(P=P, c=g, G=np.asfortranarray(self.C), x_l=xl, x_u=xu)
        else:
            self._solver.update(P=P, c=g, x_l=xl, x_u=xu)
        status = self._solver.solve()
        res = self._solver.result
        return QPResult(np.array(res.x, dtype=np.float64), status == self._piqp.PIQP_SOLVED, int(res.info.iter))

    def reset(self) -> None:
        self._solver = None


def make_dense_qp(n: int, n_eq: int, n_in: int, box_constraints: bool = False):
    """A dense ProxQP object with ``max(n_eq, 1)`` equality rows: the one place that guards
    against ``n_eq = 0`` (reported to crash proxsuite 0.8's dense backend). Returns the QP and
    the number of rows to pass as ``A``/``b``; when padded, pass :func:`pad_equalities` of the
    real rows."""
    import proxsuite

    n_rows = max(int(n_eq), 1)
    return proxsuite.proxqp.dense.QP(int(n), n_rows, int(n_in), bool(box_constraints)), n_rows


def pad_equalities(A: np.ndarray | None, b: np.ndarray | None, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The equality rows as given, or one ``0 . x = 0`` row when there are none."""
    if A is None or A.shape[0] == 0:
        return np.zeros((1, n)), np.zeros(1)
    return A, b


def make_solver(name: str, C: np.ndarray, l: np.ndarray, u: np.ndarray, box: bool, eps_abs: float, max_iter: int,
                mu_in: float = 1e-2, primal_warm_start: bool = False, bounded: np.ndarray | None = None) -> QPSolver:
    """The solver ``name`` (one of :data:`QP_SOLVERS`) for rows ``l <= C x <= u`` (and a box;
    ``bounded``: the variables whose box bounds may be finite, None for any)."""
    args = (C, l, u, box)
    kw = {"eps_abs": eps_abs, "max_iter": max_iter, "bounded": bounded}
    if name == "daqp":
        return DaqpSolver(*args, **kw)
    if name in ("proxqp", "proxqp_warm"):
        return ProxQPSolver(*args, mu_in=mu_in, primal_warm_start=primal_warm_start, warm=name == "proxqp_warm", **kw)
    if name == "quadprog":
        return QuadprogSolver(*args, **kw)
    if name == "piqp":
        return PiqpSolver(*args, **kw)
    raise ValueError(f"qp_solver must be one of {QP_SOLVERS}, got {name!r}")
