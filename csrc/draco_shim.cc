// A C interface over libdraco (Google's Draco 1.5) for the glTF reader and writer: decode a
// Draco mesh to float positions of one attribute and u32 triangle indices (counts queried
// first, arrays owned by the caller), and encode it again with new positions and given
// quantisation and speed. Every C++ exception is caught here: the functions return a code.
#include <algorithm>
#include <cstdint>
#include <cstring>
#include <limits>
#include <map>
#include <memory>
#include <new>
#include <vector>

#include "draco/attributes/attribute_octahedron_transform.h"
#include "draco/attributes/attribute_quantization_transform.h"
#include "draco/compression/decode.h"
#include "draco/compression/expert_encode.h"
#include "draco/mesh/mesh.h"

namespace {

// libdraco's entropy coder sets aside a table as large as the largest symbol it encodes: a
// mesh whose quantisation bits or integer values are wider than this is not encoded again
// (2^20 symbols: a few MB; shipped files use at most 16 bits).
constexpr int kMaxBits = 20;

enum Code : int32_t {
  OK = 0,
  DECODE_FAILED = 1,    // libdraco refused the bytes
  NOT_A_MESH = 2,       // a point cloud, or no faces
  NO_ATTRIBUTE = 3,     // no attribute of that unique id, or not 3 float components
  CAPACITY = 4,         // the caller's count does not match
  EXCEPTION = 5,        // a C++ exception (other than out of memory)
  OUT_OF_MEMORY = 6,
  ENCODE_FAILED = 7,    // libdraco refused to encode
  CONFLICT = 8,         // points sharing one stored position were given different ones
  BAD_ARGUMENT = 9,
  UNMATCHED = 10,       // the encoding's points could not be matched to the input's
  TOO_WIDE = 11,        // values too wide to encode within the memory bound (below)
  UNUSUAL = 12,         // a mesh libdraco's encoder does not take (see encode_with)
};

std::unique_ptr<draco::Mesh> decode(const uint8_t *data, size_t len, bool skip_transforms,
                                    int32_t *code) {
  if (data == nullptr || len == 0 || len > static_cast<size_t>(std::numeric_limits<int64_t>::max())) {
    *code = BAD_ARGUMENT;
    return nullptr;
  }
  draco::DecoderBuffer buffer;
  buffer.Init(reinterpret_cast<const char *>(data), len);
  auto type = draco::Decoder::GetEncodedGeometryType(&buffer);
  if (!type.ok()) {
    *code = DECODE_FAILED;
    return nullptr;
  }
  if (type.value() != draco::TRIANGULAR_MESH) {
    *code = NOT_A_MESH;
    return nullptr;
  }
  draco::Decoder decoder;
  if (skip_transforms) {
    for (auto t : {draco::GeometryAttribute::POSITION, draco::GeometryAttribute::NORMAL,
                   draco::GeometryAttribute::COLOR, draco::GeometryAttribute::TEX_COORD,
                   draco::GeometryAttribute::GENERIC}) {
      decoder.SetSkipAttributeTransform(t);
    }
  }
  auto mesh = decoder.DecodeMeshFromBuffer(&buffer);
  if (!mesh.ok() || mesh.value() == nullptr) {
    *code = DECODE_FAILED;
    return nullptr;
  }
  *code = OK;
  return std::move(mesh).value();
}

const draco::PointAttribute *position(const draco::Mesh &m, uint32_t id) {
  const draco::PointAttribute *a = m.GetAttributeByUniqueId(id);
  if (a == nullptr || a->num_components() != 3 || a->data_type() != draco::DT_FLOAT32) {
    return nullptr;
  }
  return a;
}

}  // namespace

extern "C" {

struct sm_draco {
  std::unique_ptr<draco::Mesh> mesh;
};

// Decodes `len` bytes into a new handle; the point and face counts go to `points`, `faces`.
int32_t sm_draco_decode(const uint8_t *data, size_t len, sm_draco **out, uint64_t *points,
                        uint64_t *faces) {
  if (out == nullptr || points == nullptr || faces == nullptr) return BAD_ARGUMENT;
  *out = nullptr;
  try {
    int32_t code = OK;
    auto mesh = decode(data, len, false, &code);
    if (code != OK) return code;
    if (mesh->num_faces() == 0) return NOT_A_MESH;
    *points = mesh->num_points();
    *faces = mesh->num_faces();
    auto *h = new sm_draco;
    h->mesh = std::move(mesh);
    *out = h;
    return OK;
  } catch (const std::bad_alloc &) {
    return OUT_OF_MEMORY;
  } catch (...) {
    return EXCEPTION;
  }
}

void sm_draco_free(sm_draco *h) { delete h; }

// The positions of attribute `id` (3 floats per point, `points` of them) into `out`.
int32_t sm_draco_positions(const sm_draco *h, uint32_t id, float *out, uint64_t points) {
  if (h == nullptr || out == nullptr) return BAD_ARGUMENT;
  try {
    const auto &m = *h->mesh;
    if (points != m.num_points()) return CAPACITY;
    const draco::PointAttribute *a = position(m, id);
    if (a == nullptr) return NO_ATTRIBUTE;
    for (uint32_t p = 0; p < m.num_points(); ++p) {
      const draco::AttributeValueIndex v = a->mapped_index(draco::PointIndex(p));
      if (v.value() >= a->size()) return NO_ATTRIBUTE;
      a->GetValue(v, out + 3 * static_cast<size_t>(p));
    }
    return OK;
  } catch (const std::bad_alloc &) {
    return OUT_OF_MEMORY;
  } catch (...) {
    return EXCEPTION;
  }
}

// The triangles (3 point indices each, `faces` of them) into `out`.
int32_t sm_draco_faces(const sm_draco *h, uint32_t *out, uint64_t faces) {
  if (h == nullptr || out == nullptr) return BAD_ARGUMENT;
  try {
    const auto &m = *h->mesh;
    if (faces != m.num_faces()) return CAPACITY;
    for (uint32_t f = 0; f < m.num_faces(); ++f) {
      const auto &face = m.face(draco::FaceIndex(f));
      for (int k = 0; k < 3; ++k) out[3 * static_cast<size_t>(f) + k] = face[k].value();
    }
    return OK;
  } catch (const std::bad_alloc &) {
    return OUT_OF_MEMORY;
  } catch (...) {
    return EXCEPTION;
  }
}

// How attribute `id` is stored: its quantisation bits (-1: not quantised), the quantisation
// grid's origin (3 floats) and range, and the method of the mesh (0 sequential, 1 edgebreaker).
int32_t sm_draco_position_coding(const uint8_t *data, size_t len, uint32_t id, int32_t *bits,
                                 float *origin, float *range, int32_t *method) {
  if (bits == nullptr || origin == nullptr || range == nullptr || method == nullptr) {
    return BAD_ARGUMENT;
  }
  try {
    int32_t code = OK;
    auto mesh = decode(data, len, true, &code);
    if (code != OK) return code;
    const draco::PointAttribute *a = mesh->GetAttributeByUniqueId(id);
    if (a == nullptr || a->num_components() != 3) return NO_ATTRIBUTE;
    *bits = -1;
    *range = 0.0f;
    origin[0] = origin[1] = origin[2] = 0.0f;
    const auto *t = a->GetAttributeTransformData();
    if (t != nullptr && t->transform_type() == draco::ATTRIBUTE_QUANTIZATION_TRANSFORM) {
      draco::AttributeQuantizationTransform q;
      if (q.InitFromAttribute(*a) && q.min_values().size() == 3) {
        *bits = q.quantization_bits();
        *range = q.range();
        for (int k = 0; k < 3; ++k) origin[k] = q.min_value(k);
      }
    }
    // The header: "DRACO", major, minor, geometry type, method (draco/compression/config).
    *method = len > 8 ? data[8] : -1;
    return OK;
  } catch (const std::bad_alloc &) {
    return OUT_OF_MEMORY;
  } catch (...) {
    return EXCEPTION;
  }
}

}  // extern "C"

namespace {

// The mesh of `data` with attribute `id` given `positions`, encoded: see sm_draco_encode.
int32_t encode_with(const uint8_t *data, size_t len, uint32_t id, const float *positions,
                    uint64_t points, int32_t bits, const float *origin, float range,
                    int32_t method, int32_t speed, draco::EncoderBuffer *buffer) {
  int32_t code = OK;
  auto mesh = decode(data, len, false, &code);
  if (code != OK) return code;
  auto coded = decode(data, len, true, &code);
  if (code != OK) return code;
  if (points != mesh->num_points()) return CAPACITY;
  const int aid = mesh->GetAttributeIdByUniqueId(id);
  draco::PointAttribute *a = aid < 0 ? nullptr : mesh->attribute(aid);
  if (a == nullptr || a->num_components() != 3 || a->data_type() != draco::DT_FLOAT32) {
    return NO_ATTRIBUTE;
  }
  // Each stored value once; points that share it must have been given the same position.
  std::vector<char> set(a->size(), 0);
  for (uint32_t p = 0; p < mesh->num_points(); ++p) {
    const draco::AttributeValueIndex v = a->mapped_index(draco::PointIndex(p));
    if (v.value() >= a->size()) return NO_ATTRIBUTE;
    const float *x = positions + 3 * static_cast<size_t>(p);
    if (set[v.value()]) {
      float y[3];
      a->GetValue(v, y);
      if (std::memcmp(x, y, sizeof y) != 0) return CONFLICT;
      continue;
    }
    a->SetAttributeValue(v, x);
    set[v.value()] = 1;
  }
  if (bits > kMaxBits) return TOO_WIDE;
  // libdraco's encoder assumes what its own encoder makes: one POSITION attribute (edgebreaker
  // builds the connectivity from it, and a second one crashes it), attributes of the known
  // types, every point mapped to a value.
  int positions_seen = 0;
  for (int i = 0; i < mesh->num_attributes(); ++i) {
    const draco::PointAttribute *ai = mesh->attribute(i);
    switch (ai->attribute_type()) {
      case draco::GeometryAttribute::POSITION:
        ++positions_seen;
        break;
      case draco::GeometryAttribute::NORMAL:
      case draco::GeometryAttribute::COLOR:
      case draco::GeometryAttribute::TEX_COORD:
      case draco::GeometryAttribute::GENERIC:
        break;
      default:
        return UNUSUAL;
    }
    if (ai->size() == 0) return UNUSUAL;
    for (uint32_t p = 0; p < mesh->num_points(); ++p) {
      if (ai->mapped_index(draco::PointIndex(p)).value() >= ai->size()) return UNUSUAL;
    }
  }
  if (positions_seen != 1 || a->attribute_type() != draco::GeometryAttribute::POSITION) {
    return UNUSUAL;
  }
  // Attributes encoded as they are (integers without a transform): bounded the same way.
  for (int i = 0; i < mesh->num_attributes(); ++i) {
    const draco::PointAttribute *ai = mesh->attribute(i);
    const draco::PointAttribute *ci = coded->GetAttributeByUniqueId(ai->unique_id());
    if (ci == nullptr) return NO_ATTRIBUTE;
    if (ci->GetAttributeTransformData() != nullptr || ai->data_type() == draco::DT_FLOAT32 ||
        ai->data_type() == draco::DT_FLOAT64) {
      continue;
    }
    const int n = ai->num_components();
    if (n <= 0 || n > 16) return TOO_WIDE;
    int64_t v[16];
    for (uint32_t k = 0; k < ai->size(); ++k) {
      if (!ai->ConvertValue<int64_t>(draco::AttributeValueIndex(k), n, v)) return TOO_WIDE;
      for (int c = 0; c < n; ++c) {
        if (v[c] > (int64_t{1} << kMaxBits) || v[c] < -(int64_t{1} << kMaxBits)) return TOO_WIDE;
      }
    }
  }
  draco::ExpertEncoder encoder(*mesh);
  encoder.SetSpeedOptions(speed, speed);
  encoder.SetEncodingMethod(method == 0 ? draco::MESH_SEQUENTIAL_ENCODING
                                        : draco::MESH_EDGEBREAKER_ENCODING);
  for (int i = 0; i < mesh->num_attributes(); ++i) {
    const draco::PointAttribute *ai = mesh->attribute(i);
    const draco::PointAttribute *ci = coded->GetAttributeByUniqueId(ai->unique_id());
    if (ci == nullptr) return NO_ATTRIBUTE;
    if (static_cast<uint32_t>(ai->unique_id()) == id) {
      if (bits > 0 && range > 0.0f) {
        encoder.SetAttributeExplicitQuantization(i, bits, 3, origin, range);
      } else if (bits > 0) {
        encoder.SetAttributeQuantization(i, bits);
      }
      continue;
    }
    // The other attributes keep their own quantisation (grid and bits).
    const auto *t = ci->GetAttributeTransformData();
    if (t == nullptr) continue;
    if (t->transform_type() == draco::ATTRIBUTE_QUANTIZATION_TRANSFORM) {
      draco::AttributeQuantizationTransform q;
      if (!q.InitFromAttribute(*ci)) return ENCODE_FAILED;
      if (q.quantization_bits() > kMaxBits) return TOO_WIDE;
      encoder.SetAttributeExplicitQuantization(i, q.quantization_bits(),
                                               static_cast<int>(q.min_values().size()),
                                               q.min_values().data(), q.range());
    } else if (t->transform_type() == draco::ATTRIBUTE_OCTAHEDRON_TRANSFORM) {
      draco::AttributeOctahedronTransform o;
      if (!o.InitFromAttribute(*ci)) return ENCODE_FAILED;
      if (o.quantization_bits() > kMaxBits) return TOO_WIDE;
      encoder.SetAttributeQuantization(i, o.quantization_bits());
    }
  }
  if (!encoder.EncodeToBuffer(buffer).ok()) return ENCODE_FAILED;
  return OK;
}

// Each point's values of every attribute but `skip` (unique id), as bytes.
bool point_keys(const draco::Mesh &m, int32_t skip, std::vector<std::vector<uint8_t>> *keys) {
  keys->assign(m.num_points(), {});
  std::vector<uint32_t> ids;
  for (int i = 0; i < m.num_attributes(); ++i) ids.push_back(m.attribute(i)->unique_id());
  std::sort(ids.begin(), ids.end());
  for (uint32_t u : ids) {
    const draco::PointAttribute *a = m.GetAttributeByUniqueId(u);
    if (u == static_cast<uint32_t>(skip)) continue;
    const size_t w = a->byte_stride();
    if (w == 0 || w > 64) return false;
    uint8_t v[64];
    for (uint32_t p = 0; p < m.num_points(); ++p) {
      const draco::AttributeValueIndex x = a->mapped_index(draco::PointIndex(p));
      if (x.value() >= a->size()) return false;
      a->GetValue(x, v);
      (*keys)[p].insert((*keys)[p].end(), v, v + w);
    }
  }
  return true;
}

}  // namespace

extern "C" {

// Decodes `data` again, gives attribute `id` the positions `positions` (3 floats for each of
// `points` points, as sm_draco_positions gave them), and encodes the mesh: every other
// attribute with the quantisation it had, the positions with `bits` (on the grid `origin`,
// `range` when range > 0, else on the grid of the new positions), `method` and `speed` (0-10).
// The bytes, allocated here, go to `*out` (free them with sm_draco_bytes_free).
//
// The encoder may number the points anew (edgebreaker does): `order` (`points` of them) gets,
// for each point of the output, the input point it is. It is found from an encoding of the
// unchanged mesh, whose points are matched to the input's by the values of all their
// attributes, and the encoding with the new positions
// must then give the same triangles and the same other values: UNMATCHED when not.
int32_t sm_draco_encode(const uint8_t *data, size_t len, uint32_t id, const float *positions,
                        uint64_t points, int32_t bits, const float *origin, float range,
                        int32_t method, int32_t speed, uint32_t *order, uint8_t **out,
                        size_t *out_len) {
  if (positions == nullptr || out == nullptr || out_len == nullptr || origin == nullptr ||
      order == nullptr || bits < -1 || bits > 30 || speed < 0 || speed > 10 || method < 0 ||
      method > 1) {
    return BAD_ARGUMENT;
  }
  *out = nullptr;
  *out_len = 0;
  try {
    int32_t code = OK;
    auto input = decode(data, len, false, &code);
    if (code != OK) return code;
    if (points != input->num_points()) return CAPACITY;
    const draco::PointAttribute *ia = position(*input, id);
    if (ia == nullptr) return NO_ATTRIBUTE;
    std::vector<float> same(3 * static_cast<size_t>(points));
    for (uint32_t p = 0; p < points; ++p) {
      const draco::AttributeValueIndex v = ia->mapped_index(draco::PointIndex(p));
      if (v.value() >= ia->size()) return NO_ATTRIBUTE;
      ia->GetValue(v, same.data() + 3 * static_cast<size_t>(p));
    }
    // The numbering: an encoding of the unchanged mesh, matched point by point.
    draco::EncoderBuffer dry;
    code = encode_with(data, len, id, same.data(), points, bits, origin, range, method, speed,
                       &dry);
    if (code != OK) return code;
    // Compared as stored (quantised values, before dequantisation), which an unchanged
    // attribute keeps.
    auto d = decode(reinterpret_cast<const uint8_t *>(dry.data()), dry.size(), true, &code);
    if (code != OK) return ENCODE_FAILED;
    auto input_q = decode(data, len, true, &code);
    if (code != OK) return code;
    if (d->num_points() != points || d->num_faces() != input->num_faces() ||
        input_q->num_points() != points) {
      return UNMATCHED;
    }
    std::vector<std::vector<uint8_t>> ki, kd;
    if (!point_keys(*input_q, -1, &ki) || !point_keys(*d, -1, &kd)) return UNMATCHED;
    // Points with equal values everywhere (edgebreaker splits non-manifold vertices) are
    // interchangeable if they were given the same position, which is checked.
    std::map<std::vector<uint8_t>, std::vector<uint32_t>> at;
    for (uint32_t p = points; p-- > 0;) at[ki[p]].push_back(p);
    for (const auto &e : at) {
      for (uint32_t q : e.second) {
        if (std::memcmp(positions + 3 * static_cast<size_t>(q),
                        positions + 3 * static_cast<size_t>(e.second[0]), 3 * sizeof(float))) {
          return CONFLICT;
        }
      }
    }
    for (uint32_t p = 0; p < points; ++p) {
      auto it = at.find(kd[p]);
      if (it == at.end() || it->second.empty()) return UNMATCHED;
      order[p] = it->second.back();
      it->second.pop_back();
    }
    // The encoding with the new positions: the same triangles and other values.
    draco::EncoderBuffer buffer;
    code = encode_with(data, len, id, positions, points, bits, origin, range, method, speed,
                       &buffer);
    if (code != OK) return code;
    auto r = decode(reinterpret_cast<const uint8_t *>(buffer.data()), buffer.size(), true,
                    &code);
    if (code != OK) return ENCODE_FAILED;
    if (r->num_points() != points || r->num_faces() != d->num_faces()) return UNMATCHED;
    for (uint32_t f = 0; f < r->num_faces(); ++f) {
      if (r->face(draco::FaceIndex(f)) != d->face(draco::FaceIndex(f))) return UNMATCHED;
    }
    std::vector<std::vector<uint8_t>> kr, kd2;
    if (!point_keys(*r, static_cast<int32_t>(id), &kr) ||
        !point_keys(*d, static_cast<int32_t>(id), &kd2) || kr != kd2) {
      return UNMATCHED;
    }
    const size_t n = buffer.size();
    auto *bytes = static_cast<uint8_t *>(::operator new(n == 0 ? 1 : n, std::nothrow));
    if (bytes == nullptr) return OUT_OF_MEMORY;
    std::memcpy(bytes, buffer.data(), n);
    *out = bytes;
    *out_len = n;
    return OK;
  } catch (const std::bad_alloc &) {
    return OUT_OF_MEMORY;
  } catch (...) {
    return EXCEPTION;
  }
}

void sm_draco_bytes_free(uint8_t *bytes) { ::operator delete(bytes); }

}  // extern "C"
