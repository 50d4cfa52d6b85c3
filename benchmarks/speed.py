"""Speed benchmark: ``pincal identify`` against the honest baseline, ``pyarrow.csv.read_csv``.

Baseline: ``pyarrow.csv.read_csv(path)`` at its defaults into a Table (two
threads here, the labels left in Arrow); the one option given is
``ReadOptions(skip_rows=K)``, K the comment lines before the header, without
which pyarrow refuses the file. Every ratio below is to the baseline of the
same file, measured in the same worker process.

Files (KR5 perturbed as ``pincal simulate`` does, ±0.01 mm uniform noise,
written once by ``write_measurements`` and cached in
``$TMPDIR/pincal-speed-benchmark/``):

- sweeps: six sweeps of rows/6 points and 36 base points, at each of
  ``--sizes`` (default 10^4, 10^5, 10^6 rows);
- poses: six sweeps of 36 points, 36 base points and ``--poses`` (default
  10^6) ``pose`` rows at random configurations;
- small: six sweeps of 36 points and 36 base points (the 6 × 36 file).

For each file a fresh worker process times, best of ``--repeat`` runs (the
machine is shared): (a) the baseline; (b) ``read_measurements``; (c) the whole
job in process, ``pincal.cli.main(["identify", FILE, "--robot", "kr5",
"--out", DIR, "--force"])`` = load robot, read, calibrate, write outputs
(imports done before), with its peak RSS (VmHWM, reset before it). From this
process: the wall time and peak RSS of ``pincal identify`` run as a command,
and, on the small file, ``python -X importtime`` of that command summarised by
package, beside the interpreter's own start-up.

Then the peer comparison (``peer.py``): campaigns of poses alone calibrated by
``pincal identify`` as a command and by FIGAROH 1.0.2 as a process
(``figaroh_side.py``), the same files, the same held-out configurations, both
times and held-out errors and their ratio (``--peer-only`` runs it alone,
``--no-peer`` leaves it out).

``--profile FILE_OR_ROWS`` prints a cProfile of calibrate + write_outputs.

Run: ``python benchmarks/speed.py [--sizes 1e4,1e5,1e6] [--poses 1e6]
[--repeat 3] [--out FILE]`` (a few minutes, and about two more for the peer
comparison; about half a minute more to write the files the first time). Needs
pyarrow (``pip install -e '.[fast]'``), and figaroh for the peer comparison.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import gc
import io
import json
import os
import re
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

import peer

SIZES = (10**4, 10**5, 10**6)
POSES = 10**6
ROBOT = "kr5"
NOISE = 1e-5  # uniform half-width per coordinate [m]
SEED = 0
CACHE = Path(tempfile.gettempdir()) / "pincal-speed-benchmark"
MICRO_POINTS = 36
#: The speed targets: the job against the honest baseline (pyarrow's reader of the same file).
TARGET_SWEEPS = 3.0      # 10^6 sweep rows: job ≤ 3 × baseline; command ≤ 3 × baseline + small command
TARGET_POSES = 8.0       # 10^6 pose rows (plus the sweeps): job ≤ 8 × baseline
TARGET_SMALL = 0.3       # the command on the 6 × 36 file [s]
TARGET_MEMORY = 1 << 30  # peak RSS at 10^6 rows [bytes]


# --------------------------------------------------------------------------- files


def measurement_file(points: int, poses: int = 0) -> Path:
    """The cached file of six sweeps of ``points`` points, 36 base points and ``poses`` pose rows."""
    from pincal.measurements import write_measurements
    from pincal.robot.load import load_robot
    from pincal.simulation import CampaignPlan, perturb_robot, simulate

    plan = CampaignPlan(points=points, noise=NOISE, poses=poses)
    name = f"{ROBOT}-{plan.points}x6-base{plan.base_points}" + (f"-poses{poses}" if poses else "") + f"-seed{SEED}.csv"
    path = CACHE / name
    if not path.exists():
        CACHE.mkdir(parents=True, exist_ok=True)
        truth, _ = perturb_robot(load_robot(ROBOT), seed=SEED)
        write_measurements(simulate(truth, plan, seed=SEED).measurements, path)  # atomic
    return path


def comment_lines(path: Path) -> int:
    """Lines before the header (``#`` lines): pyarrow's ``skip_rows``."""
    count = 0
    with open(path, "rb") as f:
        for line in f:
            if not line.startswith(b"#"):
                return count
            count += 1
    return count


# --------------------------------------------------------------------------- worker side


def _peak_reset() -> None:
    """Reset this process's peak RSS (VmHWM) to its RSS, after handing freed memory back."""
    gc.collect()
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    with contextlib.suppress(OSError):
        Path("/proc/self/clear_refs").write_text("5")


def _peak_bytes() -> int:
    """Peak RSS of this process since start or the last reset [bytes]."""
    with contextlib.suppress(OSError):
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) * 1024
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


def baseline(path: Path, skip: int):
    """The baseline: ``pyarrow.csv.read_csv`` at its defaults, the comment lines skipped."""
    import pyarrow.csv as pacsv

    return pacsv.read_csv(path, read_options=pacsv.ReadOptions(skip_rows=skip))


def worker(path: Path, repeat: int) -> dict:
    """Timings of one file (run in a fresh process)."""
    import pyarrow.csv  # noqa: F401  (imports out of the timings)

    import pincal.cli
    import pincal.exports.urdf  # noqa: F401
    import pincal.pipeline  # noqa: F401
    import pincal.refinement  # noqa: F401
    import pincal.reports.report  # noqa: F401
    from pincal.measurements import read_measurements
    from pincal.robot.load import load_robot

    with contextlib.suppress(ImportError):
        import scipy.linalg  # noqa: F401  (the refinement's rank test imports it)
    skip = comment_lines(path)
    out: dict = {"bytes": path.stat().st_size}
    with tempfile.TemporaryDirectory() as folder:
        argv = ["identify", str(path), "--robot", ROBOT, "--out", str(Path(folder) / "out"), "--force"]
        sink = io.StringIO()

        def identify() -> int:
            with contextlib.redirect_stdout(sink), contextlib.redirect_stderr(sink), warnings.catch_warnings():
                warnings.simplefilter("ignore")
                return pincal.cli.main(argv)

        _peak_reset()
        out["job"], status = _best(identify, repeat)
        out["job_peak"] = _peak_bytes()
        if status != 0:
            raise RuntimeError(f"pincal identify exited {status}: {sink.getvalue()[-2000:]}")
    robot = load_robot(ROBOT)
    out["read"], meas = _best(lambda: read_measurements(path, robot), repeat)
    out["rows"] = len(meas)
    del meas
    out["baseline"], table = _best(lambda: baseline(path, skip), repeat)
    out["baseline_rows"] = table.num_rows
    return out


def micro(repeat_identify: int = 200, repeat_refine: int = 50) -> dict:
    """Median and best in-process times of identify (6 × 36 points) and of the refinement alone."""
    from pincal.identification.circle_point import identify
    from pincal.refinement import refine
    from pincal.robot.load import load_robot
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

    cal = identify(meas, robot)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return {"rows": len(meas), "identify": times(lambda: identify(meas, robot), repeat_identify),
                "refine": times(lambda: refine(cal), repeat_refine)}


def profile(path: Path, top: int = 40) -> str:
    """cProfile of calibrate + write_outputs on ``path``, by cumulative time."""
    import cProfile
    import pstats

    from pincal.measurements import read_measurements
    from pincal.pipeline import calibrate, write_outputs
    from pincal.robot.load import load_robot

    robot = load_robot(ROBOT)
    meas = read_measurements(path, robot)
    with tempfile.TemporaryDirectory() as folder, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        write_outputs(calibrate(meas, robot), folder)  # warm
        prof = cProfile.Profile()
        prof.enable()
        write_outputs(calibrate(meas, robot), folder, force=True)
        prof.disable()
    text = io.StringIO()
    pstats.Stats(prof, stream=text).sort_stats("cumulative").print_stats(top)
    return text.getvalue()


# --------------------------------------------------------------------------- driver side


def _worker_env() -> dict:
    """The environment of the workers: the command's (one BLAS thread unless set, as ``pincal.cli``
    sets it before numpy loads)."""
    env = dict(os.environ)
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    return env


def _run_worker(args: list[str]) -> dict:
    done = subprocess.run([sys.executable, __file__, *args], capture_output=True, text=True, env=_worker_env())
    if done.returncode != 0:
        raise RuntimeError(f"worker {args} failed:\n{done.stderr[-3000:]}")
    return json.loads(done.stdout.splitlines()[-1])


#: ``pincal`` as its console script runs it (``pincal.cli.run``), its own peak RSS written on the
#: last stderr line by an exit handler (``run`` runs them before it exits).
_LAUNCH = (
    "import atexit, sys\n"
    "from pincal.cli import run\n"
    "def hwm():\n"
    "    lines = [l for l in open('/proc/self/status') if l.startswith('VmHWM:')]\n"
    "    sys.stderr.write('\\nVmHWM ' + (lines[0].split()[1] if lines else '0') + '\\n')\n"
    "atexit.register(hwm)\n"
    "run()\n"
)


def _identify_argv(path: Path, folder: str) -> list[str]:
    return ["identify", str(path), "--robot", ROBOT, "--out", str(Path(folder) / "out"), "--force"]


def cli_wall(path: Path, repeat: int) -> tuple[float, int]:
    """(best wall time [s], peak RSS [bytes]) of ``pincal identify`` as a command."""
    best, peak = float("inf"), 0
    with tempfile.TemporaryDirectory() as folder:
        command = [sys.executable, "-c", _LAUNCH, *_identify_argv(path, folder)]
        for _ in range(repeat):
            start = time.perf_counter()
            done = subprocess.run(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
            wall = time.perf_counter() - start
            if done.returncode != 0:
                raise RuntimeError(f"pincal identify exited {done.returncode}: {done.stderr[-2000:]}")
            best = min(best, wall)
            peak = max(peak, int(done.stderr.split()[-1]) * 1024)
    return best, peak


def _wall(command: list[str], repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        subprocess.run(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
        best = min(best, time.perf_counter() - start)
    return best


#: Packages of the import-time summary, in order; the rest is "other".
_GROUPS = ("pincal", "numpy", "pinocchio", "coal", "scipy", "lxml", "example_robot_data", "pyarrow", "matplotlib",
           "meshcat")


def import_breakdown(path: Path, repeat: int) -> dict:
    """``python -X importtime`` of the small-file command, self times summed by top-level package
    (the run with the least total of ``repeat``) [s]; and the interpreter's own start-up."""
    best = None
    with tempfile.TemporaryDirectory() as folder:
        command = [sys.executable, "-X", "importtime", "-c", _LAUNCH, *_identify_argv(path, folder)]
        for _ in range(repeat):
            done = subprocess.run(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
            groups: dict[str, float] = {}
            for line in done.stderr.splitlines():
                m = re.match(r"import time:\s+(\d+) \|\s+\d+ \|(\s*)(\S+)", line)
                if not m:
                    continue
                top = m.group(3).split(".")[0]
                key = top if top in _GROUPS else "other (stdlib, site, ...)"
                groups[key] = groups.get(key, 0.0) + int(m.group(1)) * 1e-6
            if best is None or sum(groups.values()) < sum(best.values()):
                best = groups
    python = _wall([sys.executable, "-c", "pass"], repeat)
    return {"imports": best, "python": python}


def _mib(b: float) -> str:
    return f"{b / 2**20:.0f}"


def _target(what: str, value: str, ok: bool) -> str:
    return f"  {'met   ' if ok else 'MISSED'}  {what:<58} {value}"


def _report(sweeps: list[dict], poses: dict, small: dict, micro_result: dict, imports: dict,
            repeat: int, elapsed: float, load: tuple[float, float]) -> str:
    import pyarrow

    lines = [
        "pincal speed benchmark (benchmarks/speed.py), against pyarrow.csv.read_csv",
        f"machine: {os.cpu_count()} CPUs, load average {load[0]:.1f} at the start and {load[1]:.1f} at the end "
        f"(the machine is shared); numpy {np.__version__}, pyarrow {pyarrow.__version__}; every time is the "
        f"best of {repeat} runs.",
        f"files: {ROBOT} perturbed, ±{NOISE * 1e3:g} mm uniform noise, 36 base points; 'sweeps': six sweeps of "
        "rows/6 points; 'poses': six sweeps of 36 points plus pose rows at random configurations.",
        "(a) baseline: pyarrow.csv.read_csv(path, read_options=ReadOptions(skip_rows=<comment lines>)), "
        "otherwise at its defaults, into a Table;",
        "(b) read_measurements (parse and validate); (c) the whole job in process: pincal.cli.main(['identify', "
        "FILE, '--robot', 'kr5', '--out', DIR]) = load robot, read, calibrate, write dh.csv, report.json, "
        "calibrated.urdf and the exports; command: the same as a process run as the console script runs it "
        "(pincal.cli.run), start-up and exit included (pincal's bytecode compiled first, as any run after "
        "the first has it).",
        "peak: RSS high-water mark over (c) in the worker (imports and robot included) and of the command. "
        f"BLAS threads: OPENBLAS_NUM_THREADS={_worker_env()['OPENBLAS_NUM_THREADS']} in the workers, as the "
        "command sets it unless the environment does.",
        "",
        f"{'file':<7} {'rows':>9} {'MB':>6} | {'(a) s':>7} {'(b) s':>7} {'b/a':>5} {'(c) s':>7} {'c/a':>5} | "
        f"{'cmd s':>6} {'cmd/a':>6} | {'peak (c)':>8} {'cmd':>5} MiB",
        "-" * 104,
    ]
    for name, r in [*(("sweeps", r) for r in sweeps), ("poses", poses), ("small", small)]:
        a = r["baseline"]
        lines.append(
            f"{name:<7} {r['rows']:>9} {r['bytes'] / 1e6:>6.1f} | {a:>7.3f} {r['read']:>7.3f} {r['read'] / a:>5.2f} "
            f"{r['job']:>7.3f} {r['job'] / a:>5.2f} | {r['cli']:>6.2f} {r['cli'] / a:>6.1f} | "
            f"{_mib(r['job_peak']):>8} {_mib(r['cli_peak']):>5}"
        )
    if len(sweeps) >= 2:
        r0, r1 = sweeps[0], sweeps[-1]
        growth = np.log(r1["rows"] / r0["rows"])
        slope = np.log(r1["job"] / r0["job"]) / growth
        lines.append(f"sweeps: (c) grows as rows^{slope:.2f} from {r0['rows']} to {r1['rows']} rows "
                     f"(the baseline as rows^{np.log(r1['baseline'] / r0['baseline']) / growth:.2f}).")

    groups = imports["imports"]
    total = sum(groups.values())
    lines += ["", f"start-up: `pincal identify` on the 6 × 36 file takes {small['cli']:.3f} s as a command; "
              f"the job in process {small['job'] * 1e3:.0f} ms; the interpreter alone (python -c pass) "
              f"{imports['python'] * 1e3:.0f} ms;",
              f"python -X importtime of that command, self times by package (sum {total * 1e3:.0f} ms; "
              "importtime's own overhead included):"]
    for key, value in sorted(groups.items(), key=lambda kv: -kv[1]):
        lines.append(f"  {key:<28} {value * 1e3:6.0f} ms")

    lines += ["", f"in process, {micro_result['rows']} rows ({MICRO_POINTS} points a sweep), "
                  "median (best) of many runs:"]
    med, best = micro_result["identify"]
    lines.append(f"  identify (circle point analysis)   {med * 1e3:7.2f} ms ({best * 1e3:.2f})")
    med, best = micro_result["refine"]
    lines.append(f"  refinement (refine.refine alone)   {med * 1e3:7.2f} ms ({best * 1e3:.2f})")

    big = max(sweeps, key=lambda r: r["rows"])
    a = big["baseline"]
    lines += ["", f"targets (baseline at {big['rows']} sweep rows: {a:.3f} s; at {poses['rows']} rows with poses: "
              f"{poses['baseline']:.3f} s)"]
    lines.append(_target(f"sweeps, {big['rows']} rows: (c) ≤ {TARGET_SWEEPS:g} × (a)",
                         f"{big['job'] / a:.2f} × ({big['job']:.2f} s)", big["job"] <= TARGET_SWEEPS * a))
    limit = TARGET_SWEEPS * a + small["cli"]
    lines.append(_target(f"sweeps, {big['rows']} rows: command ≤ {TARGET_SWEEPS:g} × (a) + small command",
                         f"{big['cli']:.2f} s (limit {limit:.2f} s; {(big['cli'] - small['cli']) / a:.2f} × (a) "
                         "beyond the small command)", big["cli"] <= limit))
    lines.append(_target(f"poses, {poses['rows']} rows: (c) ≤ {TARGET_POSES:g} × (a)",
                         f"{poses['job'] / poses['baseline']:.2f} × ({poses['job']:.2f} s)",
                         poses["job"] <= TARGET_POSES * poses["baseline"]))
    lines.append(_target(f"command on the 6 × {MICRO_POINTS} file ≤ {TARGET_SMALL:g} s", f"{small['cli']:.3f} s",
                         small["cli"] <= TARGET_SMALL))
    peak = max(big["job_peak"], big["cli_peak"], poses["job_peak"], poses["cli_peak"])
    lines.append(_target("peak memory at 10^6 rows ≤ 1 GiB", f"{_mib(peak)} MiB", peak <= TARGET_MEMORY))
    lines += ["", f"({elapsed:.0f} s)"]
    return "\n".join(lines) + "\n"


def _measure(path: Path, repeat: int) -> dict:
    result = _run_worker(["--worker", str(path), "--repeat", str(repeat)])
    result["cli"], result["cli_peak"] = cli_wall(path, repeat)
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default=",".join(f"{s:.0e}" for s in SIZES),
                        help="rows of the sweep files, comma-separated (default 1e4,1e5,1e6)")
    parser.add_argument("--poses", type=float, default=POSES, help="pose rows of the pose file (default 1e6)")
    parser.add_argument("--repeat", type=int, default=3, help="runs per timing, the best kept (default 3)")
    parser.add_argument("--out", type=Path, help="also write the output here")
    parser.add_argument("--profile", metavar="FILE|ROWS", help="print a cProfile of this file (or sweep file of "
                        "this many rows) instead")
    parser.add_argument("--peer-only", action="store_true", help="run the comparison with FIGAROH alone")
    parser.add_argument("--no-peer", action="store_true", help="leave the comparison with FIGAROH out")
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
        path = Path(args.profile)
        if not path.exists():
            path = measurement_file(int(float(args.profile)) // 6)
        print(profile(path), end="")
        return 0
    try:
        import pyarrow.csv  # noqa: F401
    except ImportError:
        print("speed.py: the baseline is pyarrow's CSV reader: pip install -e '.[fast]'", file=sys.stderr)
        return 2

    # The package's bytecode, as any run after the first has it: this machine sets
    # PYTHONDONTWRITEBYTECODE, so an editable install would otherwise compile pincal at every start.
    import compileall

    import pincal

    compileall.compile_dir(str(Path(pincal.__file__).parent), quiet=1)
    start, load = time.perf_counter(), os.getloadavg()[0]
    if args.peer_only:
        text = "\n".join(_peer(args.repeat, start, load)) + "\n"
        print(text, end="")
        _write(args.out, text)
        return 0
    sweeps = []
    for rows in (int(float(s)) for s in args.sizes.split(",")):
        sweeps.append(_measure(measurement_file(rows // 6), args.repeat))
        print(f"  {sweeps[-1]['rows']} sweep rows done ({time.perf_counter() - start:.0f} s)", file=sys.stderr)
    poses = _measure(measurement_file(MICRO_POINTS, int(args.poses)), args.repeat)
    print(f"  {poses['rows']} rows with poses done ({time.perf_counter() - start:.0f} s)", file=sys.stderr)
    small_path = measurement_file(MICRO_POINTS)
    small = _run_worker(["--worker", str(small_path), "--repeat", str(max(args.repeat, 5))])
    small["cli"], small["cli_peak"] = cli_wall(small_path, max(args.repeat, 5))
    imports = import_breakdown(small_path, max(args.repeat, 5))
    micro_result = _run_worker(["--micro"])
    text = _report(sweeps, poses, small, micro_result, imports, args.repeat, time.perf_counter() - start,
                   (load, os.getloadavg()[0]))
    if not args.no_peer:
        text += "\n".join(_peer(args.repeat, start, load)) + "\n"
    print(text, end="")
    _write(args.out, text)
    return 0


def _write(path: Path | None, text: str) -> None:
    if path:
        from pincal.util.output import atomic_file

        with atomic_file(path) as tmp:
            tmp.write_text(text, encoding="utf-8")


def _peer(repeat: int, start: float, load: float) -> list[str]:
    """The comparison with FIGAROH (``peer.py``), its lines for the report."""
    results = []
    for name, targets in peer.CASES:
        results.append(peer.run_case(CACHE, name, targets, repeat, _LAUNCH))
        print(f"  peer {name} x{targets} done ({time.perf_counter() - start:.0f} s)", file=sys.stderr)
    structural = peer.run_case(CACHE, "ur5", 1, 1, _LAUNCH, method="structural")
    lines = peer.report(results, structural)
    lines.append(f"(peer: load average {load:.1f} at the start of the run, {os.getloadavg()[0]:.1f} at its end; "
                 f"{time.perf_counter() - start:.0f} s from the start)")
    return lines


if __name__ == "__main__":
    sys.exit(main())
