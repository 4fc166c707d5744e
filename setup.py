"""setuptools shim for colcon (ament_python); pip reads pyproject.toml too.

The metadata, packages and console scripts (``gough-dk``, ``dk_node``, ``dk_managed_node``,
``sim_legs``) come from ``pyproject.toml``. This file adds:

- the compiled kernel, ``gough_dk_ros.native._kernel`` (C99, ``gough_dk_ros/native/csrc``),
  built by pip and by colcon alike. Its flags are part of the proof: no
  fused multiply-add contraction and no value-changing optimisation
  (``csrc/rounding.h``), and no ``-march``, so one build runs on every CPU of
  the architecture. It is optional: without a C compiler the install still
  succeeds and the package runs its numpy reference (and says so);
- what a ROS install needs beside the Python package, for ``ros2 run``: the
  ament index marker (how ``ros2 run`` and ``ament_index_python`` find the
  package), ``package.xml`` and the parameter files, under
  ``share/gough_dk_ros``; ``setup.cfg`` puts the console scripts in
  ``lib/gough_dk_ros``.
"""

from glob import glob

from setuptools import Extension, setup
from setuptools.dist import Distribution

KERNEL_FLAGS = ["-std=c99", "-O2", "-ffp-contract=off", "-fno-fast-math", "-fno-unsafe-math-optimizations"]

PACKAGE = "gough_dk_ros"
CSRC = f"{PACKAGE}/native/csrc"  # the compiled path's one room: gough_dk_ros.native


class _Distribution(Distribution):
    """colcon reads the configured distribution back through
    ``ast.literal_eval(repr(...))``; setuptools turns pyproject's
    ``requires-python`` into a ``SpecifierSet``, whose repr is not a literal,
    so colcon fails to identify the package. Keep it as the equivalent string
    (what ``setup(python_requires=...)`` would hold)."""

    def parse_config_files(self, *args, **kwargs):
        super().parse_config_files(*args, **kwargs)
        if self.python_requires is not None:
            self.python_requires = str(self.python_requires)
        if getattr(self.metadata, "python_requires", None) is not None:
            self.metadata.python_requires = str(self.metadata.python_requires)


setup(
    distclass=_Distribution,
    ext_modules=[
        Extension(
            f"{PACKAGE}.native._kernel",
            sources=[f"{CSRC}/{name}.c" for name in ("module", "fastpath", "contractors", "hulls", "search", "regions", "calibrated")],
            depends=sorted(glob(f"{CSRC}/*.h")),
            extra_compile_args=KERNEL_FLAGS,
            optional=True,
        )
    ],
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", sorted(glob("config/*.yaml"))),
    ],
)
