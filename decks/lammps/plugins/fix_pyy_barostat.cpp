/* fix pyy/barostat: the barostat of 'fix nph/sphere y ... mtk no pchain 0', acting every N steps.

   fix ID group pyy/barostat N P Pdamp Ptemp

   N      act every N steps (a multiple-time-step barostat: the box variable is integrated with the
          outer step N dt, the grains with dt)
   P      target P_yy (pressure units)
   Pdamp  barostat period (time units), as in fix nph
   Ptemp  temperature that sets the barostat mass, as fix nph's 'ptemp'

   Every N steps, at the end of the step (forces, velocities and box of that step, as fix nh reads
   its pressure in final_integrate):
     P_yy  = the pressure tensor's yy component (kinetic + virial), from its own compute pressure
             whose virial LAMMPS tallies on these steps only;
     W     = (N_atoms + 1) k_B Ptemp Pdamp^2                  (fix nph's barostat mass)
     eps'  += N dt (P_yy - P) V / W                          (eps' = d ln L_y / dt, 1/time)
   and on the next step, after the positions are updated and before neighbour lists and forces
   (post_integrate, as fix nh remaps in initial_integrate), with s = exp(eps' N dt):
     L_y -> s L_y about the box centre, y_i -> y_c + s (y_i - y_c), v_y,i -> v_y,i / s
   (affine dilation; the peculiar v_y scaled as fix nh does with mtk no). So the positions, the
   box and the forces of every step belong together: a dump or the virial at any step sees one
   configuration. x, z, the tilt factors and the other velocity components are untouched, so a
   fix deform that drives xy (Lees-Edwards, remap v) runs beside it. eps' and a dilation still
   pending are written to restart files and read back: a resumed run continues exactly.
   Global scalar: eps'.

   Stability: the box oscillates with the packing's elastic stiffness B, at Omega^2 ~ V B / W
   (much faster than 2 pi / Pdamp for stiff grains); the outer step needs Omega N dt < 2, and
   shearcell chooses N from an upper bound of B (shearcell/deck.py).

   Built by shearcell (shearcell/plugin.py) against the headers of the LAMMPS it runs and loaded
   with 'plugin load'. Part of shearcell. */

#include "atom.h"
#include "comm.h"
#include "compute.h"
#include "domain.h"
#include "error.h"
#include "fix.h"
#include "force.h"
#include "modify.h"
#include "update.h"

#include <cmath>
#include <string>

#if __has_include("lammpsplugin.h")
#include "lammpsplugin.h"
#else
// the plugin record of LAMMPS's src/PLUGIN/lammpsplugin.h (not among the installed headers)
extern "C" {
typedef void *(lammpsplugin_factory1)(void *);
typedef void *(lammpsplugin_factory2)(void *, int, char **);
typedef struct {
  const char *version;
  const char *style;
  const char *name;
  const char *info;
  const char *author;
  union {
    lammpsplugin_factory1 *v1;
    lammpsplugin_factory2 *v2;
  } creator;
  void *handle;
} lammpsplugin_t;
typedef void (*lammpsplugin_regfunc)(lammpsplugin_t *, void *);
}
#endif

#ifndef SHEARCELL_LAMMPS_VERSION
#define SHEARCELL_LAMMPS_VERSION "unknown"
#endif

namespace LAMMPS_NS {

class FixPyyBarostat : public Fix {
 public:
  FixPyyBarostat(LAMMPS *lmp, int narg, char **arg) : Fix(lmp, narg, arg)
  {
    if (narg != 7) error->all(FLERR, "fix pyy/barostat: expected 'fix ID group pyy/barostat N P Pdamp Ptemp'");
    nevery = utils::inumeric(FLERR, arg[3], false, lmp);
    p_target = utils::numeric(FLERR, arg[4], false, lmp);
    pdamp = utils::numeric(FLERR, arg[5], false, lmp);
    ptemp = utils::numeric(FLERR, arg[6], false, lmp);
    if (nevery <= 0) error->all(FLERR, "fix pyy/barostat: N must be a positive integer");
    if (pdamp <= 0.0 || ptemp <= 0.0) error->all(FLERR, "fix pyy/barostat: Pdamp and Ptemp must be > 0");
    if (!domain->yperiodic) error->all(FLERR, "fix pyy/barostat: the box must be periodic in y");
    box_change |= BOX_CHANGE_Y;
    no_change_box = 1;
    restart_global = 1;
    scalar_flag = 1;
    global_freq = 1;
    extscalar = 0;
    id_temp = std::string(id) + "_temp";
    id_press = std::string(id) + "_press";
    modify->add_compute(id_temp + " all temp");
    modify->add_compute(id_press + " all pressure " + id_temp);
  }

  ~FixPyyBarostat() override
  {
    if (modify) {
      modify->delete_compute(id_press);
      modify->delete_compute(id_temp);
    }
  }

  int setmask() override { return FixConst::POST_INTEGRATE | FixConst::END_OF_STEP; }

  void init() override
  {
    pressure = modify->get_compute_by_id(id_press);
    if (!pressure) error->all(FLERR, "fix pyy/barostat: compute {} is gone", id_press);
  }

  // the virial is tallied only on the steps this fix reads it
  void setup(int) override { pressure->addstep((update->ntimestep / nevery + 1) * nevery); }

  void end_of_step() override
  {
    modify->clearstep_compute();
    pressure->compute_vector();
    const double p_yy = pressure->vector[1];
    double volume = domain->xprd * domain->yprd;
    if (domain->dimension == 3) volume *= domain->zprd;
    const double W = (atom->natoms + 1) * force->boltz * ptemp * pdamp * pdamp;
    eps_dot += nevery * update->dt * (p_yy - p_target) * volume / (W * force->nktv2p);
    pending = 1;
    modify->addstep_compute(update->ntimestep + nevery);
    pressure->addstep(update->ntimestep + nevery);
  }

  void post_integrate() override
  {
    if (!pending) return;
    pending = 0;
    const double s = std::exp(eps_dot * nevery * update->dt);
    const double yc = 0.5 * (domain->boxlo[1] + domain->boxhi[1]);
    double **x = atom->x;
    double **v = atom->v;
    const int *mask = atom->mask;
    const int nlocal = atom->nlocal;
    for (int i = 0; i < nlocal; i++)
      if (mask[i] & groupbit) {
        x[i][1] = yc + (x[i][1] - yc) * s;
        v[i][1] /= s;
      }
    const double half = 0.5 * s * domain->yprd;
    domain->boxlo[1] = yc - half;
    domain->boxhi[1] = yc + half;
    domain->set_global_box();
    domain->set_local_box();
  }

  double compute_scalar() override { return eps_dot; }

  void write_restart(FILE *fp) override
  {
    if (comm->me == 0) {
      double state[2] = {eps_dot, static_cast<double>(pending)};
      int size = sizeof(state);
      fwrite(&size, sizeof(int), 1, fp);
      fwrite(state, sizeof(double), 2, fp);
    }
  }

  void restart(char *buf) override
  {
    auto *state = reinterpret_cast<double *>(buf);
    eps_dot = state[0];
    pending = state[1] != 0.0;
  }

 private:
  double p_target, pdamp, ptemp;
  double eps_dot = 0.0;
  int pending = 0;    // a dilation to apply at the next post_integrate
  std::string id_temp, id_press;
  Compute *pressure = nullptr;
};

}    // namespace LAMMPS_NS

using namespace LAMMPS_NS;

static Fix *pyy_barostat_creator(LAMMPS *lmp, int argc, char **argv)
{
  return new FixPyyBarostat(lmp, argc, argv);
}

extern "C" void lammpsplugin_init(void *lmp, void *handle, void *regfunc)
{
  lammpsplugin_t plugin;
  auto register_plugin = (lammpsplugin_regfunc) regfunc;
  plugin.version = SHEARCELL_LAMMPS_VERSION;
  plugin.style = "fix";
  plugin.name = "pyy/barostat";
  plugin.info = "shearcell: fix nph y barostat acting every N steps";
  plugin.author = "shearcell";
  plugin.creator.v2 = (lammpsplugin_factory2 *) &pyy_barostat_creator;
  plugin.handle = handle;
  (*register_plugin)(&plugin, lmp);
}
