"""Package layout that pyproject.toml cannot express alone.

The shipped worlds and configs live at the top of the repository (docs/architecture.md, Layers). A regular
(non-editable) install copies them into the package as simnav/_share/worlds and simnav/_share/configs, where
simnav.resources finds them; a source checkout or an editable install reads them in place. Only simnav is
installed: the top-level agents/ folder holds user agents and examples, found by path (simnav.agents.loading).
"""

from setuptools import find_packages, setup

setup(
    packages=[*find_packages(include=["simnav", "simnav.*"]), "simnav._share.worlds",
              "simnav._share.configs"],
    package_dir={"simnav._share.worlds": "worlds", "simnav._share.configs": "configs"},
)
