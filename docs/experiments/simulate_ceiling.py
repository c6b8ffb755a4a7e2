"""How fast could the full cut run if the MLI contact plant's tick cost nothing?

Runs the default cut headless three ways in one process, interleaved `--repeat` times:
as it is; with MliContactPlant's update replaced by an empty one (Drake still dispatches it
every 1 ms step, the blade then meets no MLI); and the C++-only floor of `mlicut bench
simulate`. Prints µs per 1 ms plant step (median over the repeats) and the ratio floor/cut.

    python docs/experiments/simulate_ceiling.py [--duration 10] [--repeat 3]

An experiment, not a benchmark of the product: the empty-contact run is not a valid cut.
"""

from __future__ import annotations

import argparse
import statistics
import time


def cut_us_per_step(duration: float, empty_contact: bool) -> float:
    from mlicut.diagrams.scenario import load_scenario
    from mlicut.diagrams.teleop_cut import PLANT_STEP, make_teleop_cut
    from mlicut.systems.mli_contact_plant import MliContactPlant
    from pydrake.systems.analysis import Simulator

    saved = MliContactPlant._update
    if empty_contact:
        MliContactPlant._update = lambda self, context, state: None
    try:
        cut = make_teleop_cut(scenario=load_scenario("default").with_duration(duration))
        sim = Simulator(cut.diagram)
        cut.initialize(sim.get_mutable_context())
        sim.Initialize()
        t0 = time.perf_counter()
        sim.AdvanceTo(duration)
        return 1e6 * (time.perf_counter() - t0) / (duration / PLANT_STEP)
    finally:
        MliContactPlant._update = saved


def main() -> None:
    from mlicut.bench_simulate import floor_rtf
    from mlicut.diagrams.teleop_cut import PLANT_STEP

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    runs: dict[str, list[float]] = {"cut": [], "cut, contact tick empty": [], "floor": []}
    for _ in range(args.repeat):
        runs["cut"].append(cut_us_per_step(args.duration, False))
        runs["cut, contact tick empty"].append(cut_us_per_step(args.duration, True))
        runs["floor"].append(1e6 * PLANT_STEP / floor_rtf(args.duration, PLANT_STEP))
    floor = statistics.median(runs["floor"])
    for name, values in runs.items():
        us = statistics.median(values)
        print(f"{name:26s} {us:7.1f} us/step  {1e3 / us:5.2f}x real time  "
              f"floor/this {floor / us:.2f}")


if __name__ == "__main__":
    main()
