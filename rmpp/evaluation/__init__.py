"""The evaluation layer: how often missions succeed in the worlds their probabilities describe.

One module per idea:

* :mod:`~rmpp.evaluation.worlds`: true worlds drawn from a scenario's probabilities;
* :mod:`~rmpp.evaluation.sensing`: the sensing rule (what robots discover, when);
* :mod:`~rmpp.evaluation.loops`: open-loop and closed-loop runs in a true world;
* :mod:`~rmpp.evaluation.stats`: binomial confidence intervals;
* :mod:`~rmpp.evaluation.evaluate`: ``rmpp evaluate`` (many worlds of one scenario);
* :mod:`~rmpp.evaluation.generator`: seeded scenarios on MovingAI maps or plain grids;
* :mod:`~rmpp.evaluation.spec`, :mod:`~rmpp.evaluation.tasks`,
  :mod:`~rmpp.evaluation.store`, :mod:`~rmpp.evaluation.runner`: ``rmpp sweep``
  (spec, one task, the Parquet results store, the Dask runner);
* :mod:`~rmpp.evaluation.plots`: the figures drawn from a results table.

Nothing a Robotarium bundle reaches imports this package; Dask, pyarrow and tqdm
(the ``eval`` extra) are imported inside the functions that need them.
See ``docs/evaluation.md``.
"""
