"""Build the optional C kernels (dump parsing, pair binning); everything else is in pyproject.toml."""
from setuptools import Extension, setup

setup(ext_modules=[Extension("shearcell.analysis._native", ["analysis/_native.c"],
                             extra_compile_args=["-O3", "-pthread"],
                             extra_link_args=["-pthread"], optional=True)])
