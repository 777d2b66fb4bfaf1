#!/usr/bin/env python
"""Timing of the planner on the RobotX scenes (issue 13 targets), as a recorded experiment.

The code and its flags live in eval/bench/suite_robotx.py (`vvplan bench --suite robotx -- ARGS`
runs the same); this script runs it from a checkout:

    .venv/bin/python scripts/bench_robotx.py --runs 5
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout

from eval.bench.suite_robotx import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
