"""The API reference (docs/api.md's pdoc command) builds without a warning and documents every public name."""

import importlib
import shlex
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_api_reference_builds_and_covers_every_public_name(tmp_path):
    (command,) = [line for line in (ROOT / "docs" / "api.md").read_text().splitlines()
                  if line.startswith("python -m pdoc")]
    argv = shlex.split(command)
    assert argv[3:5] == ["-o", "results/api"]
    modules = argv[5:]
    done = subprocess.run([sys.executable, "-W", "error", "-m", "pdoc", "-o", str(tmp_path), *modules],
                          capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    for name in modules:
        page = tmp_path.joinpath(*name.split(".")).with_suffix(".html").read_text()
        public = importlib.import_module(name).__all__
        missing = [p for p in public if f'id="{p}"' not in page]
        assert not missing, (name, missing)
    assert (tmp_path / "index.html").is_file()


def test_each_env_page_is_its_docstring():
    """docs/envs/<id>.md is the env's own docstring (Gymnasium's sections: Description, Action Space,
    Observation Space, Rewards, Starting State, Episode End, Arguments, Version History), so it cannot drift
    from the code; docs/envs.md says how to regenerate them."""
    import inspect

    import gymnasium as gym

    import gear_env  # noqa: F401 - registers the ids

    sections = ["Description", "Action Space", "Observation Space", "Rewards", "Starting State", "Episode End",
                "Arguments", "Version History"]
    for env_id in ("GearDiagnosis-v0", "GearActiveDiagnosis-v0"):
        env = gym.make(f"gear_env:{env_id}", observation="spectrum")
        doc = inspect.cleandoc(type(env.unwrapped).__doc__)
        env.close()
        page = (ROOT / "docs" / "envs" / f"{env_id}.md").read_text()
        assert page == f"# {env_id}\n\n{doc}\n", f"docs/envs/{env_id}.md differs from the docstring: regenerate it"
        assert [line[3:] for line in page.splitlines() if line.startswith("## ")] == sections
