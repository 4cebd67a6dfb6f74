/* Drive controllers/native/uvcosim_navigation.c over 3 s of the navigation suite's timing (each channel sampled
 * every period and delivered one period late: the 1 s late acoustic fixes re-run 100 nodes), with the parameters
 * in the file argv[1] (UVN_NAV_RAW_SIZE doubles); prints the fix count. tests/test_navigation_kernel_c.py builds
 * it warning-free and runs it, under valgrind where valgrind is installed. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "uvcosim_navigation.h"
int main(int argc, char **argv)
{
    static const double per[6] = { 1.0, 1.0, 0.1, 0.02, 0.02, 0.05 };
    double raw[UVN_NAV_RAW_SIZE], y[6] = { 0 }, yt[6] = { 0 }, u[8], out[UVN_NAV_N_OUT], h = 0.001;
    uvn_nav_params *p = malloc(sizeof(*p));
    uvn_nav_state *s = malloc(sizeof(*s));
    int k, c, i, st;
    FILE *f;
    if (argc < 2 || !(f = fopen(argv[1], "rb"))) return 2;
    if (fread(raw, sizeof(double), UVN_NAV_RAW_SIZE, f) != UVN_NAV_RAW_SIZE) return 2;
    fclose(f);
    uvn_nav_prepare(p, raw);
    if (uvn_nav_init(p, s, y, yt, 0.0)) return 3;
    for (k = 0; k <= 3000; k++) {
        double t = k * h;
        for (c = 0; c < 6; c++) {
            double ts = floor((t - per[c]) / per[c] + 1e-9) * per[c]; /* latency = period */
            if (ts > 0) {
                yt[c] = ts;
                y[c] = 0.1 * sin(ts + c);
            }
        }
        uvn_nav_set_meas(s, y, yt);
        if ((st = uvn_nav_evaluate(p, s, t, out))) {
            printf("eval %d\n", st);
            return 4;
        }
        for (i = 0; i < 8; i++) u[i] = 300.0 * sin(0.7 * t + i);
        if ((st = uvn_nav_advance(p, s, t, h, u))) {
            printf("adv %d\n", st);
            return 5;
        }
    }
    printf("fixes %lld pose_std %.6g\n", (long long)s->head.fixes, out[36]);
    free(p);
    free(s);
    return 0;
}
