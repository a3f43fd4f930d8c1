"""Parameter checks in one shape: constraints declared as data, one exception type.

An estimator declares ``_parameter_constraints`` (name → constraint) as scikit-learn's own
estimators do and calls :func:`check_params` at the start of ``fit``; a function passes its
arguments to :func:`check_arguments`. Either raises :class:`ParameterError` with
scikit-learn's message shape ("The 'mode' parameter of HistoryFilter must be one of
('keep', 'hmm'). Got 'x' instead.") and never names a command-line flag: the library does
not know who called it.

Examples
--------
>>> check_arguments("generate", {"episodes": Number(low=1, integer=True)}, episodes=0)
Traceback (most recent call last):
...
contactbench.params.ParameterError: The 'episodes' parameter of generate must be an integer >= 1. Got 0 instead.
"""

from __future__ import annotations

import numbers
import sys
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

from contactbench.errors import ContactBenchError

__all__ = ["ParameterError", "OneOf", "Number", "InstanceOf", "check_params", "check_arguments"]


class ParameterError(ContactBenchError):
    """A parameter or argument outside its declared constraint (a ``ValueError``); ``parameter``,
    ``rule`` and ``value`` say which, so that a caller can name it in its user's words (a command's
    flag for a field).

    Examples
    --------
    >>> issubclass(ParameterError, ValueError)
    True
    >>> e = ParameterError("The 'mu' parameter of Conditions must be a number >= 0. Got -1 instead.",
    ...                    parameter="mu", rule="a number >= 0", value=-1)
    >>> e.parameter, e.rule
    ('mu', 'a number >= 0')
    """

    def __init__(self, message: str, *, parameter: str | None = None, rule: str | None = None, value: Any = None):
        super().__init__(message)
        self.parameter, self.rule, self.value = parameter, rule, value


@dataclass(frozen=True)
class OneOf:
    """The value is one of ``choices`` (compared with ``==``, of the choice's type).

    Examples
    --------
    >>> OneOf(("keep", "hmm")).accepts("hmm"), OneOf((True, False)).accepts(1)
    (True, False)
    """

    choices: tuple

    def accepts(self, value: Any) -> bool:
        return any(isinstance(value, type(c)) and value == c for c in self.choices)

    def describe(self) -> str:
        return f"one of {self.choices}"


@dataclass(frozen=True)
class Number:
    """A real number (an integer if ``integer``) in ``[low, high]``, or ``(low, high]`` when
    ``open_low`` (a bound of None is unbounded). NaN and booleans are refused.

    Examples
    --------
    >>> Number(low=0, open_low=True).accepts(0.0), Number(low=1, integer=True).describe()
    (False, 'an integer >= 1')
    """

    low: float | None = None
    high: float | None = None
    integer: bool = False
    open_low: bool = False

    def accepts(self, value: Any) -> bool:
        kind = numbers.Integral if self.integer else numbers.Real
        if isinstance(value, bool) or not isinstance(value, kind) or value != value:
            return False
        if self.low is not None and (value <= self.low if self.open_low else value < self.low):
            return False
        return self.high is None or value <= self.high

    def describe(self) -> str:
        what = "an integer" if self.integer else "a number"
        if self.low is not None and self.high is not None:
            left = "(" if self.open_low else "["
            return f"{what} in {left}{self.low:g}, {self.high:g}]"
        if self.low is not None:
            return f"{what} {'>' if self.open_low else '>='} {self.low:g}"
        if self.high is not None:
            return f"{what} <= {self.high:g}"
        return what


@dataclass(frozen=True)
class InstanceOf:
    """The value is an instance of ``kind`` (a type).

    Examples
    --------
    >>> InstanceOf(dict).accepts({"E5": 2.0}), InstanceOf(dict).describe()
    (True, 'a dict')
    """

    kind: type

    def accepts(self, value: Any) -> bool:
        return isinstance(value, self.kind)

    def describe(self) -> str:
        return f"a {self.kind.__name__}"


def _check(owner: str, constraints: dict, values: dict) -> None:
    for name, constraint in constraints.items():
        if name not in values:
            continue
        allowed = constraint if isinstance(constraint, (list, tuple)) else (constraint,)
        value = values[name]
        if not any(value is None if c is None else c.accepts(value) for c in allowed):
            what = " or ".join("None" if c is None else c.describe() for c in allowed)
            raise ParameterError(f"The {name!r} parameter of {owner} must be {what}. Got {value!r} instead.",
                                 parameter=name, rule=what, value=value)


def check_params(estimator: Any) -> None:
    """Check an estimator's parameters against its class's ``_parameter_constraints``.

    Parameters
    ----------
    estimator : BaseEstimator
        Its ``get_params(deep=False)`` are checked; a parameter with no constraint is not.

    Raises
    ------
    ParameterError
        For the first parameter outside its constraint.
    """
    cls = type(estimator)
    names = _param_names(cls)
    values = {n: getattr(estimator, n) for n in names} if names is not None else estimator.get_params(deep=False)
    _check(cls.__name__, getattr(cls, "_parameter_constraints", {}), values)


@lru_cache(maxsize=None)
def _param_names(cls: type) -> tuple[str, ...] | None:
    """The parameter names of an estimator class whose ``get_params`` is scikit-learn's (None for
    another): what ``get_params(deep=False)`` reads, without its signature inspection on every
    call (34 µs, more than a streamed sample's whole analytic test)."""
    base = sys.modules.get("sklearn.base")      # not imported here: a command's --help stays light
    if base is None or getattr(cls, "get_params", None) is not base.BaseEstimator.get_params:
        return None
    return tuple(cls._get_param_names())


def check_arguments(owner: str, constraints: dict, **values: Any) -> None:
    """Check a function's arguments.

    Parameters
    ----------
    owner : str
        The function's name, for the message.
    constraints : dict
        Argument name → a constraint (:class:`OneOf`, :class:`Number`) or a tuple of them,
        any of which may hold (``None`` in the tuple allows None).
    **values
        The arguments.

    Raises
    ------
    ParameterError
        For the first argument outside its constraint.
    """
    _check(owner, constraints, values)
