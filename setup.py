"""The one thing pyproject.toml cannot say: the packages that its package-dir maps from a folder
of another name are packages too.

`[tool.setuptools.packages.find]` finds every package under dlreward/ by searching folders, so a
new subpackage ships without a list to keep. A search of folders cannot find grammars/ as
`dlreward.grammars` or models/ as `dlreward.models` (their folders sit beside dlreward/, under
other names), and pyproject.toml takes either a list of packages or a search, not both. So every
name that `[tool.setuptools.package-dir]` maps is added here to what the search found, after
setuptools has read pyproject.toml: the mapping stays the one place that names them, for the
wheel, the sdist and an editable install alike (tests/test_wheel.py checks the wheel).
"""

from setuptools import setup
from setuptools.dist import Distribution


class MappedPackagesToo(Distribution):
    def parse_config_files(self, *args, **kwargs):
        super().parse_config_files(*args, **kwargs)
        found = list(self.packages or ())
        mapped = sorted(name for name in (self.package_dir or {}) if name and name not in found)
        self.packages = found + mapped


setup(distclass=MappedPackagesToo)
