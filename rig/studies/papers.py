"""The papers' published figures (``papers.yaml``), for the tools that compare against them.

Found, in order: ``../shared/reference/papers.yaml`` next to the repository (the team's
reference copy), then the copy packaged with ``rig`` (``rig/data/papers.yaml``), which CI
and installed copies use. Units as printed in the papers.
"""

from __future__ import annotations

from pathlib import Path

from rig.base.errors import ConfigError
from rig.base.robots import read_yaml

PACKAGED = Path(__file__).resolve().parents[1] / "data" / "papers.yaml"


def papers_path() -> Path:
    """Where the figures are read from (the shared reference first, else the packaged copy)."""
    shared = Path(__file__).resolve().parents[3] / "shared" / "reference" / "papers.yaml"
    return shared if shared.is_file() else PACKAGED


def load_papers(path=None) -> dict:
    """``papers.yaml`` as a dict; a missing or malformed file is a one-line ConfigError."""
    path = Path(path) if path is not None else papers_path()
    data = read_yaml(path)
    for key in ("terneus_hyperbolic_family", "sanchez_2dof_simulator"):
        if not isinstance(data, dict) or key not in data:
            raise ConfigError(path, key, "missing")
    return data


def terneus_target(papers: dict, target_deg) -> dict:
    """The entry of paper 003's ``targets`` whose ``q_d_deg`` equals ``target_deg`` (or KeyError)."""
    for entry in papers["terneus_hyperbolic_family"]["targets"]:
        if [float(v) for v in entry["q_d_deg"]] == [float(v) for v in target_deg]:
            return entry
    raise KeyError(f"paper 003 has no target {list(target_deg)}")
