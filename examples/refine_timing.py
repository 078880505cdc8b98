"""Wall time of one refinement (FlowField.refine)
===============================================

One refinement of the demo's B: the 2 cm correction of its lower bowl
(tests/refine_cases.py's hand path, 159 samples at 10 ms).

    python examples/refine_timing.py [SKILL.json]     # default: tests/golden/skill_B_gated.json
"""

import copy
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parents[1] / "tests"))

from drake_flowfield import FlowField  # noqa: E402
from refine_cases import GOLDEN, bulge  # noqa: E402

path = sys.argv[1] if len(sys.argv) > 1 else GOLDEN / "skill_B_gated.json"
field = FlowField.load(path)
X, t = bulge(field, arc=(0.62, 0.88), centre=[0.0, -0.155, 0.40])
copy.deepcopy(field).refine(X, t)                      # the kernels compiled once
times, cpu = [], []
for _ in range(5):
    work = copy.deepcopy(field)
    t0, c0 = time.perf_counter(), time.process_time()
    work.refine(X, t)
    times.append(time.perf_counter() - t0)
    cpu.append(time.process_time() - c0)
c = work.corrections_[0]
print(f"refine: {len(X)} samples, {len(c['components'])} of {field.n_components_} components, "
      f"{c['passes']} passes: wall median {np.median(times):.3f} s, max {max(times):.3f} s; "
      f"CPU median {np.median(cpu):.3f} s (os.getloadavg: {os.getloadavg()[0]:.1f})")
