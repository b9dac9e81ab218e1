// Load a mesh with OpenMesh, embed a 64-bit payload with the default parameters (the paper's
// preset) in place, read it back blindly with the key through the C ABI, and print what was
// read. Exits 1 if the payload does not read back.
//
//     embed_detect_cpp [MESH] [OUT]      (default: the bundled bunny; OUT: write the marked mesh)
#include <spectralmark.h>

#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>

#include <cstdint>
#include <cstdio>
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

    SmParams params;
    sm_params_default(&params);  // the paper's preset: 64 bits
    const std::string key = "example key";
    const auto* key_bytes = reinterpret_cast<const uint8_t*>(key.data());
    std::vector<uint8_t> payload(params.bits), bits(params.bits);
    const unsigned long long hex_payload = 0x5a17c0ffee2009d2ull;
    for (size_t i = 0; i < payload.size(); ++i) payload[i] = hex_payload >> (63 - i % 64) & 1;

    // OpenMesh keeps its points in one array, sizeof(Point) bytes apart: embed in place.
    double* points = mesh.point(mesh.vertex_handle(0)).data();
    const size_t nv = mesh.n_vertices(), nt = triangles.size() / 3, stride = sizeof(TriMesh::Point);
    SmStatus s = sm_embed(points, nv, stride, triangles.data(), nt, key_bytes, key.size(),
                          payload.data(), payload.size(), &params, points, nullptr);
    if (s != SM_OK) {
        std::fprintf(stderr, "sm_embed: %s\n", sm_status_message(s));
        return 1;
    }
    if (argc > 2 && !OpenMesh::IO::write_mesh(mesh, argv[2])) {
        std::fprintf(stderr, "cannot write %s\n", argv[2]);
        return 1;
    }
    // Blind: detection sees only the marked mesh.
    s = sm_detect(points, nv, stride, triangles.data(), nt, key_bytes, key.size(), &params,
                  bits.size(), bits.data(), nullptr, nullptr);
    if (s != SM_OK) {
        std::fprintf(stderr, "sm_detect: %s\n", sm_status_message(s));
        return 1;
    }
    size_t errors = 0;
    for (size_t i = 0; i < bits.size(); ++i) errors += bits[i] != payload[i];
    std::printf("spectralmark %s, %s (OpenMesh): %zu vertices; embedded %s, read %s",
                sm_version(), path.c_str(), nv, hex(payload).c_str(), hex(bits).c_str());
    std::printf(" (%zu bit errors)\n", errors);
    return errors == 0 ? 0 : 1;
}
