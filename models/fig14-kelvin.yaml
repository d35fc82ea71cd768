name: fig14-kelvin
description: >-
  The paper's Fig. 14 comparison, Kelvin half: k = 100 N/m, c = 15 N s/m, m = 5 kg,
  v0 = 10 m/s (section 6); it reaches maximum crush before the Maxwell model with the same values.
nodes:
  car: {mass: 5 kg, v0: 10 m/s}
  pole: {fixed: true}
elements:
  spring: {type: spring, from: car, to: pole, k: 100 N/m}
  damper: {type: damper, from: car, to: pole, c: 15 N*s/m}
simulate: {t_end: 3 s, dt: 1 ms}
