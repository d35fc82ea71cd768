name: kelvin-raw
description: >-
  Ford Fiesta (873 kg) into a rigid pole, Kelvin model identified from the raw (unfiltered)
  pulse: f = 2.9375 Hz, zeta = 0.1, so k = 4 pi^2 f^2 m and c = 4 pi f zeta m; V0 = 10.8 m/s is
  what the raw pulse gives (paper section 3, Table 1, Fig. 5).
nodes:
  car: {mass: 873 kg, v0: 10.8 m/s}
  pole: {fixed: true}
elements:
  spring: {type: spring, from: car, to: pole, k: 297392 N/m}
  damper: {type: damper, from: car, to: pole, c: 3223 N*s/m}
simulate: {t_end: 0.3 s, dt: 0.1 ms}
