"""How the notebooks' self-checks run (:mod:`agn_lite.lessons.exercises` holds the checkers, notebooks 01-05).

A checker is a table, an :class:`Exercise`: the cases to try the answer on, what a right
answer is, and the known wrong answers, each a test and the message it deserves.
:func:`check` runs every table the same way: the first case the answer gets wrong is
explained by the first mistake that matches it, else by a general message with the hint.
Messages are format strings over the answer's value (``{value}``), the right result
(``{expected}``), the hint (``{hint}``), the case's ``{name}``, the raw result
(``{got}``, its ``{type}``), the expected ``{shape}`` and the names a table's ``fields``
adds. An unfinished answer (``None``, ``...``, a function that raises
``NotImplementedError``) gets the hint; a function that fails gets told how.

Hints stay closed until clicked (:class:`Hint`, an HTML ``<details>``): a first "Run
All" of a lesson shows that the exercises wait, not their answers.
"""

from __future__ import annotations

import copy
import html
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from IPython.display import display

CORRECT = "Correct!"
HINT_BELOW = "(see the hint below)"  # what a message's {hint} reads as: the hint itself follows, closed


class Hint:
    """A hint shown closed: a click opens it (HTML ``<details>``); plain ``Hint: ...`` where there is no HTML."""

    def __init__(self, text: str, label: str = "Hint"):
        self.text, self.label = text, label

    def _repr_html_(self) -> str:
        return (
            f"<details><summary><b>{html.escape(self.label)}</b> (click to open)</summary>"
            f"<p>{html.escape(self.text)}</p></details>"
        )

    def __repr__(self) -> str:
        return f"{self.label}: {self.text}"


class Verdict:
    """What a checker returns: true when the answer is correct. The message is already printed,
    so a notebook cell ending with a check shows nothing more (no stray ``False``)."""

    __hash__ = None

    def __init__(self, ok: bool, message: str):
        self.ok, self.message = bool(ok), message

    def __bool__(self) -> bool:
        return self.ok

    def __eq__(self, other):
        return self.ok == other if isinstance(other, bool) else NotImplemented

    def __repr__(self) -> str:
        return f"Verdict({self.ok}, {self.message!r})"

    def _ipython_display_(self):
        pass


@dataclass(frozen=True)
class Case:
    """One try of the answer: called with ``args`` (a value answer is taken as it is), it should give ``expected``.

    ``name`` describes the case in messages (``{name}``); ``refused`` and ``raised``
    replace the exercise's messages for an unusable result and for an error on this case.
    """

    args: tuple
    expected: object
    name: str = ""
    refused: str | None = None
    raised: str | None = None


def read_numbers(got, expected):
    """``got`` as a float when ``expected`` is a number, else as a float array shaped like ``expected``; or None."""
    try:
        if isinstance(got, (str, bytes)) or np.asarray(got).dtype.kind in "US":
            return None  # text such as '0.5' is not the number 0.5, although numpy would convert it
        value = np.asarray(got, dtype=float).reshape(np.shape(expected))
    except (TypeError, ValueError):
        return None
    return float(value) if value.ndim == 0 else value


class Mistake(NamedTuple):
    """A known wrong answer: ``test(value, expected, args)`` is true for it; ``message`` explains it."""

    test: Callable
    message: str


@dataclass(frozen=True)
class Exercise:
    """A checker as data.

    ``read(got, expected)`` turns the answer's result into the value judged (default
    :func:`read_numbers`; ``None``: not what was asked, say ``refused``);
    ``right(value, expected, args)`` is true for a right answer; ``mistakes`` are
    :class:`Mistake` rows, tried in order, each ``test`` taking the same three arguments;
    ``otherwise`` explains any other wrong answer; ``fields`` adds names for the messages.
    ``function=False``: the answer is a value, not a function.
    """

    hint: str
    success: str
    cases: tuple[Case, ...]
    refused: str
    right: Callable
    read: Callable = read_numbers
    mistakes: tuple[Mistake, ...] = ()
    otherwise: str = "{hint}"
    fields: Callable = lambda value, expected, args: {}
    function: bool = True


RAISED = "your function raised {error_type}: {error}. {hint}"


class _Unfinished(Exception):
    pass


def _report(ok: bool, message: str, hint: str = "") -> Verdict:
    """Print the verdict; a message that refers to the hint is followed by it, closed."""
    text = f"{CORRECT} {message}" if ok else f"Not quite: {message}"
    print(text)
    if HINT_BELOW in text:
        display(Hint(hint))
        text = text.replace(HINT_BELOW, f"Hint: {hint}")
    return Verdict(ok, text)


def _unfinished(hint: str) -> Verdict:
    print("Not done yet: replace `raise NotImplementedError` (or None) with your answer and run the cell again.")
    display(Hint(hint))
    return Verdict(False, f"Not done yet. Hint: {hint}")


def _is_unfinished(answer) -> bool:
    return answer is None or answer is Ellipsis or answer is NotImplemented


def _call(answer, args):
    """Call the student's function on a copy of ``args`` (it may change them); unfinished work raises _Unfinished."""
    try:
        return answer(*copy.deepcopy(args))
    except NotImplementedError:
        raise _Unfinished from None


def _judge(exercise: Exercise, case: Case, got) -> str | None:
    """What is wrong with ``got`` on ``case``, or None when it is right."""
    value, expected, args = exercise.read(got, case.expected), case.expected, case.args
    fields = {
        "hint": HINT_BELOW,
        "got": got,
        "type": type(got).__name__,
        "name": case.name,
        "shape": np.shape(expected),
        "value": value,
        "expected": expected,
    }
    if value is None:
        return (case.refused or exercise.refused).format(**fields)
    if exercise.right(value, expected, args):
        return None
    fields |= exercise.fields(value, expected, args)
    message = next((m for made, m in exercise.mistakes if made(value, expected, args)), exercise.otherwise)
    return message.format(**fields)


def check(answer, exercise: Exercise) -> Verdict:
    """The one checking loop: every case in turn, until one goes wrong."""
    if _is_unfinished(answer):
        return _unfinished(exercise.hint)
    if exercise.function and not callable(answer):
        return _report(False, f"expected a function, got {type(answer).__name__}. {HINT_BELOW}", exercise.hint)
    for case in exercise.cases:
        try:
            problem = _judge(exercise, case, _call(answer, case.args) if exercise.function else answer)
        except _Unfinished:
            return _unfinished(exercise.hint)
        except Exception as e:  # noqa: BLE001 -- the student's code failed: say how, do not crash the notebook
            message = case.raised or RAISED
            return _report(False, message.format(error_type=type(e).__name__, error=e, hint=HINT_BELOW), exercise.hint)
        if problem:
            return _report(False, problem, exercise.hint)
    return _report(True, exercise.success)


def first_wrong(value, expected, tolerance, /, **arrays) -> dict:
    """``arrays`` (numbers or arrays shaped like ``value``), each at the first element where ``value`` is off
    ``expected`` by ``tolerance`` or more: single numbers for a message about one pixel of a map."""
    k = int(np.argmax(np.abs(np.ravel(value) - np.ravel(expected)) >= tolerance))
    return {name: float(np.ravel(x)[k]) for name, x in arrays.items()}


def read_pair(got, expected=None):
    """``got`` as two floats, or None."""
    try:
        inside, outside = (float(v) for v in got)
    except (TypeError, ValueError):
        return None
    return inside, outside
