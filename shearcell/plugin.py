"""The project's LAMMPS plugin: ``fix pyy/barostat`` (decks/lammps/plugins/fix_pyy_barostat.cpp).

``loading.control: barostat`` holds P_yy with fix nph's barostat equation (``mtk no pchain 0``)
acting every N steps
(N chosen in :mod:`shearcell.deck`), which LAMMPS itself cannot do (fix nph acts every step and
the one fix deform of a Lees-Edwards run must move the tilt every step). The fix is a LAMMPS
plugin (PLUGIN package, in the lammps wheel), built here with the C++ compiler against the headers
the wheel installs (``lammps/include/lammps``) and MPICH's ``mpi.h``:

- :func:`build` compiles it once into a cache (``<prefix>/share/shearcell/plugins``), keyed by the
  sha256 of the source, the headers' folder, the LAMMPS binary and the compiler; written under a
  temporary name and renamed, so concurrent runs never load a half-written library;
- :func:`install` copies it into a run folder as ``shearcell_pyy.so``, the name the deck loads
  (``plugin load ./shearcell_pyy.so``): the folder holds the library it ran with (a resumed run
  keeps the one it started with), and meta.json its hash like every other file.

A LAMMPS built by hand: set ``SHEARCELL_LAMMPS_INCLUDE`` to its installed header folder(s) (``:``
separated; ``cmake -D LAMMPS_INSTALL_HEADERS`` / ``make install``) and ``CXX`` to its compiler.
Without a compiler, ``loading.control: nph`` is LAMMPS's own barostat (every step).
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

from .engine import EngineError, engine_binary

SOURCE = Path(__file__).resolve().parent.parent / "decks" / "lammps" / "plugins" / "fix_pyy_barostat.cpp"
#: the name of the library inside a run folder, as the deck loads it
RUN_NAME = "shearcell_pyy.so"


class PluginError(EngineError):
    """The plugin cannot be built."""


def _source() -> Path:
    if SOURCE.is_file():
        return SOURCE
    from importlib import resources                  # installed (not editable) package
    return Path(str(resources.files("shearcell.decks") / "lammps" / "plugins" / SOURCE.name))


def include_dirs() -> list[Path]:
    """The LAMMPS and MPI header folders to compile against."""
    given = os.environ.get("SHEARCELL_LAMMPS_INCLUDE")
    if given:
        return [Path(p) for p in given.split(os.pathsep) if p]
    import importlib.util
    dirs = []
    spec = importlib.util.find_spec("lammps")
    for folder in (spec.submodule_search_locations or []) if spec else []:
        inc = Path(folder) / "include" / "lammps"
        if (inc / "fix.h").is_file():
            dirs.append(inc)
    try:
        from importlib import metadata
        mpi_h = [f for f in metadata.files("mpich") or [] if str(f).endswith("include/mpi.h")]
        if mpi_h:
            dirs.append(Path(mpi_h[0].locate()).parent.resolve())
    except Exception:         # no MPICH distribution
        pass
    if not any((d / "fix.h").is_file() for d in dirs):
        raise PluginError("loading.control 'barostat' needs LAMMPS's headers to build its plugin: none in the "
                          "lammps package; set SHEARCELL_LAMMPS_INCLUDE to your LAMMPS's installed header "
                          "folder, or use loading.control: nph")
    return dirs


def compiler() -> str:
    cxx = os.environ.get("CXX") or shutil.which("g++") or shutil.which("c++")
    if not cxx or not shutil.which(cxx):
        raise PluginError("loading.control 'barostat' builds a LAMMPS plugin and needs a C++ compiler: none "
                          "found (install g++, or set CXX), or use loading.control: nph (LAMMPS's fix "
                          "nph/sphere every step, about 1.5x the cost)")
    return cxx


def lammps_version(lmp: str, env: dict) -> str:
    """'22 Jul 2025' from ``lmp -h`` (the string LAMMPS checks a plugin's record against)."""
    import re
    try:
        out = subprocess.run([lmp, "-h"], env=env, capture_output=True, text=True, timeout=60).stdout
    except (OSError, subprocess.TimeoutExpired):
        return "unknown"
    m = re.search(r"Parallel Simulator - (\d+ \w+ \d{4})", out)
    return m.group(1) if m else "unknown"


def cache_dir() -> Path:
    return Path(os.environ.get("SHEARCELL_PLUGIN_CACHE", Path(sys.prefix) / "share" / "shearcell" / "plugins"))


def build() -> Path:
    """The compiled plugin for the LAMMPS that :func:`engine_binary` finds (built if needed)."""
    src = _source()
    text = src.read_bytes()
    cxx = compiler()
    incs = include_dirs()
    lmp, env = engine_binary()
    try:
        cxx_version = subprocess.run([cxx, "--version"], capture_output=True, text=True, timeout=60).stdout
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise PluginError(f"the C++ compiler {cxx} does not run: {exc}") from None
    st = Path(lmp).stat()
    key = hashlib.sha256(b"\0".join([text, str(incs).encode(), f"{lmp}:{st.st_size}:{st.st_mtime_ns}".encode(),
                                     cxx_version.encode()])).hexdigest()[:16]
    out = cache_dir() / f"fix_pyy_barostat-{key}.so"
    if out.is_file():
        return out
    out.parent.mkdir(parents=True, exist_ok=True)
    version = lammps_version(lmp, env)
    tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp")
    cmd = [cxx, "-O2", "-std=c++17", "-fPIC", "-shared", *[f"-I{d}" for d in incs],
           f'-DSHEARCELL_LAMMPS_VERSION="{version}"', str(src), "-o", str(tmp)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        tmp.unlink(missing_ok=True)
        tail = "\n".join(r.stderr.strip().splitlines()[-15:])
        raise PluginError(f"building the LAMMPS plugin {src.name} failed ({' '.join(cmd)}):\n{tail}")
    os.replace(tmp, out)
    return out


def install(folder: str | Path) -> Path:
    """Copy the built plugin into ``folder`` as :data:`RUN_NAME` (temporary name, then rename).

    A folder that has one keeps it: a resumed run goes on with the library that wrote its
    checkpoints (whose restart state it reads), even if the source has changed since.
    """
    dest = Path(folder) / RUN_NAME
    if dest.is_file():
        return dest
    lib = build()
    tmp = dest.with_name(f".{RUN_NAME}.tmp")
    shutil.copyfile(lib, tmp)
    os.replace(tmp, dest)
    return dest
