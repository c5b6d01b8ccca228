distance:
  model: D_true = D' - g(D') - fpn[p] - h(ln A), D' = D - warmup(t)
  modulation_hz: 20000000.0
  cyclic:
    kind: harmonic
    domain_m:
    - 0.5262435555458069
    - 7.427631092071533
    modulation_hz: 20000000.0
    orders:
    - 1
    - 2
    - 3
    offset_m: 0.010164570103966925
    slope: 0.00023746851030180413
    cos_m:
    - -0.03828876730621291
    - -0.005250492570832736
    - -0.0012551491631591768
    sin_m:
    - -0.04719650723809462
    - -0.004884469240201086
    - -0.0004530814079694632
  reflectivity:
    kind: log_amplitude_polynomial
    log_amplitude_ref: 8.729054592292485
    coefficients_m:
    - -0.007772574798644299
    - -9.739652098709025e-05
  selected: harmonic+refl2
  selection_held_out_rms_m:
    lut: 0.0006809284965012258
    lut+refl1: 0.0006397004736618579
    lut+refl2: 0.000703126429048642
    bspline: 0.00040767616620486974
    bspline+refl1: 0.0004191643863964106
    bspline+refl2: 0.00045973119702592857
    bspline-0.25m: 0.00023446178888028365
    bspline-0.25m+refl1: 0.00025862775225614566
    bspline-0.25m+refl2: 0.00029393357511214987
    harmonic: 0.0031248395828577936
    harmonic+refl1: 0.00039350637028090637
    harmonic+refl2: 0.00023188203361007128
  steps: 69
  points: 1573243
  fpn:
    array: distance_fpn_m
    shape:
    - 144
    - 176
    source: wall
    median_filter_px: 1
    median_cv_rms_m: {}
  reference_source: truth/reference_distance_m
  range_source: truth/range_m
  wall_distance_m: 2.463
  reflectance_levels_in_truth: 2
sensor: SR-3000
image_size:
- 176
- 144
provenance:
- stage: calibrate distance
  inputs:
  - trackline_sr3000.h5
  - wall_sr3000.h5
  selected: harmonic+refl2
  date: '2026-12-13T07:47:46+00:00'
  software: rimproc 0.1.0
- stage: calibrate warmup
  inputs:
  - warmup_sr3000.h5
  sensor: SR-3000
  image_size:
  - 176
  - 144
  date: '2026-12-13T07:47:47+00:00'
  software: rimproc 0.1.0
arrays_file: sr3000.npz
warmup:
  model: y(t) = offset + amplitude * exp(-t / tau_s), t = time since power-on [s];
    the correction subtracts amplitude * exp(-t / tau_s)
  distance_m:
    offset: 2.587209930995425
    amplitude: 0.049867558608679766
    tau_s: 92.14893083346608
    offset_std: 5.687468634092526e-06
    amplitude_std: 4.0530098076570004e-05
    tau_s_std: 0.11860436871156649
    rms: 6.770615580001283e-05
  intensity:
    offset: 6517.673286990944
    amplitude: 325.38374825817596
    tau_s: 92.04904283506625
    offset_std: 0.011767920642098546
    amplitude_std: 0.08390863779525304
    tau_s_std: 0.037589971780900386
    rms: 0.1401099574533936
  time_constant_s: 92.14893083346608
  stable_threshold_m: 0.002
  stable_after_s: 296.3715552513753
  time_source: truth/time_since_power_on_s
  duration_s: 1800.0
  frames: 181
  fitted_on: distance corrected by the distance section
