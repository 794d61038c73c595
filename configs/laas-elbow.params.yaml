model: pam-joint
fitness: 55.826179423339475
parameters:
  J: 0.034031056976793164
  B: 0.23771284482272703
  Fc: 0.00010201360568953107
  mgl: 1.2593351314739039
  offset: 0.8733000795290593
  tau: 0.17308846528262645
  r0: 5.117820787707123
  alpha0: 18.602964128464905
  k: 1.2047466321543958
  eps0: 0.21928510958848507
  l0: 185.0
  R: 15.0
  theta0: 90.37499405444932
  Fp: 0.039232076652141755
  Fs: 0.05895530385490963
  ws: 0.028065669961030527
  rex: 0.6861739479603277
  dpmax: 0.0
  deps2: -0.009252217300365434
  zh: 0.4469506260533374
  Kstop: 0.0
  theta_stop: 0.0
  pth: 0.5525867066996648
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
  Kstop: N m/rad
  theta_stop: deg
  pth: bar
