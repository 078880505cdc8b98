"""Write five planar, slightly noisy demonstrations of an open arc, as a user would record them
============================================================================================

    python examples/arc_demos.py --out arc.npz --sweep 270
    drake-flowfield learn arc.npz --out arc.json          # the defaults for kinesthetic data
    drake-flowfield robustness arc.json --n 50 --out arc_campaign

The arc (radius 8 cm, mean speed 0.125 m/s, 1 mm noise) is drawn on a vertical
plane in front of the WAM, 4 cm before the demo's board: centred at
(0.78, 0, 0.45) m by default, where the WAM reaches it with the pen level.
"""

import argparse
import sys
from pathlib import Path

from drake_flowfield import InputError
from drake_flowfield.data.demos import save_demonstrations
from drake_flowfield.data.synthetic import arc_demonstrations


def main(argv=None) -> Path:
    p = argparse.ArgumentParser(description=(__doc__ or "").partition("\n")[0])
    p.add_argument("--out", type=Path, required=True, help="demonstrations file (.npz) to write")
    p.add_argument("--sweep", type=float, default=270.0, help="swept angle [deg] (default 270)")
    p.add_argument("--n", type=int, default=5, help="number of demonstrations (default 5)")
    p.add_argument("--noise", type=float, default=0.001, help="position noise, 1 sd [m] "
                   "(default 0.001)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--center", default="0.78,0,0.45",
                   help="centre of the arc x,y,z [m], world frame (default 0.78,0,0.45)")
    args = p.parse_args(argv)
    try:
        center = [float(v) for v in args.center.split(",")]
    except ValueError:
        p.exit(2, f"{p.prog}: error: --center: expected x,y,z [m], got {args.center!r}\n")
    try:
        demos = arc_demonstrations(args.n, center=center, sweep_deg=args.sweep, noise=args.noise,
                                   seed=args.seed)
        save_demonstrations(args.out, demos, dt=0.01)
    except (InputError, OSError) as err:
        p.exit(2, f"{p.prog}: error: {err}\n")
    print(f"wrote {len(demos)} demonstrations of a {args.sweep:g} degree arc to {args.out}")
    return args.out


if __name__ == "__main__":
    main(sys.argv[1:])
