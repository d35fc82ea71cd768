name: maxwell-pole
nodes:
  car:   {mass: 873 kg, v0: 35 km/h}
  joint: {}
  pole:  {fixed: true}
elements:
  damper:  {type: damper, from: car, to: joint, c: 19546 N*s/m}
  crush:   {type: spring, from: joint, to: pole, k: 578171 N/m}
simulate: {t_end: 0.3 s, dt: 1 ns}
