/* Soak: embed and detect ITERATIONS times (default 1,000) in one process, cycling through
 * every method (SM_METHOD_SPECTRAL, SM_METHOD_CHO_MEAN, SM_METHOD_CHO_VAR, SM_METHOD_SURFACE)
 * over THREADS threads (default 4), on a small mesh. Fails if any call fails, if any result
 * (marked positions, bits, ratios: bytewise) differs from the first one of its method, or if
 * the resident memory (VmRSS in /proc/self/status) grows by more than MAX_GROWTH_KIB
 * (default 4096) from the end of the warm-up (the first tenth of the iterations, after which
 * every thread, the library's worker pool and the allocator's arenas exist) to the end.
 *
 *   soak MESH.obj [ITERATIONS [THREADS [MAX_GROWTH_KIB]]]
 *
 * C99 with POSIX threads and C11 atomics. */
#define _GNU_SOURCE
#include <pthread.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <spectralmark.h>

#include "obj_load.h"

#define METHODS 4
#define BITS 16

static const int32_t kMethods[METHODS] = {SM_METHOD_SPECTRAL, SM_METHOD_CHO_MEAN, SM_METHOD_CHO_VAR,
                                          SM_METHOD_SURFACE};
static const char* const kNames[METHODS] = {"spectral", "cho-mean", "cho-var", "surface"};

typedef struct {
    SmParams params;
    double* out; /* the first result */
    uint8_t bits[BITS];
    double ratios[BITS];
} Reference;

static ObjMesh mesh;
static Reference refs[METHODS];
static uint8_t payload[BITS];
static const uint8_t key[] = "soak key";
static atomic_long next_iteration;
static atomic_long failures, mismatches, done_count[METHODS];
static pthread_barrier_t barrier;

static long rss_kib(void) {
    FILE* f = fopen("/proc/self/status", "r");
    if (!f) return -1;
    char line[256];
    long kib = -1;
    while (fgets(line, sizeof line, f))
        if (strncmp(line, "VmRSS:", 6) == 0) kib = strtol(line + 6, NULL, 10);
    fclose(f);
    return kib;
}

static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* One embed and one detect of method m into the caller's buffers. */
static int run_once(int m, double* out, uint8_t* bits, double* ratios) {
    const SmParams* p = &refs[m].params;
    SmStatus s = sm_embed(mesh.pos, mesh.nv, 24, mesh.idx, mesh.nt, key, sizeof key - 1, payload, BITS,
                          p, out, NULL);
    if (s != SM_OK) {
        fprintf(stderr, "%s: sm_embed: %s\n", kNames[m], sm_status_message(s));
        return 0;
    }
    s = sm_detect(out, mesh.nv, 24, mesh.idx, mesh.nt, key, sizeof key - 1, p, BITS, bits, ratios, NULL);
    if (s != SM_OK) {
        fprintf(stderr, "%s: sm_detect: %s\n", kNames[m], sm_status_message(s));
        return 0;
    }
    return 1;
}

static void work(double* out, long end) {
    uint8_t bits[BITS];
    double ratios[BITS];
    for (;;) {
        long i = atomic_fetch_add(&next_iteration, 1);
        if (i >= end) break;
        int m = (int)(i % METHODS);
        if (!run_once(m, out, bits, ratios)) {
            atomic_fetch_add(&failures, 1);
            continue;
        }
        if (memcmp(out, refs[m].out, mesh.nv * 3 * sizeof(double)) != 0 ||
            memcmp(bits, refs[m].bits, sizeof bits) != 0 || memcmp(ratios, refs[m].ratios, sizeof ratios) != 0)
            atomic_fetch_add(&mismatches, 1);
        atomic_fetch_add(&done_count[m], 1);
    }
}

static long warm_end, total_end;

static void* worker(void* arg) {
    (void)arg;
    double* out = (double*)malloc(mesh.nv * 3 * sizeof(double));
    work(out, warm_end);
    pthread_barrier_wait(&barrier); /* warm-up done: main samples the RSS */
    pthread_barrier_wait(&barrier);
    work(out, total_end);
    free(out);
    return NULL;
}

int main(int argc, char** argv) {
    if (argc < 2) {
        fprintf(stderr, "usage: %s MESH.obj [ITERATIONS [THREADS [MAX_GROWTH_KIB]]]\n", argv[0]);
        return 2;
    }
    const long iterations = argc > 2 ? atol(argv[2]) : 1000;
    const int threads = argc > 3 ? atoi(argv[3]) : 4;
    const long max_growth = argc > 4 ? atol(argv[4]) : 4096;
    if (iterations < METHODS * 10 || threads < 1 || threads > 64) {
        fprintf(stderr, "soak: bad arguments\n");
        return 2;
    }
    if (!obj_load(argv[1], &mesh)) {
        fprintf(stderr, "soak: cannot read %s\n", argv[1]);
        return 2;
    }
    for (int i = 0; i < BITS; i++) payload[i] = (uint8_t)((0x5A17u >> i) & 1u);
    const long rss_start = rss_kib();
    double t0 = now();
    for (int m = 0; m < METHODS; m++) {
        SmParams* p = &refs[m].params;
        if (sm_params_default(p) != SM_OK) return 1;
        p->method = kMethods[m];
        p->bits = BITS;
        p->patches = 24;
        /* spot's mean edge is longer than the default wavelength's limit (about 3,000 vertices) */
        p->surface_wavelength = 0.05;
        refs[m].out = (double*)malloc(mesh.nv * 3 * sizeof(double));
        if (!run_once(m, refs[m].out, refs[m].bits, refs[m].ratios)) return 1;
        int errors = 0;
        for (int i = 0; i < BITS; i++) errors += refs[m].bits[i] != payload[i];
        printf("soak: %-8s first result: %d bit errors of %d\n", kNames[m], errors, BITS);
        if (errors) return 1;
    }
    printf("soak: %s, %zu vertices; %ld embed + detect calls over %d threads, every method; the "
           "first of each took %.2f s in all\n",
           argv[1], mesh.nv, iterations, threads, now() - t0);

    warm_end = iterations / 10;
    total_end = iterations;
    pthread_barrier_init(&barrier, NULL, (unsigned)threads + 1);
    pthread_t* tids = (pthread_t*)calloc((size_t)threads, sizeof *tids);
    t0 = now();
    for (int t = 0; t < threads; t++) pthread_create(&tids[t], NULL, worker, NULL);
    pthread_barrier_wait(&barrier);
    const long rss_warm = rss_kib();
    const double t_warm = now() - t0;
    atomic_store(&next_iteration, warm_end); /* each thread overshot it once */
    pthread_barrier_wait(&barrier);
    for (int t = 0; t < threads; t++) pthread_join(tids[t], NULL);
    const long rss_end = rss_kib();
    const double t_all = now() - t0;

    long done = 0;
    for (int m = 0; m < METHODS; m++) done += done_count[m];
    printf("soak: %ld iterations in %.1f s (warm-up %ld in %.1f s): %ld failed calls, %ld results "
           "differing from the first\n",
           iterations, t_all, warm_end, t_warm, (long)failures, (long)mismatches);
    printf("soak: VmRSS start %ld KiB, after warm-up %ld KiB, at the end %ld KiB: growth %ld KiB "
           "(bound %ld KiB)\n",
           rss_start, rss_warm, rss_end, rss_end - rss_warm, max_growth);
    int ok = failures == 0 && mismatches == 0 && done == iterations && rss_warm > 0 && rss_end > 0 &&
             rss_end - rss_warm <= max_growth;
    for (int m = 0; m < METHODS; m++) free(refs[m].out);
    free(tids);
    obj_free(&mesh);
    printf("soak: %s\n", ok ? "passed" : "FAILED");
    return ok ? 0 : 1;
}
