model: pam-joint
fitness: 40.14755115309122
parameters:
  J: 0.035185378722605236
  B: 0.2086046726241365
  Fc: 0.006289408712966796
  mgl: 1.493023584469947
  offset: 1.4828076693072347
  tau: 0.18353171664467183
  r0: 4.71791134694293
  alpha0: 19.981501568654704
  k: 1.1197662269620765
  eps0: 0.16422905767988916
  l0: 185.0
  R: 15.0
  theta0: 89.81489360591262
  Fp: 0.05475935221846312
  Fs: 0.1448041782185181
  ws: 0.04796092117656135
  rex: 0.8468479858988456
  dpmax: 0.0
  deps2: 0.013500439516868523
  zh: 0.6045334069245948
units:
  J: kg m^2
  B: N m s/rad
  Fc: N m
  mgl: N m
  offset: deg
  tau: s
  r0: mm
  alpha0: deg
  k: '-'
  eps0: '-'
  l0: mm
  R: mm
  theta0: deg
  Fp: N m/bar
  Fs: N m
  ws: rad/s
  rex: '-'
  dpmax: bar/s
  deps2: '-'
  zh: deg
