/* Clamp: an FMU that keeps its parameters in the range it declares by clamping them,
 * silently, on leaving initialization (gain <= 10, count <= 5): a master that sets more
 * gets fmi2OK and another value. y = gain count u. */
#define MODEL_EXIT_INITIALIZATION
#include "variables.h"
#include "fmi2_cs.h"

static void model_reset(Instance *m) { (void)m; }

static fmi2Status model_exit_initialization(Instance *m)
{
    if (m->r[V_gain] > 10.0)
        m->r[V_gain] = 10.0;
    if (m->i[V_count] > 5)
        m->i[V_count] = 5;
    return fmi2OK;
}

static void model_outputs(Instance *m)
{
    m->r[V_y] = m->r[V_gain] * m->i[V_count] * m->r[V_u];
}

static fmi2Status model_step(Instance *m, double t, double h)
{
    (void)m; (void)t; (void)h;
    return fmi2OK;
}
