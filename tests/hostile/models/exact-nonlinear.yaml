name: ep
nodes:
  car: {mass: 873 kg, v0: 9.86 m/s}
  pole: {fixed: true}
elements:
  crush: {type: elastoplastic-spring, from: car, to: pole, k: 500 kN/m, F_y: 120 kN}
simulate: {t_end: 0.3 s, dt: 1 ms, method: exact}
