name: fig14-maxwell
description: >-
  The paper's Fig. 14 comparison, Maxwell half: k = 100 N/m, c = 15 N s/m, m = 5 kg,
  v0 = 10 m/s (section 6); it reaches maximum crush later than the Kelvin model.
nodes:
  car: {mass: 5 kg, v0: 10 m/s}
  joint: {}
  pole: {fixed: true}
elements:
  damper: {type: damper, from: car, to: joint, c: 15 N*s/m}
  spring: {type: spring, from: joint, to: pole, k: 100 N/m}
simulate: {t_end: 3 s, dt: 1 ms}
