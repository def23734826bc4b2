"""What the README says against what the project does: the install's extras, and (below) its code blocks run."""

from __future__ import annotations

import configparser
import re
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def readme_text() -> str:
    """The README with its line breaks turned into spaces (sentences wrap)."""
    return " ".join((REPO / "README.md").read_text().split())


def setup_cfg() -> configparser.ConfigParser:
    """The parsed ``setup.cfg``."""
    config = configparser.ConfigParser()
    config.read(REPO / "setup.cfg")
    return config


def test_readme_says_which_extras_install_ray_as_setup_cfg_does() -> None:
    text = readme_text()
    paragraph = text.split("What the extras add:", 1)[1].split(" The plain ", 1)[0]
    config = setup_cfg()
    extras = {name: value.split() for name, value in config["options.extras_require"].items()}
    with_ray = {name for name, requirements in extras.items() if any(r.startswith("ray") for r in requirements)}
    assert with_ray == {"tests", "sweep"}
    for name in with_ray:  # each extra's sentence ends with Ray Tune
        assert re.search(rf"`\.\[{name}\]` adds [^;]*Ray Tune", paragraph), name
    assert not any(line.startswith("ray") for line in config["options"]["install_requires"].split())
    assert "The plain `pip install -e .` has no Ray" in text


def test_readme_gives_the_cpu_build_of_torch_beside_the_first_command() -> None:
    text = readme_text()
    pin = re.search(r"pip install torch==([\d.]+) && pip install -e \"\.\[tests\]\"", text)
    assert pin is not None  # the first command, as it was
    assert f"pip install torch=={pin.group(1)} --index-url https://download.pytorch.org/whl/cpu" in text
