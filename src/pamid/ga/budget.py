"""The memory a search's population needs, checked against the memory there is before the
search allocates it.

A generation holds each individual's genome several times over (parents, children, the
sorted copies of selection and of the early stop, the decoded parameters the simulator
reads) and a few numbers per output signal (RMSEs, statuses); the logs' traces are
simulated lane by lane and not kept per individual, so the logs' length does not count.
Measured with the arm (9 genes, 3 signals, one population, numba): about 730 bytes per
individual (1,000,000 individuals: 1.08 GB peak resident against 0.35 GB at 20,000), the
same for a log of 200 and of 600 samples. :func:`population_bytes` estimates 1,040 bytes
for that case, a margin of about 40 %.
"""

from __future__ import annotations

import os

from pamid.errors import OptimizerError

__all__ = ["population_bytes", "available_bytes", "check_population"]

#: float64 copies of an individual's genome a generation holds (measured, with a margin)
GENOME_COPIES = 10
#: float64 numbers per output signal and individual
PER_SIGNAL = 8
#: float64 numbers per individual besides (fitness, status, ranks, indices)
PER_INDIVIDUAL = 16


def population_bytes(individuals: int, genes: int, signals: int) -> int:
    """Estimated bytes a search of ``individuals`` in all (every island's) needs for its
    population, with ``genes`` genes each and ``signals`` output signals."""
    return 8 * int(individuals) * (GENOME_COPIES * int(genes) + PER_SIGNAL * int(signals) + PER_INDIVIDUAL)


def _meminfo_available() -> int | None:
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def _cgroup_available() -> int | None:
    """What the process's cgroup (v2) still allows, or None without a limit."""
    try:
        with open("/proc/self/cgroup", encoding="ascii") as f:
            path = next((ln.split(":", 2)[2].strip() for ln in f if ln.startswith("0::")), None)
        if path is None:
            return None
        base = os.path.join("/sys/fs/cgroup", path.lstrip("/"))
        with open(os.path.join(base, "memory.max"), encoding="ascii") as f:
            limit = f.read().strip()
        if limit == "max":
            return None
        with open(os.path.join(base, "memory.current"), encoding="ascii") as f:
            current = int(f.read().strip())
        return max(0, int(limit) - current)
    except (OSError, ValueError, StopIteration):
        return None


def _address_space_available() -> int | None:
    """What ``ulimit -v`` still allows this process to map, or None without a limit."""
    try:
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
        if soft == resource.RLIM_INFINITY or soft < 0:
            return None
        with open("/proc/self/status", encoding="ascii") as f:
            size = next(int(ln.split()[1]) * 1024 for ln in f if ln.startswith("VmSize:"))
        return max(0, soft - size)
    except (ImportError, OSError, ValueError, StopIteration):
        return None


def available_bytes() -> int | None:
    """The memory this process can still use: the least of the machine's available memory
    (``MemAvailable``), its cgroup's headroom and its ``ulimit -v`` headroom; the
    environment variable ``PAMID_MEMORY_MB`` (a budget in MiB) lowers it. None where none of
    them can be read."""
    found = [v for v in (_meminfo_available(), _cgroup_available(), _address_space_available()) if v is not None]
    budget = os.environ.get("PAMID_MEMORY_MB", "").strip()
    if budget:
        try:
            found.append(max(0, int(float(budget) * 2**20)))
        except (ValueError, OverflowError):
            pass
    return min(found) if found else None


def check_population(individuals: int, genes: int, signals: int, where: str = "ga.population") -> None:
    """Refuse, before it is allocated, a population whose estimated memory
    (:func:`population_bytes`) is more than the memory available (:func:`available_bytes`).

    Raises
    ------
    OptimizerError
        One line with the estimate, what is available and the largest population that fits.
    """
    need = population_bytes(individuals, genes, signals)
    have = available_bytes()
    if have is None or need <= have:
        return
    per = max(1, need // max(1, individuals))
    fits = max(0, have // per)
    raise OptimizerError(
        f"out of memory: {individuals:,} individuals of {genes} genes need about {need / 2**30:.3g} GiB, "
        f"and {have / 2**30:.3g} GiB is available",
        where=where,
        hint=f"lower ga.population (or the number of islands) to at most about {fits:,} individuals in all, "
        "or free memory (PAMID_MEMORY_MB sets a lower budget)",
    )
