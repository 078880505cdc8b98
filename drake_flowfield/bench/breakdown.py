"""Where a control step's time goes: the step of :func:`~drake_flowfield.bench.perf.bench_control_step`
timed part by part, in the order the simulator runs them.

``python -m drake_flowfield.bench.breakdown [--steps N] [--json FILE]`` prints, for each
part, the median over N steps [us] of its wall time where it runs in the step (the
caches of the parts before it filled, as in a simulation):

- ``p_WT``: the controller's ``p_WT`` output (the plant context set to the state, the
  position kinematics) that the sampler reads first;
- ``v_WT``: its ``v_WT`` output (the velocity kinematics);
- ``sampler``: the FieldSampler's update (the reference, the field, the activation);
- ``governor``: the ReferenceGovernor's step;
- ``command``: the governor's output the controller reads (split by the source's
  Demultiplexers into ``desired_WT`` and ``activation``);
- ``controller``: the rest of the controller's update (its reads through the
  Demultiplexers, Drake's dynamics, the law, the tank, the state).

The sum is the step the benchmark times, plus what the separate timers cost.
``drake_calls`` (not in the sum) is what Drake's own calls of the step cost alone, on a
plant context of their own: setting the state, then ``CalcMassMatrix``, ``CalcBiasTerm``,
``CalcGravityGeneralizedForces``, the tip's pose, ``CalcJacobianSpatialVelocity``,
``CalcBiasSpatialAcceleration``, ``CalcPointsPositions`` and the tip's spatial velocity.
"""

from __future__ import annotations

import argparse
import gc
import time

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable

from drake_flowfield._validate import integer

__all__ = ["PARTS", "control_step_parts", "main"]

#: The parts, in the order they run.
PARTS = ("p_WT", "v_WT", "sampler", "governor", "command", "controller")


def control_step_parts(n_steps: int = 3000, seed: int = 0) -> dict:
    """Median wall time [us] of each of :data:`PARTS` over ``n_steps`` steps (after 200
    untimed), the states drawn as :func:`~drake_flowfield.bench.perf.bench_control_step`
    draws them; also ``total`` (the median of the steps' sums) and ``n``."""
    from drake_flowfield.bench.perf import control_step_setup

    n_steps = integer(n_steps, "n_steps", 1)
    built, q0, (plant_ctx, sampler_ctx, governor_ctx, ctrl_ctx) = control_step_setup()
    plant, instance = built.plant, built.instance
    controller = built.systems["controller"]
    sampler, governor = built.systems["source"].sampler, built.systems["source"].governor
    ports = [(controller.GetOutputPort("p_WT"), ctrl_ctx),
             (controller.GetOutputPort("v_WT"), ctrl_ctx)]
    reads = [(governor.GetOutputPort("command"), governor_ctx)]
    frame, world = controller.tip_frame, plant.world_frame()
    own = plant.CreateDefaultContext()
    kV, p_TT = JacobianWrtVariable.kV, np.zeros(3)

    def drake_calls(x):
        plant.SetPositionsAndVelocities(own, instance, x)
        plant.CalcMassMatrix(own)
        plant.CalcBiasTerm(own)
        plant.CalcGravityGeneralizedForces(own)
        frame.CalcPoseInWorld(own).GetAsMatrix34()
        plant.CalcJacobianSpatialVelocity(own, kV, frame, p_TT, world, world)
        plant.CalcBiasSpatialAcceleration(own, kV, frame, p_TT, world, world).get_coeffs()
        plant.CalcPointsPositions(own, frame, p_TT, world)
        frame.CalcSpatialVelocityInWorld(own).translational()
    rng = np.random.default_rng(seed)
    nq = plant.num_positions(instance)
    warm = 200
    dq = 0.01 * rng.standard_normal((warm + n_steps, nq))
    dv = 0.1 * rng.standard_normal((warm + n_steps, nq))
    clock = time.perf_counter_ns
    times = np.empty((warm + n_steps, len(PARTS)))
    calls = np.empty(warm + n_steps)
    gc_was = gc.isenabled()
    gc.disable()
    try:
        for i in range(warm + n_steps):
            x = np.concatenate([q0 + dq[i], dv[i]])
            plant.SetPositionsAndVelocities(plant_ctx, instance, x)
            t = [clock()]
            for port, ctx in ports:
                port.Eval(ctx)
                t.append(clock())
            sampler_ctx.SetDiscreteState(sampler.EvalUniquePeriodicDiscreteUpdate(sampler_ctx))
            t.append(clock())
            governor_ctx.SetDiscreteState(
                governor.EvalUniquePeriodicDiscreteUpdate(governor_ctx))
            t.append(clock())
            for port, ctx in reads:
                port.Eval(ctx)
                t.append(clock())
            controller.EvalUniquePeriodicDiscreteUpdate(ctrl_ctx)
            t.append(clock())
            times[i] = np.diff(t) * 1e-3
            t0 = clock()
            drake_calls(x)
            calls[i] = (clock() - t0) * 1e-3
    finally:
        if gc_was:
            gc.enable()
    times = times[warm:]
    out = {name: float(np.median(times[:, k])) for k, name in enumerate(PARTS)}
    out["total"] = float(np.median(times.sum(axis=1)))
    out["drake_calls"] = float(np.median(calls[warm:]))
    out["n"] = n_steps
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m drake_flowfield.bench.breakdown",
        description="Where a control step's time goes, part by part (medians [us]).")
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--json", metavar="FILE", help="also write the result as JSON")
    args = parser.parse_args(argv)
    import os

    from drake_flowfield.bench.perf import _machine, write_json

    result = control_step_parts(args.steps)
    result["machine"] = dict(_machine(), load_average=list(os.getloadavg()))
    for name in PARTS + ("total", "drake_calls"):
        print(f"{name:<12} {result[name]:8.1f} us")
    print(f"({result['n']} steps; load average {result['machine'].get('load_average')})")
    if args.json:
        write_json(result, args.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
