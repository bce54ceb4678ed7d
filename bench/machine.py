"""What the machine itself did during a benchmark: the hypervisor's steal (this is a VM).

A vCPU that is runnable but not run by the host is a late cycle no program avoids; every
realtime figure of ``make bench`` is printed with the steal during it.
"""

from __future__ import annotations


def cpu_times() -> list[int]:
    """The machine's CPU times (/proc/stat, jiffies): user nice system idle iowait irq softirq
    steal ..."""
    with open('/proc/stat') as f:
        return [int(x) for x in f.readline().split()[1:]]


def steal_pct(before: list[int], after: list[int]) -> float:
    """The share of the machine's CPU time the hypervisor gave to others [%]: a vCPU that was
    runnable but not run. Every late cycle of a VM whose host is busy shows here."""
    delta = [b - a for a, b in zip(before, after)]
    return 100.0 * delta[7] / max(sum(delta[:8]), 1)
