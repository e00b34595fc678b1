# The bag-of-balls marker used for the paper-reproduction figures (tmgym.marker.MarkerDesign fields, SI units).
# The paper does not give its 1-DOF model's masses or sizes; these are ours: equal ball and bag masses,
# 1 cm balls with 2 mm of free length per space.
n_balls: 5
e_ball: 0.7
e_bag: 1.0
ball_mass: 0.01        # kg
bag_mass: 0.01         # kg
ball_diameter: 0.01    # m
gap: 0.002             # m
e_ball_sd: 0.05        # 1-sigma spread of e_ball between balls/markers
e_bag_sd: 0.05
random_arrangement: true
