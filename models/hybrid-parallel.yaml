name: hybrid-parallel
description: >-
  Hybrid model of the paper's future work (section 9): a spring in parallel with a Maxwell
  branch (standard linear solid), two springs and one damper. The parallel spring gives the
  early stiffness, the Maxwell branch the delayed, dissipative part. Values are a starting point
  for 'netsim fit' on a pole pulse (V0 = 9.86 m/s, 873 kg).
parameters:
  k_parallel: 200000 N/m
  k_series: 600000 N/m
  c_series: 15000 N*s/m
nodes:
  car: {mass: 873 kg, v0: 9.86 m/s}
  joint: {}
  pole: {fixed: true}
elements:
  spring: {type: spring, from: car, to: pole, k: k_parallel}
  damper: {type: damper, from: car, to: joint, c: c_series}
  series_spring: {type: spring, from: joint, to: pole, k: k_series}
simulate: {t_end: 0.3 s, dt: 0.1 ms}
