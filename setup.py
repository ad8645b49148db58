"""Builds the compiled arithmetic coder (mp4fba/fba/_sac.pyx) and row writer
(mp4fba/_lines.pyx); everything else is in pyproject.toml.

The extensions are optional: without Cython or a C compiler the package installs anyway and
mp4fba.fba.arith runs its pure-Python coder, which writes the same bits (and the .fap/.bap
writers their Python loop, which writes the same text).
"""

from setuptools import Extension, setup

try:
    from Cython.Build import cythonize
except ImportError:  # building without the build requirements (no isolation): no extension
    extensions = []
else:
    extensions = cythonize(
        [
            Extension("mp4fba.fba._sac", ["mp4fba/fba/_sac.pyx"], optional=True),
            Extension("mp4fba._lines", ["mp4fba/_lines.pyx"], optional=True),
        ],
        compiler_directives={"language_level": "3"},
    )

setup(ext_modules=extensions)
