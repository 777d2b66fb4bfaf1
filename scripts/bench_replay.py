#!/usr/bin/env python
"""Replay throughput and memory benchmark (issue 5 targets: >= 50x real time, flat peak RSS).

The code and its flags live in eval/bench/suite_replay.py (`vvplan bench --suite replay -- ARGS`
runs the same); this script runs it from a checkout:

    .venv/bin/python scripts/bench_replay.py data/logs/robotx2018_dock.mcap data/logs/robotx2018_field.mcap
    .venv/bin/python scripts/bench_replay.py --synth-minutes 1 10 --points 2000
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout

from eval.bench.suite_replay import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
