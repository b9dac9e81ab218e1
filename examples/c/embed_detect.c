/* The C ABI in two steps, the library's defaults first:
 *
 * 1. defaults: embed a 48-bit payload with sm_embed and no parameters (params NULL: the
 *    library chooses the method and adds a 32-bit check value), then read it back with only
 *    the key (sm_detect_verdict, params NULL), which reports the verdict and the payload's
 *    length; and once more knowing the length (sm_detect_key with 48 payload bits), which
 *    also says which method the library chose;
 * 2. the paper's reproduction: the spectral method at the paper's preset (sm_params_paper:
 *    64 bits in raw mode) with sm_embed, read back blindly with sm_detect and the same
 *    parameters (raw mode: bits, no verdict).
 *
 * Exits 1 if a payload does not read back.
 *
 *     embed_detect_c [MESH.obj]      (default: the bundled bunny, data/meshes/bunny.obj) */
#include <spectralmark.h>

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifndef SM_DEFAULT_MESH
#define SM_DEFAULT_MESH "data/meshes/bunny.obj"
#endif

/* A minimal OBJ reader: "v x y z" and "f a b c ..." lines (polygons fanned into triangles). */
static int read_obj(const char *path, double **pos, size_t *nv, uint32_t **idx, size_t *nt) {
    FILE *f = fopen(path, "r");
    char line[4096];
    size_t cap_v = 1024, cap_t = 1024;
    if (!f) return 0;
    *pos = malloc(cap_v * 3 * sizeof **pos);
    *idx = malloc(cap_t * 3 * sizeof **idx);
    *nv = *nt = 0;
    while (fgets(line, sizeof line, f)) {
        if (line[0] == 'v' && line[1] == ' ') {
            if (*nv == cap_v) *pos = realloc(*pos, (cap_v *= 2) * 3 * sizeof **pos);
            double *p = *pos + 3 * *nv;
            if (sscanf(line + 2, "%lf %lf %lf", &p[0], &p[1], &p[2]) == 3) ++*nv;
        } else if (line[0] == 'f' && line[1] == ' ') {
            long v[64];
            int n = 0;
            for (char *t = strtok(line + 2, " \t\r\n"); t && n < 64; t = strtok(NULL, " \t\r\n")) {
                long i = strtol(t, NULL, 10); /* "i", "i/t" or "i/t/n"; negative: relative */
                v[n++] = i > 0 ? i - 1 : (long)*nv + i;
            }
            for (int k = 1; k + 1 < n; ++k) {
                if (*nt == cap_t) *idx = realloc(*idx, (cap_t *= 2) * 3 * sizeof **idx);
                uint32_t *t = *idx + 3 * *nt;
                t[0] = (uint32_t)v[0], t[1] = (uint32_t)v[k], t[2] = (uint32_t)v[k + 1];
                ++*nt;
            }
        }
    }
    fclose(f);
    return *nv > 0 && *nt > 0;
}

static void print_hex(const uint8_t *b, size_t n) {
    for (size_t i = 0; i + 4 <= n; i += 4) {
        printf("%x", b[i] << 3 | b[i + 1] << 2 | b[i + 2] << 1 | b[i + 3]);
    }
}

/* The name of an SmMethod value, from the library's table of methods. */
static const char *method_name(int32_t method) {
    SmMethodInfo info;
    for (size_t i = 0; i < sm_method_count(); ++i) {
        if (sm_method_info(i, &info) == SM_OK && info.method == method) return info.name;
    }
    return "?";
}

int main(int argc, char **argv) {
    const char *path = argc > 1 ? argv[1] : SM_DEFAULT_MESH;
    double *pos;
    uint32_t *idx;
    size_t nv, nt;
    if (!read_obj(path, &pos, &nv, &idx, &nt)) {
        fprintf(stderr, "cannot read %s\n", path);
        return 2;
    }

    const char key[] = "example key";
    printf("spectralmark %s, %s: %zu vertices\n", sm_version(), path, nv);

    /* 1. The defaults. Positions are x, y, z doubles, 3 * sizeof(double) bytes apart. */
    const unsigned long long hex48 = 0x5a17c0ffee20ull;
    uint8_t payload48[48], found[SM_DETECT_ANY_MAX_PAYLOAD_BITS];
    for (size_t i = 0; i < 48; ++i) payload48[i] = (uint8_t)(hex48 >> (47 - i) & 1);
    double *marked = malloc(nv * 3 * sizeof *marked);
    const uint8_t *k = (const uint8_t *)key;
    /* snippet: README.md C */
    SmStatus s = sm_embed(pos, nv, 3 * sizeof(double), idx, nt, k, strlen(key), payload48, 48,
                          NULL, marked, NULL); /* params NULL: the library's defaults */
    if (s != SM_OK) {
        fprintf(stderr, "sm_embed: %s\n", sm_status_message(s));
        return 1;
    }
    SmDetection d; /* with the key alone: no parameters, no payload length */
    s = sm_detect_verdict(marked, nv, 3 * sizeof(double), idx, nt, k, strlen(key), NULL,
                          sizeof found, found, NULL, &d);
    /* end snippet */
    if (s != SM_OK) {
        fprintf(stderr, "sm_detect_verdict: %s\n", sm_status_message(s));
        return 1;
    }
    int ok = d.verdict == SM_VERDICT_FOUND && d.payload_bits == 48 &&
             memcmp(found, payload48, 48) == 0;
    printf("defaults: embedded ");
    print_hex(payload48, 48);
    printf("; key alone: %s, %zu payload bits ", d.verdict == SM_VERDICT_FOUND ? "found" : "not found",
           d.payload_bits);
    print_hex(found, d.payload_bits);
    printf(", p_false %.1e\n", d.p_false);

    /* The payload's length known: only the readings of a 48-bit payload. */
    int32_t method = -1;
    size_t readings = 0;
    memset(found, 0, sizeof found);
    s = sm_detect_key(marked, nv, 3 * sizeof(double), idx, nt, k, strlen(key), 48, sizeof found,
                      found, &d, &method, &readings);
    if (s != SM_OK) {
        fprintf(stderr, "sm_detect_key: %s\n", sm_status_message(s));
        return 1;
    }
    ok = ok && d.verdict == SM_VERDICT_FOUND && d.payload_bits == 48 &&
         memcmp(found, payload48, 48) == 0;
    printf("key alone, 48 payload bits: %s, method %s (chosen by the library), payload ",
           d.verdict == SM_VERDICT_FOUND ? "found" : "not found", method_name(method));
    print_hex(found, d.payload_bits);
    printf(", p_false %.1e over %zu readings\n", d.p_false, readings);

    /* 2. The paper's reproduction: a named method and its parameters, given to both sides. */
    SmParams params;
    sm_params_paper(&params); /* the paper's preset: spectral, 64 bits, raw mode */
    const unsigned long long hex = 0x5a17c0ffee2009d2ull;
    uint8_t payload[64], bits[64];
    if (params.bits != 64) return 2;
    for (size_t i = 0; i < 64; ++i) payload[i] = (uint8_t)(hex >> (63 - i) & 1);
    SmEmbedReport report;
    s = sm_embed(pos, nv, 3 * sizeof(double), idx, nt, (const uint8_t *)key, strlen(key), payload,
                 params.bits, &params, pos, &report); /* in place */
    if (s != SM_OK) {
        fprintf(stderr, "sm_embed: %s\n", sm_status_message(s));
        return 1;
    }
    s = sm_detect(pos, nv, 3 * sizeof(double), idx, nt, (const uint8_t *)key, strlen(key), &params,
                  params.bits, bits, NULL, NULL);
    if (s != SM_OK) {
        fprintf(stderr, "sm_detect: %s\n", sm_status_message(s));
        return 1;
    }
    size_t errors = 0;
    for (size_t i = 0; i < params.bits; ++i) errors += bits[i] != payload[i];
    printf("paper (spectral, sm_params_paper): embedded ");
    print_hex(payload, params.bits);
    printf(", read ");
    print_hex(bits, params.bits);
    printf(" (%zu bit errors; raw mode: bits, no verdict)\n", errors);
    free(marked);
    free(pos);
    free(idx);
    return ok && errors == 0 ? 0 : 1;
}
