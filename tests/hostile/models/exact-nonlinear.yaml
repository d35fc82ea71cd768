name: ep
nodes:
  car: {mass: 873 kg, v0: 9.86 m/s}
  pole: {fixed: true}
elements:
  crush: {type: elastic-gap, from: car, to: pole, k: 500 kN/m, c: 10 kN*s/m}
simulate: {t_end: 0.3 s, dt: 1 ms, method: exact}
