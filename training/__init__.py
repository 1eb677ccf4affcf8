"""Training learned coordinators with stable-baselines3 (``python -m training.train``).

* :mod:`training.train`: the training script (a dataclass of arguments and ``main(args)``).
* :mod:`training.policy`: a saved model as a :class:`baselines.base.Policy`.
* :mod:`training.features`: training-side observation features and reward shaping.
* ``training/configs/*.yaml``: the default scenarios.

Needs the ``train`` extra (stable-baselines3, torch, tqdm, rich, pyyaml).
"""

if __name__ == "training":  # imported from a checkout's root: be the installed package
    try:
        from uavsurv.baselines._alias import alias_to_installed
    except ImportError:  # not installed: the top-level packages work on their own
        pass
    else:
        alias_to_installed("training", "uavsurv.training")
