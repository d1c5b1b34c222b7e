"""The PETSc side of the pressure solve: a Mat built from CSR with exact preallocation each step,
one reused KSP, per-solve statistics and a clear error when a solve fails.

Defaults (set on the objects before ``setFromOptions``, so the command line overrides them):
GMRES + ILU(0), rtol 1e-6, atol 1e-15, max_it 10000. On more than one rank ``-pc_type ilu``
(sequential only in PETSc) becomes block Jacobi with ILU(0) blocks, and this is said once.
A solve that the KSP reports as diverged is retried once with a direct LU (a warning on stderr;
the solve keeps the KSP's negative reason, is marked ``direct_fallback`` and counts as a Krylov
failure in the summary); only if that fails too is PressureSolveError raised.
``-isph_no_direct_fallback`` switches the retry off (the first failure is then fatal).
Two switches for solver studies (bench/solver_options.py): ``-isph_cold_start`` starts every
solve from zero instead of the previous step's pressure, and ``-isph_reuse_pc N`` rebuilds the
preconditioner only every N solves (the ILU or AMG of an earlier step's matrix preconditions
the later ones; rebuilt whenever the matrix size changes).
"""
import time
from dataclasses import asdict, dataclass

import numpy as np

from .petsc_setup import FORWARDED, init_petsc, user_options

DEFAULTS = {"ksp_type": "gmres", "pc_type": "ilu", "rtol": 1e-6, "atol": 1e-15, "max_it": 10000}


class PressureSolveError(RuntimeError):
    """The KSP did not converge; the message names PETSc's reason and what to try."""


@dataclass
class SolveStats:
    """The record of one pressure solve (a row of the output's /solver group)."""
    iterations: int
    reason: int
    reason_name: str
    residual_norm: float        # the norm the KSP tested (preconditioned by default)
    true_residual_norm: float   # ||b - A x||_2 of the equilibrated system
    rhs_norm: float
    setup_time_s: float         # Mat creation + PC set-up (e.g. the ILU factorisation)
    solve_time_s: float
    n_rows: int
    nnz: int
    # 1 where the Krylov solve failed and the direct LU fallback solved the system instead;
    # ``reason`` stays the Krylov solver's own (negative) reason then: a rescued solve is not a
    # converged one
    direct_fallback: int = 0

    @property
    def krylov_converged(self):
        """True if the configured Krylov solver itself converged (a positive reason)."""
        return self.reason > 0

    def as_dict(self):
        """The fields as a dict."""
        return asdict(self)


def _reason_names(PETSc):
    """{value: name} of PETSc's KSP converged and diverged reasons."""
    R = PETSc.KSP.ConvergedReason
    return {getattr(R, k): k for k in dir(R) if k.isupper() or k.startswith(("CONVERGED", "DIVERGED"))}


class PressureSolver:
    """One KSP on ``comm`` reused for every pressure solve of a run (collective)."""

    def __init__(self, comm=None, log=None):
        PETSc = init_petsc()
        self.PETSc = PETSc
        self.comm = comm or PETSc.COMM_WORLD
        self.log = log or (lambda msg: None)
        self._names = _reason_names(PETSc)
        self._A = None
        opts = PETSc.Options()
        given = user_options()
        if self.comm.getSize() > 1 and given.get("pc_type", DEFAULTS["pc_type"]) == "ilu":
            # PCILU works on sequential matrices only; block Jacobi with ILU(0) blocks is
            # PETSc's parallel form of the same preconditioner.
            opts["pc_type"] = "bjacobi"
            if "sub_pc_type" not in given:
                opts["sub_pc_type"] = "ilu"
            for k in [k for k in given if k.startswith("pc_factor_")]:
                # ILU settings for the serial PC (e.g. -pc_factor_levels 1) go to the blocks
                opts["sub_" + k] = given[k]
                opts.delValue(k)
                FORWARDED.add(k)
            if self.comm.getRank() == 0:
                what = "-pc_type ilu" if "pc_type" in given else "the default ILU(0)"
                self.log(f"note: {what} is sequential in PETSc; using -pc_type bjacobi "
                         f"-sub_pc_type {opts.getString('sub_pc_type')} (ILU blocks per rank) on "
                         f"{self.comm.getSize()} ranks; -pc_type asm, gamg or hypre are the "
                         "other parallel choices")
        self.ksp = self._make_ksp()
        # a failed Krylov solve is retried once with a direct LU
        self.fallback = not opts.getBool("isph_no_direct_fallback", False)
        self.cold_start = opts.getBool("isph_cold_start", False)
        self.reuse_pc = max(1, opts.getInt("isph_reuse_pc", 1))
        self._pc_age = 0
        self._lu = None

    def _make_ksp(self):
        """A KSP with our defaults, then the options database on top (the command line wins)."""
        PETSc = self.PETSc
        ksp = PETSc.KSP().create(self.comm)
        ksp.setType(DEFAULTS["ksp_type"])
        ksp.getPC().setType(DEFAULTS["pc_type"] if self.comm.getSize() == 1 else "bjacobi")
        ksp.setTolerances(rtol=DEFAULTS["rtol"], atol=DEFAULTS["atol"], max_it=DEFAULTS["max_it"])
        ksp.setFromOptions()
        return ksp

    @property
    def ksp_type(self):
        """The KSP type in use (after the options database)."""
        return self.ksp.getType()

    @property
    def pc_type(self):
        """The preconditioner type in use (after the options database)."""
        return self.ksp.getPC().getType()

    def tolerances(self):
        """The KSP's tolerances: {"rtol", "atol", "dtol", "max_it"}."""
        rtol, atol, dtol, max_it = self.ksp.getTolerances()
        return {"rtol": rtol, "atol": atol, "dtol": dtol, "max_it": max_it}

    def solve(self, indptr, cols, vals, rhs, row_start, n_global, x0=None, where=""):
        """Solves A x = rhs for this rank's rows row_start..row_start+len(rhs)-1 of the
        n_global x n_global system given as local CSR with global column ids; x [Pa], x0 the
        initial guess. Returns (x, stats); raises PressureSolveError on divergence. Collective."""
        PETSc = self.PETSc
        nloc = rhs.shape[0]
        t0 = time.perf_counter()
        csr = (indptr.astype(PETSc.IntType), cols.astype(PETSc.IntType), vals)
        sizes = ((nloc, n_global), (nloc, n_global))
        A = PETSc.Mat().createAIJ(size=sizes, csr=csr, comm=self.comm)
        A.assemble()
        fresh_pc = self._pc_age % self.reuse_pc == 0
        if self._A is not None:
            if self._A.getSizes() != A.getSizes():
                # a new system size (particles lost, rows reclassified): a new KSP, since some
                # preconditioners (GAMG in PETSc 3.18) refuse a resized operator even after
                # KSPReset
                self.ksp.destroy()
                self.ksp = self._make_ksp()
                fresh_pc = True
            self._A.destroy()
        self._A = A
        self._pc_age = 1 if fresh_pc else self._pc_age + 1
        b = A.createVecLeft()
        b.setArray(rhs)
        x = A.createVecRight()
        if x0 is not None and not self.cold_start:
            x.setArray(x0)
            self.ksp.setInitialGuessNonzero(True)
        self.ksp.getPC().setReusePreconditioner(not fresh_pc)
        self.ksp.setOperators(A)
        self.ksp.setUp()
        t1 = time.perf_counter()
        self.ksp.solve(b, x)
        t2 = time.perf_counter()
        reason = int(self.ksp.getConvergedReason())
        r = b.duplicate()
        A.mult(x, r)
        r.aypx(-1.0, b)
        stats = SolveStats(iterations=int(self.ksp.getIterationNumber()), reason=reason,
                           reason_name=self._names.get(reason, str(reason)),
                           residual_norm=float(self.ksp.getResidualNorm()),
                           true_residual_norm=float(r.norm()), rhs_norm=float(b.norm()),
                           setup_time_s=t1 - t0, solve_time_s=t2 - t1, n_rows=int(A.getSize()[0]),
                           nnz=int(A.getInfo()["nz_used"]))
        if reason < 0 and self.fallback:
            # the configured Krylov solve failed (e.g. GMRES+ILU(0) stagnating on a violent
            # splash): solve this one system with a direct LU instead, say so, and count it
            first = stats.reason_name
            solution, ok = self._direct_solve(A, b, x, r)
            if ok:
                stats.direct_fallback = 1
                stats.reason_name = f"DIRECT_LU_AFTER_{first}"
                stats.true_residual_norm = float(r.norm())
                stats.solve_time_s = time.perf_counter() - t1
                self.log(f"warning: pressure solve {where}: ksp {self.ksp_type}/{self.pc_type} "
                         f"{first} after {stats.iterations} iterations; solved with a direct LU "
                         f"instead (true residual {stats.true_residual_norm:.2e}). Such "
                         "fallbacks are counted in the summary (solver.direct_fallbacks).")
                for v in (b, x, r):
                    v.destroy()
                return solution, stats
        solution = x.getArray().copy()
        for v in (b, x, r):
            v.destroy()
        if reason < 0:
            if self.fallback:
                hint = ("The direct LU fallback failed too, so the matrix is singular or the "
                        "source is not finite: the flow has likely blown up already (see the "
                        "previous steps' warnings and u_max); a smaller time step or "
                        "--retry-half-dt N may help.")
            else:
                hint = ("Try a stronger preconditioner (-pc_type ilu or hypre), a larger "
                        "-ksp_max_it, a looser -ksp_rtol, or the direct LU fallback (on unless "
                        "-isph_no_direct_fallback).")
            raise PressureSolveError(
                f"pressure solve {where}did not converge: {stats.reason_name} after "
                f"{stats.iterations} iterations (residual {stats.residual_norm:.3e}, "
                f"||b|| {stats.rhs_norm:.3e}, ksp {self.ksp_type}, pc {self.pc_type}). " + hint)
        return solution, stats

    def _direct_solve(self, A, b, x, r):
        """x = A^{-1} b by LU (PETSc's own on one rank, MUMPS on several); returns (x, ok) with r
        the residual b - A x."""
        PETSc = self.PETSc
        if self._lu is None:
            ksp = PETSc.KSP().create(self.comm)
            ksp.setOptionsPrefix("isph_fallback_")
            ksp.setType("preonly")
            pc = ksp.getPC()
            pc.setType("lu")
            if self.comm.getSize() > 1:
                pc.setFactorSolverType("mumps")
            self._lu = ksp
        self._lu.reset()
        self._lu.setOperators(A)
        try:
            self._lu.solve(b, x)
        except PETSc.Error:
            return None, False
        A.mult(x, r)
        r.aypx(-1.0, b)
        ok = bool(np.isfinite(r.norm())) and r.norm() <= max(1e-6 * b.norm(), 1e-12)
        return x.getArray().copy(), ok

    def destroy(self):
        """Frees the PETSc objects (the last matrix and the KSP)."""
        if self._A is not None:
            self._A.destroy()
            self._A = None
        self.ksp.destroy()
