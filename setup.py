"""Build of the compiled kernels; everything else is configured in pyproject.toml.

The hot loops of the onboard step, the cloud server and the metrics are Cython
(docs/architecture.md, "Compiled kernels"): compiled once at install time, so a
vehicle process imports them in a millisecond instead of compiling anything.
"""

from Cython.Build import cythonize
from setuptools import Extension, setup

KERNELS = [
    "vehicles/_kernels.pyx",
    "vehicles/_horizon.pyx",
    "vehicles/_aco.pyx",
    "scenarios/_grid.pyx",
    "gcs/cs/_priority.pyx",
]

setup(
    ext_modules=cythonize(
        [
            Extension(
                path[: -len(".pyx")].replace("/", "."),
                [path],
                # no fused multiply-add: the kernels compute the same bits as numpy; no errno
                # from sqrt and the like (nothing reads it), so that their loops vectorise
                extra_compile_args=["-O3", "-ffp-contract=off", "-fno-math-errno"],
            )
            for path in KERNELS
        ],
        compiler_directives={"language_level": 3},
    )
)
