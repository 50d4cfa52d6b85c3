"""Which C parser reads the numbers of a measurement file fastest? (run by hand)

    python benchmarks/parse_choice.py [ROWS]

Writes a file of ROWS rows (default 10^6) with ``write_measurements`` (every
number at full ``repr`` precision, random non-zero locks), then times, best of
3, wall and CPU:

- ``read_measurements`` end to end (fast path: pyarrow's CSV reader for bodies of
  ``_PYARROW_MIN_BYTES`` or more when it is installed, numpy's C ``loadtxt`` else);
- ``np.loadtxt`` alone on the numeric columns (the floor of that design);
- ``np.fromstring(sep=",")`` alone (numpy's other C text parser);
- ``pyarrow.csv.read_csv`` (if importable; the optional ``fast`` extra) with 1 and
  2 threads, including the conversion of its columns to one numpy array.

and checks that each parser gives the same floats as Python's ``float``.
"""

from __future__ import annotations

import io
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from pincal.measurements import BASE, POSE, Measurements, read_measurements, write_measurements

NAMES = tuple(f"joint_a{i}" for i in range(1, 7))


def simulated(rows: int, rng: np.random.Generator) -> Measurements:
    """Base rows, 6 sweeps on circles with random locks, pose rows (grouped, as devices write)."""
    n_base = n_pose = max(3, rows // 1000)
    per_sweep = (rows - n_base - n_pose) // 6
    kinds = [np.full(n_base, BASE)]
    qs = [np.full((n_base, 6), np.nan)]
    points = [np.c_[rng.uniform(0.5, 1.5, (n_base, 2)), rng.normal(0.01, 1e-4, n_base)]]
    locks = rng.uniform(-1, 1, 6)
    for j in range(6):
        m = per_sweep if j < 5 else rows - n_base - n_pose - 5 * per_sweep
        q = np.tile(locks, (m, 1))
        q[:, j] = np.linspace(-1.0, 1.0, m)
        u, v = np.linalg.qr(rng.standard_normal((3, 3)))[0][:, :2].T
        t = q[:, j][:, None]
        circle = (0.3 + 0.1 * j) * (np.cos(t) * u + np.sin(t) * v)
        points.append(rng.uniform(-1, 1, 3) + [1.5, 0, 1] + circle + rng.normal(0, 1e-5, (m, 3)))
        kinds.append(np.full(m, j))
        qs.append(q)
    kinds.append(np.full(n_pose, POSE))
    qs.append(rng.uniform(-1, 1, (n_pose, 6)))
    points.append(rng.uniform(0, 2, (n_pose, 3)))
    kind = np.concatenate(kinds)
    return Measurements(NAMES, kind, np.concatenate(qs), np.concatenate(points),
                        np.zeros(kind.size, dtype=int))


def best_of(fn, repeat: int = 3) -> tuple[float, float, object]:
    """(best wall [s], best CPU [s], last result) of ``fn()``."""
    walls, cpus = [], []
    for _ in range(repeat):
        wall, cpu = time.perf_counter(), time.process_time()
        out = fn()
        walls.append(time.perf_counter() - wall)
        cpus.append(time.process_time() - cpu)
    return min(walls), min(cpus), out


def main(rows: int) -> None:
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "m.csv"
        write_measurements(simulated(rows, np.random.default_rng(0)), path)
        data = path.read_bytes()
        body = data[data.index(b"\nsweep,") + 1:]
        body = body[body.index(b"\n") + 1:]
        numeric = b"".join(line.split(b",", 1)[1] + b"\n" for line in body.splitlines()
                           if not line.startswith(b"base"))
        flat = numeric.replace(b"\n", b",")[:-1]
        reference = np.array([float(v) for v in flat.split(b",")])
        print(f"{rows} rows, {len(data) / 1e6:.1f} MB, {os.cpu_count()} CPUs, "
              f"load {os.getloadavg()[0]:.1f}")

        def report(name, fn, check=True):
            wall, cpu, values = best_of(fn)
            same = ""
            if check:
                same = np.array_equal(np.ravel(values), reference)
                same = "  same floats as float()" if same else "  DIFFERENT floats"
            print(f"  {name:<34} wall {wall:6.3f} s  cpu {cpu:6.3f} s{same}")

        report("read_measurements (end to end)", lambda: read_measurements(path, NAMES),
               check=False)
        report("np.loadtxt", lambda: np.loadtxt(io.BytesIO(numeric), delimiter=",", comments=None))
        report("np.fromstring(sep=',')", lambda: np.fromstring(flat, sep=","))
        try:
            import pyarrow as pa
            import pyarrow.csv as pacsv
        except ImportError:
            print("  pyarrow: not installed")
            return
        for threads in (False, True):
            def arrow(threads=threads):
                table = pacsv.read_csv(pa.py_buffer(numeric), read_options=pacsv.ReadOptions(
                    use_threads=threads, autogenerate_column_names=True))
                return np.column_stack([c.to_numpy() for c in table.columns])
            report(f"pyarrow.csv ({'2 threads' if threads else '1 thread'})", arrow)


if __name__ == "__main__":
    main(int(float(sys.argv[1])) if len(sys.argv) > 1 else 10**6)
