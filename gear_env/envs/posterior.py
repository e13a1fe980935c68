"""The ``"posterior"`` observation of the active env: each window's log-odds of a fault from a fixed classifier.

The classifier is a model folder that ``train_classifier``/``save_model`` (or ``gear-env benchmark``) wrote,
trained on windows of the length and rate the env records. Each window is featurized and scored by the route
``gear-env diagnose`` takes (``gear_env.diagnose.plan`` and ``window_features``, then the model), so an
episode's evidence is what diagnosing that record window by window would give.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from gymnasium import spaces

__all__ = ["LOG_ODDS_CLIP", "Posterior"]

LOG_ODDS_CLIP = 10.0
"""Log-odds are clipped to +-10 (probabilities 4.5e-5 .. 1 - 4.5e-5): beyond that a window only says "sure"."""


class Posterior:
    """Log-odds ``log P(faulty) - log P(healthy)`` of every window of a record, per channel.

    Args:
        model_dir: the classifier's folder (``weights.npz`` and ``config.json``); a healthy/faulty model.
        sampler: the env's ``ScenarioSampler`` (its rate, gearbox and largest load).
        n: the env's window length in samples: the model's.
    """

    def __init__(self, model_dir: str | Path, sampler, n: int):
        from gear_env.data.recipe import slowest_speed_rpm
        from gear_env.diagnose import plan
        from gear_env.learn.saved import load_model

        fs_Hz, gearbox = sampler.sample_rate_Hz, sampler.transmission.gearbox

        self.model, record = load_model(model_dir)
        classes = list(record["config"]["classes"])
        if classes != ["healthy", "faulty"]:
            raise ValueError(f"classifier = {str(model_dir)!r} tells {classes}; the posterior observation takes a "
                             "healthy/faulty model (target 'faulty')")
        sig = record["signal"]
        if float(sig["sample_rate_Hz"]) != fs_Hz or int(sig["window_samples"]) != n:
            raise ValueError(f"classifier = {str(model_dir)!r} was trained on windows of {sig['window_samples']} "
                             f"samples at {sig['sample_rate_Hz']} Hz; the env records {n} at {fs_Hz} Hz: give the "
                             f"sampler duration_s = {sig['window_samples'] / sig['sample_rate_Hz']!r} and "
                             f"sample_rate_Hz = {sig['sample_rate_Hz']!r}")
        self.plan = plan(record, fs_Hz, (gearbox.pinion_teeth, gearbox.wheel_teeth))
        if self.plan.revolutions is not None:
            # A window starts anywhere in a revolution: it holds the feature's revolutions (pulses bounding
            # them) once revolutions + 1 periods fit, the rule ``window_features`` applies to each record.
            slowest = slowest_speed_rpm(sampler)
            needed_rpm = 60.0 * (self.plan.revolutions + 1) / ((n - 2) / fs_Hz)
            if slowest < needed_rpm:
                raise ValueError(
                    f"classifier = {str(model_dir)!r}: its {self.plan.kind!r} feature reads "
                    f"{self.plan.revolutions} revolutions, which a window of {n / fs_Hz:g} s starting anywhere "
                    f"holds only above {needed_rpm:.0f} rpm; the sampler's gearbox slows to {slowest:.0f} rpm "
                    "under its largest torque: give a sampler with lighter loads, or a classifier trained on "
                    "longer windows or fewer revolutions")
        self.scale = dict(sig["feature_params"]).get("scale", "linear")
        self.n = n
        self.space = spaces.Box(-LOG_ODDS_CLIP, LOG_ODDS_CLIP, (1,), np.float32)

    def __call__(self, acceleration: np.ndarray, tacho_times_s: np.ndarray, windows: int) -> np.ndarray:
        """Log-odds (windows, channels, 1) float32 of the first ``windows`` windows of a record
        (channels, samples) whose tachometer pulses are ``tacho_times_s``."""
        from gear_env.diagnose import window_features
        from gear_env.learn.saved import prepare

        x = np.asarray(acceleration[:, : windows * self.n], dtype=np.float64).T
        values = window_features(x, self.plan, shaft_speed=np.asarray(tacho_times_s, dtype=np.float64))[0]
        if len(values) != windows:  # window_features lengthens windows that hold too few revolutions
            raise ValueError(f"the classifier's {self.plan.kind!r} feature needs longer windows than the env's "
                             f"{self.n} samples at this speed: train it on longer windows")
        flat = values.reshape(windows * values.shape[1], 1, *values.shape[2:])
        probs = self.model.predict_proba(prepare(flat, self.scale))
        if not np.all(np.isfinite(probs)):
            raise ValueError("the classifier's probabilities are not finite on this record: no evidence")
        with np.errstate(divide="ignore"):  # a probability of 0 gives an infinite log-odds, clipped below
            logs = np.log(probs[:, 1]) - np.log(probs[:, 0])
        logs = np.clip(logs, -LOG_ODDS_CLIP, LOG_ODDS_CLIP)
        return logs.reshape(windows, values.shape[1], 1).astype(np.float32)
