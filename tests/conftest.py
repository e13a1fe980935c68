import warnings

import numba
import pytest

# Numba's advice about contiguous matmul in the exact reference kernel is a
# performance note, not a fault.
warnings.filterwarnings("ignore", category=numba.NumbaPerformanceWarning)


SMALL_RECIPE = """
name = "tiny"
seed = 3
chunk_size = 4
store_signals = true
[sampler]
duration_s = 0.1
fault_probability = 0.5
[sampler.solver]
warmup_s = 0.05
[splits.train]
size = 10
[splits.test]
size = 4
[features.spectrum]
kind = "spectrum"
segment_length = 512
[features.stft]
kind = "stft"
window_length = 128
hop = 32
"""


@pytest.fixture(scope="session")
def small_dataset(tmp_path_factory):
    """A built dataset of 0.1 s windows with signals and tachometers, train 10 and test 4, spectrum and STFT
    (seconds to build): for tests of what reads a dataset (export, plots)."""
    from gear_env.data import build_dataset

    root = tmp_path_factory.mktemp("small")
    (root / "tiny.toml").write_text(SMALL_RECIPE)
    build_dataset(root / "tiny.toml", root / "data", workers=1)
    return root / "data"
