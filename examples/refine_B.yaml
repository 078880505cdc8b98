# Incremental refinement (the paper's section V; docs/method.md, section 12): the arm
# draws B; at 4 s, on the lower bowl, a hand grasps the pen tip and guides it 2 cm
# outward in the board plane over about a quarter of the letter's arc (arc 0.62 to
# 0.88), and releases it at 6 s back on the letter. The grasp is a correction
# (`refine: true`): at the release the skill is refined by the tip's path and the arm
# finishes B with the refined field, without a stop. `run` writes B_refined.json beside
# the run (skill_B_gated.json is the original) and says in the summary which stretch
# was corrected and by how much. Run with:
#   drake-flowfield run examples/refine_B.yaml --out out/
# and the refined skill, untouched: a scenario with `file: out/B_refined.json`.
name: refine_B
weighting: gated
skills:
  - name: B                   # built-in letter, taught in simulation (as by the demo)
start_skill: B
duration: 10.0                # [s]
grasps:
  - t_start: 4.0              # [s] the tip is at 0.62 of B's arc
    t_end: 6.0                # [s] released on the letter (the hand moves for 1.6 s)
    refine: true              # a correction: the skill is refined at the release
    interpolation: spline     # the hand traces the waypoints (min_jerk: at rest at each)
    stiffness: 2000.0         # hand stiffness [N/m]: the tip follows the hand closely
    damping: 20.0             # [N s/m]: light, so that it does not brake the tip as it closes
    waypoints:                # [m] world frame: the lower bowl, 2 cm outward
      - [0.7692, -0.1572, 0.4428]
      - [0.7699, -0.1755, 0.4477]
      - [0.7701, -0.1931, 0.4483]
      - [0.7718, -0.2097, 0.4426]
      - [0.7801, -0.2182, 0.4308]
      - [0.7925, -0.2192, 0.4177]
      - [0.8052, -0.2175, 0.4039]
      - [0.8142, -0.2117, 0.3886]
      - [0.8184, -0.1996, 0.3766]
      - [0.8195, -0.1849, 0.3692]
      - [0.8184, -0.1667, 0.3637]
      - [0.8127, -0.1514, 0.3594]
teaching:
  demonstrations: 5
  letter_height: 0.16         # [m]
  time_scale: 4.0
field_period: 0.01            # [s]
time_step: 0.001              # [s]
torque_period: 0.001          # [s]
