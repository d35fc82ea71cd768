name: two-mass-10146
description: 'NHTSA test 10146 (2018 Toyota Camry, 1719 kg, full-frontal rigid barrier at 57.09 km/h)
  as two masses: the fore-frame ''fore'' (the engine and what moves with it; curve 95, top of engine
  X) and the occupant compartment ''aft'' (curve 93, left rear-seat cross-member X). The compartment
  crushes into the barrier through its crush zone, and the fore-frame reaches the barrier after a
  gap (its travel before it stacks up against the barrier), both through contacts that push and never
  pull, so the car separates; the fore-frame rides on the compartment through mounts, a spring and
  a damper. Not a series chain barrier-fore-aft: the engine does not decelerate in the first 12 ms
  while the compartment already does at 10-20 g, so that load does not pass through the fore-frame;
  the series chain, fitted the same way, misses curve 95 by 29.7 mm rms (this model: 2.8 mm). Mass
  split m_fore = 200 kg (11.6 %) from a scan of this fit over m_fore = 150-450 kg: the rms crush error
  is flat (2.93-2.98 mm from 150 to 250 kg, 3.26 mm at 450 kg) and least at 175-200 kg. Fitted to
  both channels at once from the starting values in fitted.params by: netsim fit models/two-mass-10146.yaml
  --cfc 60 --data data/nhtsa-10146/v10146.EV5 --curve 93 --node aft --data data/nhtsa-10146/v10146.EV5
  --curve 95 --node fore --out models/two-mass-10146.yaml --force'
parameters:
  m_fore: 200.0
  m_aft: 1519.0
  v0: 15.858333333333334
  k_crush: 210451.01495245096
  c_crush: 6906.2311568601
  k_stack: 2124291.6865267106
  c_stack: 14060.994780320858
  gap: 0.33129593553803716
  k_mount: 852718.2141796302
  c_mount: 11035.836424288897
nodes:
  aft:
    mass: m_aft
    fixed: false
    v0: v0
  fore:
    mass: m_fore
    fixed: false
    v0: v0
  barrier:
    fixed: true
elements:
  crush_zone:
    type: contact
    from: aft
    to: barrier
    k: k_crush
    c: c_crush
    gap: 0.0
  stack_up:
    type: contact
    from: fore
    to: barrier
    k: k_stack
    c: c_stack
    gap: gap
  mount_spring:
    type: spring
    from: aft
    to: fore
    k: k_mount
    length: 0.0
  mount_damper:
    type: damper
    from: aft
    to: fore
    c: c_mount
simulate:
  t_end: 0.3 s
  dt: 0.1 ms
  method: auto
  rtol: 1.0e-09
  atol: 1.0e-12
  max_crush:
  - aft
  - fore
fitted:
  model: models/two-mass-10146.yaml
  channels:
  - data: data/nhtsa-10146/v10146.EV5
    channel: curve 93
    filter: CFC 60 (J211)
    node: aft
    weight: 1.0
    v0_m_s: 15.858333333333334
    rms_crush_m: 0.0030662981394535206
    rms_accel_m_s2: 96.74953181501873
  - data: data/nhtsa-10146/v10146.EV5
    channel: curve 95
    filter: CFC 60 (J211)
    node: fore
    weight: 1.0
    v0_m_s: 15.858333333333334
    rms_crush_m: 0.002789220883652706
    rms_accel_m_s2: 254.19887429734348
  target: x
  window_s:
  - 0.0
  - 0.0955662778386195
  v0_m_s: 15.858333333333334
  mass_kg: 1719.0
  params:
    k_crush:
      value: 210451.01495245096
      stderr: 6814.565964654911
      start: 700000.0
    c_crush:
      value: 6906.2311568601
      stderr: 93.40260364868111
      start: 20000.0
    k_stack:
      value: 2124291.6865267106
      stderr: 42580.954778261425
      start: 2000000.0
    c_stack:
      value: 14060.994780320858
      stderr: 460.821817261625
      start: 20000.0
    gap:
      value: 0.33129593553803716
      stderr: 0.0014792097813774406
      start: 0.15
    k_mount:
      value: 852718.2141796302
      stderr: 14496.102440352752
      start: 500000.0
    c_mount:
      value: 11035.836424288897
      stderr: 190.7546768278295
      start: 10000.0
  rms_crush_m: 0.002931035432899141
  rms_accel_m_s2: 192.3246468870565
  warnings: []
