"""Build-time mapping of the repository's ``schemas/`` and ``pipelines/`` into the package.

Both folders stay at the repository root (their one source of truth); the wheel carries them as
``fdtools/schemas`` and ``fdtools/pipelines``, read through :mod:`importlib.resources`
(see ``fdtools/_resources.py``). Everything else is configured in pyproject.toml.
"""

from setuptools import find_packages, setup

BUNDLED = {"fdtools.schemas": "schemas", "fdtools.pipelines": "pipelines"}

setup(
    packages=find_packages(include=["fdtools", "fdtools.*"]) + list(BUNDLED),
    package_dir=BUNDLED,
    package_data={"fdtools": ["py.typed", "view/static/*", "view/static/vendor/*", "retarget/maps/*.yaml", "demo/demo_rig.txt", "synth/biwi_demo_face.npz", "models/*/*"], "fdtools.schemas": ["*.schema.json"], "fdtools.pipelines": ["*.yaml"]},
)
