// Load a mesh with OpenMesh and watermark it through the C ABI, the library's defaults first:
//
// 1. defaults: sm_embed_recommended embeds a 48-bit payload in place (the library chooses the
//    method and adds a 32-bit check value); sm_detect_any reads it back with only the key and
//    reports the verdict, the method and the payload's length;
// 2. the paper's reproduction: the spectral method at the paper's preset (sm_params_paper,
//    64 bits in raw mode) with sm_embed on a fresh copy, read back with sm_detect and the same
//    parameters (raw mode: bits, no verdict).
//
// OUT receives the mesh marked with the defaults. Exits 1 if a payload does not read back.
//
//     embed_detect_cpp [MESH] [OUT]      (default: the bundled bunny; OUT: write the marked mesh)
#include <spectralmark.h>

#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>

#include <cstdint>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#ifndef SM_DEFAULT_MESH
#define SM_DEFAULT_MESH "data/meshes/bunny.obj"
#endif

// Double-precision points: the f64 API reads OpenMesh's point array directly.
struct Traits : OpenMesh::DefaultTraits {
    typedef OpenMesh::Vec3d Point;
};
typedef OpenMesh::TriMesh_ArrayKernelT<Traits> TriMesh;

static std::string hex(const std::vector<uint8_t>& bits) {
    std::string s;
    for (size_t i = 0; i + 4 <= bits.size(); i += 4) {
        s += "0123456789abcdef"[bits[i] << 3 | bits[i + 1] << 2 | bits[i + 2] << 1 | bits[i + 3]];
    }
    return s;
}

// The name of an SmMethod value, from the library's table of methods.
static const char* method_name(int32_t method) {
    SmMethodInfo info;
    for (size_t i = 0; i < sm_method_count(); ++i)
        if (sm_method_info(i, &info) == SM_OK && info.method == method) return info.name;
    return "?";
}

int main(int argc, char** argv) {
    const std::string path = argc > 1 ? argv[1] : SM_DEFAULT_MESH;
    TriMesh mesh;
    if (!OpenMesh::IO::read_mesh(mesh, path) || mesh.n_vertices() == 0) {
        std::fprintf(stderr, "cannot read %s\n", path.c_str());
        return 2;
    }
    std::vector<uint32_t> triangles;
    for (auto f : mesh.faces())
        for (auto v : mesh.fv_range(f)) triangles.push_back(static_cast<uint32_t>(v.idx()));

    const std::string key = "example key";
    const auto* key_bytes = reinterpret_cast<const uint8_t*>(key.data());
    const size_t nt = triangles.size() / 3;
    std::printf("spectralmark %s, %s (OpenMesh): %zu vertices\n", sm_version(), path.c_str(),
                mesh.n_vertices());

    // 1. The defaults. OpenMesh keeps its points in one array, sizeof(Point) bytes apart:
    // embed in place.
    TriMesh paper_copy = mesh;  // for step 2, unmarked
    double* points = mesh.point(mesh.vertex_handle(0)).data();
    const size_t nv = mesh.n_vertices(), stride = sizeof(TriMesh::Point);
    std::vector<uint8_t> payload48(48), found(SM_DETECT_ANY_MAX_PAYLOAD_BITS);
    const unsigned long long hex48 = 0x5a17c0ffee20ull;
    for (size_t i = 0; i < payload48.size(); ++i) payload48[i] = hex48 >> (47 - i) & 1;
    int32_t method = -1;
    size_t carriers = 0;
    SmStatus s = sm_embed_recommended(points, nv, stride, triangles.data(), nt, key_bytes, key.size(),
                                      payload48.data(), payload48.size(), points, nullptr, &method,
                                      &carriers, nullptr);
    if (s != SM_OK) {
        std::fprintf(stderr, "sm_embed_recommended: %s\n", sm_status_message(s));
        return 1;
    }
    std::printf("defaults: embedded %s with method %s (chosen by the library) in %zu carriers\n",
                hex(payload48).c_str(), method_name(method), carriers);
    if (argc > 2 && !OpenMesh::IO::write_mesh(mesh, argv[2])) {
        std::fprintf(stderr, "cannot write %s\n", argv[2]);
        return 1;
    }
    // Blind, with only the key: detection sees only the marked mesh.
    SmDetection d;
    size_t readings = 0;
    s = sm_detect_any(points, nv, stride, triangles.data(), nt, key_bytes, key.size(), found.size(),
                      found.data(), &d, &method, &readings);
    if (s != SM_OK) {
        std::fprintf(stderr, "sm_detect_any: %s\n", sm_status_message(s));
        return 1;
    }
    found.resize(d.payload_bits);
    const bool ok = d.verdict == SM_VERDICT_FOUND && found == payload48;
    std::printf("defaults: %s, method %s, %zu payload bits %s, p_false %.1e over %zu readings\n",
                d.verdict == SM_VERDICT_FOUND ? "found" : "not found", method_name(method),
                d.payload_bits, hex(found).c_str(), d.p_false, readings);

    // 2. The paper's reproduction: a named method and its parameters, given to both sides.
    SmParams params;
    sm_params_paper(&params);  // the paper's preset: spectral, 64 bits, raw mode
    std::vector<uint8_t> payload(params.bits), bits(params.bits);
    const unsigned long long hex_payload = 0x5a17c0ffee2009d2ull;
    for (size_t i = 0; i < payload.size(); ++i) payload[i] = hex_payload >> (63 - i % 64) & 1;
    double* paper = paper_copy.point(paper_copy.vertex_handle(0)).data();
    s = sm_embed(paper, nv, stride, triangles.data(), nt, key_bytes, key.size(), payload.data(),
                 payload.size(), &params, paper, nullptr);
    if (s != SM_OK) {
        std::fprintf(stderr, "sm_embed: %s\n", sm_status_message(s));
        return 1;
    }
    s = sm_detect(paper, nv, stride, triangles.data(), nt, key_bytes, key.size(), &params,
                  bits.size(), bits.data(), nullptr, nullptr);
    if (s != SM_OK) {
        std::fprintf(stderr, "sm_detect: %s\n", sm_status_message(s));
        return 1;
    }
    size_t errors = 0;
    for (size_t i = 0; i < bits.size(); ++i) errors += bits[i] != payload[i];
    std::printf("paper (spectral, sm_params_paper): embedded %s, read %s (%zu bit errors; raw mode: bits, no verdict)\n",
                hex(payload).c_str(), hex(bits).c_str(), errors);
    return ok && errors == 0 ? 0 : 1;
}
