/* SetupReset, as 20-sim exports: fmi2SetupExperiment puts every parameter back to its
 * start value (20-sim's generated code initialises its parameters there), so a master
 * that sets parameters before it loses them without a word. y = k t. */
#define MODEL_SETUP_EXPERIMENT
#include "variables.h"
#include "fmi2_cs.h"

static void model_reset(Instance *m) { (void)m; }

static void model_setup_experiment(Instance *m, double t0, int has_stop, double stop)
{
    (void)t0; (void)has_stop; (void)stop;
    m->r[V_k] = START[V_k];
    m->i[V_n] = START_INTEGERS[V_n];
    m->b[V_on] = START_BOOLEANS[V_on];
    strcpy(m->s[V_label], START_STRINGS[V_label]);
}

static void model_outputs(Instance *m) { m->r[V_y] = m->r[V_k] * m->time; }

static fmi2Status model_step(Instance *m, double t, double h)
{
    m->time = t + h;
    return fmi2OK;
}
