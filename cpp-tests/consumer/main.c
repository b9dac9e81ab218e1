/* Calls the library through the installed header on a unit cube: volume 1, centre (0.5,0.5,0.5),
 * central second moments 1/12 on the diagonal. Exit status 0 only if everything agrees. */
#include <math.h>
#include <stdio.h>
#include <spectralmark.h>

static const double cube[8][3] = {
    {0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1},
};
/* Outward winding. */
static const uint32_t faces[12][3] = {
    {0, 2, 1}, {0, 3, 2}, {4, 5, 6}, {4, 6, 7}, {0, 1, 5}, {0, 5, 4},
    {1, 2, 6}, {1, 6, 5}, {2, 3, 7}, {2, 7, 6}, {3, 0, 4}, {3, 4, 7},
};

int main(void) {
    SmMoments m;
    SmStatus s = sm_volume_moments(&cube[0][0], 8, sizeof cube[0], &faces[0][0], 12, &m);
    printf("spectralmark %s: status %d (%s)\n", sm_version(), (int)s, sm_status_message(s));
    if (s != SM_OK) return 1;
    printf("volume %.17g signed %.17g centre %.17g %.17g %.17g\n", m.volume, m.signed_volume,
           m.centre[0], m.centre[1], m.centre[2]);
    int ok = fabs(m.volume - 1.0) < 1e-12 && fabs(m.signed_volume - 1.0) < 1e-12;
    for (int i = 0; i < 3; i++) {
        ok = ok && fabs(m.centre[i] - 0.5) < 1e-12;
        for (int j = 0; j < 3; j++) {
            ok = ok && fabs(m.second[i][j] - (i == j ? 1.0 / 12.0 : 0.0)) < 1e-12;
        }
    }
    puts(ok ? "consumer: OK" : "consumer: WRONG MOMENTS");
    return ok ? 0 : 1;
}
