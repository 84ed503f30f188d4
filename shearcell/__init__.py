"""shearcell: granular shear cells from a short scene to LAMMPS runs and their micromechanics."""
__version__ = "0.1.0"
