name: bouncing-masses
description: >-
  Two masses on springs that meet, bounce apart and meet again: mass a (1 kg, 100 N/m to its
  wall) starts at 1 m/s toward mass b (2 kg at rest, 300 N/m to its wall) across a 2 cm
  clearance; between them a unilateral contact (10 kN/m, 5 N s/m), the linear spring-dashpot
  (Kelvin-Voigt) contact law that Hunt and Crossley (J. Appl. Mech. 42, 1975, 440-445) show
  pulls the bodies together at the end of an impact unless it is let go, as this contact is
  where its force falls to zero. The two oscillators have different periods (0.63 s, 0.51 s),
  so the contact closes and opens six times in 2 s. Illustrative values (issue 9's re-closing
  contact); positions from rest, +x from a toward b.
nodes:
  wall_a: {fixed: true}
  a: {mass: 1 kg, v0: 1 m/s}
  b: {mass: 2 kg}
  wall_b: {fixed: true}
elements:
  spring_a: {type: spring, from: a, to: wall_a, k: 100 N/m}
  contact: {type: contact, from: a, to: b, k: 10 kN/m, c: 5 N*s/m, gap: 2 cm}
  spring_b: {type: spring, from: b, to: wall_b, k: 300 N/m}
simulate: {t_end: 2 s, dt: 1 ms}
