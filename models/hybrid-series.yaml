name: hybrid-series
description: >-
  Hybrid model of the paper's future work (section 9): a spring in series with a Kelvin branch,
  two springs and one damper. The series spring is the stiff front structure, the Kelvin branch
  the crushing zone. Values are a starting point for 'netsim fit' (V0 = 9.86 m/s, 873 kg).
parameters:
  k_front: 1500000 N/m
  k_crush: 450000 N/m
  c_crush: 6000 N*s/m
nodes:
  car: {mass: 873 kg, v0: 9.86 m/s}
  joint: {}
  pole: {fixed: true}
elements:
  front: {type: spring, from: car, to: joint, k: k_front}
  spring: {type: spring, from: joint, to: pole, k: k_crush}
  damper: {type: damper, from: joint, to: pole, c: c_crush}
simulate: {t_end: 0.3 s, dt: 0.1 ms}
