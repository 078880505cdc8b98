# Switch without a pause: the arm draws A; mid-letter a hand grasps the pen
# tip and guides it along the board, straight from where it is to B's start
# point, and releases it there; the arm draws B and comes to rest at its end.
# Run with:
#   drake-flowfield run examples/switch.yaml --out out/
name: switch
weighting: gated              # independent | gmm | gated
skills:
  - name: A                   # built-in letters, taught in simulation
  - name: B
start_skill: A                # start at the mean start point of A's demonstrations
duration: 20.0                # [s]
grasps:
  - t_start: 3.5              # [s] mid-letter
    t_end: 6.5                # released here, at B's start
    to: B                     # B's start point (the same as B@0)
    stiffness: 500.0          # hand stiffness [N/m]
    damping: 30.0             # hand damping [N s/m]
teaching:
  demonstrations: 5
  letter_height: 0.16         # [m]
  time_scale: 4.0             # the handwriting, slowed down 4 times (peak about 0.25 m/s)
field_period: 0.01            # [s] FlowFieldSource update, as in the paper
time_step: 0.001              # [s] MultibodyPlant step
torque_period: 0.001          # [s] impedance controller update
