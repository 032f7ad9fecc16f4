"""Parameter sweeps: many runs of one scenario over a grid of ``--set`` overrides (DESIGN §10).

A sweep is a list of points; each point is an ordinary run (the same code as ``hil-bench run``
with ``--set KEY=VALUE`` for each swept key), written to ``DIR/points/<i>/``. The parts:

- :mod:`.spec`: the swept dimensions (``--grid``, a sweep file's grids, zips and seeds) and the
  points they expand to;
- :mod:`.point`: one point as a task (scenario text + overrides) and the function that runs it
  on a worker, returning the run folder's files;
- :mod:`.local_engine`, :mod:`.dask_engine`: where the tasks run (a process pool; Dask);
- :mod:`.results`, :mod:`.plots`, :mod:`.progress`: ``results.csv``, PNGs, the progress bar;
- :mod:`.sweep`: validation, resume and the whole study end to end.
"""
