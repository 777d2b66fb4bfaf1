"""Pipeline orchestration, formats, plan checking, metrics, rerun recordings, CLI and benchmarks."""
