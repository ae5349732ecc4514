"""The memory of this process, for the benchmarks that watch it."""

from __future__ import annotations

import resource


def rss_mib() -> float:
    """The resident set size in MiB (Linux: /proc/self/statm)."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * resource.getpagesize() / 2**20
