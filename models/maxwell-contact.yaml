name: maxwell-contact
description: >-
  Ford Fiesta (873 kg) into a rigid pole at V0 = 9.86 m/s, the paper's complete Maxwell model
  (section 7.2, Eq. 19, Fig. 17: c = 19546 N s/m, k = 578171 N/m) whose spring is a unilateral
  contact between the car and the zero-mass joint: it carries the Maxwell model's force while
  that force pushes, and the car lets go where it falls to zero (the paper's separation, where
  the acceleration returns to zero). The damper then holds its deflection: the permanent crush.
parameters:
  m: 873 kg
  v0: 9.86 m/s
nodes:
  car: {mass: m, v0: v0}
  joint: {}
  pole: {fixed: true}
elements:
  spring: {type: contact, from: car, to: joint, k: 578171 N/m}
  damper: {type: damper, from: joint, to: pole, c: 19546 N*s/m}
simulate: {t_end: 0.3 s, dt: 0.1 ms}
