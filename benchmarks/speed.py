"""Speed benchmark: ``pincal identify`` from 10^3 to 10^6 rows, against the bare parse of the file.

For each size (KR5, perturbed as ``pincal simulate`` does, six dense sweeps of
rows/6 points, ±0.01 mm uniform noise; files written once with
``write_measurements`` and cached under the temp directory), a fresh worker
process times, best of ``--repeat`` runs (the machine is shared):

(a) the bare parse: the same file into arrays (the label column and the 9
    numeric columns), by the fastest parser found here among
    ``np.loadtxt`` (one pass with a structured dtype, or one pass per column
    group; empty joint cells of base rows made ``nan`` first, as loadtxt
    refuses empty cells) and ``pyarrow.csv`` (if importable; not a pincal
    dependency). ``np.loadtxt`` on the 9 numeric columns alone is shown too;
(b) ``read_measurements``: pincal reading and validating the file;
(c) the whole identification, in process: ``pincal.cli.main(["identify",
    FILE, "--robot", "kr5", "--out", DIR, "--force"])``, i.e. load the robot,
    read, ``pipeline.calibrate`` (outliers, circle point analysis,
    conditioning, refinement) and ``pipeline.write_outputs``;

and, from this process, the wall time and peak RSS of ``pincal identify`` run
as a command (start-up and imports included). Peak RSS in process is the
worker's VmHWM over phase (c) (reset before it through
``/proc/self/clear_refs``). The scaling exponent is the slope of log(time)
over log(rows), from 10^4 to 10^6 and per decade; the affine fit
``t = fixed + per_row · rows`` separates the size-independent cost.

The micro-benchmark times, in process, ``identify`` on 6 sweeps of 36 points
and the refinement alone (``refine.refine``), median of many runs.

``--profile ROWS`` prints a cProfile of ``calibrate`` + ``write_outputs`` at
that size instead.

Run: ``python benchmarks/speed.py [--sizes 1e3,1e4,1e5,1e6] [--repeat 3]
[--out FILE] [--profile ROWS]`` (about two minutes, plus about ten seconds
to write the 10^6-row file the first time); the stored output is
``benchmarks/results/speed.txt``.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import gc
import io
import json
import os
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

SIZES = (10**3, 10**4, 10**5, 10**6)
ROBOT = "kr5"
NOISE = 1e-5  # uniform half-width per coordinate [m]
SEED = 0
CACHE = Path(tempfile.gettempdir()) / "pincal-speed-benchmark"
MICRO_POINTS = 36
#: Targets of the issue: at 10^6 rows.
TARGET_RATIO = 3.0
TARGET_SECONDS = 5.0
TARGET_MEMORY = 1 << 30
TARGET_LINEARITY = 0.2
TARGET_IDENTIFY = 5e-3
TARGET_REFINE = 0.1


# --------------------------------------------------------------------------- files


def measurement_file(rows: int) -> Path:
    """The cached measurement file of about ``rows`` rows (written if missing)."""
    from pincal.measurements import write_measurements
    from pincal.robots import load_robot
    from pincal.simulation import CampaignPlan, perturb_robot, simulate

    plan = CampaignPlan(points=rows // 6, noise=NOISE)
    path = CACHE / f"{ROBOT}-{plan.points}x6-base{plan.base_points}-seed{SEED}.csv"
    if not path.exists():
        CACHE.mkdir(parents=True, exist_ok=True)
        truth, _ = perturb_robot(load_robot(ROBOT), seed=SEED)
        campaign = simulate(truth, plan, seed=SEED)
        write_measurements(campaign.measurements, path)  # atomic: no half-written cache
    return path


# --------------------------------------------------------------------------- worker side


def _peak_reset() -> bool:
    """Reset this process's peak RSS (VmHWM) to its RSS, after handing freed memory back
    (``malloc_trim``, glibc); False where the kernel does not allow it."""
    gc.collect()
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    try:
        Path("/proc/self/clear_refs").write_text("5")
        return True
    except OSError:
        return False


def _peak_bytes() -> int:
    """Peak RSS of this process since start or the last reset [bytes]."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def _best(fn, repeat: int) -> tuple[float, object]:
    """(best wall time [s], last result) of ``fn()`` over ``repeat`` runs."""
    best, out = float("inf"), None
    for _ in range(repeat):
        start = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - start)
    return best, out


def _skip_rows(data: bytes) -> int:
    """Lines up to and including the header (the comment lines before it included)."""
    at, count = 0, 0
    while data.startswith(b"#", at):
        at = data.index(b"\n", at) + 1
        count += 1
    return count + 1


def _nan_cells(data: bytes, n: int) -> bytes:
    """``data`` with the empty joint cells of base rows ``nan``: loadtxt refuses empty cells.

    One pass with a long needle (a base row's label and n + 1 commas): about 3×
    faster than replacing every ``,,``.
    """
    return data.replace(b"\nbase" + b"," * (n + 1), b"\nbase" + b",nan" * n + b",")


def _loadtxt_structured(path: Path, n: int):
    data = _nan_cells(path.read_bytes(), n)
    dtype = np.dtype([("label", "S32")] + [(f"c{k}", "f8") for k in range(n + 3)])
    table = np.loadtxt(io.BytesIO(data), delimiter=",", comments=None, quotechar=None,
                       skiprows=_skip_rows(data), dtype=dtype)
    return table["label"], np.column_stack([table[f"c{k}"] for k in range(n + 3)])


def _loadtxt_two_passes(path: Path, n: int):
    data = _nan_cells(path.read_bytes(), n)
    skip = _skip_rows(data)
    values = np.loadtxt(io.BytesIO(data), delimiter=",", comments=None, quotechar=None, skiprows=skip,
                        usecols=range(1, n + 4))
    labels = np.loadtxt(io.BytesIO(data), delimiter=",", comments=None, quotechar=None, skiprows=skip,
                        usecols=0, dtype="S32")
    return labels, values


def _loadtxt_numbers_only(path: Path, n: int):
    data = _nan_cells(path.read_bytes(), n)
    return None, np.loadtxt(io.BytesIO(data), delimiter=",", comments=None, quotechar=None,
                            skiprows=_skip_rows(data), usecols=range(1, n + 4))


def _pyarrow_csv(path: Path, n: int):
    import pyarrow as pa
    import pyarrow.csv as pacsv

    data = path.read_bytes()
    skip = _skip_rows(data)
    columns = [f"c{k}" for k in range(n + 4)]
    table = pacsv.read_csv(
        pa.py_buffer(data),
        read_options=pacsv.ReadOptions(column_names=columns, skip_rows=skip, use_threads=True),
        convert_options=pacsv.ConvertOptions(column_types={c: pa.float64() for c in columns[1:]},
                                             null_values=[""]),
    )
    values = np.column_stack([table.column(k).to_numpy() for k in range(1, n + 4)])
    return table.column(0).to_numpy(zero_copy_only=False), values


def _parsers() -> dict:
    """The bare parsers that give the label column and the numbers, by name."""
    parsers = {
        "np.loadtxt, structured dtype (1 pass)": _loadtxt_structured,
        "np.loadtxt, labels and numbers (2 passes)": _loadtxt_two_passes,
    }
    try:
        import pyarrow.csv  # noqa: F401

        parsers["pyarrow.csv (2 threads)"] = _pyarrow_csv
    except ImportError:
        pass
    return parsers


def worker(path: Path, repeat: int) -> dict:
    """Timings of one file (run in a fresh process)."""
    import pincal.cli
    import pincal.pipeline  # noqa: F401  (imports out of the timings)
    import pincal.report  # noqa: F401
    import pincal.urdf  # noqa: F401
    from pincal.measurements import read_measurements
    from pincal.robots import load_robot

    with contextlib.suppress(ImportError):
        import pincal.refine  # noqa: F401
    robot = load_robot(ROBOT)
    n = robot.n_joints
    out: dict = {"bytes": path.stat().st_size, "parsers": {}}

    # (c) first, then (b): each peak from a process that has held nothing big yet.
    with tempfile.TemporaryDirectory() as folder:
        argv = ["identify", str(path), "--robot", ROBOT, "--out", str(Path(folder) / "out"), "--force"]
        sink = io.StringIO()

        def identify() -> int:
            with contextlib.redirect_stdout(sink), contextlib.redirect_stderr(sink):
                return pincal.cli.main(argv)

        out["peak_reset"] = _peak_reset()
        out["identify"], status = _best(identify, repeat)
        out["identify_peak"] = _peak_bytes()
        if status != 0:
            raise RuntimeError(f"pincal identify exited {status}: {sink.getvalue()[-2000:]}")

    def read():
        return read_measurements(path, robot)

    _peak_reset()
    out["read"], meas = _best(read, repeat)
    out["read_peak"] = _peak_bytes()

    for name, parse in _parsers().items():
        out["parsers"][name], (labels, values) = _best(lambda parse=parse: parse(path, n), repeat)
        # The same numbers as pincal's: NaN where pincal has NaN, the same floats elsewhere.
        out.setdefault("same_floats", True)
        out["same_floats"] &= bool(np.array_equal(values, np.hstack([meas.q, meas.points]), equal_nan=True))
        del labels, values
    out["rows"] = len(meas)
    del meas
    out["numbers_only"], _ = _best(lambda: _loadtxt_numbers_only(path, n), repeat)
    return out


def micro(repeat_identify: int = 300, repeat_refine: int = 50) -> dict:
    """Median and best in-process times of identify (6 × 36 points) and of the refinement alone."""
    from pincal.identify import identify
    from pincal.robots import load_robot
    from pincal.simulation import CampaignPlan, perturb_robot, simulate

    robot = load_robot(ROBOT)
    truth, _ = perturb_robot(robot, seed=SEED)
    meas = simulate(truth, CampaignPlan(points=MICRO_POINTS, noise=NOISE), seed=SEED).measurements

    def times(fn, count):
        fn()  # warm
        samples = []
        for _ in range(count):
            start = time.perf_counter()
            fn()
            samples.append(time.perf_counter() - start)
        return float(np.median(samples)), float(np.min(samples))

    out = {"rows": len(meas), "identify": times(lambda: identify(meas, robot), repeat_identify)}
    try:
        from pincal.refine import refine
    except ImportError:
        out["refine"] = None
        return out
    cal = identify(meas, robot)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out["refine"] = times(lambda: refine(cal), repeat_refine)
    return out


def profile(rows: int, top: int = 40) -> str:
    """cProfile of calibrate + write_outputs on the ``rows`` file, by cumulative time."""
    import cProfile
    import pstats

    from pincal.measurements import read_measurements
    from pincal.pipeline import calibrate, write_outputs
    from pincal.robots import load_robot

    robot = load_robot(ROBOT)
    meas = read_measurements(measurement_file(rows), robot)
    with tempfile.TemporaryDirectory() as folder, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        write_outputs(calibrate(meas, robot), folder)  # warm
        prof = cProfile.Profile()
        prof.enable()
        write_outputs(calibrate(meas, robot), folder)
        prof.disable()
    text = io.StringIO()
    pstats.Stats(prof, stream=text).sort_stats("cumulative").print_stats(top)
    return text.getvalue()


# --------------------------------------------------------------------------- driver side


def _run_worker(args: list[str]) -> dict:
    done = subprocess.run([sys.executable, __file__, *args], capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"worker {args} failed:\n{done.stderr[-3000:]}")
    return json.loads(done.stdout.splitlines()[-1])


#: ``pincal`` as its console script runs it (``from pincal.cli import main``), then the
#: process's own peak RSS on the last stderr line: VmHWM belongs to the process image
#: after exec, unlike the rusage a parent sees (which keeps the forking parent's peak).
_LAUNCH = (
    "import sys\n"
    "from pincal.cli import main\n"
    "status = main(sys.argv[1:])\n"
    "hwm = [l for l in open('/proc/self/status') if l.startswith('VmHWM:')]\n"
    "sys.stderr.write('\\nVmHWM ' + (hwm[0].split()[1] if hwm else '0') + '\\n')\n"
    "sys.exit(status)\n"
)


def cli_wall(path: Path, repeat: int) -> tuple[float, int]:
    """(best wall time [s], peak RSS [bytes]) of ``pincal identify`` as a command."""
    best, peak = float("inf"), 0
    with tempfile.TemporaryDirectory() as folder:
        command = [sys.executable, "-c", _LAUNCH, "identify", str(path), "--robot", ROBOT, "--out",
                   str(Path(folder) / "out"), "--force"]
        for _ in range(repeat):
            start = time.perf_counter()
            done = subprocess.run(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
            wall = time.perf_counter() - start
            if done.returncode != 0:
                raise RuntimeError(f"pincal identify exited {done.returncode}: {done.stderr[-2000:]}")
            best = min(best, wall)
            peak = max(peak, int(done.stderr.split()[-1]) * 1024)
    return best, peak


def _base_points() -> int:
    from pincal.simulation import CampaignPlan

    return CampaignPlan().base_points


def _slope(x0: float, t0: float, x1: float, t1: float) -> float:
    return float(np.log(t1 / t0) / np.log(x1 / x0))


def _mib(b: float) -> str:
    return f"{b / 2**20:.0f}"


def _report(results: list[dict], micro_result: dict, repeat: int, elapsed: float) -> str:
    parser_names = list(results[0]["parsers"])
    lines = [
        "pincal speed benchmark (benchmarks/speed.py)",
        f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f} at the end; numpy {np.__version__}; "
        f"every time is the best of {repeat} runs (the machine is shared).",
        f"files: {ROBOT} perturbed, 6 sweeps of rows/6 points and {_base_points()} base points, ±{NOISE * 1e3:g} mm "
        "uniform noise, written by write_measurements (shortest round-trip repr, up to 17 digits).",
        "(a) bare parse into arrays (labels + 9 numeric columns), fastest of: " + "; ".join(parser_names)
        + ("" if any("pyarrow" in p for p in parser_names) else " (pyarrow: not installed)"),
        "(b) pincal read_measurements (parse + validate); (c) in process: pincal.cli.main(['identify', FILE, "
        "'--robot', 'kr5', '--out', DIR]) = load robot + read + calibrate (outliers, circle point analysis, "
        "conditioning, refinement) + write_outputs; CLI: the same as a command, start-up and imports included.",
        "peak: RSS high-water mark of the worker process over (b), over (c) (each after handing freed memory back; "
        "imports and robot included, about 140 MiB) and of the whole CLI process.",
        "",
        f"{'rows':>9} {'MB':>6} | {'(a) s':>7} {'(b) s':>7} {'b/a':>5} {'(c) s':>7} {'c/a':>5} | "
        f"{'CLI s':>6} | {'peak (b)':>8} {'(c)':>5} {'CLI':>5} MiB | (a) parser",
        "-" * 118,
    ]
    for r in results:
        a_name = min(r["parsers"], key=r["parsers"].get)
        a = r["parsers"][a_name]
        lines.append(
            f"{r['rows']:>9} {r['bytes'] / 1e6:>6.1f} | {a:>7.3f} {r['read']:>7.3f} {r['read'] / a:>5.2f} "
            f"{r['identify']:>7.3f} {r['identify'] / a:>5.2f} | {r['cli']:>6.2f} | "
            f"{_mib(r['read_peak']):>8} {_mib(r['identify_peak']):>5} {_mib(r['cli_peak']):>5}     | {a_name}"
        )
    same = all(r["same_floats"] for r in results)
    lines += ["", "bare parsers [s] (and np.loadtxt on the 9 numeric columns alone, no labels); their numbers "
              f"are {'the same floats as' if same else 'NOT the same as'} read_measurements':"]
    for r in results:
        cells = "  ".join(f"{name}: {t:.3f}" for name, t in r["parsers"].items())
        lines.append(f"{r['rows']:>9}  {cells}  numbers only: {r['numbers_only']:.3f}")

    by_rows = {10 ** round(np.log10(r["rows"])): r for r in results}
    series = {
        "(a)": lambda r: min(r["parsers"].values()),
        "(b)": lambda r: r["read"],
        "(c)": lambda r: r["identify"],
    }
    sizes = sorted(by_rows)
    lines += ["", "scaling exponent d log(time) / d log(rows)"]
    header = "      " + "".join(f"{f'{sizes[i]:.0e}->{sizes[i + 1]:.0e}':>14}" for i in range(len(sizes) - 1))
    if 10**4 in by_rows and 10**6 in by_rows:
        header += f"{'1e+04->1e+06':>14}"
    lines.append(header)
    for name, get in series.items():
        row = f"{name:<6}"
        for i in range(len(sizes) - 1):
            r0, r1 = by_rows[sizes[i]], by_rows[sizes[i + 1]]
            row += f"{_slope(r0['rows'], get(r0), r1['rows'], get(r1)):>14.2f}"
        if 10**4 in by_rows and 10**6 in by_rows:
            r0, r1 = by_rows[10**4], by_rows[10**6]
            row += f"{_slope(r0['rows'], get(r0), r1['rows'], get(r1)):>14.2f}"
        lines.append(row)

    big = [r for r in results if r["rows"] >= 10**4]
    if len(big) >= 2:
        x = np.array([r["rows"] for r in big], dtype=float)
        lines += ["", "affine fit t = fixed + per_row · rows over the sizes ≥ 10^4 (relative least squares; "
                  "largest relative misfit):"]
        for name, get in series.items():
            t = np.array([get(r) for r in big])
            (per_row, fixed), *_ = np.linalg.lstsq(np.c_[x, np.ones_like(x)] / t[:, None], np.ones_like(t),
                                                   rcond=None)
            misfit = np.max(np.abs(fixed + per_row * x - t) / t)
            lines.append(f"{name:<6} fixed {fixed:7.3f} s   per row {per_row * 1e6:6.3f} µs   misfit {misfit:5.1%}")
    linearity = _marginal_ratio(by_rows, series["(c)"])
    if linearity is not None:
        lines.append(f"(c) marginal cost per row, 10^5 -> 10^6 over 10^4 -> 10^5: {linearity:.2f} (1 = linear)")

    lines += ["", f"in process, {micro_result['rows']} rows ({MICRO_POINTS} points a sweep), median (best) of many runs:"]
    med, best = micro_result["identify"]
    lines.append(f"  identify (circle point analysis)   {med * 1e3:7.2f} ms ({best * 1e3:.2f})")
    if micro_result["refine"] is None:
        lines.append("  refinement: not available")
    else:
        med, best = micro_result["refine"]
        lines.append(f"  refinement (refine.refine alone)   {med * 1e3:7.2f} ms ({best * 1e3:.2f})")

    lines += ["", "targets"]
    if 10**6 in by_rows:
        r = by_rows[10**6]
        a = min(r["parsers"].values())
        lines.append(_target(f"10^6 rows: (c) ≤ {TARGET_RATIO:g} × (a)", f"{r['identify'] / a:.2f} ×",
                             r["identify"] <= TARGET_RATIO * a))
        lines.append(_target(f"10^6 rows: (c) < {TARGET_SECONDS:g} s", f"{r['identify']:.2f} s (CLI {r['cli']:.2f} s)",
                             r["identify"] < TARGET_SECONDS))
        peak = max(r["read_peak"], r["identify_peak"], r["cli_peak"])
        lines.append(_target("10^6 rows: peak memory < 1 GiB", f"{_mib(peak)} MiB", peak < TARGET_MEMORY))
    if 10**4 in by_rows and 10**6 in by_rows and len(big) >= 2:
        # Linear within 20 %: no worse than linear (the per-row cost at 10^6 at
        # most 1.2 times that at 10^4) and an affine law (a fixed cost plus a
        # constant cost per row) fitting every size >= 10^4 within 20 %.
        # (The marginal ratio above divides by a small, noisy difference at
        # 10^4 -> 10^5, where the fixed cost dominates: shown, not judged.)
        r0, r1 = by_rows[10**4], by_rows[10**6]
        slope = _slope(r0["rows"], r0["identify"], r1["rows"], r1["identify"])
        growth = (r1["identify"] / r1["rows"]) / (r0["identify"] / r0["rows"])
        t = np.array([r["identify"] for r in big])
        (per_row, fixed), *_ = np.linalg.lstsq(np.c_[x, np.ones_like(x)] / t[:, None], np.ones_like(t), rcond=None)
        misfit = float(np.max(np.abs(fixed + per_row * x - t) / t))
        lines.append(_target(f"10^4 -> 10^6: (c) linear within {TARGET_LINEARITY:.0%}",
                             f"per-row cost 10^6 / 10^4 {growth:.2f}, affine misfit {misfit:.1%}, exponent {slope:.2f}",
                             growth <= 1 + TARGET_LINEARITY and misfit <= TARGET_LINEARITY,
                             "exponent below 1: a size-independent cost" if slope < 1 - TARGET_LINEARITY else ""))
    med, _ = micro_result["identify"]
    lines.append(_target(f"identify 6 × {MICRO_POINTS} < {TARGET_IDENTIFY * 1e3:g} ms", f"{med * 1e3:.2f} ms",
                         med < TARGET_IDENTIFY))
    if micro_result["refine"] is not None:
        med, _ = micro_result["refine"]
        lines.append(_target(f"refinement 6 × {MICRO_POINTS} < {TARGET_REFINE * 1e3:g} ms", f"{med * 1e3:.2f} ms",
                             med < TARGET_REFINE))
    lines += ["", f"({elapsed:.0f} s)"]
    return "\n".join(lines) + "\n"


def _marginal_ratio(by_rows: dict, get) -> float | None:
    """Per-row cost from 10^5 to 10^6 over that from 10^4 to 10^5 (None without those sizes)."""
    if not all(size in by_rows for size in (10**4, 10**5, 10**6)):
        return None
    r4, r5, r6 = by_rows[10**4], by_rows[10**5], by_rows[10**6]
    late = (get(r6) - get(r5)) / (r6["rows"] - r5["rows"])
    early = (get(r5) - get(r4)) / (r5["rows"] - r4["rows"])
    return float(late / early)


def _target(what: str, value: str, ok: bool, note: str = "") -> str:
    return f"  {'met   ' if ok else 'MISSED'}  {what:<42} {value}" + (f"  ({note})" if note else "")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default=",".join(f"{s:.0e}" for s in SIZES),
                        help="rows per file, comma-separated (default 1e3,1e4,1e5,1e6)")
    parser.add_argument("--repeat", type=int, default=3, help="runs per timing, the best kept (default 3)")
    parser.add_argument("--out", type=Path, help="also write the output here")
    parser.add_argument("--profile", type=float, metavar="ROWS", help="print a cProfile at this size instead")
    parser.add_argument("--worker", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("--micro", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker is not None:
        print(json.dumps(worker(args.worker, args.repeat)))
        return 0
    if args.micro:
        print(json.dumps(micro()))
        return 0
    if args.profile is not None:
        print(profile(int(args.profile)), end="")
        return 0

    start = time.perf_counter()
    results = []
    for rows in (int(float(s)) for s in args.sizes.split(",")):
        path = measurement_file(rows)
        result = _run_worker(["--worker", str(path), "--repeat", str(args.repeat)])
        result["cli"], result["cli_peak"] = cli_wall(path, args.repeat)
        results.append(result)
        print(f"  {result['rows']} rows done ({time.perf_counter() - start:.0f} s)", file=sys.stderr)
    micro_result = _run_worker(["--micro"])
    text = _report(results, micro_result, args.repeat, time.perf_counter() - start)
    print(text, end="")
    if args.out:
        from pincal.output import atomic_file

        with atomic_file(args.out) as tmp:
            tmp.write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
