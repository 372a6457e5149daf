"""Vehicle-steps per second of both engines on the same scenario in the same run (run by hand).

    python benchmarks/bench_sumo.py [--n-vehicles N] [--duration T] [--repeat R] [--smoke]

Scenario: MSL (M = 4), p = 0.3, seed 3, IDM HDVs, eq. 30 head, dt = 0.1 s (default N = 100,
T = 150 s). Engines: the symplatoon simulator (numpy kernel, recorded trajectories; and its
default backend without recording), SUMO through libsumo (in process) and over a TraCI
socket (the package's ``sumo`` binary), the CAVs driven by the toolkit's controllers in both.
Each line gives the best of ``--repeat`` wall times (SUMO's include writing the folder and
starting SUMO), the vehicle-steps per second and the ratio to the symplatoon numpy engine; the
last line the largest velocity difference between SUMO and symplatoon. The ring rows: Flow's ring (22 IDM
drivers on 230 m, one CAV under a FollowerStopper from T / 2 on, a 1 m/s kick), the ring simulator
(numpy, recorded; and its default backend) against SUMO through libsumo and over TraCI, in the same
run. ``--smoke`` (tests/test_benchmarks.py): N = 10, T = 10 s, one repeat.
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import replace

import numpy as np

from symplatoon import SimulationConfig, Simulator, Topology, TrafficSetup, random_placement
from symplatoon.models import idm
from symplatoon.ring.plant import RingRoad
from symplatoon.simulation.ring import RingSimulator
from symplatoon.simulation.ring_controllers import FollowerStopper
from symplatoon.simulation.sumo import SumoRingSimulator, SumoSimulator


def best(run, repeat: int) -> tuple[float, object]:
    times, result = [], None
    for _ in range(repeat):
        started = time.perf_counter()
        result = run()
        times.append(time.perf_counter() - started)
    return min(times), result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n-vehicles", type=int, default=100)
    parser.add_argument("--duration", type=float, default=150.0)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--smoke", action="store_true")
    args = parser.parse_args()
    if args.smoke:
        args.n_vehicles, args.duration, args.repeat = 10, 10.0, 1
    load = os.getloadavg()
    print(f"load average at the start: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores")
    topology, setup = Topology.msl(4), TrafficSetup(hdv=idm())
    config = SimulationConfig(duration=args.duration, record=True, backend="numpy")
    placement = random_placement(args.n_vehicles, 0.3, seed=3)
    steps = args.n_vehicles * config.n_steps
    print(f"MSL (M = 4), p = 0.3, N = {args.n_vehicles}, {config.n_steps} steps of {config.dt:g} s, IDM HDVs "
          f"(best of {args.repeat}):")
    engines = {
        "symplatoon numpy, recorded": lambda: Simulator(topology, setup, config).run(placement),
        "symplatoon default backend": lambda: Simulator(topology, setup, replace(config, record=False,
                                                                                  backend="auto")).run(placement),
        "SUMO libsumo": lambda: SumoSimulator(topology, setup, config).run(placement),
        "SUMO TraCI socket": lambda: SumoSimulator(topology, setup, config, connection="traci").run(placement),
    }
    rows(engines, steps, args.repeat)
    ring(args)
    load = os.getloadavg()
    print(f"load average at the end: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores")


def rows(engines: dict, steps: int, repeat: int) -> None:
    """Time each engine (best of ``repeat``), print its vehicle-steps per second and its ratio to the first, then the
    largest velocity difference of the SUMO runs from the recorded symplatoon run."""
    results, reference = {}, None
    for name, run in engines.items():
        seconds, results[name] = best(run, repeat)
        reference = seconds if reference is None else reference
        print(f"  {name:<28}{seconds:9.3f} s  {steps / seconds:12.0f} vehicle-steps/s   ratio {seconds / reference:.2f}x")
    deviation = max(float(np.abs(results[name].v - results["symplatoon numpy, recorded"].v).max())
                    for name in ("SUMO libsumo", "SUMO TraCI socket"))
    print(f"  largest |v_SUMO - v_symplatoon| over every vehicle and step: {deviation:.1e} m/s")


def ring(args: argparse.Namespace) -> None:
    """The ring rows (module docs)."""
    road = RingRoad(22, (0,), hdv=idm(v0=30, T=1, a=1, b=1.5, delta=4, s0=2), length=230.0)
    controller = FollowerStopper(t_on=args.duration / 2.0)
    config = SimulationConfig(duration=args.duration, record=True, backend="numpy")
    steps = road.n_vehicles * config.n_steps
    print(f"ring: 22 IDM drivers on 230 m, one FollowerStopper CAV (on at {controller.t_on:g} s), {config.n_steps} "
          f"steps of {config.dt:g} s (best of {args.repeat}):")
    engines = {
        "symplatoon numpy, recorded": lambda: RingSimulator(road, controller, config).run(1.0),
        "symplatoon default backend": lambda: RingSimulator(road, controller, replace(config, record=False,
                                                                                       backend="auto")).run(1.0),
        "SUMO libsumo": lambda: SumoRingSimulator(road, controller, config).run(1.0),
        "SUMO TraCI socket": lambda: SumoRingSimulator(road, controller, config, connection="traci").run(1.0),
    }
    rows(engines, steps, args.repeat)


if __name__ == "__main__":
    main()
