name: stick-slip-belt
description: >
  A block on a spring to a wall, dragged by a belt moving at constant speed (the belt is a
  prescribed node): Coulomb friction sticks it to the belt until the spring's pull reaches
  mu_s N, then it slips back at mu_k N until it moves with the belt again (stick-slip).
nodes:
  block: {mass: 1 kg, v0: 0.5 m/s}
  wall:  {fixed: true}
  belt:  {prescribed: {velocity: 0.5 m/s}}
elements:
  spring:   {type: spring, from: block, to: wall, k: 100 N/m}
  friction: {type: friction, from: block, to: belt, mu_s: 0.6, mu_k: 0.4, N: 9.81 N}
simulate: {t_end: 2 s, dt: 10 ms}
