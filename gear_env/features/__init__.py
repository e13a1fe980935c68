"""Time-frequency and angle-domain features of vibration signals.

Every extractor takes signals of any leading batch shape with time last and
returns a ``Feature``: float32 values of fixed shape with their axes.

- ``Spectrum``, ``EnvelopeSpectrum``: Welch amplitude spectra (``spectrum``).
- ``STFT``: ``scipy.signal.ShortTimeFFT`` magnitude (``stft``).
- ``WignerVille``: WVD, pseudo and smoothed pseudo WVD, numpy or torch (``wigner``).
- ``OrderSpectrum``, ``SynchronousAverage``, ``order_track``: angle domain from a tachometer (``order``).
- ``OrderSTFT``, ``OrderWignerVille``: time-frequency maps of the order-tracked signal (``angle``).
- ``FastKurtogram``, ``EnvelopeOrderSpectrum``: Antoni's fast kurtogram; the squared envelope in its band, in
  shaft orders (``kurtogram``).
- ``ConditionIndicators``: RMS, kurtosis, FM0, FM4, NA4, M6A, M8A, ... of the synchronous average (``indicators``).
- ``estimate_speed``, ``band_limited``: the shaft speed from the vibration, without a tachometer (``speed``).
- ``featurize``: a set of extractors on a batch of signals, each angle-domain one with its pulses.
- ``compact``, ``harmonic_band``: fixed small images for networks; ``ridge`` (``compact``).
"""

from gear_env.features.angle import OrderSTFT, OrderWignerVille
from gear_env.features.base import Feature
from gear_env.features.compact import compact, harmonic_band, ridge
from gear_env.features.featurize import ANGLE_EXTRACTORS, featurize
from gear_env.features.indicators import ConditionIndicators
from gear_env.features.kurtogram import EnvelopeOrderSpectrum, FastKurtogram, Kurtogram
from gear_env.features.order import OrderSpectrum, SynchronousAverage, order_track
from gear_env.features.spectrum import EnvelopeSpectrum, Spectrum
from gear_env.features.speed import band_limited, estimate_speed
from gear_env.features.stft import STFT
from gear_env.features.wigner import WignerVille

__all__ = [
    "ANGLE_EXTRACTORS",
    "STFT",
    "ConditionIndicators",
    "EnvelopeOrderSpectrum",
    "EnvelopeSpectrum",
    "FastKurtogram",
    "Feature",
    "Kurtogram",
    "OrderSTFT",
    "OrderSpectrum",
    "OrderWignerVille",
    "Spectrum",
    "SynchronousAverage",
    "WignerVille",
    "band_limited",
    "compact",
    "estimate_speed",
    "featurize",
    "harmonic_band",
    "order_track",
    "ridge",
]
