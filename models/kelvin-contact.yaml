name: kelvin-contact
description: >-
  Ford Fiesta (873 kg) into a rigid pole at V0 = 9.86 m/s, the paper's Kelvin model from the
  CFC 180 filtered pulse (section 5.1, Table 2, Fig. 9: k = 344150 N/m, c = 2427 N s/m) as a
  unilateral contact: it pushes and never pulls, so the car separates where the contact force
  k x + c v falls to zero (while the crush is still positive) and then coasts at its rebound
  velocity, instead of being pulled back into the pole as the paper's Kelvin model is.
nodes:
  car: {mass: 873 kg, v0: 9.86 m/s}
  pole: {fixed: true}
elements:
  contact: {type: contact, from: car, to: pole, k: 344150 N/m, c: 2427 N*s/m}
simulate: {t_end: 0.3 s, dt: 0.1 ms}
