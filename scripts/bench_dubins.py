#!/usr/bin/env python
"""Benchmark of planner.dubins: one start -> many goals (shortest_lengths) and sample_batch.

The code and its flags live in eval/bench/suite_dubins.py (`vvplan bench --suite dubins -- ARGS`
runs the same); this script runs it from a checkout:

    .venv/bin/python scripts/bench_dubins.py --goals 10000 --paths 1000 --step 0.1 --repeats 9
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout

from eval.bench.suite_dubins import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
