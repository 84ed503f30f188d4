"""The benchmarks' measured results, installed as the package data ``shearcell.measured`` (read by ``shearcell.analysis.measured``)."""
