# A push while drawing: the arm draws B; a 10 N push of 0.2 s on the pen tip,
# away from the board (along the board's normal, towards the writer), moves
# it off the path; the arm returns to the path and finishes B. Run with:
#   drake-flowfield run examples/push.yaml --out out/
name: push
weighting: gated              # independent | gmm | gated
skills:
  - name: B                   # built-in letter, taught in simulation
start_skill: B                # start at the mean start point of B's demonstrations
duration: 12.0                # [s]
pushes:
  - t_start: 3.0              # [s] on B's upper bowl
    t_end: 3.2                # [s]
    direction: away_from_board  # away_from_board | into_board | up | down | left | right
    magnitude: 10.0           # [N]
    ramp: 0.0                 # [s] linear rise and fall inside the interval (0: a step)
    # or, instead of direction and magnitude, the force in the world frame:
    # force: [-10.0, 0.0, 0.0]  # [N]
teaching:
  demonstrations: 5
  letter_height: 0.16         # [m]
  time_scale: 4.0             # the handwriting, slowed down 4 times (peak about 0.25 m/s)
field_period: 0.01            # [s] FlowFieldSource update, as in the paper
time_step: 0.001              # [s] MultibodyPlant step
torque_period: 0.001          # [s] impedance controller update
