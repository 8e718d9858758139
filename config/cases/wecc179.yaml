# WECC 179-bus (ANDES wecc_full: 29 GENROU, IEEEG1, ESDC2A/EXST1/ESST3A, IEEEST/ST2CUT) rebuilt as
# the paper's wNAPS: 11 wind IBRs (REGCA1 + REECA1), 7 of them with damping controllers, PSS kept
# only at generator buses 10, 29, 64, 69, 78, 139 so that the inter-area modes are poorly damped.
case_id: wecc179
description: WECC-179 wNAPS with 11 wind IBRs, 7 IBRDC damping controllers, reduced PSS
andes_case: wecc/wecc_full.xlsx
f_nominal: 60.0
reference_bus: 77          # HANFORD 500 kV, the north end of the 77-79 tie
# gen_buses: all 29 synchronous-generator buses (default)
tie_lines: ["6-7", "4-16", "4-159", "77-79", "83-84", "82-167", "82-169", "82-171",
            "107-173", "107-175", "107-177"]
fault_buses: [57, 157, 69, 107, 154, 85, 13, 7, 160, 112, 138]
generalisation_fault_buses: [28, 27, 6]   # corridor 13 - 7
fault_xf: 1.0e-4
# smallest fault reactance (of 1e-4, 3e-4, 1e-3, 3e-3, 1e-2) for which ANDES solves the fault with
# the IBRs online (a bolted fault at MIDWAY 107 does not solve even without them)
fault_xf_by_bus: {107: 1.0e-2, 85: 1.0e-3, 13: 3.0e-3, 160: 3.0e-4, 112: 3.0e-4, 138: 3.0e-4, 28: 1.0e-2}
pss_keep_buses: [10, 29, 64, 69, 78, 139, 161]   # 161: without it the 1.0 Hz swing of gen 161 is marginally unstable (-0.03 %) with the IBRs online
init_ignore: ["sig IEEEST", "IN ST2CUT"]   # offsets present in the original ANDES data
ibr_q_limit: 0.5               # IBR |Q| <= 0.5 * rating in the power flow (PV -> PQ at the limit)
ibr_params:                 # at light load the IBR PVs absorb Q beyond the default Iq floor (-1.5 pu)
  REGCA1.Iolim: -9.9
  REGCA1.Volim: 1.3
ibrs:
  # the paper's fixed-set DC sites
  - {id: w63,  bus: 63,  p_mw: 900}    # VICTORVL 500 kV (S. California)
  - {id: w79,  bus: 79,  p_mw: 900}    # NORTH 500 kV (Pacific NW)
  - {id: w107, bus: 107, p_mw: 900}    # MIDWAY 500 kV (central California)
  - {id: w140, bus: 140, p_mw: 600}    # LITEHIPE 230 kV (S. California)
  # three more DC sites chosen on the inter-area mode shapes (see dcs.why)
  - {id: w160, bus: 160, p_mw: 250}    # NAUGHTON (next to gen 161; more than ~300 MW here destabilises the 161-vs-44/158 swing)
  - {id: w112, bus: 112, p_mw: 800}    # ROUND MT (next to gen 111)
  - {id: w138, bus: 138, p_mw: 900}    # ELDORADO (next to gen 137)
  # wind without DC
  - {id: w43,  bus: 43,  p_mw: 500}    # INTERMT (Utah)
  - {id: w118, bus: 118, p_mw: 800}    # TEVATR (S. California)
  - {id: w15,  bus: 15,  p_mw: 900}    # PALOVRDE (Arizona)
  - {id: w75,  bus: 75,  p_mw: 800}    # JOHN DAY (Pacific NW)
dc_design: residue   # `tac design dcs` writes other designs; `--case wecc179@<design>` selects one
dcs:   # the DC sites; their tuning is the DC design (config/cases/dc_designs/wecc179/<dc_design>.yaml)
  - {id: dc63, ibr: w63}
  - {id: dc79, ibr: w79}
  - {id: dc107, ibr: w107}
  - {id: dc140, ibr: w140}
  - {id: dc160, ibr: w160}
  - {id: dc112, ibr: w112}
  - {id: dc138, ibr: w138}
pmus: auto
fixed_set: [dc63, dc79, dc107, dc140]   # the paper's fixed set (FC)
base_oc: OC2
operating_conditions:
  # wind_scale 1 = 9.2 GW, about 15 % of generation; 2 = about 30 %
  - {name: OC1,  load_scale: 1.05, wind_scale: 1.6,  description: "high demand, high wind"}
  - {name: OC2,  load_scale: 1.00, wind_scale: 1.0,  description: base case}
  - {name: OC3,  load_scale: 0.95, wind_scale: 2.0,  description: "30 % wind"}
  - {name: OC4,  load_scale: 1.00, wind_scale: 0.5,  description: low wind}
  - {name: OC5,  load_scale: 0.85, wind_scale: 0.8,  description: medium-low demand}
  - {name: OC6,  load_scale: 0.70, wind_scale: 0.0,  description: "paper OC6: -30 % demand, no wind"}
  - {name: OC7,  load_scale: 0.80, wind_scale: 1.8,  description: "low demand, high wind"}
  - {name: OC8,  load_scale: 1.05, wind_scale: 0.3,  description: "high demand, low wind"}
  - {name: OC9,  load_scale: 0.90, wind_scale: 1.2,  description: medium demand}
  - {name: OC10, load_scale: 0.90, wind_scale: 0.69, description: "paper OC10: -10 % demand, -31 % wind"}
  - {name: OC11, load_scale: 0.75, wind_scale: 0.6,  description: low demand}
  - {name: OC12, load_scale: 1.06, wind_scale: 1.3,  description: "peak demand, high wind"}
  - {name: OC13, load_scale: 0.95, wind_scale: 0.0,  description: no wind}
sampler:
  load_scale: [0.7, 1.06]
  wind_scale: [0.0, 2.0]
t_fault: 2.0
t_clear: 2.05
t_switch: 2.55
t_end: 20.0
v_limits: [0.80, 1.20]   # base data already has 1.15-1.17 pu at buses 31 and 108
