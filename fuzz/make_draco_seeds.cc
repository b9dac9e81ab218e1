// Writes the decode_draco fuzz target's small seeds: an octahedron (6 points, 8 triangles)
// encoded by libdraco with each method, quantised and not, with a normal attribute or not.
//   g++ -std=c++17 fuzz/make_draco_seeds.cc -ldraco -o /tmp/seeds && /tmp/seeds fuzz/corpus/decode_draco
// (seed-spot.drc, the Draco stream of data/meshes/spot-draco.glb at bytes 1416..+22079, is the
// large seed.)
#include <cstdio>
#include <fstream>
#include <string>

#include "draco/compression/encode.h"
#include "draco/mesh/triangle_soup_mesh_builder.h"

int main(int argc, char **argv) {
  const std::string dir = argc > 1 ? argv[1] : ".";
  const float v[6][3] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  const int f[8][3] = {{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4},
                       {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}};
  for (int normals = 0; normals < 2; ++normals) {
    draco::TriangleSoupMeshBuilder b;
    b.Start(8);
    const int pos = b.AddAttribute(draco::GeometryAttribute::POSITION, 3, draco::DT_FLOAT32);
    const int nor = normals ? b.AddAttribute(draco::GeometryAttribute::NORMAL, 3, draco::DT_FLOAT32) : -1;
    for (int t = 0; t < 8; ++t) {
      b.SetAttributeValuesForFace(pos, draco::FaceIndex(t), v[f[t][0]], v[f[t][1]], v[f[t][2]]);
      if (normals) {
        b.SetAttributeValuesForFace(nor, draco::FaceIndex(t), v[f[t][0]], v[f[t][1]], v[f[t][2]]);
      }
    }
    auto mesh = b.Finalize();
    for (int method = 0; method < 2; ++method) {
      for (int bits : {0, 11}) {
        draco::Encoder e;
        e.SetEncodingMethod(method ? draco::MESH_EDGEBREAKER_ENCODING : draco::MESH_SEQUENTIAL_ENCODING);
        if (bits) e.SetAttributeQuantization(draco::GeometryAttribute::POSITION, bits);
        if (bits && normals) e.SetAttributeQuantization(draco::GeometryAttribute::NORMAL, 8);
        draco::EncoderBuffer out;
        if (!e.EncodeMeshToBuffer(*mesh, &out).ok()) return 1;
        const std::string name = dir + "/seed-octahedron-" + (method ? "edgebreaker" : "sequential") +
                                 (bits ? "-q11" : "-float") + (normals ? "-normals" : "") + ".drc";
        std::ofstream(name, std::ios::binary).write(out.data(), out.size());
        std::printf("%s %zu bytes\n", name.c_str(), out.size());
      }
    }
  }
  return 0;
}
