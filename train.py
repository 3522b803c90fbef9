#!/usr/bin/env python
"""Train the critical-period reacher with PPO: one run, many seeds, or a whole sweep as one program.

    python train.py                                   # the paper's agent, a CPU-sized budget
    python train.py --sweep critical_period --seeds 20
    python train.py --help                            # every flag

A thin entry point: the command line lives in `sra.cli` (installed as `sra-train`); importing `sweeps` registers
the studies of this checkout.
"""

from __future__ import annotations

import sys


def main(argv=None) -> int:
    import sweeps  # noqa: F401  (registers the studies of sweeps/)
    from sra import cli
    return cli.main(argv)


if __name__ == "__main__":
    sys.exit(main())
