# A raw tension-distribution problem for `cdpr solve` (the POST /tension/solve body): a point
# held in a vertical plane by four cables at 45°, 135°, 225° and 315°, carrying 50 N.
# W (d × m): column i is the unit vector of cable i (rows fx, fz); W t = −w.
W:
  - [0.7071068, -0.7071068, -0.7071068, 0.7071068]   # fx
  - [0.7071068, 0.7071068, -0.7071068, -0.7071068]   # fz
wrench: [0.0, -50.0]          # w [N]: the load's weight (W t balances it)
t_min: 10.0                   # [N], one value for every cable (or a list of m)
t_max: 150.0                  # [N]
method: barycenter            # overridden by --method
