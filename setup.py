"""Build hook: ship `models/` and `examples/` inside the wheel as `analysis/_data/`.

Everything else is declared in pyproject.toml. A non-editable build (`pip install .`, `python -m
build`) copies the two folders into the built package, so an installed fleetcert finds its plant
model sources and its example missions without a checkout (`analysis.resources`). An editable
install reads them from the checkout instead, and nothing is copied.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = Path(__file__).resolve().parent
SHIPPED = ("models", "examples")
IGNORED = shutil.ignore_patterns("__pycache__", "*.py[co]", "*.o", "*.so", "*.fmu", ".build")


class BuildPyWithData(build_py):
    """`build_py` that also copies `models/` and `examples/` to `analysis/_data/`."""

    def run(self) -> None:
        super().run()
        if getattr(self, "editable_mode", False):
            return
        for name in SHIPPED:
            source = HERE / name
            if not source.is_dir():
                raise FileNotFoundError(f"{source}: missing; the wheel must ship {name}/")
            target = Path(self.build_lib) / "analysis" / "_data" / name
            shutil.rmtree(target, ignore_errors=True)
            shutil.copytree(source, target, ignore=IGNORED)


setup(cmdclass={"build_py": BuildPyWithData})
