"""Reader benchmark: ``read_measurements`` on 10^6 rows with and without a sigma column, in metres and
in millimetres, for one or more checkouts of pincal at once; and the refusal of a file whose one line
is hundreds of MB long (time and peak memory).

Files (cached in ``$TMPDIR/pincal-reader-benchmark/``; delete it to write them again): speed.py's
10^6-row sweep file (version 1, SI) and the same rows written by ``write_measurements`` as version 2
in m/rad and in mm/deg, each without and with a sigma per row (10^-5.3 to 10^-4.5 m, full precision:
17 digits, as the points). ``long_line.csv``: the 6 × 36 file then one line of ``--long-mb`` MB.

Each interpreter given (``--python LABEL=PATH``, e.g. ``before=/work/main/.venv/bin/python``; the
pincal that interpreter imports is the one measured) reads each file it can (a checkout without the
sigma column refuses those files: "-") in a fresh worker process, best of ``--repeat`` runs, the
interpreters taking turns file by file (``--rounds`` times, the best kept) so that the machine's load
falls on all alike. Also: the 6 × 36 file, and whether reading it imported pyarrow (it must not).

Run: ``python benchmarks/reader.py --python before=/work/main/.venv/bin/python
--python after=.venv/bin/python [--rows 1e6] [--repeat 5] [--rounds 3] [--out FILE]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
CACHE = Path(tempfile.gettempdir()) / "pincal-reader-benchmark"
#: (name, units, sigma) of the version 2 files, beside speed.py's version 1 file.
VARIANTS = (("v2 m/rad", ("m", "rad"), False), ("v2 m/rad + sigma", ("m", "rad"), True),
            ("v2 mm/deg", ("mm", "deg"), False), ("v2 mm/deg + sigma", ("mm", "deg"), True))


# --------------------------------------------------------------------------- files


def files(rows: int, long_mb: int) -> dict[str, Path]:
    """{name: path} of the benchmark's files, written once (this interpreter's pincal writes them)."""
    sys.path.insert(0, str(HERE))
    import speed
    from pincal.measurements import read_measurements, write_measurements

    out = {"v1 m/rad": speed.measurement_file(rows // 6), "small 6 x 36": speed.measurement_file(speed.MICRO_POINTS)}
    CACHE.mkdir(parents=True, exist_ok=True)
    meas = None
    for name, units, sigma in VARIANTS:
        path = CACHE / f"{out['v1 m/rad'].stem}-{units[0]}-{units[1]}{'-sigma' if sigma else ''}.csv"
        if not path.exists():
            if meas is None:
                meas = read_measurements(out["v1 m/rad"], [f"joint_a{i}" for i in range(1, 7)])
            value = replace(meas, sigma=10 ** np.random.default_rng(0).uniform(-5.3, -4.5, len(meas)))
            write_measurements(value if sigma else meas, path, units=units, version=2)
        out[name] = path
    long_line = CACHE / f"long_line-{long_mb}MB.csv"
    if not long_line.exists():
        with open(long_line, "wb") as f:
            f.write(out["small 6 x 36"].read_bytes())
            for _ in range(long_mb):
                f.write(b"1" * 1_000_000)
    out["long line"] = long_line
    return out


# --------------------------------------------------------------------------- worker side


def worker(path: Path, repeat: int) -> dict:
    """Best time of ``read_measurements(path, kr5)`` [s] (or the refusal), and whether pyarrow got imported."""
    import resource

    from pincal.errors import PincalError
    from pincal.measurements import read_measurements
    from pincal.robot.load import load_robot

    def cpu() -> float:
        usage = resource.getrusage(resource.RUSAGE_SELF)
        return usage.ru_utime + usage.ru_stime

    robot = load_robot("kr5")
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    best, best_cpu, refused, rows = float("inf"), float("inf"), None, 0
    for _ in range(repeat):
        start, start_cpu = time.perf_counter(), cpu()
        try:
            rows = len(read_measurements(path, robot))  # the value freed before the next run
        except PincalError as e:
            refused = f"line {e.line}: {e.reason}"
        best, best_cpu = min(best, time.perf_counter() - start), min(best_cpu, cpu() - start_cpu)
    grown = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before) * 1024
    return {"read": best, "cpu": best_cpu, "refused": refused, "rows": rows, "pyarrow": "pyarrow" in sys.modules,
            "grown": grown}


# --------------------------------------------------------------------------- driver side


#: A worker starts through a shell that forks it: exec'd straight from the driver, its ru_maxrss would
#: start at the driver's own (Linux keeps the high-water mark across exec).
_FRESH = ("sh", "-c", '"$@"; exit $?', "sh")


def _run(python: str, path: Path, repeat: int) -> dict:
    done = subprocess.run([*_FRESH, python, __file__, "--worker", str(path), "--repeat", str(repeat)],
                          capture_output=True, text=True, env={**os.environ, "OPENBLAS_NUM_THREADS": "1"})
    if done.returncode != 0:
        raise RuntimeError(f"worker {python} {path} failed:\n{done.stderr[-3000:]}")
    return json.loads(done.stdout.splitlines()[-1])


def measure(pythons: dict[str, str], paths: dict[str, Path], repeat: int, rounds: int) -> dict:
    """{file: {label: worker result, the best read over the rounds}}, the interpreters taking turns."""
    out: dict[str, dict[str, dict]] = {name: {} for name in paths}
    for _ in range(rounds):
        for name, path in paths.items():
            for label, python in pythons.items():
                result = _run(python, path, 1 if name == "long line" else repeat)
                kept = out[name].get(label)
                if kept is not None:  # the best of each figure over the rounds
                    result = {**result, **{k: min(result[k], kept[k]) for k in ("read", "cpu")}}
                out[name][label] = result
    return out


def _cell(result: dict, name: str) -> str:
    """Wall and CPU time [s] (user + system, every thread), or "-" if refused."""
    if result["refused"] is not None and name != "long line":
        return "-"
    return f"{result['read']:.3f} {result['cpu']:.3f}"


def report(results: dict, pythons: dict[str, str], paths: dict[str, Path], args, elapsed: float,
           load: tuple[float, float]) -> str:
    labels = list(pythons)
    lines = [
        "pincal reader benchmark (benchmarks/reader.py): read_measurements(FILE, kr5), best of "
        f"{args.repeat} runs in a fresh process, best of {args.rounds} rounds, the checkouts taking turns",
        f"machine: {os.cpu_count()} CPUs, load average {load[0]:.1f} at the start and {load[1]:.1f} at the end "
        "(the machine is shared); checkouts: " + ", ".join(f"{k} = {v}" for k, v in pythons.items()),
        "",
        "times: wall and CPU (user + system, every thread) [s]; ratios of the last checkout to the first",
        "",
        f"{'file':<20} {'rows':>8} {'MB':>6} | " + " ".join(f"{label + ' wall cpu':>15}" for label in labels)
        + (" | wall   cpu" if len(labels) > 1 else ""),
        "-" * (40 + 16 * len(labels) + 14),
    ]
    for name, path in paths.items():
        if name == "long line":
            continue
        row = results[name]
        rows = max(r["rows"] for r in row.values())
        cells = " ".join(f"{_cell(row[label], name):>15}" for label in labels)
        ratio = ""
        if len(labels) > 1 and row[labels[0]]["refused"] is None and row[labels[-1]]["refused"] is None:
            a, b = row[labels[0]], row[labels[-1]]
            ratio = f" | {b['read'] / a['read']:4.2f}  {b['cpu'] / a['cpu']:4.2f}"
        lines.append(f"{name:<20} {rows:>8} {path.stat().st_size / 1e6:6.1f} | {cells}{ratio}")
    lines += ["", "sigma against the same rows without it (the same checkout):"]
    for label in labels:
        for units in ("m/rad", "mm/deg"):
            with_sigma, without = results[f"v2 {units} + sigma"][label], results[f"v2 {units}"][label]
            if with_sigma["refused"] is None:
                lines.append(f"  {label}, {units}: wall {with_sigma['read'] / without['read']:.2f} x, "
                             f"CPU {with_sigma['cpu'] / without['cpu']:.2f} x")
    small = results["small 6 x 36"]
    lines += ["", "the 6 x 36 file imports pyarrow: " + ", ".join(
        f"{label} {'yes' if small[label]['pyarrow'] else 'no'}" for label in labels)]
    size = paths["long line"].stat().st_size / 1e6
    lines += ["", f"a file whose last line is {args.long_mb} MB long ({size:.0f} MB), refused:"]
    for label in labels:
        r = results["long line"][label]
        lines.append(f"  {label}: {r['read']:.3f} s, peak RSS grown by {r['grown'] / 2**20:.0f} MiB; {r['refused']}")
    lines += ["", f"({elapsed:.0f} s)"]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--python", action="append", metavar="LABEL=PATH",
                        help="an interpreter to measure (repeatable; default: this one, as 'this')")
    parser.add_argument("--rows", type=float, default=1e6, help="rows of the big files (default 1e6)")
    parser.add_argument("--long-mb", type=int, default=300, help="MB of the long line (default 300)")
    parser.add_argument("--repeat", type=int, default=5, help="runs per worker, the best kept (default 5)")
    parser.add_argument("--rounds", type=int, default=3, help="turns of the checkouts (default 3)")
    parser.add_argument("--out", type=Path, help="also write the output here")
    parser.add_argument("--worker", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker is not None:
        print(json.dumps(worker(args.worker, args.repeat)))
        return 0
    pythons = dict(p.split("=", 1) for p in args.python) if args.python else {"this": sys.executable}
    paths = files(int(args.rows), args.long_mb)
    start, load = time.perf_counter(), os.getloadavg()[0]
    results = measure(pythons, paths, args.repeat, args.rounds)
    text = report(results, pythons, paths, args, time.perf_counter() - start, (load, os.getloadavg()[0]))
    print(text, end="")
    if args.out:
        from pincal.util.output import atomic_file

        with atomic_file(args.out) as tmp:
            tmp.write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
