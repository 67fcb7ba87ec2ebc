/* spring_net: a structure solver in C for the FSI co-simulation, on the C ABI of the
 * participant SDK (fsi_participant.h). The contract it follows is docs/structure-solver.md.
 *
 * The model is the one of the Rust template protocol/examples/spring_film.rs: every mesh edge
 * a tension-only linear spring, every node a lumped mass.
 *   - masses m_i = sum over the triangles around i of rho t A / 3;
 *   - spring on edge e of rest length L: k = E t (sum of the areas of its triangles) / L^2,
 *     pre-force f0 = (2/3) N (sum of areas) / L for the isotropic pre-tension N;
 *   - tension T = max(k (l - L) + f0, 0): a film carries no compression, it wrinkles. This net
 *     is tension-only, so it refuses a setup with wrinkling = false;
 *   - a constant follower pressure p (FSI_LOAD_CONSTANT): -p a_T / 3 on each node of triangle
 *     T, a_T the area vector (toward the gas); the control-volume load is refused;
 *   - mass-proportional damping, force -alpha m v; fixed nodes never move.
 * Each coupling step: the coupler's forces as one impulse, v += F dt / m, then velocity-Verlet
 * sub-steps of the film's own forces, as many as the Gershgorin bound of the stable step asks
 * (re-evaluated every step). Energy book-keeping as the contract states it: external_work +=
 * J.v + |J|^2/(2m) per node (J = F dt, v before the impulse), pressure_work by the
 * trapezoidal rule, damping_loss += h alpha m |v|^2 per sub-step.
 *
 * Options (scene [structure] options = ["key=value"]): safety (0, 1], default 0.25;
 * substeps >= 1, default 1; max_substeps >= 1, default 100000. Unknown keys are refused.
 *
 * Build and run (docs/structure-solver.md, "Install and run"):
 *   cargo build --release -p fsi-participant-capi
 *   cc -O2 -std=c99 -Iprotocol/capi/include protocol/capi/examples/spring_net.c \
 *      target/release/libfsi_participant.a -lpthread -ldl -lm -lrt -o spring_net
 *   target/release/coupler run --structure ./spring_net
 */
#include "fsi_participant.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct { uint32_t a, b; double rest, k, f0; } Spring;

/* The part of the state a checkpoint carries (everything else follows from the setup). */
typedef struct {
    uint64_t step;
    double time, external_work, pressure_work, damping_loss;
    double external_force[3];
} Scalars;

typedef struct {
    size_t n, nt, ns;
    double *x0, *x, *v, *mass, *inv_mass, *f_int, *f_p, *dx, *row, *f_ext;
    uint32_t *tri;
    Spring *springs;
    double pressure, damping, safety, strain_energy, stable_dt;
    unsigned min_substeps, max_substeps, last_substeps;
    Scalars s;
} Net;

static void vsub(const double *a, const double *b, double *out) {
    for (int k = 0; k < 3; k++) out[k] = a[k] - b[k];
}
static double dot(const double *a, const double *b) {
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}
/* Half the cross product (x2 - x1) x (x3 - x1): the area vector of a triangle. */
static void area_vector(const double *x, const uint32_t *t, double *out) {
    double u[3], w[3];
    vsub(&x[3 * t[1]], &x[3 * t[0]], u);
    vsub(&x[3 * t[2]], &x[3 * t[0]], w);
    out[0] = 0.5 * (u[1] * w[2] - u[2] * w[1]);
    out[1] = 0.5 * (u[2] * w[0] - u[0] * w[2]);
    out[2] = 0.5 * (u[0] * w[1] - u[1] * w[0]);
}

/* Writes the message (a format with one %g for value) and returns code. */
static int fail(FsiError *e, int code, const char *fmt, double value) {
    snprintf(e->message, sizeof e->message, fmt, value);
    return code;
}

static int refuse(FsiError *e, const char *message) {
    snprintf(e->message, sizeof e->message, "%s", message);
    return FSI_ERROR_SETUP;
}

/* Spring tensions, film and pressure forces, strain energy, stable step at the positions x. */
static void evaluate(Net *net) {
    memset(net->f_int, 0, 3 * net->n * sizeof(double));
    memset(net->f_p, 0, 3 * net->n * sizeof(double));
    memset(net->row, 0, net->n * sizeof(double));
    double energy = 0.0;
    for (size_t e = 0; e < net->ns; e++) {
        const Spring *s = &net->springs[e];
        double d[3];
        vsub(&net->x[3 * s->b], &net->x[3 * s->a], d);
        double l = sqrt(dot(d, d)), delta = l - s->rest, t = s->k * delta + s->f0;
        if (t < 0.0) {
            t = 0.0; /* slack: no force, energy at its minimum */
            energy -= s->f0 * s->f0 / (2.0 * s->k);
        } else {
            energy += 0.5 * s->k * delta * delta + s->f0 * delta;
        }
        double stiff = 2.0 * s->k;
        if (l > 0.0) {
            for (int k = 0; k < 3; k++) {
                net->f_int[3 * s->a + k] += t * d[k] / l;
                net->f_int[3 * s->b + k] -= t * d[k] / l;
            }
            stiff = 2.0 * (s->k + t / l);
        }
        net->row[s->a] += stiff;
        net->row[s->b] += stiff;
    }
    net->strain_energy = energy;
    if (net->pressure != 0.0) {
        for (size_t t = 0; t < net->nt; t++) {
            double a[3];
            area_vector(net->x, &net->tri[3 * t], a);
            for (int c = 0; c < 3; c++)
                for (int k = 0; k < 3; k++)
                    net->f_p[3 * net->tri[3 * t + c] + k] -= net->pressure * a[k] / 3.0;
        }
    }
    double omega2 = 0.0;
    for (size_t i = 0; i < net->n; i++)
        if (net->row[i] * net->inv_mass[i] > omega2) omega2 = net->row[i] * net->inv_mass[i];
    net->stable_dt = omega2 > 0.0 ? 2.0 / sqrt(omega2) : INFINITY;
}

static double substeps_for(const Net *net, double dt) {
    double n = ceil(dt / (net->safety * net->stable_dt));
    return n < net->min_substeps ? net->min_substeps : n;
}

/* One velocity-Verlet sub-step of size h with mass-proportional damping. */
static void substep(Net *net, double h) {
    double open = 1.0 - 0.5 * net->damping * h, close = 1.0 / (1.0 + 0.5 * net->damping * h);
    double w_p = 0.0, loss = 0.0;
    for (size_t i = 0; i < net->n; i++) {
        double im = net->inv_mass[i];
        if (im == 0.0) continue;
        double *v = &net->v[3 * i];
        for (int k = 0; k < 3; k++) {
            v[k] = open * v[k] + 0.5 * h * im * (net->f_int[3 * i + k] + net->f_p[3 * i + k]);
            net->dx[3 * i + k] = h * v[k];
            net->x[3 * i + k] += net->dx[3 * i + k];
        }
        w_p += 0.5 * dot(&net->f_p[3 * i], &net->dx[3 * i]);
        loss += net->damping * h * net->mass[i] * dot(v, v);
    }
    evaluate(net);
    for (size_t i = 0; i < net->n; i++) {
        double im = net->inv_mass[i];
        if (im == 0.0) continue;
        for (int k = 0; k < 3; k++)
            net->v[3 * i + k] = close * (net->v[3 * i + k] +
                                         0.5 * h * im * (net->f_int[3 * i + k] + net->f_p[3 * i + k]));
        w_p += 0.5 * dot(&net->f_p[3 * i], &net->dx[3 * i]);
    }
    net->s.pressure_work += w_p;
    net->s.damping_loss += loss;
}

static void diagnostics(const Net *net, FsiDiagnostics *d) {
    memset(d, 0, sizeof *d);
    for (size_t i = 0; i < net->n; i++) {
        const double *v = &net->v[3 * i];
        d->mass += net->mass[i];
        d->kinetic_energy += 0.5 * net->mass[i] * dot(v, v);
        for (int k = 0; k < 3; k++) d->momentum[k] += net->mass[i] * v[k];
    }
    d->strain_energy = net->strain_energy;
    d->external_work = net->s.external_work;
    d->pressure_work = net->s.pressure_work;
    d->damping_loss = net->s.damping_loss;
    memcpy(d->external_force, net->s.external_force, sizeof d->external_force);
    d->substeps = net->last_substeps;
}

static int parse_options(Net *net, const FsiStructureSetup *s, FsiError *e) {
    net->safety = 0.25;
    net->min_substeps = 1;
    net->max_substeps = 100000;
    for (size_t o = 0; o < s->option_count; o++) {
        const char *opt = s->options[o], *eq = strchr(opt, '=');
        char *end = NULL;
        double v = eq ? strtod(eq + 1, &end) : NAN;
        int ok = eq && end && *end == '\0' && isfinite(v);
        size_t key = eq ? (size_t)(eq - opt) : strlen(opt);
        if (key == 6 && strncmp(opt, "safety", 6) == 0 && ok && v > 0.0 && v <= 1.0) {
            net->safety = v;
        } else if (key == 8 && strncmp(opt, "substeps", 8) == 0 && ok && v >= 1.0 && v == floor(v)) {
            net->min_substeps = (unsigned)v;
        } else if (key == 12 && strncmp(opt, "max_substeps", 12) == 0 && ok && v >= 1.0 && v == floor(v)) {
            net->max_substeps = (unsigned)v;
        } else {
            snprintf(e->message, sizeof e->message,
                     "option '%s' not accepted; allowed: safety=(0, 1], substeps=integer >= 1, "
                     "max_substeps=integer >= 1", opt);
            return FSI_ERROR_SETUP;
        }
    }
    return FSI_OK;
}

/* An edge as a sorted node pair (lo << 32 | hi) with the area of one triangle on it. */
typedef struct { uint64_t key; double area; } EdgeSide;

static int cmp_edge(const void *p, const void *q) {
    const uint64_t a = ((const EdgeSide *)p)->key, b = ((const EdgeSide *)q)->key;
    return (a > b) - (a < b);
}

static int setup(void *user, const FsiStructureSetup *s, FsiSetupReply *reply, FsiPlan *plan,
                 FsiError *e) {
    Net *net = user;
    const FsiMaterial *m = &s->material;
    if (!(m->young > 0.0 && isfinite(m->young)))
        return fail(e, FSI_ERROR_SETUP, "material.young = %g out of range (0, inf) Pa", m->young);
    if (!(m->thickness > 0.0 && isfinite(m->thickness)))
        return fail(e, FSI_ERROR_SETUP, "material.thickness = %g out of range (0, inf) m", m->thickness);
    if (!(m->density > 0.0 && isfinite(m->density)))
        return fail(e, FSI_ERROR_SETUP, "material.density = %g out of range (0, inf) kg/m3", m->density);
    if (!(s->dt > 0.0 && isfinite(s->dt)))
        return fail(e, FSI_ERROR_SETUP, "dt = %g out of range (0, inf) s", s->dt);
    if (!(s->damping >= 0.0 && isfinite(s->damping)))
        return fail(e, FSI_ERROR_SETUP, "damping = %g out of range [0, inf) 1/s", s->damping);
    if (!(s->prestress >= 0.0 && isfinite(s->prestress)))
        return fail(e, FSI_ERROR_SETUP, "prestress = %g out of range [0, inf) N/m", s->prestress);
    if (!s->wrinkling)
        return refuse(e, "wrinkling = false is not supported: this spring net is tension-only "
                         "(it carries no compression)");
    if (s->pressure_load.kind == FSI_LOAD_CONTROL_VOLUME)
        return refuse(e, "pressure_load = ControlVolume is not supported by this solver; "
                         "supported: None, Constant");
    int rc = parse_options(net, s, e);
    if (rc != FSI_OK) return rc;
    size_t n = s->nodes, nt = s->triangles;
    net->n = n;
    net->nt = nt;
    net->x0 = malloc(3 * n * sizeof(double));
    net->x = malloc(3 * n * sizeof(double));
    net->v = calloc(3 * n, sizeof(double));
    net->f_int = calloc(3 * n, sizeof(double));
    net->f_p = calloc(3 * n, sizeof(double));
    net->f_ext = calloc(3 * n, sizeof(double));
    net->dx = calloc(3 * n, sizeof(double));
    net->mass = calloc(n, sizeof(double));
    net->inv_mass = calloc(n, sizeof(double));
    net->row = calloc(n, sizeof(double));
    net->tri = malloc(3 * nt * sizeof(uint32_t));
    EdgeSide *sides = malloc(3 * nt * sizeof(EdgeSide));
    net->springs = malloc(3 * nt * sizeof(Spring));
    if (!net->x0 || !net->x || !net->v || !net->f_int || !net->f_p || !net->f_ext || !net->dx ||
        !net->mass || !net->inv_mass || !net->row || !net->tri || !sides || !net->springs)
        return fail(e, FSI_ERROR_OTHER, "out of memory for %g nodes", (double)n);
    memcpy(net->x0, s->positions, 3 * n * sizeof(double));
    memcpy(net->x, s->positions, 3 * n * sizeof(double));
    memcpy(net->tri, s->triangle_nodes, 3 * nt * sizeof(uint32_t));
    /* Lumped masses, and every edge (as a sorted node pair) with its triangle's area. */
    size_t ne = 3 * nt;
    for (size_t t = 0; t < nt; t++) {
        double a[3];
        area_vector(net->x0, &net->tri[3 * t], a);
        double area = sqrt(dot(a, a));
        for (int c = 0; c < 3; c++) {
            uint32_t i = net->tri[3 * t + c], j = net->tri[3 * t + (c + 1) % 3];
            net->mass[i] += m->density * m->thickness * area / 3.0;
            uint64_t lo = i < j ? i : j, hi = i < j ? j : i;
            sides[3 * t + c].key = (lo << 32) | hi;
            sides[3 * t + c].area = area;
        }
    }
    /* One spring per distinct edge, with the area of the (one or two) triangles on it. */
    qsort(sides, ne, sizeof(EdgeSide), cmp_edge);
    net->ns = 0;
    for (size_t q = 0; q < ne;) {
        double area = 0.0;
        size_t r = q;
        for (; r < ne && sides[r].key == sides[q].key; r++) area += sides[r].area;
        Spring *sp = &net->springs[net->ns++];
        sp->a = (uint32_t)(sides[q].key >> 32);
        sp->b = (uint32_t)(sides[q].key & 0xffffffffu);
        q = r;
        double d[3];
        vsub(&net->x0[3 * sp->b], &net->x0[3 * sp->a], d);
        sp->rest = sqrt(dot(d, d));
        if (!(sp->rest > 0.0)) {
            free(sides);
            return fail(e, FSI_ERROR_SETUP, "mesh: an edge of node %g has zero length", (double)sp->a);
        }
        sp->k = m->young * m->thickness * area / (sp->rest * sp->rest);
        sp->f0 = 2.0 / 3.0 * s->prestress * area / sp->rest;
    }
    free(sides);
    for (size_t i = 0; i < n; i++) {
        if (!(net->mass[i] > 0.0))
            return fail(e, FSI_ERROR_SETUP, "mesh: node %g belongs to no triangle", (double)i);
        net->inv_mass[i] = 1.0 / net->mass[i];
    }
    for (size_t f = 0; f < s->fixed_count; f++) net->inv_mass[s->fixed[f]] = 0.0;
    net->pressure = s->pressure_load.kind == FSI_LOAD_CONSTANT ? s->pressure_load.pressure : 0.0;
    net->damping = s->damping;
    memset(&net->s, 0, sizeof net->s);
    evaluate(net);
    double sub = substeps_for(net, s->dt);
    net->last_substeps = 0;
    reply->stable_dt = net->stable_dt;
    reply->substeps = (uint32_t)sub;
    diagnostics(net, &reply->initial);
    char line[256];
    snprintf(line, sizeof line,
             "spring_net (C): %zu nodes, %zu triangles, %zu tension-only springs k = E t A/L^2", n,
             nt, net->ns);
    fsi_plan_add(plan, line);
    snprintf(line, sizeof line,
             "spring_net (C): stable dt %.4e s, coupling dt %.4e s: %.0f velocity-Verlet "
             "sub-step(s) (safety %g, re-checked every step)",
             net->stable_dt, s->dt, sub, net->safety);
    fsi_plan_add(plan, line);
    return FSI_OK;
}

static int advance(void *user, const FsiStepInput *in, FsiError *e) {
    Net *net = user;
    double sub = substeps_for(net, in->dt);
    if (sub > net->max_substeps) {
        snprintf(e->message, sizeof e->message,
                 "the net needs %.0f sub-steps (stable dt %.3e s), more than max_substeps = %u",
                 sub, net->stable_dt, net->max_substeps);
        return FSI_ERROR_UNSTABLE;
    }
    /* The coupler's forces: one impulse J = F dt at the start of the step. */
    memset(net->s.external_force, 0, sizeof net->s.external_force);
    for (size_t i = 0; i < net->n; i++) {
        const double *f = &in->forces[3 * i];
        for (int k = 0; k < 3; k++) net->s.external_force[k] += f[k];
        double im = net->inv_mass[i];
        if (im == 0.0) continue;
        double j[3] = {f[0] * in->dt, f[1] * in->dt, f[2] * in->dt};
        net->s.external_work += dot(j, &net->v[3 * i]) + 0.5 * im * dot(j, j);
        for (int k = 0; k < 3; k++) net->v[3 * i + k] += im * j[k];
    }
    unsigned count = (unsigned)sub;
    for (unsigned q = 0; q < count; q++) substep(net, in->dt / count);
    net->last_substeps = count;
    net->s.step = in->step + 1;
    net->s.time = (double)net->s.step * in->dt;
    for (size_t q = 0; q < 3 * net->n; q++)
        if (!isfinite(net->x[q]) || !isfinite(net->v[q]))
            return fail(e, FSI_ERROR_UNSTABLE, "non-finite position or velocity of node %g",
                        (double)(q / 3));
    return FSI_OK;
}

static void report(void *user, FsiReport *out) {
    Net *net = user;
    out->step = net->s.step;
    out->time = net->s.time;
    memcpy(out->positions, net->x, 3 * net->n * sizeof(double));
    memcpy(out->velocities, net->v, 3 * net->n * sizeof(double));
    diagnostics(net, &out->diagnostics);
}

/* The checkpoint: the scalars, then positions and velocities, as raw doubles (this program
 * reads only what it wrote itself). */
static int checkpoint(void *user, FsiBytes *out, FsiError *e) {
    (void)e;
    Net *net = user;
    fsi_bytes_append(out, (const uint8_t *)&net->s, sizeof net->s);
    fsi_bytes_append(out, (const uint8_t *)net->x, 3 * net->n * sizeof(double));
    fsi_bytes_append(out, (const uint8_t *)net->v, 3 * net->n * sizeof(double));
    return FSI_OK;
}

static int restore(void *user, const uint8_t *bytes, size_t len, FsiError *e) {
    Net *net = user;
    size_t want = sizeof net->s + 6 * net->n * sizeof(double);
    if (len != want) {
        snprintf(e->message, sizeof e->message,
                 "checkpoint of %zu bytes, expected %zu for %zu nodes", len, want, net->n);
        return FSI_ERROR_OTHER;
    }
    memcpy(&net->s, bytes, sizeof net->s);
    memcpy(net->x, bytes + sizeof net->s, 3 * net->n * sizeof(double));
    memcpy(net->v, bytes + sizeof net->s + 3 * net->n * sizeof(double), 3 * net->n * sizeof(double));
    evaluate(net);
    return FSI_OK;
}

static void output(void *user, FsiFrame *frame) {
    Net *net = user;
    double *u = malloc(3 * net->n * sizeof(double));
    if (!u) return;
    for (size_t q = 0; q < 3 * net->n; q++) u[q] = net->x[q] - net->x0[q];
    fsi_frame_point_field(frame, "velocity", 3, net->v, 3 * net->n);
    fsi_frame_point_field(frame, "displacement", 3, u, 3 * net->n);
    free(u);
}

int main(int argc, char **argv) {
    static Net net;
    FsiStructureCallbacks cb = {
        .user = &net,
        .solver_name = "spring_net C example 0.1.0",
        .setup = setup,
        .advance = advance,
        .report = report,
        .checkpoint = checkpoint,
        .restore = restore,
        .output = output,
    };
    return fsi_structure_main(&cb, argc, (const char *const *)argv);
}
