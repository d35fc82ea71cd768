name: occupant-10146
description: >-
  A 75 kg occupant on a belt restraint in NHTSA test 10146 (2018 Toyota Camry, full-frontal rigid
  barrier at 57.09 km/h). The vehicle is not modelled: its motion is prescribed from the measured
  rear-seat cross-member pulse (curve 93), processed as `netsim pulse --curve 93 --cfc 60` does.
  The occupant moves freely through the belt's slack (gap) and is then held by the belt, a spring
  and damper in contact that push and never pull. What it reports: the occupant's chest
  deceleration (peak and 3 ms clip, the table "peak decel"), the forward excursion relative to the
  vehicle (the largest crush of the element belt, x_occupant - x_vehicle) and the time of
  restraint contact (the transition of belt from open to closed). The belt values are generic
  (a belt and retractor of about 50 kN/m, 5 cm of slack), not identified from this test, which
  has no occupant channel bundled.
parameters:
  v0: 57.09 km/h
  m_occupant: 75 kg
  k_belt: 50 kN/m
  c_belt: 1 kN*s/m
  slack: 5 cm
nodes:
  vehicle:
    v0: v0
    prescribed:
      acceleration: {pulse: ../data/nhtsa-10146/v10146.EV5, curve: 93, cfc: 60}
  occupant:
    mass: m_occupant
    v0: v0
elements:
  belt:
    type: contact
    from: occupant
    to: vehicle
    k: k_belt
    c: c_belt
    gap: slack
simulate:
  t_end: 200 ms
  dt: 0.1 ms
  max_crush: [occupant, belt]
