/* A minimal OBJ reader for the C tests: "v x y z" and "f a b c ..." lines (polygons fanned,
 * "a/b/c" references and negative indices allowed), nothing else. Header-only, C99. */
#ifndef SM_TEST_OBJ_LOAD_H
#define SM_TEST_OBJ_LOAD_H

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct {
    double* pos; /* 3 per vertex */
    uint32_t* idx; /* 3 per triangle */
    size_t nv, nt;
} ObjMesh;

static int obj_push(void** buf, size_t* cap, size_t n, size_t elem) {
    if (n < *cap) return 1;
    size_t c = *cap ? 2 * *cap : 1024;
    void* p = realloc(*buf, c * elem);
    if (!p) return 0;
    *buf = p;
    *cap = c;
    return 1;
}

/* Returns 1 on success; the mesh is freed with obj_free. */
static int obj_load(const char* path, ObjMesh* m) {
    FILE* f = fopen(path, "r");
    if (!f) return 0;
    size_t pcap = 0, icap = 0, np = 0, ni = 0;
    double* pos = NULL;
    uint32_t* idx = NULL;
    char line[4096];
    int ok = 1;
    while (ok && fgets(line, sizeof line, f)) {
        if (line[0] == 'v' && line[1] == ' ') {
            double x, y, z;
            if (sscanf(line + 2, "%lf %lf %lf", &x, &y, &z) != 3) ok = 0;
            for (int k = 0; ok && k < 3; k++) {
                ok = obj_push((void**)&pos, &pcap, np, sizeof *pos);
                if (ok) pos[np++] = k == 0 ? x : k == 1 ? y : z;
            }
        } else if (line[0] == 'f' && line[1] == ' ') {
            long v[64];
            int n = 0;
            char* s = line + 2;
            while (n < 64) {
                char* end;
                long i = strtol(s, &end, 10);
                if (end == s) break;
                v[n++] = i > 0 ? i - 1 : (long)(np / 3) + i;
                s = end;
                while (*s && *s != ' ' && *s != '\t' && *s != '\n' && *s != '\r') s++;
            }
            for (int k = 1; ok && k + 1 < n; k++) {
                long t[3] = {v[0], v[k], v[k + 1]};
                for (int j = 0; ok && j < 3; j++) {
                    ok = t[j] >= 0 && obj_push((void**)&idx, &icap, ni, sizeof *idx);
                    if (ok) idx[ni++] = (uint32_t)t[j];
                }
            }
        }
    }
    fclose(f);
    if (!ok || np == 0 || ni == 0) {
        free(pos);
        free(idx);
        return 0;
    }
    m->pos = pos;
    m->idx = idx;
    m->nv = np / 3;
    m->nt = ni / 3;
    return 1;
}

static void obj_free(ObjMesh* m) {
    free(m->pos);
    free(m->idx);
    m->pos = NULL;
    m->idx = NULL;
}

#endif
