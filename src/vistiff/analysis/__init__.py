"""Reading and summarising training runs and results records (``vistiff runs ...``).

One module per job:

* :mod:`~vistiff.analysis.runs`: the one reader of a run folder's ``eval.csv`` and
  ``train.csv``, and groups of runs;
* :mod:`~vistiff.analysis.run_table`: Markdown tables of runs and groups of runs;
* :mod:`~vistiff.analysis.curves`: learning curves of groups of runs (a figure);
* :mod:`~vistiff.analysis.success_table`: the HRL success table and the paper's claim
  tested on it, from ``docs/data/success_table.json``;
* :mod:`~vistiff.analysis.failures`: what a policy's failed episodes did;
* :mod:`~vistiff.analysis.calls`: a policy's primitive calls beside the oracle's;
* :mod:`~vistiff.analysis.ship`: ship a run's actor as a pretrained policy;
* :mod:`~vistiff.analysis.findings`: the README's "What we found" section, from the
  results records.

Importing this package needs neither PyTorch nor matplotlib; the modules that play a
policy (``failures``, ``calls``, ``ship``) need the ``rl`` extra.
"""
