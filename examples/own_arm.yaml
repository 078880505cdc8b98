# Another arm: the package's second 7-joint arm (arm7) draws A, a hand guides
# it to B's start and releases it there, and it draws B. The built-in letters
# are taught on the same arm (kinesthetic teaching in gravity compensation).
# Run with:
#   drake-flowfield run examples/own_arm.yaml --out out/
# For your own arm, give its model file (URDF or SDFormat; a relative path is
# relative to this file), the frame that follows the field and, where the arm
# cannot reach the first skill's start with its tip frame's z along the
# world's +x, an initial posture, one angle per joint [rad]:
#   arm:
#     model: my_arm.urdf
#     tip_frame: tool0
#     q0: [0.0, 0.5, 0.0, 1.2, 0.0, 0.6, 0.0]
name: own_arm
arm:
  model: arm7                 # wam (the default) | arm7 | a model file
  tip_frame: tool_tip         # arm7's own tip frame (the default for arm7)
  board: true                 # the WAM's writing board in front of the arm
weighting: gated              # independent | gmm | gated
skills:
  - name: A                   # built-in letters, taught in simulation on this arm
  - name: B
start_skill: A
duration: 20.0                # [s]
grasps:
  - t_start: 3.5              # [s] mid-letter
    t_end: 6.5                # released here, at B's start
    to: B
    stiffness: 500.0          # hand stiffness [N/m]
    damping: 30.0             # hand damping [N s/m]
teaching:
  demonstrations: 5
  letter_height: 0.16         # [m]
  time_scale: 4.0
