name: elastoplastic
description: >-
  Nonlinear model of the paper's future work (section 9): the car (873 kg, 9.86 m/s) crushes an
  elastic-perfectly-plastic structure (k = 500 kN/m up to the 120 kN yield force, then constant
  force), so most of the energy is dissipated and the rebound is elastic
  (-F_y / sqrt(k m) = -5.74 m/s). Illustrative values, for 'netsim fit'.
parameters:
  k: 500 kN/m
  F_y: 120 kN
nodes:
  car: {mass: 873 kg, v0: 9.86 m/s}
  pole: {fixed: true}
elements:
  crush: {type: elastoplastic-spring, from: car, to: pole, k: k, F_y: F_y}
simulate: {t_end: 0.3 s, dt: 0.1 ms}
