# Conda environment for `snakemake --use-conda`; keep in step with pyproject.toml
# (tests/test_packaging.py checks that every pin here matches).
name: shearcell
channels:
  - conda-forge
dependencies:
  - python=3.11
  - pip
  - cxx-compiler        # builds the project's LAMMPS plugin (fix pyy/barostat, shearcell/plugin.py)
  - pip:
      - lammps[mpi]==2025.7.22.4.0
      - snakemake==9.27.1
      - numpy==2.4.6
      - pyarrow==26.0.1
      - Jinja2==3.1.6
      - jsonschema==4.26.0
      - PyYAML==6.0.4
      - scipy==1.17.1
      - tqdm==4.70.1
      - matplotlib==3.11.2
      - zstandard==0.25.0
      - pandas==3.1.2
      - MDAnalysis==2.11.0
      - h5py==3.16.0
      - -e ..
