"""``pincal demo``: the KR5 case of the paper's Table 2, end to end."""

from __future__ import annotations

from pathlib import Path

from ..util.output import FOLDER, Output


def add_parser(sub) -> None:
    p = sub.add_parser("demo", help="the KUKA KR5 case of the paper's Table 2, end to end",
                       description="Simulate the KR5 (as specified, and perturbed) at ±0.01 mm and ±0.1 mm, "
                       "identify it "
                       "and print specification / truth / identified side by side.")
    p.add_argument("--points", type=int, default=360, help="points per sweep (default 360)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--out", type=Path, metavar="DIR", help="also write the perturbed case's outputs here")
    p.add_argument("--force", action="store_true", help="replace an existing --out directory")


def outputs(args) -> list[Output]:
    return [] if args.out is None else [Output(args.out, FOLDER, "--out")]


def inputs(args) -> list:
    return []


def run(args) -> int:
    from ..demo import run_demo
    from ..robot.load import load_robot
    from ..util.output import commit_outputs, reserve_space
    from .identify import result_bytes

    if args.out is not None:
        reserve_space(args.out, *result_bytes(load_robot("kr5")))
    text = run_demo(points=args.points, seed=args.seed, out=args.out, force=args.force)
    commit_outputs()
    print(text)
    return 0
