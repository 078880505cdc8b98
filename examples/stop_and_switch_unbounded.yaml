# The paper's experiment as the paper ran it: gmm weights and no speed bound.
# The pull drags the tip where the gmm field commands metres per second and
# hundreds of m/s^2, the torques follow it to the effort limits, and the
# released arm runs off; only the energy tank limits what it injects. With
# the package's default 0.25 m/s bound (stop_and_switch.yaml) it runs off at
# 0.25 m/s at most (gmm weights are active everywhere).
#
# The script is that of stop_and_switch.yaml. Run with:
#   drake-flowfield run examples/stop_and_switch_unbounded.yaml --out out/
name: stop_and_switch_unbounded
weighting: gmm                # independent | gmm | gated
skills:
  - name: A                   # built-in letters, taught in simulation;
  - name: B                   # or `file: my_skill.json` from `drake-flowfield learn`
start_skill: A                # start at the mean start point of A's demonstrations
duration: 24.0                # [s]
away_distance: 0.30           # [m] from every demonstration point, towards the robot
max_speed: 0.0                # [m/s] bound on the commanded tip speed (0: none, as in the paper;
                              # the default 0.25 is ISO 10218-1's reduced speed), see examples/SAFETY.md
grasps:
  - t_start: 4.0              # [s] midway through A
    t_end: 7.0                # released here
    to: away
    stiffness: 500.0          # hand stiffness [N/m]
    damping: 30.0             # hand damping [N s/m]
  - t_start: 10.5
    t_end: 13.5
    to: B                     # B's start point
    stiffness: 500.0
    damping: 30.0
teaching:
  demonstrations: 5
  letter_height: 0.16         # [m]
  time_scale: 4.0             # the handwriting, slowed down 4 times (peak about 0.25 m/s)
  n_components: auto          # Gaussians per letter: auto (from the arc length), "bic" or an int
field_period: 0.01            # [s] FlowFieldSource update, as in the paper
time_step: 0.001              # [s] MultibodyPlant step
torque_period: 0.001          # [s] impedance controller update
