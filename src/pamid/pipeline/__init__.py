"""The pipelines behind the commands: a validated config in, plain result data out.

One module per command (:mod:`~pamid.pipeline.identify`, :mod:`~pamid.pipeline.simulate`,
:mod:`~pamid.pipeline.trust` for ``assess``, :mod:`~pamid.pipeline.synth`,
:mod:`~pamid.pipeline.control` for ``control`` and ``tune-controller``), and what they share:
the problem built from an identify config (:mod:`~pamid.pipeline.problem`), one search run
on this machine or a cluster (:mod:`~pamid.pipeline.search`), the step check
(:mod:`~pamid.pipeline.steps`) and the results (:mod:`~pamid.pipeline.results`). The
library API (:mod:`pamid.api`) re-exports them.
"""
