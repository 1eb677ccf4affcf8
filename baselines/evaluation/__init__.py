"""The evaluation, split by concern: :mod:`~.specs` (the algorithm mini-language),
:mod:`~.settings` (what a setting is, how its policy is built), :mod:`~.runner` (the batch
scheduler of a worker and :func:`~.runner.run_episode`), the episode adapters per env
(:mod:`~.search_episode` with its :mod:`~.diagnostics`, :mod:`~.observation_episodes`),
:mod:`~.replay` (the sweep-only fast path), :mod:`~.backends` (where episodes run, with
:mod:`~.journal` and :mod:`~.ray_setup`), :mod:`~.stats` (summaries and confidence intervals),
:mod:`~.scenario` (like for like), :mod:`~.api` (:func:`evaluate`), :mod:`~.io`,
:mod:`~.tables`, :mod:`~.plots`, :mod:`~.video`, and the command: :mod:`~.arguments` and
:mod:`~.cli`. :mod:`baselines.evaluate` is the command and the documented entry point."""
