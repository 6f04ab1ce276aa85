"""Real-time scheduling for a loop process: SCHED_FIFO when the OS permits it, reported either way.

A robot's real-time interface runs its loop at a real-time priority (libfranka asks for
SCHED_FIFO; ROS 2 control nodes are configured so): under load, an ordinary process can wait
milliseconds for a core, which at 1 kHz is several missed deadlines. :func:`realtime_priority`
asks for SCHED_FIFO at a given priority and never fails: if the OS refuses (no CAP_SYS_NICE, not
Linux), the loop runs under the ordinary scheduler and the description says so. The loops that
use it block in ``select``/``recv`` between ticks, so they never spin a core at real-time priority;
Linux also reserves 5 % of each second for ordinary processes (``sched_rt_runtime_us``).
``PINADAPT_RT_PRIORITY=0`` turns it off.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable

#: SCHED_FIFO priority asked for by default (1-99; libfranka's default is 80, a modest 10 here).
DEFAULT_PRIORITY = 10


def realtime_priority(priority: int | None = None) -> tuple[str, Callable[[], None]]:
    """Ask for SCHED_FIFO at ``priority`` for this process; (what was granted, a function that restores it)."""
    env = os.environ.get("PINADAPT_RT_PRIORITY")
    want = DEFAULT_PRIORITY if priority is None else int(priority)
    if env is not None and env.strip():
        try:
            want = int(env)
        except ValueError:
            return f"ordinary scheduler (PINADAPT_RT_PRIORITY={env!r} is not an integer)", lambda: None
    if want <= 0:
        return "ordinary scheduler (real-time priority off)", lambda: None
    if not hasattr(os, "sched_setscheduler"):
        return "ordinary scheduler (this OS has no sched_setscheduler)", lambda: None
    try:
        old_policy, old_param = os.sched_getscheduler(0), os.sched_getparam(0)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(want))
    except (OSError, ValueError) as exc:
        return f"ordinary scheduler (SCHED_FIFO {want} refused: {exc})", lambda: None

    def restore() -> None:
        with contextlib.suppress(OSError):
            os.sched_setscheduler(0, old_policy, old_param)

    return f"SCHED_FIFO priority {want}", restore
