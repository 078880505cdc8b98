# Pause and resume: the arm draws A; mid-letter a hand grasps the pen tip,
# pulls it away from both letters and releases it there (it must stay still);
# after a pause the hand guides it back into the middle of A (the point at
# half the arc of A's mean path, `to: A@0.5`) and releases it; the arm
# finishes A and comes to rest at its end. Run with:
#   drake-flowfield run examples/resume.yaml --out out/
name: resume
weighting: gated              # independent | gmm | gated
skills:
  - name: A                   # built-in letter, taught in simulation
start_skill: A                # start at the mean start point of A's demonstrations
duration: 20.0                # [s]
away_distance: 0.30           # [m] from every demonstration point, towards the robot
grasps:
  - t_start: 4.0              # [s] mid-letter
    t_end: 7.0                # released here, 30 cm from A; then a 3 s pause
    to: away
    stiffness: 500.0          # hand stiffness [N/m]
    damping: 30.0             # hand damping [N s/m]
  - t_start: 10.0
    t_end: 13.0               # released here, in the middle of A
    to: A@0.5                 # <skill>@<arc fraction in [0, 1]>
    stiffness: 500.0
    damping: 30.0
teaching:
  demonstrations: 5
  letter_height: 0.16         # [m]
  time_scale: 4.0             # the handwriting, slowed down 4 times (peak about 0.25 m/s)
field_period: 0.01            # [s] FlowFieldSource update, as in the paper
time_step: 0.001              # [s] MultibodyPlant step
torque_period: 0.001          # [s] impedance controller update
