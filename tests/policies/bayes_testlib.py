"""What the bayes tests that follow particular searches share."""

PICKED = dict(los_low_ground=False, predict_subcells=False, terrain_subcell_m=75.0, terrain_steep_subcell_m=37.5,
              low_snr_signal=False, node_height_from_map=False, terrain_samples=24, los_point_renew=1.0,
              temper_adaptive=None)
"""bayes's options as when those searches were picked for their events: the cells' LoS samples
in equal shares and the planner's predictions from each cell's centre (before the twenty-sixth
round), a refined cell under 56 m sampled once (before the twenty-seventh), every heard
report scored at its P_rx, also under 0 dB SNR (before the thirtieth), and the flight altitude
above every cell (before the thirty-second), 24 samples a ray (before the thirty-third), and
a cell's LoS share drawn afresh at every report (before the thirty-seventh), and one tempering
throughout, not the one that has predicted the reports better (before the forty-second)"""
