model: pam-joint
fitness: 49.050609216857474
parameters:
  J: 0.03396008055306059
  B: 0.07290817663875639
  Fc: 0.030725694693260062
  mgl: 1.2233672465884926
  offset: 1.3135660650711714
  tau: 0.13523224679827472
  r0: 5.174371341190792
  alpha0: 18.83629729523422
  k: 1.3126404038501838
  eps0: 0.21686939980426567
  l0: 185.0
  R: 15.0
  theta0: 99.6504541950946
  Fp: 0.016355894754752666
  Fs: 0.10007333452124767
  ws: 0.44821139271928806
  rex: 1.2971570789551807
  dpmax: 4.966905247274779
  deps2: -0.04017759542441388
  zh: 6.519119749230025
  Kstop: 0.0
  theta_stop: 0.0
  pth: 0.6348524358206412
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
