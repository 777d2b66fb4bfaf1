#!/usr/bin/env python
"""Benchmark of perception/: speed (× real time), quality against truth, segmentation choice,
and peak memory over log length.

The code and its flags live in eval/bench/suite_perception.py (`vvplan bench --suite perception -- ARGS`
runs the same); this script runs it from a checkout:

    .venv/bin/python scripts/bench_perception.py
    .venv/bin/python scripts/bench_perception.py --memory short.mcap long.mcap
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout

from eval.bench.suite_perception import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
