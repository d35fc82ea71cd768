name: maxwell
description: >-
  Ford Fiesta (873 kg) into a rigid pole at V0 = 9.86 m/s, complete Maxwell model from the
  roots a = -14.79 1/s, b = 21.06 1/s fitted to the test's crush (paper section 7.2, Eq. 19,
  Fig. 17): c = m (a^2 + b^2) / (-2a), k = -2 a c.
parameters:
  m: 873 kg
  v0: 9.86 m/s
nodes:
  car: {mass: m, v0: v0}
  joint: {}
  pole: {fixed: true}
elements:
  damper: {type: damper, from: car, to: joint, c: 19546 N*s/m}
  spring: {type: spring, from: joint, to: pole, k: 578171 N/m}
simulate: {t_end: 0.3 s, dt: 0.1 ms}
