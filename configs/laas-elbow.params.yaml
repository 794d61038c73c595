model: pam-joint
fitness: 51.983795085951215
parameters:
  J: 0.03437270020033798
  B: 0.06779431023965271
  Fc: 0.058130873057552636
  mgl: 1.198804127188142
  offset: 1.542320468631047
  tau: 0.14698183886476465
  r0: 5.145898179313057
  alpha0: 18.582865076984316
  k: 1.3115649472812723
  eps0: 0.2205147042076135
  l0: 185.0
  R: 15.0
  theta0: 99.90572773898435
  Fp: 0.011222208005429663
  Fs: 0.0990357164847763
  ws: 0.4362556579084112
  rex: 1.1131943386024892
  dpmax: 5.668816251661771
  deps2: -0.0437733558333479
  zh: 6.359761505559398
  Kstop: 0.0
  theta_stop: 0.0
  pth: 0.6318381442792578
  rexdp: 0.694272500904576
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
  rexdp: '-'
