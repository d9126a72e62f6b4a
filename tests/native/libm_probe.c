/*
 * The C library's sin, cos and exp alone (test helper): for x_i = -4 + 8 i / n, i = 0 .. n - 1 (n = 20000), write
 * x_i, sin(x_i), cos(x_i), exp(x_i) as raw doubles to the file named by the one argument.  Built for another
 * platform (tests/test_native_hosts.py), it shows whether that platform's C library rounds them as glibc does.
 */
#include <math.h>
#include <stdio.h>

int main(int argc, char **argv)
{
    const int n = 20000;
    FILE *out;
    int i;
    if (argc != 2 || (out = fopen(argv[1], "wb")) == NULL) {
        fprintf(stderr, "usage: libm_probe OUT\n");
        return 2;
    }
    for (i = 0; i < n; ++i) {
        volatile double x = -4.0 + 8.0 * (double)i / (double)n; /* volatile: no constant folding by the compiler */
        double row[4];
        row[0] = x;
        row[1] = sin(x);
        row[2] = cos(x);
        row[3] = exp(x);
        if (fwrite(row, sizeof row[0], 4, out) != 4) {
            return 2;
        }
    }
    return fclose(out) == 0 ? 0 : 2;
}
