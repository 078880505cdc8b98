"""The measured numbers of incremental refinement (docs/method.md, section 12)
===========================================================================

The learning core's rollouts of the refined golden A and B, and, for each of
``examples/refine_B.yaml`` and ``examples/refine_A.yaml``, four runs on the WAM
(refined, the same grasp with ``refine: false``, the original and the refined
skill untouched). Run from the repository's top::

    PYTHONPATH=tests python examples/refine_numbers.py
"""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import copy, io, time, tempfile
from pathlib import Path
import numpy as np
from refine_cases import ARM_CASES, arm_runs, bulge, distances, skill
from test_refine import CASES
from drake_flowfield.learning.refine import own_path

print("== learning core (rollouts of the field, Euler 10 ms)")
for n in "BA":
    f = skill(n); X, t = bulge(f, **CASES[n]); g = copy.deepcopy(f).refine(X, t)
    P, s = own_path(f, 0); P2, _ = own_path(g, 0); u = s / s[-1]; a, b = CASES[n]['arc']
    far = (u < a - 0.05) | (u > b + 0.05)
    r = f.mahalanobis(X).min(0)
    c = g.corrections_[0]
    print(f"{n}: arc {np.round(c['arc'], 3)}, hand path max {distances(X, P2).max()*1e3:.2f} mm mean "
          f"{distances(X, P2).mean()*1e3:.2f} mm; elsewhere max {distances(P[far], P2).max()*1e3:.2f} mm; "
          f"updated {len(c['components'])} of {f.n_components_}, >3 sd from every sample {int((r > 3).sum())}, "
          f"passes {c['passes']}, last measured residual {c['residual']*1e3:.2f} mm")
    U = c["components"]
    print(f"   attractors of the updated components: at most {distances(g.attractors_[U], P2).max()*1e3:.1f} mm from the refined path "
          f"(before: {distances(f.attractors_[U], P).max()*1e3:.1f} mm from the original)")
    X2, t2 = bulge(f, height=0.01, **CASES[n]); h = copy.deepcopy(g).refine(X2, t2); P3, _ = own_path(h, 0)
    print(f"   second correction to 1 cm: before {distances(X2, P2).max()*1e3:.2f} mm, after {distances(X2, P3).max()*1e3:.2f} mm")

for name in ("B", "A"):
    scenario, T0, T1, _ = ARM_CASES[name]
    print(f"== runs (examples/{scenario} on the golden {name} = the demo's skill_{name}_gated.json)")
    w = time.time()
    r = arm_runs(name, Path(tempfile.mkdtemp()))
    refined, pulled, before, after, new = (r[k] for k in ("refined", "pulled", "before",
                                                           "after", "skill"))
    print(f"(4 runs: {time.time() - w:.0f} s wall)")
    c = refined["corrections"][0]
    print("correction:", {k: (np.round(v, 4).tolist() if isinstance(v, (list, float)) else v) for k, v in c.items() if k != "components"}, "components", len(c["components"]), "of", r["original"].n_components_)
    def win(L, a, b): return (L["t"] >= a) & (L["t"] < b)
    def step(L):
        jump = np.abs(np.diff(L["tau"], axis=0)).max(axis=1)
        return jump[win(L, T1 - 0.05, T1 + 0.15)[1:]].max()
    print(f"largest torque step around the release: refine {step(refined):.3f} N m, refine: false {step(pulled):.3f} N m")
    sp = np.linalg.norm(refined["v_WT"], axis=1)
    way = win(refined, T1 + 0.03, np.inf) & (np.linalg.norm(refined["p_WT"] - refined["p_WT"][-1], axis=1) > 0.01)
    print(f"speed after the release until 1 cm from the end: min {sp[way].min():.3f} m/s; end {np.linalg.norm(refined['p_WT'][-1] - before['p_WT'][-1])*1e3:.3f} mm from the untouched run's end")
    hand = refined["p_WT"][win(refined, T0, T1)]
    d = distances(hand, after["p_WT"][::2])
    held = np.arange(len(hand)) >= c["samples"]          # (the still end left out: B's hold)
    p = before["p_WT"]; s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))]); u = s / s[-1]
    a, b = c["arc"]; far = (u < a - 0.05) | (u > b + 0.05)
    print(f"untouched refined run vs the recorded correction: max {d.max()*1e3:.2f} mm, mean {d.mean()*1e3:.2f} mm, 95th pct {np.percentile(d, 95)*1e3:.2f} mm; "
          f"where the hand guides (the first {c['samples']} samples) max {d[~held].max()*1e3:.2f} mm")
    print(f"elsewhere vs the original untouched run: max {distances(p[far][::2], after['p_WT']).max()*1e3:.2f} mm; inside: max {distances(p[~far][::2], after['p_WT']).max()*1e3:.2f} mm")
    orig = r["original"]; farc = orig.mahalanobis(hand).min(0) > 3
    print("far components changed by at most", max(np.abs(getattr(new, k)[farc] - getattr(orig, k)[farc]).max() for k in ("means_", "covariances_", "A_", "b_", "attractors_")), "of", int(farc.sum()))
