"""The reproduction of the thesis's experiments, one module per chapter (:mod:`~.ch4`,
:mod:`~.ch5`, :mod:`~.ch6`), each experiment an :class:`~.common.Experiment` described as data
(its settings, its sweep, its table and figure), all finished by
:func:`~.common.finish`. :mod:`baselines.reproduce` is the command."""
