"""gear_env.plot.quicklook: a figure of one channel from each kind of source a user has."""

import numpy as np
import pytest

from gear_env import Scenario, simulate
from gear_env.data import open_split
from gear_env.plot import PANELS, quicklook
from gear_env.records import read_record


@pytest.fixture(scope="module")
def response():
    return simulate(Scenario(duration_s=0.1))


def _titles(fig) -> list[str]:
    return [ax.get_ylabel() for ax in fig.axes]


def test_a_response_gives_every_panel_and_a_png(response, tmp_path):
    fig = quicklook(response, channel="y1")
    assert len(fig.axes) == len(PANELS)  # a response brings its tachometer: the order panel too
    assert _titles(fig) == ["signal", "amplitude [dB]", "STFT: frequency [Hz]", "SWVD: frequency [Hz]",
                            "amplitude [dB]"]
    assert fig.axes[0].get_title().startswith("simulated y1: healthy")
    # The spectrum panel draws the package's own feature: its line is Spectrum's values.
    from gear_env.features import Spectrum

    line = fig.axes[1].get_lines()[0].get_ydata()
    np.testing.assert_array_equal(line, Spectrum(fs_Hz=20000.0, segment_length=2000)(response.channel("y1")).values)
    fig.savefig(tmp_path / "look.png")
    assert (tmp_path / "look.png").stat().st_size > 10_000


def test_a_dataset_sample_a_record_and_an_array(response, small_dataset, tmp_path):
    split = open_split(small_dataset, "train")
    fig = quicklook(split, 2)
    assert len(fig.axes) == len(PANELS) and "[train] 2, y1" in fig.axes[0].get_title()
    t = np.arange(2000) / 20000.0
    path = tmp_path / "record.csv"
    np.savetxt(path, np.column_stack([t, response.channel("y1")]), delimiter=",", header="time,x1", comments="")
    fig = quicklook(read_record(path), channel="x1")  # the rate from the time column
    assert _titles(fig)[:2] == ["signal", "amplitude [dB]"] and len(fig.axes) == 4  # no pulses: no order panel
    fig = quicklook(read_record(path), channel="x1", tacho_times_s=response.tacho_times_s, panels=("order",))
    assert len(fig.axes) == 1
    assert len(quicklook(response.channel("y1"), fs_Hz=20000.0, panels=("signal", "swvd")).axes) == 2


@pytest.mark.parametrize(("call", "match"), [
    (lambda r: quicklook(r, panels=("signal", "bode")), r"panels = \('signal', 'bode'\) must be some of"),
    (lambda r: quicklook(r.channel("y1"), fs_Hz=2e4, panels=("order",)), r"'order' needs the tachometer's pulses"),
    (lambda r: quicklook(r, 3), r"index = 3 applies to a dataset split"),
    (lambda r: quicklook(r, channel="z9"),
     r"channel = 'z9' must be one of \['x1', 'y1', 'x2', 'y2'\] or an index 0 .. 3"),
    (lambda r: quicklook(r.channel("y1")), r"source must be a Response, .* fs_Hz = None"),
])
def test_bad_arguments_are_named(response, call, match):
    with pytest.raises(ValueError, match=match):
        call(response)
