"""The evaluation, split by concern: :mod:`~.specs` (the algorithm mini-language),
:mod:`~.runner` (episode adapters per env and the batch scheduler), :mod:`~.backends` (where
episodes run), :mod:`~.stats` (summaries and confidence intervals), :mod:`~.api`
(:func:`evaluate`), :mod:`~.io`, :mod:`~.tables`, :mod:`~.plots` and :mod:`~.cli`.
:mod:`baselines.evaluate` is the command and the documented entry point."""
