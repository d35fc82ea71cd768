name: kelvin-filtered
description: >-
  Ford Fiesta (873 kg) into a rigid pole at V0 = 9.86 m/s, Kelvin model identified from the
  CFC 180 filtered pulse (paper section 5.1, Table 2, Fig. 9); zeta = 0.07, f = 3.16 Hz.
nodes:
  car: {mass: 873 kg, v0: 9.86 m/s}
  pole: {fixed: true}
elements:
  spring: {type: spring, from: car, to: pole, k: 344150 N/m}
  damper: {type: damper, from: car, to: pole, c: 2427 N*s/m}
simulate: {t_end: 0.3 s, dt: 0.1 ms}
