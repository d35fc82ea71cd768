name: cubic-spring-pole
description: >-
  The paper's Ford Fiesta (873 kg, 9.86 m/s) into a rigid pole through a hardening crush zone,
  f = k1 d + k3 d^3, the element type 'cubic-spring' of the plugin package in this folder
  (pip install examples/plugin first). Illustrative stiffnesses: the force is 281 kN at the
  closed-form maximum crush of 0.456 m, reached at 65.4 ms. The spring is bilateral, so the car
  rebounds at -9.86 m/s and is then pulled back, as with the paper's spring-mass model.
parameters:
  k1: 200 kN/m
  k3: 2 MN/m^3
nodes:
  car: {mass: 873 kg, v0: 9.86 m/s}
  pole: {fixed: true}
elements:
  crush: {type: cubic-spring, from: car, to: pole, k1: k1, k3: k3}
simulate: {t_end: 0.3 s, dt: 0.1 ms}
