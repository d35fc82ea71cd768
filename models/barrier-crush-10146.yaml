name: barrier-crush-10146
description: >-
  NHTSA test 10146 (2018 Toyota Camry, 1719 kg, into a rigid barrier at V0 = 15.858 m/s, the
  file header's), a crush-spring identified from the test's own pulse, curve 93 (left rear-seat
  cross-member) at CFC 180, in contact with the barrier. Its loading curve is the measured
  force-crush curve F = -m a in barrier-crush-10146-curve.csv, written by
  `netsim crush-curve data/nhtsa-10146/v10146.EV5 --curve 93 --cfc 180 --mass 1719
  --out models/barrier-crush-10146-curve.csv`. k_unload = 26.683 MN/m is that command's
  energy-equivalent unloading stiffness (f_max^2 / (2 energy_returned): unloading from the
  force at maximum crush, 512.8 kN, it gives back the measured 4.928 kJ). scale = 0.989892 =
  energy_absorbed / (energy_absorbed + energy_clipped) = 216.153 / 218.360 kJ, from the same
  command: the curve dips to -149 kN near 0.33 m of crush (the cross-member ringing), which the
  CSV writes as 0 N, adding 2.207 kJ to the table; scaled, the crush-spring absorbs the
  measured energy at the measured maximum crush. The crush-spring never pulls, so it is the
  contact: unloaded to zero force the car separates and coasts. Not fitted: against the test's
  own figures (netsim pulse at CFC 180) it gives the maximum crush to 0.01 mm, its time 0.25 ms
  late, the rebound velocity 0.024 m/s slow and the separation 4.5 ms early (86.98 ms against
  91.45 ms). A linear unloading from the top force lasts (pi/2) sqrt(m / k_unload) and leaves
  at f_top / sqrt(k_unload m), so no k_unload gives both the test's unloading time and its
  rebound velocity (the one that lasts 17.1 ms leaves 0.8 m/s too fast); the test's unloading
  drops fast from the top, then tails off. netsim fit of k_unload and scale to the crush over
  the contact (what netsim compare does) gives 31.27 MN/m and 0.98841: the separation 5.1 ms
  early, the rebound 0.21 m/s slow. At CFC 60 the test separates 4.1 ms later (95.57 ms: the
  tail of the force crosses zero later) and this construction separates 8.4 ms early.
parameters:
  m: 1719 kg
  v0: 57.09 km/h
  k_unload: 26683099 N/m
  scale: 0.989892
nodes:
  car: {mass: m, v0: v0}
  barrier: {fixed: true}
elements:
  crush:
    type: crush-spring
    from: car
    to: barrier
    curve: {file: barrier-crush-10146-curve.csv}
    k_unload: k_unload
    scale: scale
simulate: {t_end: 0.3 s, dt: 0.1 ms}
