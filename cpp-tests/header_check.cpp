// The header alone, first, compiled as C++17 with -Wall -Wextra -Werror -pedantic.
#include <spectralmark.h>
#include <cstdio>

int main() {
    SmParams p{};
    SmStatus s = sm_params_default(&p);
    std::printf("C++17: spectralmark %s, sm_params_default: %s\n", sm_version(), sm_status_message(s));
    return s == SM_OK && p.bits == 64 ? 0 : 1;
}
