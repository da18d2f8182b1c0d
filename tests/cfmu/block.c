/* Block: y = a u + b (feedthrough), x = integral of u (exact for u held over a step),
 * ramp = slope t, n_steps = the steps taken. */
#include "variables.h"
#include "fmi2_cs.h"

static void model_reset(Instance *m) { (void)m; }

static void model_outputs(Instance *m)
{
    m->r[V_y] = m->r[V_a] * m->r[V_u] + m->r[V_b];
    m->r[V_ramp] = m->r[V_slope] * m->time;
}

static fmi2Status model_step(Instance *m, double t, double h)
{
    m->r[V_x] += m->r[V_u] * h;
    m->i[V_n_steps] += 1;
    m->time = t + h; /* before model_outputs: ramp at the end of the step */
    return fmi2OK;
}
