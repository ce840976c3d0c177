/*
 * pam_cascade_replay.c - run pam_cascade_step over recorded sensor samples,
 * to check a build of the controller on its target against the design.
 *
 *     cc -std=c99 -O2 -ffp-contract=off pam_cascade.c pam_cascade_replay.c -lm -o pam_cascade_replay
 *     ./pam_cascade_replay INPUT OUTPUT
 *
 * INPUT is text, whitespace-separated numbers:
 *     n_ref n_steps
 *     w(0) w(1) ... w(n_ref - 1)          reference angle at each sample, rad
 *     angle p1 p2                          measurement at the reset, rad, Pa, Pa
 *     t angle p1 p2                        n_steps lines, one per sample k = 0, 1, ...
 * Sample k uses w(k) and previews w(k+1) .. (as many as there are, at most
 * the GPC horizon).  OUTPUT gets one line per sample, printed with %.17g:
 *     u1 u2 p1_ref p2_ref tau_ref v v1 v2 angle_rate allocation_mode status
 */
#include <stdio.h>
#include <stdlib.h>

#include "pam_cascade.h"

static int read_double(FILE *f, double *x) { return fscanf(f, "%lf", x) == 1; }

int main(int argc, char **argv)
{
    FILE *in, *out;
    long n_ref, n_steps, k;
    double *ref, a0, p10, p20;
    pam_cascade_state state;
    pam_cascade_output o;
    if (argc != 3) {
        fprintf(stderr, "usage: %s INPUT OUTPUT\n", argv[0]);
        return 2;
    }
    in = fopen(argv[1], "r");
    if (in == NULL) {
        perror(argv[1]);
        return 2;
    }
    if (fscanf(in, "%ld %ld", &n_ref, &n_steps) != 2 || n_ref < 1 || n_steps < 0 || n_steps > n_ref) {
        fprintf(stderr, "%s: expected 'n_ref n_steps' with 0 <= n_steps <= n_ref, n_ref >= 1\n", argv[1]);
        return 2;
    }
    ref = (double *)malloc((size_t)n_ref * sizeof(double));
    if (ref == NULL) {
        fprintf(stderr, "out of memory\n");
        return 2;
    }
    for (k = 0; k < n_ref; ++k) {
        if (!read_double(in, &ref[k])) {
            fprintf(stderr, "%s: reference value %ld missing\n", argv[1], k);
            return 2;
        }
    }
    if (!(read_double(in, &a0) && read_double(in, &p10) && read_double(in, &p20))) {
        fprintf(stderr, "%s: the reset measurement 'angle p1 p2' is missing\n", argv[1]);
        return 2;
    }
    out = fopen(argv[2], "w");
    if (out == NULL) {
        perror(argv[2]);
        return 2;
    }
    pam_cascade_reset(&state, a0, p10, p20);
    for (k = 0; k < n_steps; ++k) {
        double t, angle, p1, p2;
        int rc;
        if (!(read_double(in, &t) && read_double(in, &angle) && read_double(in, &p1) && read_double(in, &p2))) {
            fprintf(stderr, "%s: sample %ld 't angle p1 p2' is missing\n", argv[1], k);
            return 2;
        }
        rc = pam_cascade_step(&state, t, ref[k], ref + k + 1, (size_t)(n_ref - k - 1), angle, p1, p2, &o);
        fprintf(out, "%.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %d %d\n", o.u1_v, o.u2_v,
                o.p1_ref_pa, o.p2_ref_pa, o.tau_ref_nm, o.v_rad_s2, o.v1_pa_s, o.v2_pa_s, o.angle_rate_rad_s,
                o.allocation_mode, rc);
    }
    fclose(in);
    if (fclose(out) != 0) {
        perror(argv[2]);
        return 2;
    }
    free(ref);
    return 0;
}
