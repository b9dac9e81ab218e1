/* The header alone, first, compiled as strict C99 with -Wall -Wextra -Werror -pedantic. */
#include <spectralmark.h>
#include <stdio.h>

int main(void) {
    SmParams p;
    SmStatus s = sm_params_default(&p);
    printf("C99: spectralmark %s, sm_params_default: %s\n", sm_version(), sm_status_message(s));
    return s == SM_OK && p.bits == 64 ? 0 : 1;
}
