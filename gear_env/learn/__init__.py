"""Learning on built datasets: models shared by the agent scripts, training and evaluation.

The names load on first use: a saved model is read and run (``gear_env.learn.saved``) without torch, whose
import alone takes 1.5 s; training (``train``, ``models``) imports it.
"""

from importlib import import_module

_HOMES = {"FeatureClassifier": "models", "device": "models", "classification_metrics": "metrics",
          "SavedClassifier": "saved", "load_model": "saved", "prepare": "saved", "save_model": "saved",
          "load_split": "train", "predict": "train", "train_classifier": "train"}

__all__ = sorted(_HOMES)


def __getattr__(name: str):
    if name in _HOMES:
        return getattr(import_module(f"gear_env.learn.{_HOMES[name]}"), name)
    raise AttributeError(f"module 'gear_env.learn' has no attribute {name!r}")
