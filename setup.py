"""Build the optional C accelerator for text dumps; everything else is in pyproject.toml."""
from setuptools import Extension, setup

setup(ext_modules=[Extension("shearcell.analysis._fastparse", ["analysis/_fastparse.c"],
                             extra_compile_args=["-O3"], optional=True)])
