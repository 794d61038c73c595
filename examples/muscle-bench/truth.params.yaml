# The "true" parameters of the synthetic bench (model.py's units), read by synth.yaml.
# pamid identify identify.yaml should find them again (m is fixed there: it is weighed).
parameters:
  m: 8.0        # kg, the load
  c: 110.0      # N s/m, viscous friction
  Fc: 2.5       # N, Coulomb friction of the braid
  tau: 0.045    # s, regulator time constant
  b: 214.0      # mm, braid thread length (braid angle 20.8 deg at L0 = 200 mm)
  n: 2.2        # turns of a thread (D0 = b sin(20.8 deg) / (n pi) = 11.0 mm)
