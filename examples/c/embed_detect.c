/* Embed a 64-bit payload into a mesh with the default parameters (the paper's preset), read it
 * back blindly with the key through the C ABI, and print what was read. Exits 1 if the payload
 * does not read back.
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

int main(int argc, char **argv) {
    const char *path = argc > 1 ? argv[1] : SM_DEFAULT_MESH;
    double *pos;
    uint32_t *idx;
    size_t nv, nt;
    if (!read_obj(path, &pos, &nv, &idx, &nt)) {
        fprintf(stderr, "cannot read %s\n", path);
        return 2;
    }

    SmParams params;
    sm_params_default(&params); /* the paper's preset: 64 bits */
    const char key[] = "example key";
    const unsigned long long hex = 0x5a17c0ffee2009d2ull;
    uint8_t payload[64], bits[64];
    if (params.bits != 64) return 2;
    for (size_t i = 0; i < 64; ++i) payload[i] = (uint8_t)(hex >> (63 - i) & 1);

    /* Positions are x, y, z doubles, 3 * sizeof(double) bytes apart; embed in place. */
    SmEmbedReport report;
    SmStatus s = sm_embed(pos, nv, 3 * sizeof(double), idx, nt, (const uint8_t *)key, strlen(key),
                          payload, params.bits, &params, pos, &report);
    if (s != SM_OK) {
        fprintf(stderr, "sm_embed: %s\n", sm_status_message(s));
        return 1;
    }
    /* Blind: detection sees only the marked positions and the triangles. */
    s = sm_detect(pos, nv, 3 * sizeof(double), idx, nt, (const uint8_t *)key, strlen(key), &params,
                  params.bits, bits, NULL, NULL);
    if (s != SM_OK) {
        fprintf(stderr, "sm_detect: %s\n", sm_status_message(s));
        return 1;
    }
    size_t errors = 0;
    for (size_t i = 0; i < params.bits; ++i) errors += bits[i] != payload[i];
    printf("spectralmark %s, %s: %zu vertices; embedded ", sm_version(), path, nv);
    print_hex(payload, params.bits);
    printf(", read ");
    print_hex(bits, params.bits);
    printf(" (%zu bit errors)\n", errors);
    free(pos);
    free(idx);
    return errors == 0 ? 0 : 1;
}
