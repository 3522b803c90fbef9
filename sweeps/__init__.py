"""Studies, one file each. A study is a module with `NAME`, `DESCRIPTION`, `DEFAULTS` and `grid(args)`."""

from sweeps import critical_period

SWEEPS = {m.NAME: m for m in (critical_period,)}
