/* Labeller: String and Enumeration variables of every causality.
 * count = steps taken; mode (Enumeration Mode: off 1, low 2, high 3) = 1 + count % 3;
 * text = prefix followed by count ("n=3"); echo = u_text; length = strlen(u_text);
 * y = u_int + 10 u_mode (Integer and Enumeration inputs seen as a number). */
#include <stdio.h>
#include "variables.h"
#include "fmi2_cs.h"

static void model_reset(Instance *m) { (void)m; }

static void model_outputs(Instance *m)
{
    m->i[V_mode] = 1 + m->i[V_count] % 3;
    /* the prefix cut to 200 bytes: room for the count */
    snprintf(m->s[V_text], STRING_CAPACITY, "%.200s%d", m->s[V_prefix], (int)m->i[V_count]);
    strcpy(m->s[V_echo], m->s[V_u_text]);
    m->i[V_length] = (fmi2Integer)strlen(m->s[V_u_text]);
    m->r[V_y] = m->i[V_u_int] + 10.0 * m->i[V_u_mode];
}

static fmi2Status model_step(Instance *m, double t, double h)
{
    m->i[V_count] += 1;
    m->time = t + h;
    return fmi2OK;
}
