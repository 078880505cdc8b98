# Incremental refinement on a second skill (docs/method.md, section 12): the arm draws
# A; from 0.44 s a hand grasps the pen tip on the left leg and guides it 2 cm across the
# leg, in the board plane, over arc 0.05 to 0.28 of the letter, then releases it back on
# the letter at 1.68 s, before the apex. The grasp is a correction (`refine: true`): at
# the release A is refined by the tip's path and the arm finishes A with the refined
# field. `run` writes A_refined.json beside the run. Run with:
#   drake-flowfield run examples/refine_A.yaml --out out/
name: refine_A
weighting: gated
skills:
  - name: A                   # built-in letter, taught in simulation (as by the demo)
start_skill: A
duration: 9.0                 # [s]
grasps:
  - t_start: 0.44             # [s] the tip is at 0.05 of A's arc
    t_end: 1.68               # [s] released on the letter (the hand moves for 1 s)
    refine: true              # a correction: the skill is refined at the release
    interpolation: spline     # the hand traces the waypoints (min_jerk: at rest at each)
    stiffness: 2000.0         # hand stiffness [N/m]: the tip follows the hand closely
    damping: 20.0             # [N s/m]
    waypoints:                # [m] world frame: the left leg, 2 cm across it
      - [0.8199, 0.1911, 0.3845]
      - [0.8197, 0.1855, 0.3997]
      - [0.8198, 0.1860, 0.4208]
      - [0.8198, 0.1826, 0.4354]
      - [0.8198, 0.1765, 0.4455]
      - [0.8196, 0.1707, 0.4548]
      - [0.8194, 0.1634, 0.4657]
      - [0.8196, 0.1538, 0.4738]
      - [0.8187, 0.1420, 0.4791]
      - [0.8172, 0.1327, 0.4834]
      - [0.8144, 0.1258, 0.4885]
      - [0.8101, 0.1218, 0.4939]
teaching:
  demonstrations: 5
  letter_height: 0.16         # [m]
  time_scale: 4.0
field_period: 0.01            # [s]
time_step: 0.001              # [s]
torque_period: 0.001          # [s]
