name: spring-mass
description: >-
  Ford Fiesta (873 kg) into a rigid pole at V0 = 9.86 m/s, spring-mass model with
  k = V^2 m / C^2 for C = 0.52 m (paper section 5.2, Eq. 7, Table 3, Fig. 11).
nodes:
  car: {mass: 873 kg, v0: 9.86 m/s}
  pole: {fixed: true}
elements:
  spring: {type: spring, from: car, to: pole, k: 313878 N/m}
simulate: {t_end: 0.3 s, dt: 0.1 ms}
