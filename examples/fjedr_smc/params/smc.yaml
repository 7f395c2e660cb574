# The sliding-mode example's section, to pass after a robot's file:
#   fjedr-sim --controller smc --params params/single_link.yaml --params examples/fjedr_smc/params/smc.yaml
# (joint_names comes from the robot's file, its /** section)
smc_controller:
  ros__parameters:
    lambda: [12.2]                 # 1/s: with k = lambda, the PD part is the paper's Gamma_p, Gamma_d
    k: [12.2]                      # 1/s
    eta: [10.0]                    # V
    boundary: [0.5]                # rad/s
