"""Exceptions shared by the numerical modules."""

from __future__ import annotations

import math

import numpy as np


class NumericalInstabilityError(RuntimeError):
    """A field became non-finite or left its physical bounds.

    Carries which field, where (grid index and position in m, or particle
    index) and when (simulated seconds), so a failed run can be diagnosed.
    A solver raises it on its own clock; the simulation that drives the solver
    raises it again on the simulation's clock (:meth:`at`), with the solver's
    clock (``solver_time``) and what drove the step (``context``: the decision
    and the extremes of its actions) in the same one line.
    """

    def __init__(self, field: str, time: float, index=None, position=None, value=None, hint: str = "",
                 solver_time: float | None = None, context: str = ""):
        self.field = field
        self.time = float(time)
        self.index = index
        self.position = position
        self.value = value
        self.hint = hint
        self.solver_time = None if solver_time is None else float(solver_time)
        self.context = context
        where = ""
        if index is not None:
            where += f" at index {tuple(np.atleast_1d(index).tolist())}"
        if position is not None:
            where += f" (x, y) = ({position[0]:.3f} m, {position[1]:.3f} m)"
        msg = f"{field} became unstable{where} at t = {self.time:.4f} s"
        if self.solver_time is not None:
            msg += f" (solver clock {self.solver_time:.4f} s)"
        if context:
            msg += f" in {context}"
        if value is not None:
            msg += f" (value {value!r})"
        if hint:
            msg += f": {hint}"
        super().__init__(msg)

    def at(self, time: float | None = None, context: str = "") -> NumericalInstabilityError:
        """The same error on another clock: ``time`` (the simulation's, s; the solver's becomes
        ``solver_time``) and/or with ``context`` (what drove the step) prepended to any it had."""
        solver_time = self.solver_time
        if time is not None and solver_time is None:
            solver_time = self.time
        ctx = "; ".join(c for c in (context, self.context) if c)
        return type(self)(self.field, self.time if time is None else time, self.index, self.position, self.value,
                          self.hint, solver_time, ctx)

    def __reduce__(self):  # pickles with its fields (a worker process sends it to the parent)
        return (type(self), (self.field, self.time, self.index, self.position, self.value, self.hint,
                             self.solver_time, self.context))


def check_finite(field: str, array: np.ndarray, time: float, spacing: float | None = None,
                 staggering: tuple[float, float] = (0.5, 0.5)) -> None:
    """Raise :class:`NumericalInstabilityError` if ``array`` holds NaN or inf.

    The fast path is one reduction (``np.sum``); only on failure is the first
    bad entry located. ``spacing`` (m) and ``staggering`` (offset of index 0 in
    cells) turn a grid index into a position.
    """
    if not isinstance(array, np.ndarray):
        array = np.asarray(array)
    total = float(array.sum())
    if math.isfinite(total):
        return
    bad = np.argwhere(~np.isfinite(array))
    if len(bad) == 0:  # the sum overflowed, the entries are finite
        big = np.unravel_index(np.argmax(np.abs(array)), array.shape)
        raise NumericalInstabilityError(field, time, index=big, value=float(array[big]),
                                        hint="values overflow")
    idx = tuple(int(k) for k in bad[0])
    pos = None
    if spacing is not None and len(idx) >= 2:
        pos = ((idx[0] + staggering[0]) * spacing, (idx[1] + staggering[1]) * spacing)
    raise NumericalInstabilityError(field, time, index=idx, position=pos, value=float(array[idx]))


class CheckpointError(ValueError):
    """A checkpoint file is not one, is truncated, corrupted, of another version, or holds
    something other than a simulation's state (wrong members, dtypes, shapes, JSON types or keys)."""
