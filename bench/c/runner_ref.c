/*
 * Reference C for bench/runner.py, built with cc -O2 in the same run.
 *
 *   runner_ref kernel NMOD NSEC CYCLES BLOCK
 *       NMOD standard filter modules run by fm_step of filter_module.c (the
 *       C transcription of filters/kernel.py's module, on the same flat
 *       arrays: INPUT, OFFSET and its ramp, the ten FMs with their switching
 *       logic, NSEC of them engaged with one biquad-form section each, GAIN
 *       and its ramp, the 1e20 clamp, LIMIT, HOLD, OUTPUT and the OUT16
 *       decimation filter), module m fed ADC channel m % 32, outputs summed
 *       in groups of 50 into DAC channels; called once per block of BLOCK
 *       cycles. Prints nanoseconds per cycle.
 *
 *   runner_ref check NMOD NSEC CYCLES
 *       The same model from rest for CYCLES cycles; prints the 16 DAC values
 *       of every cycle, one cycle a line, for the benchmark to compare with
 *       the numba kernel's.
 *
 *   As a shared library (cc -O2 -shared -fPIC): runner_ref_setup(NMOD, NSEC,
 *       BLOCK) builds that bank once, runner_ref_block() runs one block of it;
 *       the benchmark calls the latter from Python per block through ctypes,
 *       as the runner calls its kernel.
 *
 *   runner_ref pace RATE BLOCK SECONDS
 *       A bare pacing loop: absolute deadlines every BLOCK/RATE s on
 *       CLOCK_MONOTONIC, sleep until 200 us before each, spin the rest, no
 *       work. Prints "blocks overruns p50_us p99_us max_us" of the block
 *       start lateness; an overrun is a block that starts later than the
 *       next block's deadline (the same rule as the Python runner's).
 *
 * Both sides see the ADC value ((37 i + 101 c) % 2001) - 1000 on channel c
 * at cycle i of a block.
 */
#define _GNU_SOURCE
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "filter_module.c"

#define NADC 32
#define NDAC 16
#define RATE 4096.0

typedef struct {
    int64_t n;
    double *coef, *hist, *mf, g[G_DEC + 9];
    int64_t *fmi, *mi;
} bank_t;

static double now_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

/* The bank as ModuleBank leaves it after a foton load of NSEC sections of
 * 0.00125 * (1 + 2/z + 1/z^2) / (1 + a1/z + 0.905/z^2), a1 = -1.9 + 0.001 i,
 * and a press of FM1..FM NSEC: switching type 11, engaged. */
static void bank_init(bank_t *b, int64_t n, int nsec)
{
    b->n = n;
    b->coef = calloc((size_t)n * NFM * NCOEF, sizeof(double));
    b->hist = calloc((size_t)n * NFM * NHIST, sizeof(double));
    b->fmi = calloc((size_t)n * NFM * NFI, sizeof(int64_t));
    b->mi = calloc((size_t)n * NMI, sizeof(int64_t));
    b->mf = calloc((size_t)n * NMF, sizeof(double));
    const double dec[9] = {7.705446e-9, -1.97673337437048, 0.97695747524900, 2.00000006227141,
                           1.00000000659235, -1.98984125831661, 0.99039139954634,
                           1.99999993772859, 0.99999999340765};
    b->g[G_FS] = RATE;
    b->g[G_MINACC] = 0.05 * RATE;
    memcpy(b->g + G_DEC, dec, sizeof dec);
    for (int64_t m = 0; m < n; m++) {
        double *f = b->mf + m * NMF;
        f[MF_GAIN] = f[MF_G_VAL] = f[MF_G_REQ] = 1.0;
        int64_t req = 0x4 | ((int64_t)0x600 << 16), rt = 0;   /* INPUT, OUTPUT, DECIMATION */
        for (int i = 0; i < nsec; i++) {
            int64_t k = m * NFM + i;
            double a1 = -1.9 + 0.001 * i, a2 = 0.905, b1 = 2.0, b2 = 1.0;
            double *c = b->coef + k * NCOEF;
            c[0] = 0.00125;
            c[1] = -a1 - 1.0;
            c[2] = -a2 - a1 - 1.0;
            c[3] = b1 - a1;
            c[4] = b2 - a2 + b1 - a1;
            b->fmi[k * NFI + FI_NSOS] = 1;
            b->fmi[k * NFI + FI_STYPE] = 11;
            req |= (int64_t)0x10 << (2 * i);
            rt |= (int64_t)0x20 << (2 * i);
        }
        b->mi[m * NMI + MI_REQ] = req;
        b->mi[m * NMI + MI_RT] = rt;
    }
}

/* exc: block x n excitations (zeros), read as the runner reads its EXC array. */
static void run_block(bank_t *b, const double *adc, const double *exc, double *dac, int block)
{
    for (int i = 0; i < block; i++) {
        double *d = dac + i * NDAC;
        memset(d, 0, sizeof(double) * NDAC);
        for (int64_t m = 0; m < b->n; m++)
            d[(m / 50) % NDAC] += fm_step(b->coef, b->hist, b->fmi, b->mi, b->mf, b->g, m,
                                          adc[i * NADC + m % NADC], exc[i * b->n + m]);
    }
}

static double *adc_block(int block)
{
    double *adc = malloc(sizeof(double) * NADC * block);
    for (int i = 0; i < block; i++)
        for (int c = 0; c < NADC; c++)
            adc[i * NADC + c] = (double)((37L * i + 101L * c) % 2001) - 1000.0;
    return adc;
}

static int kernel(int nmod, int nsec, long cycles, int block)
{
    bank_t b;
    bank_init(&b, nmod, nsec);
    double *adc = adc_block(block);
    double *exc = calloc((size_t)nmod * block, sizeof(double));
    double *dac = malloc(sizeof(double) * NDAC * block);
    long nblocks = cycles / block;
    run_block(&b, adc, exc, dac, block);
    double t = now_s();
    for (long k = 0; k < nblocks; k++)
        run_block(&b, adc, exc, dac, block);
    double dt = now_s() - t;
    volatile double sink = dac[0];
    (void)sink;
    printf("%.3f\n", dt / (nblocks * (double)block) * 1e9);
    return 0;
}

static bank_t lib_bank;
static double *lib_adc, *lib_exc, *lib_dac;
static int lib_nblock;

void runner_ref_setup(int nmod, int nsec, int block)
{
    if (lib_adc) {   /* the bank of the previous setup */
        free(lib_bank.coef); free(lib_bank.hist); free(lib_bank.fmi); free(lib_bank.mi);
        free(lib_bank.mf); free(lib_adc); free(lib_exc); free(lib_dac);
    }
    bank_init(&lib_bank, nmod, nsec);
    lib_adc = adc_block(block);
    lib_exc = calloc((size_t)nmod * block, sizeof(double));
    lib_dac = malloc(sizeof(double) * NDAC * block);
    lib_nblock = block;
}

void runner_ref_block(void)
{
    run_block(&lib_bank, lib_adc, lib_exc, lib_dac, lib_nblock);
}

static int check(int nmod, int nsec, int cycles)
{
    bank_t b;
    bank_init(&b, nmod, nsec);
    double *adc = adc_block(cycles);
    double *exc = calloc((size_t)nmod * cycles, sizeof(double));
    double *dac = malloc(sizeof(double) * NDAC * cycles);
    run_block(&b, adc, exc, dac, cycles);
    for (int i = 0; i < cycles; i++)
        for (int c = 0; c < NDAC; c++)
            printf("%.17g%c", dac[i * NDAC + c], c == NDAC - 1 ? '\n' : ' ');
    return 0;
}

static int cmp(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static int pace(int rate, int block, double seconds)
{
    double period = (double)block / rate;
    long n = (long)(seconds / period);
    double *late = malloc(sizeof(double) * n);
    long overruns = 0;
    double t0 = now_s() + 0.01;
    for (long k = 0; k < n; k++) {
        double due = t0 + k * period;
        double t = now_s();
        if (due - t > 200e-6) {
            struct timespec ts;
            double s = due - t - 200e-6;
            ts.tv_sec = (time_t)s;
            ts.tv_nsec = (long)((s - ts.tv_sec) * 1e9);
            nanosleep(&ts, NULL);
        }
        while ((t = now_s()) < due)
            ;
        late[k] = t - due;
        if (t > due + period)
            overruns++;
    }
    qsort(late, n, sizeof(double), cmp);
    printf("%ld %ld %.3f %.3f %.3f\n", n, overruns, late[n / 2] * 1e6,
           late[(long)(0.99 * (n - 1))] * 1e6, late[n - 1] * 1e6);
    return 0;
}

int main(int argc, char **argv)
{
    if (argc == 6 && !strcmp(argv[1], "kernel"))
        return kernel(atoi(argv[2]), atoi(argv[3]), atol(argv[4]), atoi(argv[5]));
    if (argc == 5 && !strcmp(argv[1], "check"))
        return check(atoi(argv[2]), atoi(argv[3]), atoi(argv[4]));
    if (argc == 5 && !strcmp(argv[1], "pace"))
        return pace(atoi(argv[2]), atoi(argv[3]), atof(argv[4]));
    fprintf(stderr, "usage: runner_ref kernel NMOD NSEC CYCLES BLOCK | check NMOD NSEC CYCLES | pace RATE BLOCK SECONDS\n");
    return 2;
}
