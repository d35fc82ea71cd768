name: two-mass
description: >-
  Two-mass model of the paper's future work (section 9): the fore-frame (engine and front
  structure, 200 kg) crushes against the pole through a Kelvin element, and the aft-frame
  (occupant compartment, 673 kg) rides on it through an energy-absorbing Kelvin element.
  Total mass 873 kg at V0 = 9.86 m/s; values are illustrative, for 'netsim fit'.
parameters:
  m_fore: 200 kg
  m_aft: 673 kg
nodes:
  aft: {mass: m_aft, v0: 9.86 m/s}
  fore: {mass: m_fore, v0: 9.86 m/s}
  pole: {fixed: true}
elements:
  spring: {type: spring, from: fore, to: pole, k: 400000 N/m}
  damper: {type: damper, from: fore, to: pole, c: 4000 N*s/m}
  ea_spring: {type: spring, from: aft, to: fore, k: 900000 N/m}
  ea_damper: {type: damper, from: aft, to: fore, c: 8000 N*s/m}
simulate: {t_end: 0.3 s, dt: 0.1 ms, max_crush: [aft, fore]}
