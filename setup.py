"""setuptools entry for colcon's ament_python build; the package metadata is in pyproject.toml.

colcon runs ``setup.py`` itself (``egg_info build install``, or ``develop`` with
``--symlink-install``). This file adds what an ament_python package installs
besides the code: the ament index marker, the manifest and the parameter files.
Where the scripts go (``lib/edt_ros/`` for colcon, ``bin/`` for pip) is set in
setup.cfg. pip (PEP 517) runs this file too: ``pip install .`` then also puts the
data files in the environment's ``share/`` (``pip install -e .`` does not).
"""

import os
from glob import glob

from setuptools import setup
from setuptools.dist import Distribution

PACKAGE = "edt_ros"
# `colcon build --symlink-install` runs `setup.py develop` from its build directory,
# where it links setup.py, setup.cfg, the packages and the data files but not
# pyproject.toml: point setuptools at the source tree then (`src_root`).
SOURCE = os.path.dirname(os.path.realpath(__file__))
LOCATION = {} if os.path.exists("pyproject.toml") else {"src_root": SOURCE}


class _Distribution(Distribution):
    """Keep ``python_requires`` a plain string.

    colcon-python-setup-py (0.2.9) reads the configured distribution back with
    ``ast.literal_eval(repr(...))``; pyproject's ``requires-python`` arrives as a
    packaging ``SpecifierSet``, whose repr is not a literal, and colcon then
    fails to identify the package. A string is what setup.py projects pass anyway.
    """

    def parse_config_files(self, *args, **kwargs):
        super().parse_config_files(*args, **kwargs)
        for holder in (self, self.metadata):
            if getattr(holder, "python_requires", None) is not None:
                holder.python_requires = str(holder.python_requires)


setup(
    distclass=_Distribution,
    **LOCATION,
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", sorted(glob("config/*.yaml"))),
    ],
)
