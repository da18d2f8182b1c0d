/* Terminator: a model that ends the run, as FMI 2.0 (section 4.2.3) lets a slave do.
 * x = t. The step that would pass t_end is made only up to t_end (the last successful
 * time) and returns fmi2Discard; fmi2GetBooleanStatus(fmi2Terminated) then says true,
 * or, with the parameter terminated = false, false (a discard that is an error). */
#include "variables.h"
#include "fmi2_cs.h"

static void model_reset(Instance *m) { (void)m; }

static void model_outputs(Instance *m) { m->r[V_x] = m->time; }

static fmi2Status model_step(Instance *m, double t, double h)
{
    double end = m->r[V_t_end];
    if (t + h > end + 1e-12 * (1.0 + end)) {
        m->time = t > end ? t : end;
        model_outputs(m);
        m->terminated = m->b[V_terminated];
        LOG(m, fmi2Discard, "logStatusDiscard", "model ends at t = %g s", end);
        return fmi2Discard;
    }
    m->time = t + h;
    return fmi2OK;
}
