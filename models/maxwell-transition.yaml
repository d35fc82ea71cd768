name: maxwell-transition
description: >-
  Ford Fiesta (873 kg) into a rigid pole at V0 = 9.86 m/s, Maxwell model (damper and spring in
  series through a zero-mass joint) at the transition damping c* = sqrt(k m)/2, with
  k = omega^2 m for omega = 37.52 rad/s (paper section 7.1, Eqs. 16-18, Fig. 15).
nodes:
  car: {mass: 873 kg, v0: 9.86 m/s}
  joint: {}
  pole: {fixed: true}
elements:
  damper: {type: damper, from: car, to: joint, c: 16377 N*s/m}
  spring: {type: spring, from: joint, to: pole, k: 1228966 N/m}
simulate: {t_end: 1.0 s, dt: 0.1 ms}
