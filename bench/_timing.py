"""Timing helper shared by the benchmarks: warm up, then time many single calls with
time.perf_counter_ns and report median / p95 (robust on a noisy 2-core machine).

    from bench._timing import time_call
    st = time_call(lambda: fk(q), n=20_000)
    print(st.median_us, st.p95_us)

For calls far below a microsecond, ``inner`` runs the callable that many times per sample (the
sample is divided by ``inner``) so the timer's own ~50-100 ns overhead is amortised.
``time_calls`` cycles through a list of argument tuples (e.g. different q) so caches and branch
predictors do not see the same input every time.
"""

from __future__ import annotations

import gc
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any


@dataclass(frozen=True)
class Stats:
    n: int            # samples
    inner: int        # calls per sample
    median_ns: float
    p95_ns: float
    min_ns: float
    mean_ns: float

    @property
    def median_us(self) -> float:
        return self.median_ns / 1e3

    @property
    def p95_us(self) -> float:
        return self.p95_ns / 1e3

    def as_dict(self) -> dict[str, float]:
        d = asdict(self)
        d["median_us"] = self.median_us
        d["p95_us"] = self.p95_us
        return d

    def __str__(self) -> str:
        return (f"median {fmt_ns(self.median_ns)}  p95 {fmt_ns(self.p95_ns)}  "
                f"(n={self.n}x{self.inner})")


def fmt_ns(ns: float) -> str:
    if ns < 1e3:
        return f"{ns:.0f} ns"
    if ns < 1e6:
        return f"{ns / 1e3:.2f} us"
    if ns < 1e9:
        return f"{ns / 1e6:.2f} ms"
    return f"{ns / 1e9:.3f} s"


def _percentile(sorted_xs: Sequence[float], p: float) -> float:
    if not sorted_xs:
        return float("nan")
    k = (len(sorted_xs) - 1) * p
    lo = int(k)
    hi = min(lo + 1, len(sorted_xs) - 1)
    return sorted_xs[lo] + (sorted_xs[hi] - sorted_xs[lo]) * (k - lo)


def summarize(samples_ns: Sequence[float], inner: int = 1) -> Stats:
    xs = sorted(s / inner for s in samples_ns)
    return Stats(
        n=len(xs),
        inner=inner,
        median_ns=statistics.median(xs),
        p95_ns=_percentile(xs, 0.95),
        min_ns=xs[0],
        mean_ns=statistics.fmean(xs),
    )


def time_calls(fn: Callable[..., Any], args: Sequence[tuple[Any, ...]], n: int = 20_000,
               warmup: int = 1_000, inner: int = 1, disable_gc: bool = True) -> Stats:
    """Time ``fn(*args[i % len(args)])``: ``warmup`` untimed calls, then ``n`` samples of
    ``inner`` calls each."""
    if not args:
        args = [()]
    m = len(args)
    for i in range(warmup):
        fn(*args[i % m])
    pc = time.perf_counter_ns
    samples = [0] * n
    gc_was = gc.isenabled()
    if disable_gc:
        gc.disable()
    try:
        if inner == 1:
            for i in range(n):
                a = args[i % m]
                t0 = pc()
                fn(*a)
                samples[i] = pc() - t0
        else:
            for i in range(n):
                a = args[i % m]
                t0 = pc()
                for _ in range(inner):
                    fn(*a)
                samples[i] = pc() - t0
    finally:
        if gc_was:
            gc.enable()
    return summarize(samples, inner)


def time_call(fn: Callable[[], Any], n: int = 20_000, warmup: int = 1_000, inner: int = 1,
              disable_gc: bool = True) -> Stats:
    """Time a zero-argument callable (no wrapper in the timed loop)."""
    for _ in range(warmup):
        fn()
    pc = time.perf_counter_ns
    samples = [0] * n
    rng = range(inner)
    gc_was = gc.isenabled()
    if disable_gc:
        gc.disable()
    try:
        for i in range(n):
            t0 = pc()
            for _ in rng:
                fn()
            samples[i] = pc() - t0
    finally:
        if gc_was:
            gc.enable()
    return summarize(samples, inner)


def time_once(fn: Callable[[], Any], repeat: int = 7, warmup: int = 1) -> Stats:
    """For long calls (batched FK, an IK sweep): ``repeat`` timed runs of the whole call."""
    for _ in range(warmup):
        fn()
    pc = time.perf_counter_ns
    samples = []
    for _ in range(repeat):
        t0 = pc()
        fn()
        samples.append(pc() - t0)
    return summarize(samples)


_SPIN = """
import sys, time
end = time.perf_counter() + float(sys.argv[1])
last = time.perf_counter()
gaps = []
while last < end:
    t = time.perf_counter()
    if t - last > 100e-6:
        gaps.append(t - last)
    last = t
print(len(gaps), sum(g > 1e-3 for g in gaps), max(gaps, default=0.0))
"""


def cpu_stalls(processes: int, seconds: float = 3.0) -> list[tuple[int, int, float]]:
    """How often this machine takes the CPU away from a busy process: ``processes`` Python
    loops that only read the clock run at once for ``seconds``; per loop, (gaps > 100 us,
    gaps > 1 ms, longest gap s). A fixed-rate loop overruns on every such gap longer than its
    slack, whatever its own code does."""
    import subprocess
    import sys

    procs = [subprocess.Popen([sys.executable, "-c", _SPIN, str(seconds)],
                              stdout=subprocess.PIPE, text=True) for _ in range(processes)]
    out = []
    for p in procs:
        n100, n1000, longest = p.communicate()[0].split()
        out.append((int(n100), int(n1000), float(longest)))
    return out
