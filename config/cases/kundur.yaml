# Kundur two-area system (ANDES kundur_full: 4 GENROU + TGOV1 + EXDC2, no PSS) with 3 wind IBRs
# carrying damping controllers: the small, fast case for tests and demos.
# Bus ids are ANDES idx: generators 1, 2 (area 1) and 3, 4 (area 2); 5-6-7 area 1, 8-9-10 area 2;
# the three circuits 7-8 are the inter-area tie.
case_id: kundur
description: Kundur two-area, 3 REGCA1/REECA1 wind plants with IBRDC damping controllers
andes_case: kundur/kundur_full.xlsx
f_nominal: 60.0
reference_bus: 7
gen_buses: [1, 2, 3, 4]
tie_lines: ["7-8", "6-7", "9-8", "5-6", "10-9"]
fault_buses: [5, 6, 7, 8, 9, 10]
generalisation_fault_buses: [1, 3]
fault_xf: 1.0e-3   # a bolted (1e-4) fault at the load buses does not solve with the IBRs online
disable:
  Toggle: [1]      # the data's line trip at t = 2 s
ibrs:
  - {id: w6, bus: 6, p_mw: 150}
  - {id: w7, bus: 7, p_mw: 200}
  - {id: w9, bus: 9, p_mw: 200}
dcs:
  - id: dc6
    ibr: w6
    input: local
    K: 150
    Tw: 5.0
    T1: 0.15
    T2: 0.05
    p_max_mw: 45
    why: local frequency in area 1 near G2; small lead for the local modes
  - id: dc7
    ibr: w7
    input: diff
    bus1: 7
    bus2: 9
    K: 150
    Tw: 5.0
    p_max_mw: 60
    why: remote signal f(7) - f(9) across the tie, phased for the 0.6-0.7 Hz inter-area mode
  - id: dc9
    ibr: w9
    input: local
    K: 150
    Tw: 5.0
    T1: 0.05
    T2: 0.3
    p_max_mw: 60
    why: local frequency in area 2 with a lag stage (adverse phase for some events)
pmus: auto
fixed_set: [dc6, dc7, dc9]   # every DC on: the conventional deployment (no coordination)
base_oc: OC2
operating_conditions:
  - {name: OC1,  load_scale: 1.05, wind_scale: 1.2,  description: "high demand, high wind"}
  - {name: OC2,  load_scale: 1.00, wind_scale: 1.0,  description: base case}
  - {name: OC3,  load_scale: 0.95, wind_scale: 1.4,  description: high wind}
  - {name: OC4,  load_scale: 1.00, wind_scale: 0.5,  description: low wind}
  - {name: OC5,  load_scale: 0.85, wind_scale: 0.8,  description: medium-low demand}
  - {name: OC6,  load_scale: 0.70, wind_scale: 0.0,  description: "paper OC6: -30 % demand, no wind"}
  - {name: OC7,  load_scale: 0.80, wind_scale: 1.1,  description: "low demand, high wind"}
  - {name: OC8,  load_scale: 1.05, wind_scale: 0.3,  description: "high demand, low wind"}
  - {name: OC9,  load_scale: 0.90, wind_scale: 1.1,  description: medium demand}
  - {name: OC10, load_scale: 0.90, wind_scale: 0.69, description: "paper OC10: -10 % demand, -31 % wind"}
  - {name: OC11, load_scale: 0.75, wind_scale: 0.6,  description: low demand}
  - {name: OC12, load_scale: 1.08, wind_scale: 0.9,  description: peak demand}
  - {name: OC13, load_scale: 0.95, wind_scale: 0.0,  description: no wind}
sampler:
  load_scale: [0.7, 1.08]
  wind_scale: [0.0, 1.4]
t_fault: 2.0
t_clear: 2.05
t_switch: 2.55
t_end: 20.0
