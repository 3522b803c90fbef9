"""The one check behind every "unknown X ...; valid: ..." error: bad names fail with the names and what is valid."""

from __future__ import annotations

from typing import Iterable


def check_known(given: Iterable[str], valid: Iterable[str], what: str, where: str = "", valid_label: str = "valid") -> None:
    """ValueError `unknown <what> <names><where>; <valid_label>: <valid names>` if any of `given` is not in `valid`."""
    valid = list(valid)
    unknown = sorted(set(given) - set(valid))
    if unknown:
        raise ValueError(f"unknown {what} {', '.join(map(str, unknown))}{where}; {valid_label}: "
                         f"{', '.join(map(str, sorted(valid))) or 'none'}")
