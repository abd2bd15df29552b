"""Upper bounds on every size a user can ask for, derived from the machine or the model, so that a typo such as
``--threads 1000000`` or ``buffer_size=10**13`` is refused up front in one line instead of exhausting the machine.

No torch import; :func:`total_memory` and :func:`cores` read the operating system.
"""

from __future__ import annotations

import os

#: [steps] the longest window a per-step history may span: five times the longest episode any protocol runs
#: (the test protocol's 2000 steps), so ``entrapment_window`` can never ask for more memory than an episode uses.
MAX_WINDOW_STEPS = 10_000
#: parallel robots: 256x the profiles' 16; every per-robot array (observations, rollout and replay buffers) grows
#: linearly with it.
MAX_N_ENVS = 4096
#: the largest seed numpy and torch accept alike.
MAX_SEED = 2**32 - 1
#: [bytes] what one stored transition can take (observation and next observation, 407 float32 each, plus action,
#: reward and flags, rounded up): the replay buffer's size bound is the machine's memory over this.
TRANSITION_BYTES = 4 * 407 * 2 + 64


def cores() -> int:
    """The CPU cores this process may run on (its affinity mask, else the machine's count)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def total_memory() -> int:
    """[bytes] the machine's physical memory (a large fallback where the system does not say)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, OSError, ValueError):
        return 1 << 40


def max_threads() -> int:
    """Threads a run may ask for: every core this process may use (more only oversubscribe them)."""
    return max(cores(), os.cpu_count() or 1)


def max_buffer_size() -> int:
    """Transitions a replay buffer may hold on this machine: its memory over :data:`TRANSITION_BYTES`."""
    return total_memory() // TRANSITION_BYTES


def check_at_most(where: str, value, bound: int, why: str) -> None:
    """Raise ``ValueError("<where> must be <= <bound> (<why>), got <value>")`` when ``value`` exceeds ``bound``."""
    if value is not None and not isinstance(value, bool) and isinstance(value, int | float) and value > bound:
        raise ValueError(f"{where} must be <= {bound:,} ({why}), got {value:,}")
