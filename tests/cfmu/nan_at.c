/* NanAt: y = t until t_bad, then not a number (kind 0: NaN, 1: +inf, 2: -inf), as a
 * model does that divides by zero or takes the log of a negative number; z = 1. */
#include <math.h>
#include "variables.h"
#include "fmi2_cs.h"

static void model_reset(Instance *m) { (void)m; }

static void model_outputs(Instance *m)
{
    static const double bad[3] = {NAN, INFINITY, -INFINITY};
    int kind = m->i[V_kind];
    m->r[V_y] = m->time < m->r[V_t_bad] - 1e-12 ? m->time : bad[kind >= 0 && kind < 3 ? kind : 0];
    m->r[V_z] = 1.0;
}

static fmi2Status model_step(Instance *m, double t, double h)
{
    m->time = t + h;
    return fmi2OK;
}
