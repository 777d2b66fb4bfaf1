"""Checks shared by several subcommands, all run before any work starts: the planning budget
flag (one meaning everywhere), output paths and the Ray cluster address.

`--budget-ms`: a positive number of milliseconds is a deadline per plan; 0 (or inf) means no
budget, run to completion, as leaving the flag out does when the task file sets none. A negative
or NaN value is bad input (exit 2).
"""

from __future__ import annotations

import argparse
import math

from eval.errors import InputError

BUDGET_HELP = "planning budget per plan in ms; 0 = no budget (run to completion)"
RAY_CONNECT_TIMEOUT_S = 10.0


def add_force_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--force",
        action="store_true",
        help="write into an output folder that is not empty: replaces only the files an "
        "earlier vvplan run wrote there (listed in its manifest); other files are kept",
    )


def budget_ms(value: float | None, *, flag: str = "--budget-ms") -> float | None:
    """The budget in ms, or None for no budget (flag absent, 0 or inf)."""
    if value is None:
        return None
    if math.isnan(value) or value < 0:
        raise InputError(f"must be >= 0 ms (0 = no budget, run to completion), got {value:g}",
                         field=flag)
    if value == 0 or math.isinf(value):
        return None
    return float(value)


def check_ray_address(address: str | None, *, timeout_s: float = RAY_CONNECT_TIMEOUT_S) -> None:
    """An explicit Ray address (HOST:PORT or ray://HOST:PORT) must accept a TCP connection within
    timeout_s; otherwise one line, exit 2, instead of ray.init waiting forever. "auto" and
    "local" are left to Ray (they look for a cluster on this machine and fail fast)."""
    import socket

    if not address or address in ("auto", "local"):
        return
    hostport = address.split("://", 1)[1] if "://" in address else address
    host, sep, port_text = hostport.rpartition(":")
    host = host.strip("[]")
    if not sep or not host or not port_text.isdigit():
        raise InputError(f"expected HOST:PORT or ray://HOST:PORT, got {address!r}",
                         field="--address")
    try:
        with socket.create_connection((host, int(port_text)), timeout=timeout_s):
            pass
    except TimeoutError:
        raise InputError(
            f"no answer from the Ray cluster at {address} within {timeout_s:g} s; start it "
            "(`ray start --head`) or fix --address", field="--address") from None
    except OSError as exc:
        raise InputError(
            f"cannot reach the Ray cluster at {address} ({exc.strerror or exc}); start it "
            "(`ray start --head`) or fix --address", field="--address") from None
