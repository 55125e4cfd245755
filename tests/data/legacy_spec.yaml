n: 8
scar: false
dp: 3.0
dt_save: [13.0, 32.0]
duration: {S1: 2600.0, S1S2: 3900.0}
geometry:
  templates: [1, 2, 3, 4, 5, 6, 7, 8]
  n_deform: [8, 20]
  sigma_deform: [0.05, 0.3]
  theta_epi: [-90.0, -60.0]
  theta_span: [80.0, 120.0]
electrophysiology:
  models: [AP]
  protocols: [S1S2]
  d_iso:
    S1: [0.2, 0.4]
    S1S2: [0.1, 0.1]
  d_ratio: [2.0, 4.0]
  xi_h: [0.0, 0.3]
  p_scar: [0.0, 0.2]
mechanics:
  enabled: true
  materials: [holzapfel, goktepe, wang, eriksson]
  k_a: [0.8, 1.2]
  k_t: [80.0, 120.0]
  young: [5.0, 15.0]
fixed: {electrophysiology.max_restarts: 3, electrophysiology.calibrate_cv: true, electrophysiology.s2_radius: 40.0}
