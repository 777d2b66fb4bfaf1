#!/usr/bin/env python
"""The perception noise matrix: scene × noise → recall, precision, centroid error, vertices,
runtime × real time, over fresh synthetic seeds (issue #12).

The code and its flags live in eval/bench/suite_noise_matrix.py (`vvplan bench --suite noise-matrix -- ARGS`
runs the same); this script runs it from a checkout:

    .venv/bin/python scripts/bench_noise_matrix.py --seeds 11-30 --out runs.jsonl --readme
    .venv/bin/python scripts/bench_noise_matrix.py --from runs.jsonl --readme
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout

from eval.bench.suite_noise_matrix import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
