/* The SmParams growth mechanism, from the side of an existing program.
 *
 * This program is compiled against this release's include/spectralmark.h and plays a plugin
 * built today. cpp-tests/run.sh runs it twice:
 *   abi_grown MESH current   against this release's library;
 *   abi_grown MESH grown     against a build simulating the next release, whose SmParams has
 *                            one more field at its end (Cargo feature abi-grown-test: a double,
 *                            default 1, refused unless in (0, 2]).
 * Both must embed and detect with 0 bit errors using the program's own values. The struct
 * lives right before 64 bytes of 0xFF: a library that wrote past sizeof(SmParams) would change
 * them, and the grown library reading past it would see a NaN for its new field and refuse
 * the call (SM_ERR_INVALID_PARAMETER).
 * Exit status 0 only if every check passes. C99. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include <spectralmark.h>

#include "obj_load.h"

#define GUARD 64

static int failures = 0;
#define CHECK(c)                                                              \
    do {                                                                      \
        if (!(c)) {                                                           \
            fprintf(stderr, "%s:%d: check failed: %s\n", __FILE__, __LINE__, #c); \
            failures++;                                                       \
        }                                                                     \
    } while (0)
#define CHECK_STATUS(call, want)                                                          \
    do {                                                                                  \
        SmStatus s_ = (call);                                                             \
        if (s_ != (want)) {                                                               \
            fprintf(stderr, "%s:%d: %s: status %d (%s), expected %d\n", __FILE__, __LINE__, \
                    #call, (int)s_, sm_status_message(s_), (int)(want));                  \
            failures++;                                                                   \
        }                                                                                 \
    } while (0)

/* An SmParams followed by guard bytes, aligned as SmParams. */
typedef union {
    SmParams p;
    unsigned char bytes[sizeof(SmParams) + GUARD];
    double align;
} Guarded;

static void guard_init(Guarded* g) { memset(g->bytes, 0xFF, sizeof g->bytes); }

static int guard_intact(const Guarded* g, size_t from) {
    for (size_t i = from; i < sizeof g->bytes; i++)
        if (g->bytes[i] != 0xFF) return 0;
    return 1;
}

int main(int argc, char** argv) {
    if (argc != 3 || (strcmp(argv[2], "current") != 0 && strcmp(argv[2], "grown") != 0)) {
        fprintf(stderr, "usage: %s MESH.obj current|grown\n", argv[0]);
        return 2;
    }
    const int grown = strcmp(argv[2], "grown") == 0;
    ObjMesh mesh;
    if (!obj_load(argv[1], &mesh)) {
        fprintf(stderr, "cannot read %s\n", argv[1]);
        return 2;
    }
    printf("abi_grown (%s library): spectralmark %s, this program's sizeof(SmParams) %zu, mesh %zu vertices\n",
           argv[2], sm_version(), sizeof(SmParams), mesh.nv);

    /* Which layout the library has: the next header's size (ours + one double) is known only
     * to the grown library, which then fills the new field with its default, 1. */
    {
        Guarded big[2]; /* contiguous: room for the next layout, then guard bytes */
        memset(big, 0xFF, sizeof big);
        SmParams* next = &big[0].p;
        const size_t next_size = sizeof(SmParams) + sizeof(double);
        if (grown) {
            CHECK_STATUS(sm_params_default_sized(next, next_size), SM_OK);
            double field;
            memcpy(&field, big[0].bytes + sizeof(SmParams), sizeof field);
            CHECK(next->struct_size == next_size && field == 1.0);
            CHECK(guard_intact(&big[0], next_size) && guard_intact(&big[1], 0));
            printf("  library layout: %zu bytes (one field more), its default %g\n", next_size, field);
        } else {
            CHECK_STATUS(sm_params_default_sized(next, next_size), SM_ERR_PARAMS_STRUCT);
            CHECK(guard_intact(&big[0], 0) && guard_intact(&big[1], 0));
            printf("  library layout: %zu bytes (a newer header's %zu refused: SM_ERR_PARAMS_STRUCT)\n",
                   sizeof(SmParams), next_size);
        }
    }

    /* This program's own struct: filled by the macro, exactly sizeof(SmParams) bytes. */
    Guarded g;
    guard_init(&g);
    SmParams* p = &g.p;
    CHECK_STATUS(sm_params_default(p), SM_OK);
    CHECK(p->struct_size == sizeof(SmParams) && p->reserved == 0);
    CHECK(p->patches == 70 && p->bits == 64 && p->strength == 15 && isnan(p->alpha));
    CHECK(guard_intact(&g, sizeof(SmParams)));
    /* Its own values, none of them the defaults. */
    p->patches = 40;
    p->bits = 24;
    p->check_bits = 8;
    p->strength = 12;

    uint8_t payload[16];
    for (int i = 0; i < 16; i++) payload[i] = (uint8_t)((0xC0DEu >> i) & 1u);
    const uint8_t key[] = "a plugin built against 0.1";
    const size_t key_len = sizeof key - 1;
    double* marked = (double*)malloc(mesh.nv * 3 * sizeof(double));
    SmEmbedReport rep;
    memset(&rep, 0, sizeof rep);
    CHECK_STATUS(sm_embed(mesh.pos, mesh.nv, 24, mesh.idx, mesh.nt, key, key_len, payload, 16, p,
                          marked, &rep),
                 SM_OK);
    CHECK(rep.bits == 24 && rep.patches_used == 24);
    CHECK(guard_intact(&g, sizeof(SmParams)));

    uint8_t bits[24];
    SmDetection det;
    memset(bits, 9, sizeof bits);
    CHECK_STATUS(sm_detect_verdict(marked, mesh.nv, 24, mesh.idx, mesh.nt, key, key_len, p, 24, bits,
                                   NULL, &det),
                 SM_OK);
    int errors = 0;
    for (int i = 0; i < 16; i++) errors += bits[i] != payload[i];
    CHECK(errors == 0);
    CHECK(det.verdict == SM_VERDICT_FOUND && det.check == 1 && det.payload_bits == 16);

    /* An output struct is written to its own struct_size, no further; the parameters the
     * automatic detection used keep this program's bits and check bits. */
    Guarded u;
    guard_init(&u);
    CHECK_STATUS(sm_params_default(&u.p), SM_OK);
    SmParams base;
    CHECK_STATUS(sm_params_auto(mesh.nv, 24, &base), SM_OK);
    base.check_bits = 8;
    double* marked_auto = (double*)malloc(mesh.nv * 3 * sizeof(double));
    CHECK_STATUS(sm_embed(mesh.pos, mesh.nv, 24, mesh.idx, mesh.nt, key, key_len, payload, 16, &base,
                          marked_auto, NULL),
                 SM_OK);
    uint8_t auto_bits[24];
    SmDetection det_auto;
    CHECK_STATUS(sm_detect_auto(marked_auto, mesh.nv, 24, mesh.idx, mesh.nt, key, key_len, &base, 24,
                                auto_bits, NULL, &det_auto, &u.p),
                 SM_OK);
    int auto_errors = 0;
    for (int i = 0; i < 16; i++) auto_errors += auto_bits[i] != payload[i];
    CHECK(auto_errors == 0 && det_auto.verdict == SM_VERDICT_FOUND);
    CHECK(u.p.struct_size == sizeof(SmParams) && u.p.bits == 24 && u.p.check_bits == 8);
    CHECK(guard_intact(&u, sizeof(SmParams)));

    /* Not filled: refused with its own status, nothing written. */
    SmParams junk;
    memset(&junk, 0, sizeof junk);
    CHECK_STATUS(sm_detect(marked, mesh.nv, 24, mesh.idx, mesh.nt, key, key_len, &junk, 24, bits, NULL,
                           NULL),
                 SM_ERR_PARAMS_STRUCT);

    printf("  embed: %zu bits (this program's 24, 8 of them check bits), margin %.3f\n", rep.bits,
           rep.min_margin);
    printf("  detect: %d bit errors of 16, verdict %s, check %d; auto: %d bit errors, used bits %zu\n",
           errors, det.verdict == SM_VERDICT_FOUND ? "found" : "not found", det.check, auto_errors,
           u.p.bits);
    printf("  guard bytes after each struct untouched: %s\n",
           guard_intact(&g, sizeof(SmParams)) && guard_intact(&u, sizeof(SmParams)) ? "yes" : "NO");
    free(marked);
    free(marked_auto);
    obj_free(&mesh);
    printf("abi_grown (%s library): %s (%d failed checks)\n", argv[2], failures ? "FAILED" : "passed",
           failures);
    return failures ? 1 : 0;
}
