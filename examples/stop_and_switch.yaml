# The paper's experiment (section IV.B, Fig. 3-5): the arm draws A; midway a
# hand grasps the pen tip, pulls it 30 cm away from both letters and releases
# it there (it must stay still); later the hand guides it into B's region and
# releases it; the arm draws B. Run with:
#   drake-flowfield run examples/stop_and_switch.yaml --out out/
# (the demo runs this file under every weighting scheme).
name: stop_and_switch
weighting: independent        # independent | gmm | gated
skills:
  - name: A                   # built-in letters, taught in simulation;
  - name: B                   # or `file: my_skill.json` from `drake-flowfield learn`
start_skill: A                # start at the mean start point of A's demonstrations
duration: 24.0                # [s]
away_distance: 0.30           # [m] from every demonstration point, towards the robot
max_speed: 0.25               # [m/s] bound on the commanded tip speed: the default, ISO 10218-1's
                              # reduced speed (0: none, as in the paper: stop_and_switch_unbounded.yaml);
                              # see examples/SAFETY.md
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
