# Example re-analysis config (workflow/reanalyse.smk): each dump set is analysed by
# 'shearcell analyse' with the options given here. Paths are relative to the working directory.
results: results/reanalysis
dumpsets:
  demo-I0.1:
    grains: results/runs/demo-I0.1/grains.bin
    contacts: results/runs/demo-I0.1/contacts.txt
    # shear_rate: 0.1          # else measured from the tilt with the timestep of a log.lammps beside the dumps
    # columns: "ftx=c_pc[5],fty=c_pc[6]"
    # from_strain: 1.0
    # skip_bad_frames: true
target_error: {mu: 0.02}
