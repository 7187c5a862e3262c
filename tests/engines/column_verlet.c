/* column_verlet: a code of its own for beadcol's engine kind "command" (docs/engines.md).

   Usage: column_verlet [--scale-k F] [--closed] INPUT.json OUTPUT.txt

   Reads the column beadcol writes (format "beadcol-column" 1, harness/data/schemas/
   engine_input.schema.json) and integrates it by velocity Verlet in LAMMPS' order, the
   arithmetic of beadcol's native solver (reference_solver/kernels.py, the scheme
   "velocity-verlet-lammps"): the displacements u_j (m) of beads j = 1..N from their rest
   heights and the half-step velocities v_j (m/s), forces per unit mass as increments over
   the rest forces (which balance gravity exactly, so neither appears). Step n (t_n = n dt):
   the driver's displacement and velocity at t_n (the drive with its ramp), the contact forces
   from u^n and v^{n-1/2}, the second half kick of step n (none at n = 0: v^{1/2} = dt/2 a^0),
   the first half kick of step n+1 and the drift to u^{n+1}. A Hertz contact's elastic increment
   k (xi^1.5 - xi_rest^1.5) keeps its digits near rest: from the overlap change and the change
   of the root (native's elastic_increment), or, while every contact 1..N-1 is within 1/1024
   of its rest overlap, from the Taylor series of sqrt(1 + e) (native's _near; --closed: the
   closed form always). Writes "# code column_verlet 1.0", then "STEP Z_TOP [Z_BELOW]" per
   recorded step, heights above the driver's rest level at 17 digits.

   --scale-k F multiplies every elastic coefficient k by F (a planted error: the tests show
   that 1 % fails the comparison with native).

   The input is parsed by the small JSON reader below: objects, arrays of scalars, strings,
   numbers (strtod: exact for Python's repr), true, false, null. Each scalar is handed to
   take() with its path ("contact.pair.k", "rest.overlaps" and its index); unknown keys are
   ignored. Only the C standard library: cc -O2 -o column_verlet column_verlet.c -lm */

#include <ctype.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define NEAR (1.0 / 1024.0)
enum { UNDAMPED, SQRT, QUARTER, DASHPOT };
enum { CLOSED, NEAR_CLIPPED, NEAR_FREE };

static void fail(const char *what, const char *detail) {
    fprintf(stderr, "column_verlet: error: %s%s\n", what, detail ? detail : "");
    exit(2);
}

/* ---- the input ---------------------------------------------------------------------- */

typedef struct { double k, p, c, q; int damped; } Contact;

static struct {
    long n, steps, first;
    double radius, mass, gravity, amplitude, omega, phase, ramp, dt;
    int clip, below, wall, version;
    Contact pair, driver;
    double *heights, *overlaps;
    long n_heights, n_overlaps;
} in;

static void put(double **array, long *count, long index, double value) {
    if (index != *count) fail("input: array elements out of order", NULL);
    *array = realloc(*array, (size_t)(index + 1) * sizeof(double));
    if (!*array) fail("out of memory", NULL);
    (*array)[index] = value;
    *count = index + 1;
}

static double number(const char *path, const char *text) {
    char *end;
    double x = strtod(text, &end);
    if (end == text || *end) fail("input: not a number: ", path);
    return x;
}

static int boolean(const char *path, const char *text) {
    if (!strcmp(text, "true")) return 1;
    if (!strcmp(text, "false")) return 0;
    fail("input: not true or false: ", path);
    return 0;
}

static void contact(Contact *c, const char *key, const char *path, const char *text) {
    if (!strcmp(key, "k")) c->k = number(path, text);
    else if (!strcmp(key, "p")) c->p = number(path, text);
    else if (!strcmp(key, "c")) c->c = number(path, text);
    else if (!strcmp(key, "q")) {
        c->damped = strcmp(text, "null") != 0;
        c->q = c->damped ? number(path, text) : 0.0;
    }
}

/* One scalar of the input: its path, its index in an array (-1 if none), its text. */
static void take(const char *path, long index, const char *text) {
    if (!strcmp(path, "version")) in.version = (int)number(path, text);
    else if (!strcmp(path, "beads.n")) in.n = (long)number(path, text);
    else if (!strcmp(path, "beads.radius")) in.radius = number(path, text);
    else if (!strcmp(path, "beads.mass")) in.mass = number(path, text);
    else if (!strcmp(path, "gravity")) in.gravity = number(path, text);
    else if (!strcmp(path, "contact.clip_attractive")) in.clip = boolean(path, text);
    else if (!strncmp(path, "contact.pair.", 13)) contact(&in.pair, path + 13, path, text);
    else if (!strncmp(path, "contact.driver.", 15)) contact(&in.driver, path + 15, path, text);
    else if (!strcmp(path, "rest.heights")) put(&in.heights, &in.n_heights, index,
                                                number(path, text));
    else if (!strcmp(path, "rest.overlaps")) put(&in.overlaps, &in.n_overlaps, index,
                                                 number(path, text));
    else if (!strcmp(path, "drive.kind")) in.wall = !strcmp(text, "wall");
    else if (!strcmp(path, "drive.amplitude")) in.amplitude = number(path, text);
    else if (!strcmp(path, "drive.omega")) in.omega = number(path, text);
    else if (!strcmp(path, "drive.phase")) in.phase = number(path, text);
    else if (!strcmp(path, "drive.ramp_time")) in.ramp = number(path, text);
    else if (!strcmp(path, "time.dt")) in.dt = number(path, text);
    else if (!strcmp(path, "time.steps")) in.steps = (long)number(path, text);
    else if (!strcmp(path, "time.first_record")) in.first = (long)number(path, text);
    else if (!strcmp(path, "record.below")) in.below = boolean(path, text);
}

/* ---- a small JSON reader ------------------------------------------------------------ */

static const char *at;
static char path[512];

static void blank(void) { while (isspace((unsigned char)*at)) at++; }

static void string(char *out, size_t size) {  /* at the opening quote */
    size_t len = 0;
    for (at++; *at != '"'; at++) {
        if (!*at) fail("input: unterminated string", NULL);
        if (*at == '\\') at++;  /* an escape: the next character as it is (enough here) */
        if (len + 1 < size) out[len++] = *at;
    }
    at++;
    out[len] = 0;
}

static void value(long index);

static void object(void) {
    size_t depth = strlen(path);
    char key[128];
    at++;
    blank();
    if (*at == '}') { at++; return; }
    for (;;) {
        blank();
        if (*at != '"') fail("input: a key expected at: ", path);
        string(key, sizeof key);
        if (depth + strlen(key) + 2 > sizeof path) fail("input: too deep", NULL);
        if (depth) strcat(path, ".");
        strcat(path, key);
        blank();
        if (*at++ != ':') fail("input: ':' expected after ", path);
        value(-1);
        path[depth] = 0;
        blank();
        if (*at == ',') { at++; continue; }
        if (*at++ != '}') fail("input: ',' or '}' expected in ", path);
        return;
    }
}

static void array(void) {
    long index = 0;
    at++;
    blank();
    if (*at == ']') { at++; return; }
    for (;; index++) {
        value(index);
        blank();
        if (*at == ',') { at++; continue; }
        if (*at++ != ']') fail("input: ',' or ']' expected in ", path);
        return;
    }
}

static void value(long index) {
    char text[128];
    size_t len = 0;
    blank();
    if (*at == '{') { object(); return; }
    if (*at == '[') { array(); return; }
    if (*at == '"') { string(text, sizeof text); take(path, index, text); return; }
    while (*at && !strchr(",]} \t\r\n", *at)) {
        if (len + 1 < sizeof text) text[len++] = *at;
        at++;
    }
    text[len] = 0;
    if (!len) fail("input: a value expected at: ", path);
    take(path, index, text);
}

static void read_input(const char *name) {
    FILE *f = fopen(name, "rb");
    if (!f) fail("cannot open ", name);
    fseek(f, 0, SEEK_END);
    long size = ftell(f);
    rewind(f);
    char *text = malloc((size_t)size + 1);
    if (!text || fread(text, 1, (size_t)size, f) != (size_t)size) fail("cannot read ", name);
    text[size] = 0;
    fclose(f);
    at = text;
    value(-1);
    free(text);
    if (in.version != 1) fail("input: not version 1 of beadcol-column", NULL);
    if (in.n < 1 || in.n_overlaps != in.n || in.n_heights != in.n + 1)
        fail("input: beads.n, rest.overlaps and rest.heights disagree", NULL);
    if (in.pair.p != in.driver.p || in.pair.damped != in.driver.damped
        || in.pair.q != in.driver.q || (in.pair.p != 1.5 && in.pair.p != 1.0))
        fail("input: a contact law this program does not integrate", NULL);
}

/* ---- the column (reference_solver/kernels.py, in C) ---------------------------------- */

static int hertz, damping;
static double *XI, *ROOT, *FLOOR, *INV, *HALF_INV, *KROOT, *DDAMP, *LIMIT;

static void drive_at(double t, double *u0, double *v0) {
    double a = in.amplitude, w = in.omega, theta = w * t + in.phase;
    double c = cos(theta), s = sin(theta);
    if (t < in.ramp) {
        double x = t / in.ramp;
        double r = x * x * x * (10.0 + x * (6.0 * x - 15.0));
        double dr = 30.0 * x * x * (1.0 - x) * (1.0 - x) / in.ramp;
        *u0 = a * r * c;
        *v0 = a * (dr * c - r * w * s);
    } else {
        *u0 = a * c;
        *v0 = -a * w * s;
    }
}

static double elastic_increment(double xi, double dxi, long j, double k) {
    double xp = xi > 0.0 ? xi : 0.0, change = xi > 0.0 ? dxi : -XI[j];
    double root = sqrt(xp), dr = root - ROOT[j];
    dr = (change - dr * dr) * HALF_INV[j];
    return k * (change * root + XI[j] * dr);
}

static double root_series(double e) {  /* (sqrt(1 + e) - 1) / e, |e| <= NEAR */
    static const double terms[] = {1.0 / 2, -1.0 / 8, 1.0 / 16, -5.0 / 128, 7.0 / 256};
    double p = terms[4];
    for (int i = 3; i >= 0; i--) p = p * e + terms[i];
    return p;
}

/* The force increment per mass (m/s^2) of contact j, overlap xi = xi_rest + dxi, approach
   speed dv (m/s): the closed form. */
static double closed(double xi, double dxi, long j, double k, double d, double dv) {
    double f = hertz ? elastic_increment(xi, dxi, j, k) : k * (xi > 0.0 ? dxi : -XI[j]);
    if (damping == UNDAMPED) return f;
    if (damping == DASHPOT) {
        f = f + d * (xi > 0.0 ? 1.0 : 0.0) * dv;
    } else {
        double root = sqrt(xi > 0.0 ? xi : 0.0);
        if (damping == QUARTER) root = sqrt(root);
        f = f + d * root * dv;
    }
    return f > FLOOR[j] ? f : FLOOR[j];
}

/* The same near rest (|dxi / xi_rest| <= NEAR), a Hertz contact: the series. */
static double near(double dxi, long j, double dv, int mode) {
    double e = dxi * INV[j], p = root_series(e), s = 1.0 + e * p, el = KROOT[j] * dxi, f;
    if (damping == UNDAMPED) return el * (p + s);
    if (damping == SQRT) {
        f = s * (el + DDAMP[j] * dv) + el * p;
    } else if (damping == QUARTER) {
        double w = s - 1.0;
        f = el * (p + s) + DDAMP[j] * (1.0 + w * root_series(w)) * dv;
    } else {
        f = el * (p + s) + DDAMP[j] * dv;
    }
    if (mode == NEAR_FREE) return f;
    return f > FLOOR[j] ? f : FLOOR[j];
}

static double kick_drift(double *u, double *v, long j, double a, double kick, double h) {
    double w = v[j] + kick * a;
    w = w + 0.5 * h * a;
    v[j] = w;
    u[j] = u[j] + h * w;
    return u[j];
}

/* One step of every bead; returns whether a contact 1..N-1 is far from rest at t_{n+1}. */
static int sweep(double *u, double *v, double k0, double k, double d0, double d, double h,
                 double kick, double u0, double v0, int mode) {
    long n = in.n;
    double dxi = u0 - u[1], f_below, moved = NAN, now;
    int far = 0;
    f_below = closed(XI[0] + dxi, dxi, 0, k0, d0, v0 - v[1]);
    for (long j = 1; j < n; j++) {
        double f;
        dxi = u[j] - u[j + 1];
        if (mode == CLOSED) f = closed(XI[j] + dxi, dxi, j, k, d, v[j] - v[j + 1]);
        else f = near(dxi, j, v[j] - v[j + 1], mode);
        now = kick_drift(u, v, j, f_below - f, kick, h);
        far |= fabs(moved - now) > LIMIT[j - 1];
        f_below = f;
        moved = now;
    }
    now = kick_drift(u, v, n, f_below, kick, h);
    far |= fabs(moved - now) > LIMIT[n - 1];
    return far;
}

int main(int argc, char **argv) {
    double scale = 1.0;
    int series = 1, arg = 1;
    for (; arg < argc && !strncmp(argv[arg], "--", 2); arg++) {
        if (!strcmp(argv[arg], "--closed")) series = 0;
        else if (!strcmp(argv[arg], "--scale-k") && arg + 1 < argc) scale = atof(argv[++arg]);
        else fail("unknown option ", argv[arg]);
    }
    if (argc - arg != 2) fail("usage: column_verlet [--scale-k F] [--closed] INPUT OUTPUT", NULL);
    read_input(argv[arg]);
    long n = in.n;
    double m = in.mass, h = in.dt;
    hertz = in.pair.p == 1.5;
    damping = !in.pair.damped ? UNDAMPED : in.pair.q == 0.5 ? SQRT
              : in.pair.q == 0.25 ? QUARTER : DASHPOT;
    /* per unit mass, as native's ColumnState; the rest table (kernels.rest_table) */
    double k0 = scale * in.driver.k / m, k = scale * in.pair.k / m;
    double d0 = in.driver.c / m, d = in.pair.c / m;
    double *table = calloc(8 * (size_t)n, sizeof(double));
    if (!table) fail("out of memory", NULL);
    XI = table, ROOT = XI + n, FLOOR = ROOT + n, INV = FLOOR + n, HALF_INV = INV + n;
    KROOT = HALF_INV + n, DDAMP = KROOT + n, LIMIT = DDAMP + n;
    for (long j = 0; j < n; j++) {
        double xi = in.overlaps[j], stiff = j ? k : k0, damp = j ? d : d0;
        /* with --scale-k the rest overlaps are those of the scaled k (the state at rest) */
        if (scale != 1.0) xi = hertz ? xi * pow(scale, -2.0 / 3.0) : xi / scale;
        XI[j] = xi;
        ROOT[j] = sqrt(xi);
        INV[j] = xi > 0.0 ? 1.0 / xi : 0.0;
        HALF_INV[j] = xi > 0.0 ? 0.5 / ROOT[j] : 0.0;
        KROOT[j] = stiff * ROOT[j];
        LIMIT[j] = xi > 0.0 ? NEAR * xi : -1.0;
        DDAMP[j] = damp * (damping == SQRT ? sqrt(xi) : damping == QUARTER ? pow(xi, 0.25)
                           : 1.0);
        double force = stiff * xi;
        if (hertz) force = force * ROOT[j];
        FLOOR[j] = in.clip ? -force : -INFINITY;
    }
    int near_mode = !series || !hertz ? CLOSED
                    : (in.clip && damping != UNDAMPED) ? NEAR_CLIPPED : NEAR_FREE;
    /* the rest heights: beadcol's, or with --scale-k those of the scaled overlaps */
    double *rest = malloc((size_t)(n + 1) * sizeof(double));
    double *u = malloc((size_t)(n + 1) * sizeof(double)), *v = calloc((size_t)n + 1, 8);
    if (!rest || !u || !v) fail("out of memory", NULL);
    rest[0] = 0.0;
    for (long j = 1; j <= n; j++) {
        double gap = (j == 1 && in.wall ? in.radius : 2.0 * in.radius) - XI[j - 1];
        rest[j] = scale != 1.0 ? rest[j - 1] + gap : in.heights[j];
    }
    double u0, v0;
    drive_at(0.0, &u0, &v0);
    for (long j = 0; j <= n; j++) u[j] = u0;
    FILE *out = fopen(argv[arg + 1], "w");
    if (!out) fail("cannot write ", argv[arg + 1]);
    fprintf(out, "# code column_verlet 1.0\n# step z_top%s (m)\n", in.below ? " z_below" : "");
    int far = 0;
    for (long j = 1; j < n; j++) far |= fabs(u[j] - u[j + 1]) > LIMIT[j];
    for (long step = 0; step <= in.steps; step++) {
        drive_at((double)step * h, &u0, &v0);
        if (step >= in.first) {
            fprintf(out, "%ld %.17g", step, rest[n] + u[n]);
            if (in.below) fprintf(out, " %.17g", n > 1 ? rest[n - 1] + u[n - 1] : u0);
            fputc('\n', out);
        }
        if (!isfinite(u[n])) fail("the state became non-finite", NULL);
        if (step == in.steps) break;
        double kick = step == 0 ? 0.0 : 0.5 * h;
        far = sweep(u, v, k0, k, d0, d, h, kick, u0, v0, far ? CLOSED : near_mode);
    }
    if (fclose(out)) fail("cannot write ", argv[arg + 1]);
    return 0;
}
