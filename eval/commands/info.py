"""`vvplan info LOG [--json] [--check]`: what is in a log, like `ros2 bag info`."""

from __future__ import annotations

import argparse

HELP = "show a log's format, time span, topics, message types, counts and rates"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "log",
        nargs="+",
        help="ROS1 .bag (several split .bag files are merged), ROS2 bag directory, .db3 or .mcap",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    parser.add_argument(
        "--check",
        action="store_true",
        help="also read every message (decompress + CRC-check each chunk) and report damage; "
        "exit 1 when message counts disagree with the bag's metadata.yaml",
    )


def run(args: argparse.Namespace) -> int:
    import json
    import warnings
    from pathlib import Path

    from replay.base import LogWarning
    from replay.info import format_info, log_info

    logs: list[str] = []
    seen: set[Path] = set()
    for p in args.log:  # the same file twice would count every message twice
        key = Path(p).resolve()
        if key in seen:
            warnings.warn(f"{p} is given more than once; counted once", UserWarning,
                          stacklevel=1)
            continue
        seen.add(key)
        logs.append(p)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)  # they are part of the output below
        info = log_info(logs[0] if len(logs) == 1 else logs, check=args.check)
    if args.json:
        print(json.dumps(info.to_json(), indent=2))
    else:
        print(format_info(info))
    if args.check and info.count_mismatches:
        import sys

        print(f"vvplan info: {len(info.count_mismatches)} topic(s) whose message count disagrees "
              "with metadata.yaml (the storage's count is shown)", file=sys.stderr)
        return 1
    return 0
