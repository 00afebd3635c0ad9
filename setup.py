"""Build hook: ship the registry's robot files inside the package.

The repository's top-level ``robots/`` folder is where robot configs are edited. A wheel (or any
non-editable install) gets a copy of it as ``manipplan/_robots/``, which
:mod:`manipplan.registry` prefers when present; an editable install reads ``robots/`` directly.
Everything else about the build is in ``pyproject.toml``.
"""

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

ROBOTS = Path(__file__).resolve().parent / "robots"


class BuildPyWithRobots(build_py):
    def run(self):
        super().run()
        if getattr(self, "editable_mode", False):
            return  # editable: manipplan/registry.py finds the repository's robots/ itself
        if not ROBOTS.is_dir():
            raise RuntimeError(f"robots/ not found beside setup.py ({ROBOTS}); the wheel would have no robots")
        dst = Path(self.build_lib) / "manipplan" / "_robots"
        if dst.exists():
            shutil.rmtree(dst)
        shutil.copytree(ROBOTS, dst, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))


setup(cmdclass={"build_py": BuildPyWithRobots})
