"""ODE solvers with root finding that advance a Model Exchange instance over one communication step.

An integrator works on a ``ContinuousModel`` (the FMU seen as ``x' = f(t, x)`` with event indicators
``z(t, x)``) and has one call, ``advance(t0, t1) -> (reached, roots)``: integrate from the model's current
states at ``t0`` towards ``t1`` and stop at ``t1`` or at the first instant where an indicator changes sign
(``roots``: the indices of those that did; empty when it reached ``t1``).  The model is left at the instant
reached, with the states there.  Each call starts the solver afresh from the model's states (a restart, as
after every event in FMI), so that repeating a step from a restored state gives the same result bit for bit
— what the master's rollback relies on.

* ``CVodeIntegrator`` — SUNDIALS CVODE (BDF, dense Newton) through FMPy's bindings, with its root finding;
  the step ends exactly at ``t1`` (CVodeSetStopTime).
* ``ScipyIntegrator`` — ``scipy.integrate.solve_ivp`` (DOP853 by default) with terminal event functions.

Tolerances: relative ``relative_tolerance``, absolute that times each state's nominal value (as FMPy does).
A callback that raises (an FMU call that failed) makes the solver stop; ``advance`` raises it again.
"""

from __future__ import annotations

import ctypes
import math
from dataclasses import asdict, dataclass

import numpy as np

METHODS = ("cvode", "scipy")
DEFAULT_RELATIVE_TOLERANCE = 1e-10
MAX_SOLVER_STEPS = 100_000  # internal steps within one communication step


@dataclass(frozen=True)
class IntegratorOptions:
    """How the master integrates Model Exchange instances: ``method`` "cvode" or "scipy" (``scipy_method``:
    any of solve_ivp's), ``relative_tolerance`` (None: the FMU's DefaultExperiment tolerance where it declares
    one, else ``DEFAULT_RELATIVE_TOLERANCE``)."""

    method: str = "cvode"
    relative_tolerance: float | None = None
    scipy_method: str = "DOP853"

    def __post_init__(self):
        if self.method not in METHODS:
            raise ValueError(f"integrator method = {self.method!r}; allowed: {', '.join(METHODS)}")
        tolerance = self.relative_tolerance
        if tolerance is not None and not (math.isfinite(tolerance) and 0 < tolerance < 1):
            raise ValueError(f"relative_tolerance = {tolerance!r}; allowed: a number between 0 and 1")

    def as_kwargs(self) -> dict:
        return asdict(self)


class ContinuousModel:
    """What an integrator needs of the FMU (implemented by the Model Exchange instance): ``nx`` states, ``nz``
    indicators, and calls that take and fill C arrays of doubles."""

    nx: int
    nz: int

    def set_time(self, t: float) -> None: ...
    def set_states(self, x) -> None: ...
    def get_states(self, x) -> None: ...
    def get_derivatives(self, dx) -> None: ...
    def get_indicators(self, z) -> None: ...
    def get_nominals(self, nominal) -> None: ...


class SolverFailure(RuntimeError):
    """The solver could not advance (too many steps, a step size that vanished, ...)."""


class CVodeIntegrator:
    """CVODE with root finding; one solver memory per instance, re-initialised at every ``advance``."""

    def __init__(self, model: ContinuousModel, relative_tolerance: float):
        from fmpy.sundials import (  # noqa: F401
            cvode,
            cvode_ls,
            nvector_serial,
            sundials_context,
            sundials_linearsolver,
            sundials_matrix,
            sundials_nvector,
            sundials_types,
        )
        from fmpy.sundials.libraries import sundials_cvode
        from fmpy.sundials.sunlinsol_dense import SUNLinSol_Dense
        from fmpy.sundials.sunmatrix_dense import SUNDenseMatrix

        self._cv = cvode
        self.model = model
        self.rhs_calls = 0
        self.nx = max(model.nx, 1)  # a model without states gets one that stays put (its indicators still count)
        self._error: BaseException | None = None
        self._message = ""
        self._ctx = sundials_types.SUNContext()
        self._check(sundials_context.SUNContext_Create(sundials_types.SUN_COMM_NULL, ctypes.byref(self._ctx)),
                    "SUNContext_Create")
        self._y = nvector_serial.N_VNew_Serial(self.nx, self._ctx)
        self._abstol = nvector_serial.N_VNew_Serial(self.nx, self._ctx)
        self._y_data = nvector_serial.NV_DATA_S(self._y)
        self._abstol_data = nvector_serial.NV_DATA_S(self._abstol)
        self.relative_tolerance = relative_tolerance
        self._memory = cvode.CVodeCreate(cvode.CV_BDF, self._ctx)
        self._rhs = cvode.CVRhsFn(self._derivatives)
        self._roots = cvode.CVRootFn(self._indicators)
        self._handler = sundials_types.SUNErrHandlerFn(self._on_error)
        self._load_states()
        self._check(cvode.CVodeInit(self._memory, self._rhs, 0.0, self._y), "CVodeInit")
        self._check(cvode.CVodeSVtolerances(self._memory, relative_tolerance, self._abstol), "CVodeSVtolerances")
        if model.nz:
            self._check(cvode.CVodeRootInit(self._memory, model.nz, self._roots), "CVodeRootInit")
        self._matrix = SUNDenseMatrix(self.nx, self.nx, self._ctx)
        self._solver = SUNLinSol_Dense(self._y, self._matrix, self._ctx)
        self._check(cvode_ls.CVodeSetLinearSolver(self._memory, self._solver, self._matrix), "CVodeSetLinearSolver")
        self._check(cvode.CVodeSetMaxNumSteps(self._memory, MAX_SOLVER_STEPS), "CVodeSetMaxNumSteps")
        self._check(cvode.CVodeSetNoInactiveRootWarn(self._memory), "CVodeSetNoInactiveRootWarn")
        self._check(sundials_context.SUNContext_PushErrHandler(self._ctx, self._handler, None),
                    "SUNContext_PushErrHandler")
        self._set_stop_time = sundials_cvode.CVodeSetStopTime
        self._set_stop_time.argtypes = [ctypes.c_void_p, ctypes.c_double]
        self._set_stop_time.restype = ctypes.c_int
        self._root_info = (ctypes.c_int * max(model.nz, 1))()

    def _check(self, flag: int, call: str) -> None:
        if flag < 0:
            raise SolverFailure(f"{call} failed (CVODE flag {flag}){': ' + self._message if self._message else ''}")

    def _on_error(self, line, function, file, message, code, user_data, context) -> None:
        self._message = (message or b"").decode("utf-8", "replace")

    def _load_states(self) -> None:
        """The model's states (and, scaled by its nominals, the absolute tolerances) into the solver's vectors."""
        if self.model.nx:
            self.model.get_states(self._y_data)
            self.model.get_nominals(self._abstol_data)
            for i in range(self.nx):
                self._abstol_data[i] = abs(self._abstol_data[i] or 1.0) * self.relative_tolerance
        else:
            self._y_data[0] = 0.0
            self._abstol_data[0] = 1.0

    def _derivatives(self, t, y, ydot, _user_data) -> int:
        try:
            self.rhs_calls += 1
            self.model.set_time(t)
            data = self._cv_data(ydot)
            if self.model.nx:
                self.model.set_states(self._cv_data(y))
                self.model.get_derivatives(data)
            else:
                data[0] = 0.0
            return 0
        except BaseException as error:  # noqa: BLE001 - handed back to the caller of advance
            self._error = error
            return -1

    def _indicators(self, t, y, gout, _user_data) -> int:
        try:
            self.model.set_time(t)
            if self.model.nx:
                self.model.set_states(self._cv_data(y))
            self.model.get_indicators(gout)
            return 0
        except BaseException as error:  # noqa: BLE001
            self._error = error
            return -1

    @staticmethod
    def _cv_data(vector):
        from fmpy.sundials.nvector_serial import NV_DATA_S

        return NV_DATA_S(vector)

    def advance(self, t0: float, t1: float) -> tuple[float, list[int]]:
        cv = self._cv
        self._load_states()
        self._error, self._message = None, ""
        self._check(cv.CVodeReInit(self._memory, t0, self._y), "CVodeReInit")
        self._check(self._set_stop_time(self._memory, t1), "CVodeSetStopTime")
        reached = ctypes.c_double(t0)
        flag = cv.CVode(self._memory, t1, self._y, ctypes.byref(reached), cv.CV_NORMAL)
        if self._error is not None:
            error, self._error = self._error, None
            raise error
        if flag < 0:
            raise SolverFailure(f"CVODE could not advance from t = {t0!r} to {t1!r} s (flag {flag})"
                                + (f": {self._message}" if self._message else ""))
        roots = []
        if flag == cv.CV_ROOT_RETURN:
            self._check(cv.CVodeGetRootInfo(self._memory, self._root_info), "CVodeGetRootInfo")
            roots = [i for i in range(self.model.nz) if self._root_info[i] != 0]
        when = reached.value if roots else t1
        self.model.set_time(when)
        if self.model.nx:
            self.model.set_states(self._y_data)
        return when, roots

    def __del__(self):
        cv = getattr(self, "_cv", None)
        if cv is None or not getattr(self, "_memory", None):
            return
        try:
            from fmpy.sundials.libraries import sundials_core
            from fmpy.sundials.nvector_serial import N_VDestroy_Serial

            cv.CVodeFree(ctypes.byref(ctypes.c_void_p(self._memory)))
            self._memory = None
            sundials_core.SUNLinSolFree(ctypes.c_void_p(self._solver))
            sundials_core.SUNMatDestroy(ctypes.c_void_p(self._matrix))
            N_VDestroy_Serial(self._y)
            N_VDestroy_Serial(self._abstol)
            sundials_core.SUNContext_Free(ctypes.byref(self._ctx))
        except Exception:  # noqa: BLE001 - at interpreter exit the bindings may be gone
            pass


class ScipyIntegrator:
    """``scipy.integrate.solve_ivp`` with one terminal event function per indicator (its dense output locates the
    crossing to machine precision)."""

    def __init__(self, model: ContinuousModel, relative_tolerance: float, method: str = "DOP853"):
        self.model = model
        self.method = method
        self.relative_tolerance = relative_tolerance
        self.rhs_calls = 0
        self.nx = max(model.nx, 1)
        self._x = (ctypes.c_double * self.nx)()
        self._dx = (ctypes.c_double * self.nx)()
        self._z = (ctypes.c_double * max(model.nz, 1))()
        self._z_at = None
        nominals = (ctypes.c_double * self.nx)()
        if model.nx:
            model.get_nominals(nominals)
        self._atol = np.array([abs(n or 1.0) * relative_tolerance for n in nominals])

    def _apply(self, t, y) -> None:
        self.model.set_time(t)
        if self.model.nx:
            self._x[:] = y
            self.model.set_states(self._x)

    def _derivatives(self, t, y):
        self.rhs_calls += 1
        if not self.model.nx:
            return np.zeros(1)
        self._apply(t, y)
        self.model.get_derivatives(self._dx)
        return np.array(self._dx[:])

    def _indicator(self, index: int, t0: float, start: list[float]):
        """Indicator ``index`` as a solve_ivp event; at ``t0`` an indicator at exactly zero counts with the sign
        it takes just after (``start``), so that leaving zero is not an event at ``t0`` (CVODE ignores roots at
        its initial point too; solve_ivp would report one there, or fail in its root search)."""
        def value(t, y):
            key = (t, tuple(y))
            if self._z_at != key:
                self._apply(t, y)
                self.model.get_indicators(self._z)
                self._z_at = key
            found = self._z[index]
            return start[index] if t == t0 and found == 0.0 else found

        value.terminal = True
        return value

    def _signs_just_after(self, t0: float, y0: np.ndarray, span: float) -> list[float]:
        """The indicators a hair after ``t0`` (one explicit Euler step of 1e-9 of the step), where they are 0 at
        ``t0``: their value, else a tiny one of their coming sign."""
        self._apply(t0, y0)
        self.model.get_indicators(self._z)
        now = list(self._z[:self.model.nz])
        if all(value != 0.0 for value in now):
            return now
        delta = 1e-9 * span
        y1 = y0 + delta * self._derivatives(t0, y0)
        self._apply(t0 + delta, y1)
        self.model.get_indicators(self._z)
        return [value if value != 0.0 else math.copysign(5e-324, after) if after != 0.0 else 5e-324
                for value, after in zip(now, self._z[:self.model.nz])]

    def advance(self, t0: float, t1: float) -> tuple[float, list[int]]:
        from scipy.integrate import solve_ivp

        if self.model.nx:
            self.model.get_states(self._x)
        y0 = np.array(self._x[:]) if self.model.nx else np.zeros(1)
        start = self._signs_just_after(t0, y0, t1 - t0) if self.model.nz else []
        self._z_at = None
        events = [self._indicator(i, t0, start) for i in range(self.model.nz)]
        solution = solve_ivp(self._derivatives, (t0, t1), y0, method=self.method, rtol=self.relative_tolerance,
                             atol=self._atol, events=events or None, dense_output=bool(events))
        if solution.status < 0:
            raise SolverFailure(f"solve_ivp ({self.method}) could not advance from t = {t0!r} to {t1!r} s: "
                                f"{solution.message}")
        roots, when, y = [], t1, solution.y[:, -1]
        if solution.status == 1:
            found = [(float(times[0]), i) for i, times in enumerate(solution.t_events) if len(times)]
            when = min(found)[0]
            roots = [i for t, i in found if t == when]
            when, y = self._past_the_root(solution.sol, when, t1, roots, start)
        self._apply(when, y)
        return when, roots

    def _past_the_root(self, dense, when: float, t1: float, roots: list[int], start: list[float]):
        """The root as solve_ivp's search leaves it may lie a few ulps before the crossing: moved on (by ulps,
        doubling) until every indicator in ``roots`` is on its new side, as CVODE returns it."""
        step = 4 * 2.220446049250313e-16 * max(1.0, abs(when))
        for _ in range(60):
            y = dense(when)
            self._apply(when, y)
            self.model.get_indicators(self._z)
            if all((self._z[i] > 0) != (start[i] > 0) for i in roots) or when >= t1:
                return when, y
            when, step = min(when + step, t1), 2 * step
        return when, y


def make_integrator(model: ContinuousModel, options: IntegratorOptions, relative_tolerance: float):
    if options.method == "scipy":
        return ScipyIntegrator(model, relative_tolerance, options.scipy_method)
    return CVodeIntegrator(model, relative_tolerance)
