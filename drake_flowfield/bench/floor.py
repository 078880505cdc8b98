"""What Python systems cost the closed loop when they do nothing: the floor under the
closed-loop ratio of :func:`~drake_flowfield.bench.perf.bench_closed_loop`.

``python -m drake_flowfield.bench.floor [--duration S] [--rounds N] [--json FILE]``
simulates the closed loop's plant (the WAM on its board, 1 ms steps, zero actuation)
alone, then with three Python LeafSystems that do only what the framework must:

- a controller: a 1 ms discrete update that reads the arm's state, its actuation
  served from state to the plant;
- a governor: a second 1 ms update that reads the state;
- a hand: a spatial-force output (an empty list) that the plant reads at every step.

Both simulate the same motion (the systems apply nothing). It prints the median
wall time per simulated ms [us] of each over ``--rounds`` alternating rounds and what
the three systems add.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import ExternallyAppliedSpatialForce_
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource

from drake_flowfield._validate import integer, positive_finite

__all__ = ["floor", "main"]

_PERIOD = 1e-3


class _Reader(LeafSystem):
    """A periodic update that reads a vector input and changes nothing; its state served."""

    def __init__(self, n_in: int, n_out: int):
        super().__init__()
        self._input = self.DeclareVectorInputPort("u", n_in)
        self.DeclareStateOutputPort("y", self.DeclareDiscreteState(n_out))
        self.DeclarePeriodicDiscreteUpdateEvent(_PERIOD, 0.0, self._Update)

    def _Update(self, context, discrete_state):
        self._input.Eval(context)


class _NoForce(LeafSystem):
    """An output of spatial forces, computed anew at every read: none."""

    def __init__(self):
        super().__init__()
        self.DeclareAbstractOutputPort(
            "spatial_force", lambda: AbstractValue.Make([ExternallyAppliedSpatialForce_[float]()]),
            lambda context, output: output.set_value([]))


def _simulate(empty_systems: bool, duration: float):
    """Wall time per simulated second [s] and the arm's final state (nx,)."""
    from drake_flowfield.bench.perf import _board_plant

    builder = DiagramBuilder()
    plant, instance = _board_plant(builder, _PERIOD)
    nx = plant.num_positions(instance) + plant.num_velocities(instance)
    actuation = plant.get_actuation_input_port(instance)
    if empty_systems:
        controller = builder.AddSystem(_Reader(nx, actuation.size()))
        governor = builder.AddSystem(_Reader(nx, 3))
        hand = builder.AddSystem(_NoForce())
        for system in (controller, governor):
            builder.Connect(plant.get_state_output_port(instance), system.get_input_port(0))
        builder.Connect(controller.get_output_port(0), actuation)
        builder.Connect(hand.get_output_port(0), plant.get_applied_spatial_force_input_port())
    else:
        zero = builder.AddSystem(ConstantVectorSource(np.zeros(actuation.size())))
        builder.Connect(zero.get_output_port(), actuation)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.Initialize()
    t0 = time.perf_counter()
    simulator.AdvanceTo(duration)
    wall = time.perf_counter() - t0
    context = plant.GetMyContextFromRoot(simulator.get_context())
    return wall / duration, plant.GetPositionsAndVelocities(context, instance)


def floor(duration: float = 3.0, rounds: int = 5) -> dict:
    """The plant alone and with the three empty Python systems, in alternating rounds.

    Returns
    -------
    dict
        ``plant_us``, ``with_systems_us`` (medians of the wall time per simulated ms
        [us]), ``added_us`` (their difference), ``ratio``, ``rounds`` and
        ``state_difference`` (the largest difference of the final states: the empty
        systems apply nothing, so it is 0).
    """
    duration = positive_finite(duration, "duration")
    rounds = integer(rounds, "rounds", 1)
    walls = {False: [], True: []}
    final = {}
    for _ in range(rounds):
        for empty in (False, True):
            wall, final[empty] = _simulate(empty, duration)
            walls[empty].append(wall * 1e3)       # [s per s] -> [us per ms]
    plant, with_systems = float(np.median(walls[False])), float(np.median(walls[True]))
    return {"plant_us": plant, "with_systems_us": with_systems,
            "added_us": with_systems - plant, "ratio": with_systems / plant,
            "rounds": rounds, "state_difference": float(np.max(np.abs(final[True] - final[False])))}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m drake_flowfield.bench.floor",
        description="What three Python systems that do nothing add to the closed loop's plant.")
    parser.add_argument("--duration", type=float, default=3.0, help="simulated seconds per run")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--json", metavar="FILE", help="also write the result as JSON")
    args = parser.parse_args(argv)
    from drake_flowfield.bench.perf import _machine, write_json

    result = floor(args.duration, args.rounds)
    result["machine"] = dict(_machine(), load_average=list(os.getloadavg()))
    print(f"the plant alone {result['plant_us']:.1f} us per simulated ms; with three empty "
          f"Python systems {result['with_systems_us']:.1f} us (+{result['added_us']:.1f} us, "
          f"ratio {result['ratio']:.2f}; {result['rounds']} rounds, load "
          f"{result['machine']['load_average'][0]:.2f})")
    if args.json:
        write_json(result, args.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
