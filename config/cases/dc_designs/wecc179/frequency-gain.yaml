# DC design `frequency-gain` of wecc179 (the tuning used up to issue 16): every DC is a washout
# (Tw = 5 s) and a gain on a frequency (local, or a difference across a swing), no lead-lag
# (T1..T4 = 0), gains picked by hand. Select it with `--case wecc179@frequency-gain`.
design: frequency-gain
dcs:
  dc63: {input: local, K: 6000, Tw: 5.0, p_max_mw: 150, why: paper fixed set}
  dc79: {input: local, K: 6000, Tw: 5.0, p_max_mw: 150, why: paper fixed set}
  dc107: {input: local, K: 6000, Tw: 5.0, p_max_mw: 150, why: paper fixed set}
  dc140: {input: local, K: 2000, Tw: 5.0, p_max_mw: 100, why: paper fixed set}
  dc160: {input: diff, bus2: 112, K: 600, Tw: 5.0, p_max_mw: 60, why: 'gen 161 has the largest speed mode shape in the 0.72 Hz and 0.68 Hz modes (Utah/Wyoming vs N. California, 111/10/5 in antiphase) and the 1.03 Hz mode; input f(160) - f(112) spans that swing'}
  dc112: {input: diff, bus2: 75, K: 3000, Tw: 5.0, p_max_mw: 130, why: 'gen 111 leads the 0.86 Hz (vs John Day 76 / 69), 0.68 Hz and 0.81 Hz modes; input f(112) - f(75)'}
  dc138: {input: diff, bus2: 118, K: 3000, Tw: 5.0, p_max_mw: 150, why: 'gens 137/117 swing against each other in the 0.97 Hz mode, 137 leads the 0.94 Hz mode; input f(138) - f(118)'}
