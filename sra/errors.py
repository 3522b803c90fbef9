"""The one check behind every "unknown X ...; valid: ..." error (bad names fail with the names and what is valid), the
argument parser whose errors are one line (`OneLineParser`), `UsageError` and the parsers of flag values every part
of the command line shares (`positive_int`, `step_count`, `parse_float_list`), the curricula's own flags included."""

from __future__ import annotations

import argparse
import difflib
from typing import Iterable, List, Sequence

import numpy as np


def check_known(given: Iterable[str], valid: Iterable[str], what: str, where: str = "", valid_label: str = "valid") -> None:
    """ValueError `unknown <what> <names><where>; <valid_label>: <valid names>` if any of `given` is not in `valid`."""
    valid = list(valid)
    unknown = sorted(set(given) - set(valid))
    if unknown:
        raise ValueError(f"unknown {what} {', '.join(map(str, unknown))}{where}; {valid_label}: "
                         f"{', '.join(map(str, sorted(valid))) or 'none'}")


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line and exit status 2, like every other expected error of sra's
    commands: `PROG: error: <what> (PROG --help lists the flags)`, not argparse's usage block. A mistyped flag
    names the flags it is close to."""

    def error(self, message: str):  # noqa: D102  (argparse's hook; must not return)
        unknown = message.startswith("unrecognized arguments: ")
        if unknown:
            message = _with_suggestions(message, self._flags())
        self.exit(2, f"{self.prog}: error: {message} ({self.prog} --help lists the flags)\n")

    def _flags(self) -> List[str]:
        return [s for a in self._actions for s in a.option_strings if a.help is not argparse.SUPPRESS]


def _with_suggestions(message: str, flags: Sequence[str]) -> str:
    """'unrecognized arguments: --step 5' -> 'unknown flag --step (did you mean --steps?), unexpected 5'."""
    words = message[len("unrecognized arguments: "):].split()
    parts, after_flag = [], False
    for w in words:
        if w.startswith("-"):
            name = w.split("=", 1)[0]
            close = difflib.get_close_matches(name, flags, n=2, cutoff=0.6)
            hint = f" (did you mean {' or '.join(close)}?)" if close else ""
            parts.append(f"unknown flag {name}{hint}")
            after_flag = "=" not in w
        elif not after_flag:  # a word after an unknown flag is taken as its value
            parts.append(f"unexpected argument {w!r}")
        else:
            after_flag = False
    return ", ".join(parts)


def positive_int(text: str) -> int:
    """An argparse `type` for counts: an integer >= 1, else a one-line error naming the value."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


class UsageError(ValueError):
    """A command-line value that is not valid (an expected error: one line, exit status 2)."""


def parse_float_list(text: str, flag: str, integer: bool = False) -> List[float]:
    """'a,b,c' or 'START:STOP:STEP' (STOP excluded)."""
    text = str(text).strip()
    try:
        if ":" in text:
            parts = [float(t) for t in text.split(":")]
            if len(parts) != 3:
                raise ValueError
            start, stop, step = parts
        else:
            values = [float(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise UsageError(f"{flag} must be a list like 0,4e5,8e5 or a range START:STOP:STEP; got {text!r}") from None
    if ":" in text:
        if step <= 0 or stop <= start:
            raise UsageError(f"{flag} range {text!r} needs STEP > 0 and STOP > START")
        values = list(np.arange(start, stop, step))
    if not values:
        raise UsageError(f"{flag} is empty: {text!r}")
    if any(v < 0 for v in values):
        raise UsageError(f"{flag} values must be >= 0, got {text!r}")
    if integer:
        values = [float(int(round(v))) for v in values]
    return values


def step_count(text: str) -> int:
    """An argparse `type` for learner-step counts: a non-negative integer, also written 6e6 or 4e5."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number of steps: {text!r} (e.g. 6e6 or 400000)") from None
    if value < 0 or value != int(value):
        raise argparse.ArgumentTypeError(f"steps must be a non-negative integer, got {text!r}")
    return int(value)
