// C++ tests of the spectralmark C ABI against OpenMesh (loading, attacks) and CGAL (moments).
// One executable, one ctest case per argv[1]; see CMakeLists.txt for the list.

#include <spectralmark.h>

#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <OpenMesh/Tools/Decimater/DecimaterT.hh>
#include <OpenMesh/Tools/Decimater/ModQuadricT.hh>
#include <OpenMesh/Tools/Smoother/JacobiLaplaceSmootherT.hh>

#include <CGAL/Exact_predicates_exact_constructions_kernel.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/measure.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/boost/graph/helpers.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <functional>
#include <limits>
#include <map>
#include <random>
#include <string>
#include <thread>
#include <vector>

#ifndef SM_MESH_DIR
#error "SM_MESH_DIR must name the test mesh directory (data/meshes)"
#endif

namespace {

int g_failures = 0;

#define CHECK(cond)                                                                     \
    do {                                                                                \
        if (!(cond)) {                                                                  \
            std::printf("  FAILED %s:%d: %s\n", __FILE__, __LINE__, #cond);             \
            ++g_failures;                                                               \
        }                                                                               \
    } while (0)

#define CHECK_STATUS(expr, expected)                                                    \
    do {                                                                                \
        SmStatus s_ = (expr);                                                           \
        if (s_ != (expected)) {                                                         \
            std::printf("  FAILED %s:%d: %s gave %d (%s), expected %s\n", __FILE__,     \
                        __LINE__, #expr, (int)s_, sm_status_message(s_), #expected);    \
            ++g_failures;                                                               \
        }                                                                               \
    } while (0)

struct Traits : OpenMesh::DefaultTraits {
    // Double precision, so the f64 API sees the OBJ's coordinates unrounded.
    typedef OpenMesh::Vec3d Point;
    typedef OpenMesh::Vec3d Normal;
    VertexAttributes(OpenMesh::Attributes::Status);
    EdgeAttributes(OpenMesh::Attributes::Status);
    FaceAttributes(OpenMesh::Attributes::Status);
};
typedef OpenMesh::TriMesh_ArrayKernelT<Traits> OMesh;

// Plain buffers as the C API takes them.
struct Buffers {
    std::vector<double> pos;  // xyz, tightly packed
    std::vector<uint32_t> idx;
    size_t nv() const { return pos.size() / 3; }
    size_t nt() const { return idx.size() / 3; }
};

std::string mesh_path(const std::string& name) { return std::string(SM_MESH_DIR) + "/" + name; }

OMesh load(const std::string& name) {
    OMesh m;
    if (!OpenMesh::IO::read_mesh(m, mesh_path(name))) {
        std::printf("  cannot read %s\n", mesh_path(name).c_str());
        std::exit(2);
    }
    return m;
}

Buffers buffers_of(const OMesh& m) {
    Buffers b;
    b.pos.reserve(3 * m.n_vertices());
    for (auto v : m.vertices()) {
        auto p = m.point(v);
        b.pos.insert(b.pos.end(), {p[0], p[1], p[2]});
    }
    for (auto f : m.faces()) {
        for (auto v : m.fv_range(f)) b.idx.push_back((uint32_t)v.idx());
    }
    return b;
}

void set_positions(OMesh& m, const std::vector<double>& pos) {
    for (auto v : m.vertices()) {
        size_t i = 3 * (size_t)v.idx();
        m.set_point(v, OMesh::Point(pos[i], pos[i + 1], pos[i + 2]));
    }
}

const std::vector<std::string> kAllMeshes = {"bunny.obj",  "bunny-open.obj", "cow.obj",
                                             "fandisk.obj", "homer.obj",     "horse.obj",
                                             "rocker-arm.obj", "spot.obj"};

const char kKey[] = "spectralmark C++ test key";
const size_t kKeyLen = sizeof kKey - 1;

std::vector<uint8_t> random_bits(size_t n, uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::vector<uint8_t> bits(n);
    for (auto& b : bits) b = (uint8_t)(rng() & 1);
    return bits;
}

size_t bit_errors(const std::vector<uint8_t>& a, const std::vector<uint8_t>& b) {
    size_t e = 0;
    for (size_t i = 0; i < a.size(); ++i) e += a[i] != b[i];
    return e;
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// ---------------------------------------------------------------------------------------
// Moments against CGAL.

typedef CGAL::Exact_predicates_inexact_constructions_kernel Epick;
typedef CGAL::Surface_mesh<Epick::Point_3> SurfaceMesh;
// The exact number type behind CGAL's exact-constructions kernel: a rational.
typedef CGAL::Exact_predicates_exact_constructions_kernel::Exact_kernel::FT Exact;

struct ExactMoments {
    double signed_volume;
    double centre[3];
    double second[3][3];  // central, orientation-corrected like the library's
};

// Signed tetrahedra (origin, a, b, c) summed exactly: S0 = Σ det, S1 = Σ det (a + b + c),
// S2_ij = Σ det (Σ_k p_ki p_kj + Σ_k p_ki Σ_k p_kj); M0 = S0/6, M1 = S1/24, M2 = S2/120.
ExactMoments exact_moments(const Buffers& b) {
    Exact s0 = 0, s1[3] = {0, 0, 0}, s2[3][3];
    for (auto& r : s2)
        for (auto& x : r) x = 0;
    for (size_t t = 0; t < b.nt(); ++t) {
        Exact p[3][3];
        for (int k = 0; k < 3; ++k)
            for (int i = 0; i < 3; ++i) p[k][i] = b.pos[3 * b.idx[3 * t + k] + i];
        Exact det = p[0][0] * (p[1][1] * p[2][2] - p[1][2] * p[2][1]) -
                    p[0][1] * (p[1][0] * p[2][2] - p[1][2] * p[2][0]) +
                    p[0][2] * (p[1][0] * p[2][1] - p[1][1] * p[2][0]);
        s0 += det;
        Exact sum[3];
        for (int i = 0; i < 3; ++i) {
            sum[i] = p[0][i] + p[1][i] + p[2][i];
            s1[i] += det * sum[i];
        }
        for (int i = 0; i < 3; ++i)
            for (int j = i; j < 3; ++j)
                s2[i][j] += det * (p[0][i] * p[0][j] + p[1][i] * p[1][j] + p[2][i] * p[2][j] +
                                   sum[i] * sum[j]);
    }
    ExactMoments out;
    Exact m0 = s0 / 6;
    Exact c[3];
    for (int i = 0; i < 3; ++i) {
        c[i] = s1[i] / (s0 * 4);
        out.centre[i] = CGAL::to_double(c[i]);
    }
    out.signed_volume = CGAL::to_double(m0);
    int sign = CGAL::sign(s0) == CGAL::NEGATIVE ? -1 : 1;
    for (int i = 0; i < 3; ++i)
        for (int j = i; j < 3; ++j) {
            Exact central = s2[i][j] / 120 - m0 * c[i] * c[j];
            out.second[i][j] = out.second[j][i] = sign * CGAL::to_double(central);
        }
    return out;
}

bool rel_close(double got, double want, double scale, double tol = 1e-9) {
    return std::fabs(got - want) <= tol * scale;
}

// Bit-identical values (memcmp on the whole struct would compare its padding too).
bool same_moments(const SmMoments& a, const SmMoments& b) {
    auto same = [](const double* x, const double* y, size_t n) { return std::memcmp(x, y, n * sizeof(double)) == 0; };
    return same(&a.volume, &b.volume, 1) && same(&a.signed_volume, &b.signed_volume, 1) &&
           same(a.centre, b.centre, 3) && same(&a.second[0][0], &b.second[0][0], 9) &&
           same(&a.axes[0][0], &b.axes[0][0], 9) && same(a.eigenvalues, b.eigenvalues, 3) &&
           a.basis == b.basis;
}

// Closed once coincident vertices are welded: every directed edge, keyed by its end
// positions, is matched by as many opposite ones.
bool geometrically_closed(const Buffers& b) {
    typedef std::array<double, 3> P;
    std::map<std::pair<P, P>, int> edges;
    auto at = [&](uint32_t i) { return P{b.pos[3 * i], b.pos[3 * i + 1], b.pos[3 * i + 2]}; };
    for (size_t t = 0; t < b.nt(); ++t)
        for (int k = 0; k < 3; ++k) {
            P a = at(b.idx[3 * t + k]), c = at(b.idx[3 * t + (k + 1) % 3]);
            if (a < c) ++edges[{a, c}];
            else --edges[{c, a}];
        }
    for (auto& e : edges)
        if (e.second != 0) return false;
    return true;
}

void test_moments(const std::string& name) {
    OMesh om = load(name);
    Buffers b = buffers_of(om);
    std::printf("  %s: %zu vertices, %zu triangles\n", name.c_str(), b.nv(), b.nt());
    SmMoments m;
    SmStatus st = sm_volume_moments(b.pos.data(), b.nv(), 3 * sizeof(double), b.idx.data(),
                                    b.nt(), &m);

    SurfaceMesh sm;
    std::vector<SurfaceMesh::Vertex_index> vs;
    for (size_t i = 0; i < b.nv(); ++i)
        vs.push_back(sm.add_vertex(Epick::Point_3(b.pos[3 * i], b.pos[3 * i + 1], b.pos[3 * i + 2])));
    bool built = true;
    for (size_t t = 0; t < b.nt(); ++t)
        built &= sm.add_face(vs[b.idx[3 * t]], vs[b.idx[3 * t + 1]], vs[b.idx[3 * t + 2]]) !=
                 SurfaceMesh::null_face();
    const bool cgal_closed = built && CGAL::is_closed(sm);
    const bool welded_closed = geometrically_closed(b);
    if (!cgal_closed && !welded_closed) {
        // Really open: the moments depend on the reference point and CGAL's volume and
        // centroid require a closed mesh, so there is nothing to compare against.
        std::printf("  CGAL refuses %s (%s, open even with coincident vertices welded); library "
                    "status %d (%s)",
                    name.c_str(), built ? "not closed" : "non-manifold", (int)st, sm_status_message(st));
        if (st == SM_OK)
            std::printf(", volume %.9g (%s basis, boundary loops closed by fans)", m.volume,
                        m.basis == SM_BASIS_VOLUME ? "volume" : "surface");
        std::printf("\n");
        CHECK(st == SM_OK || st == SM_ERR_NO_VOLUME);
        return;
    }
    CHECK_STATUS(st, SM_OK);
    if (st != SM_OK) return;
    CHECK(m.basis == SM_BASIS_VOLUME);

    double cgal_volume = 0;
    Epick::Point_3 cgal_centre;
    if (cgal_closed) {
        cgal_volume = CGAL::Polygon_mesh_processing::volume(sm);
        cgal_centre = CGAL::Polygon_mesh_processing::centroid(sm);
    } else {
        // OpenMesh's reader splits non-manifold ("complex") vertices into coincident copies, so
        // CGAL sees boundaries in a solid that is closed once welded. PMP::volume refuses it;
        // its definition, the sum of CGAL::volume(origin, p, q, r), still applies.
        std::printf("  CGAL::is_closed is false (OpenMesh split complex vertices: %zu vertices as "
                    "loaded), but the mesh is closed welded: per-triangle CGAL::volume sums used\n",
                    b.nv());
        Epick::Point_3 o(0, 0, 0);
        double c[3] = {0, 0, 0};
        for (auto f : sm.faces()) {
            auto h = sm.halfedge(f);
            auto p0 = sm.point(sm.target(h)), p1 = sm.point(sm.target(sm.next(h))),
                 p2 = sm.point(sm.source(h));
            double v = CGAL::volume(o, p0, p1, p2);
            cgal_volume += v;
            for (int k = 0; k < 3; ++k) c[k] += v * (p0[k] + p1[k] + p2[k]) / 4;
        }
        cgal_centre = Epick::Point_3(c[0] / cgal_volume, c[1] / cgal_volume, c[2] / cgal_volume);
    }
    auto t0 = std::chrono::steady_clock::now();
    ExactMoments ex = exact_moments(b);
    double exact_time = seconds_since(t0);

    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (size_t i = 0; i < b.nv(); ++i)
        for (int k = 0; k < 3; ++k) {
            lo[k] = std::min(lo[k], b.pos[3 * i + k]);
            hi[k] = std::max(hi[k], b.pos[3 * i + k]);
        }
    double diag = std::sqrt((hi[0] - lo[0]) * (hi[0] - lo[0]) + (hi[1] - lo[1]) * (hi[1] - lo[1]) +
                            (hi[2] - lo[2]) * (hi[2] - lo[2]));

    std::printf("  volume lib %.17g signed %.17g | CGAL %.17g | exact %.17g (exact sums %.1f s)\n",
                m.volume, m.signed_volume, cgal_volume, ex.signed_volume, exact_time);
    // CGAL's volume is signed like the winding (horse.obj winds inwards); ours is |V|.
    if (!built) std::printf("  CGAL Surface_mesh rejected faces: comparing with the exact sums only\n");
    CHECK(!built || rel_close(m.volume, std::fabs(cgal_volume), std::fabs(cgal_volume)));
    CHECK(!built || rel_close(m.signed_volume, cgal_volume, std::fabs(cgal_volume)));
    CHECK(rel_close(m.signed_volume, ex.signed_volume, std::fabs(ex.signed_volume)));
    double cc[3] = {cgal_centre.x(), cgal_centre.y(), cgal_centre.z()};
    double worst_centre = 0, worst_second = 0;
    double scale2 = std::max({std::fabs(ex.second[0][0]), std::fabs(ex.second[1][1]),
                              std::fabs(ex.second[2][2])});
    for (int i = 0; i < 3; ++i) {
        // Centre coordinates may be near 0: relative to the mesh size.
        CHECK(!built || rel_close(m.centre[i], cc[i], diag));
        CHECK(rel_close(m.centre[i], ex.centre[i], diag));
        worst_centre = std::max(worst_centre, std::fabs(m.centre[i] - ex.centre[i]) / diag);
        for (int j = 0; j < 3; ++j) {
            // Off-diagonal moments may be near 0: relative to the largest diagonal one.
            CHECK(rel_close(m.second[i][j], ex.second[i][j], scale2));
            worst_second =
                std::max(worst_second, std::fabs(m.second[i][j] - ex.second[i][j]) / scale2);
        }
    }
    std::printf("  worst relative deviation from exact: centre %.2e, second moments %.2e\n",
                worst_centre, worst_second);

    // The frame: orthonormal, right-handed rows, eigenvalues of `second`, decreasing.
    for (int k = 0; k < 3; ++k) {
        const double* w = m.axes[k];
        CHECK(std::fabs(w[0] * w[0] + w[1] * w[1] + w[2] * w[2] - 1) < 1e-12);
        double sw[3];
        for (int i = 0; i < 3; ++i)
            sw[i] = m.second[i][0] * w[0] + m.second[i][1] * w[1] + m.second[i][2] * w[2];
        double rayleigh = w[0] * sw[0] + w[1] * sw[1] + w[2] * sw[2];
        CHECK(rel_close(rayleigh, m.eigenvalues[k], scale2));
        if (k > 0) CHECK(m.eigenvalues[k] <= m.eigenvalues[k - 1]);
    }
    const double *w1 = m.axes[0], *w2 = m.axes[1], *w3 = m.axes[2];
    CHECK(std::fabs(w1[1] * w2[2] - w1[2] * w2[1] - w3[0]) < 1e-12);
    CHECK(std::fabs(w1[2] * w2[0] - w1[0] * w2[2] - w3[1]) < 1e-12);
    CHECK(std::fabs(w1[0] * w2[1] - w1[1] * w2[0] - w3[2]) < 1e-12);

    // The f32 entry point on float-rounded input, strided with a padding float, equals the
    // f64 entry point on the same rounded values.
    std::vector<float> f(4 * b.nv());
    std::vector<double> rounded(3 * b.nv());
    for (size_t i = 0; i < b.nv(); ++i)
        for (int k = 0; k < 3; ++k) rounded[3 * i + k] = f[4 * i + k] = (float)b.pos[3 * i + k];
    SmMoments mf, md;
    CHECK_STATUS(sm_volume_moments_f32(f.data(), b.nv(), 4 * sizeof(float), b.idx.data(), b.nt(), &mf),
                 SM_OK);
    CHECK_STATUS(sm_volume_moments(rounded.data(), b.nv(), 3 * sizeof(double), b.idx.data(), b.nt(), &md),
                 SM_OK);
    CHECK(same_moments(mf, md));
}

// ---------------------------------------------------------------------------------------
// Round trips and attacks.

std::vector<uint8_t> detect(const Buffers& b, const SmParams& p, double* margin = nullptr,
                            SmStatus* status = nullptr) {
    std::vector<uint8_t> bits(p.bits, 0xFF);
    double mm = NAN;
    SmStatus s = sm_detect(b.pos.data(), b.nv(), 3 * sizeof(double), b.idx.data(), b.nt(),
                           (const uint8_t*)kKey, kKeyLen, &p, bits.size(), bits.data(), nullptr, &mm);
    if (margin) *margin = mm;
    if (status) *status = s;
    return bits;
}

struct Attack {
    const char* name;
    std::function<void(OMesh&)> apply;
    size_t max_errors;  // what the method reliably survives, measured (see README)
};

double bbox_diagonal(const OMesh& m, OMesh::Point* lo_out = nullptr, OMesh::Point* hi_out = nullptr) {
    OMesh::Point lo(INFINITY, INFINITY, INFINITY), hi(-INFINITY, -INFINITY, -INFINITY);
    for (auto v : m.vertices()) {
        lo.minimize(m.point(v));
        hi.maximize(m.point(v));
    }
    if (lo_out) *lo_out = lo;
    if (hi_out) *hi_out = hi;
    return (hi - lo).norm();
}

void smooth(OMesh& m) {
    OpenMesh::Smoother::JacobiLaplaceSmootherT<OMesh> s(m);
    s.initialize(OpenMesh::Smoother::SmootherT<OMesh>::Tangential_and_Normal,
                 OpenMesh::Smoother::SmootherT<OMesh>::C0);
    s.smooth(1);
}

void decimate(OMesh& m) {
    OpenMesh::Decimater::DecimaterT<OMesh> d(m);
    OpenMesh::Decimater::ModQuadricT<OMesh>::Handle quadric;
    d.add(quadric);
    d.module(quadric).unset_max_err();
    d.initialize();
    d.decimate_to((size_t)std::lround(0.9 * (double)m.n_vertices()));
    m.garbage_collection();
}

void quantise(OMesh& m) {
    OMesh::Point lo, hi;
    bbox_diagonal(m, &lo, &hi);
    const double levels = (1 << 10) - 1;
    for (auto v : m.vertices()) {
        OMesh::Point p = m.point(v);
        for (int k = 0; k < 3; ++k) {
            double ext = hi[k] - lo[k];
            p[k] = lo[k] + std::round((p[k] - lo[k]) / ext * levels) / levels * ext;
        }
        m.set_point(v, p);
    }
}

void add_noise(OMesh& m) {
    double a = 0.0005 * bbox_diagonal(m);
    std::mt19937_64 rng(20090101);
    std::uniform_real_distribution<double> u(-a, a);
    for (auto v : m.vertices()) {
        OMesh::Point p = m.point(v);
        for (int k = 0; k < 3; ++k) p[k] += u(rng);
        m.set_point(v, p);
    }
}

SmParams paper_params() {
    SmParams p;
    sm_params_default(&p);
    return p;
}

void test_roundtrip(const std::string& name, bool attacks) {
    OMesh om = load(name);
    Buffers b = buffers_of(om);
    SmParams p = paper_params();
    std::vector<uint8_t> payload = random_bits(p.bits, 64);
    std::vector<double> marked(b.pos.size(), -1.0);
    SmEmbedReport report;
    auto t0 = std::chrono::steady_clock::now();
    CHECK_STATUS(sm_embed(b.pos.data(), b.nv(), 3 * sizeof(double), b.idx.data(), b.nt(),
                          (const uint8_t*)kKey, kKeyLen, payload.data(), payload.size(), &p,
                          marked.data(), &report),
                 SM_OK);
    std::printf("  %s: embed %.1f s, bits %zu, capacity %zu, iterations %zu, min margin %.3f, "
                "converged %d\n",
                name.c_str(), seconds_since(t0), report.bits, report.capacity, report.iterations,
                report.min_margin, (int)report.converged);
    Buffers wm{marked, b.idx};
    double margin = 0;
    SmStatus st;
    std::vector<uint8_t> got = detect(wm, p, &margin, &st);
    CHECK_STATUS(st, SM_OK);
    size_t e = bit_errors(got, payload);
    std::printf("  %-28s bit errors %2zu / %zu (min margin %.3f)\n", "no attack", e, p.bits, margin);
    CHECK(e == 0);
    // The original carries no such watermark: about half the bits differ.
    std::vector<uint8_t> orig = detect(b, p, nullptr, &st);
    std::printf("  %-28s bit errors %2zu / %zu (status %d)\n", "unmarked original",
                st == SM_OK ? bit_errors(orig, payload) : p.bits, p.bits, (int)st);
    if (!attacks) return;

    // Bounds from measurements on bunny, horse and rocker-arm (0 errors after quantisation
    // and noise with margins >= 1.2; 0-3 after decimation; 11-20 after one smoothing step, to
    // which the paper's method is fragile, so smoothing is reported, not asserted).
    const std::vector<Attack> list = {
        {"Jacobi Laplace smoothing x1", smooth, p.bits},
        {"quadric decimation to 90%", decimate, 6},
        {"10-bit quantisation", quantise, 0},
        {"uniform noise 0.05% diag", add_noise, 0},
    };
    for (const Attack& a : list) {
        OMesh attacked = om;
        set_positions(attacked, marked);
        a.apply(attacked);
        Buffers ab = buffers_of(attacked);
        std::vector<uint8_t> bits = detect(ab, p, &margin, &st);
        if (st != SM_OK) {
            std::printf("  %-28s detection failed: %s\n", a.name, sm_status_message(st));
            CHECK(a.max_errors >= p.bits);
            continue;
        }
        e = bit_errors(bits, payload);
        std::printf("  %-28s bit errors %2zu / %zu (min margin %.3f, %zu vertices)\n", a.name, e,
                    p.bits, margin, ab.nv());
        CHECK(e <= a.max_errors);
    }
}

// f32 positions interleaved with a float normal: stride 24 bytes; embedding in place.
void test_roundtrip_f32(const std::string& name) {
    OMesh om = load(name);
    om.request_vertex_normals();
    om.request_face_normals();
    om.update_normals();
    Buffers b = buffers_of(om);
    std::vector<float> vbuf(6 * b.nv());
    for (auto v : om.vertices()) {
        size_t i = (size_t)v.idx();
        auto n = om.normal(v);
        for (int k = 0; k < 3; ++k) {
            vbuf[6 * i + k] = (float)b.pos[3 * i + k];
            vbuf[6 * i + 3 + k] = (float)n[k];
        }
    }
    const std::vector<float> before = vbuf;
    const size_t stride = 6 * sizeof(float);
    SmParams p = paper_params();
    std::vector<uint8_t> payload = random_bits(p.bits, 32);
    SmEmbedReport report;
    auto t0 = std::chrono::steady_clock::now();
    CHECK_STATUS(sm_embed_f32(vbuf.data(), b.nv(), stride, b.idx.data(), b.nt(), (const uint8_t*)kKey,
                              kKeyLen, payload.data(), payload.size(), &p, vbuf.data(), &report),
                 SM_OK);
    size_t moved = 0, normals_changed = 0;
    for (size_t i = 0; i < b.nv(); ++i)
        for (int k = 0; k < 3; ++k) {
            moved += vbuf[6 * i + k] != before[6 * i + k];
            normals_changed += std::memcmp(&vbuf[6 * i + 3 + k], &before[6 * i + 3 + k], sizeof(float)) != 0;
        }
    std::printf("  %s f32 in place: embed %.1f s, %zu coordinates moved, min margin %.3f\n", name.c_str(),
                seconds_since(t0), moved, report.min_margin);
    CHECK(moved > 0);
    CHECK(normals_changed == 0);  // only xyz of each record is written
    std::vector<uint8_t> bits(p.bits, 0xFF);
    std::vector<double> ratios(p.bits, NAN);
    double margin = NAN;
    CHECK_STATUS(sm_detect_f32(vbuf.data(), b.nv(), stride, b.idx.data(), b.nt(), (const uint8_t*)kKey,
                               kKeyLen, &p, bits.size(), bits.data(), ratios.data(), &margin),
                 SM_OK);
    size_t e = bit_errors(bits, payload);
    std::printf("  f32 detection: bit errors %zu / %zu (min margin %.3f)\n", e, p.bits, margin);
    CHECK(e == 0);
    for (double r : ratios) CHECK(std::isfinite(r) && r >= 1.0);
}

// ---------------------------------------------------------------------------------------
// Threads: 8 concurrent embed + detect on small meshes equal sequential calls bit for bit.

SmParams small_params() {
    SmParams p = paper_params();
    p.bits = 16;
    p.patches = 24;
    return p;
}

struct Job {
    const Buffers* mesh;
    std::string key;
    std::vector<uint8_t> payload;
    std::vector<double> out;
    std::vector<uint8_t> bits;
    std::vector<double> ratios;
    SmStatus embed_status = SM_ERR_PANIC, detect_status = SM_ERR_PANIC;
};

void run_job(Job& j, const SmParams& p) {
    const Buffers& b = *j.mesh;
    j.out.assign(b.pos.size(), 0.0);
    j.bits.assign(p.bits, 0xFF);
    j.ratios.assign(p.bits, NAN);
    j.embed_status = sm_embed(b.pos.data(), b.nv(), 3 * sizeof(double), b.idx.data(), b.nt(),
                              (const uint8_t*)j.key.data(), j.key.size(), j.payload.data(),
                              j.payload.size(), &p, j.out.data(), nullptr);
    j.detect_status = sm_detect(j.out.data(), b.nv(), 3 * sizeof(double), b.idx.data(), b.nt(),
                                (const uint8_t*)j.key.data(), j.key.size(), &p, j.bits.size(),
                                j.bits.data(), j.ratios.data(), nullptr);
}

void test_threads() {
    const Buffers spot = buffers_of(load("spot.obj")), cow = buffers_of(load("cow.obj"));
    const SmParams p = small_params();
    const int n = 8;
    std::vector<Job> seq(n), par(n);
    for (int i = 0; i < n; ++i) {
        seq[i].mesh = i % 2 ? &cow : &spot;
        seq[i].key = "thread key " + std::to_string(i);
        seq[i].payload = random_bits(p.bits, 100 + i);
        par[i] = seq[i];
    }
    auto t0 = std::chrono::steady_clock::now();
    for (auto& j : seq) run_job(j, p);
    double t_seq = seconds_since(t0);
    t0 = std::chrono::steady_clock::now();
    std::vector<std::thread> threads;
    for (auto& j : par) threads.emplace_back([&j, &p] { run_job(j, p); });
    for (auto& t : threads) t.join();
    std::printf("  8 jobs: sequential %.1f s, 8 threads %.1f s\n", t_seq, seconds_since(t0));
    for (int i = 0; i < n; ++i) {
        CHECK_STATUS(seq[i].embed_status, SM_OK);
        CHECK_STATUS(seq[i].detect_status, SM_OK);
        CHECK_STATUS(par[i].embed_status, SM_OK);
        CHECK_STATUS(par[i].detect_status, SM_OK);
        CHECK(bit_errors(seq[i].bits, seq[i].payload) == 0);
        CHECK(seq[i].out.size() == par[i].out.size() &&
              std::memcmp(seq[i].out.data(), par[i].out.data(), seq[i].out.size() * sizeof(double)) == 0);
        CHECK(seq[i].bits == par[i].bits);
        CHECK(std::memcmp(seq[i].ratios.data(), par[i].ratios.data(), seq[i].ratios.size() * sizeof(double)) == 0);
    }
}

// In-place (aliased) embedding gives the out-of-place result exactly.
void test_inplace() {
    const Buffers spot = buffers_of(load("spot.obj"));
    const SmParams p = small_params();
    std::vector<uint8_t> payload = random_bits(p.bits, 7);
    std::vector<double> out(spot.pos.size()), inplace = spot.pos;
    CHECK_STATUS(sm_embed(spot.pos.data(), spot.nv(), 24, spot.idx.data(), spot.nt(), (const uint8_t*)kKey,
                          kKeyLen, payload.data(), payload.size(), &p, out.data(), nullptr),
                 SM_OK);
    CHECK_STATUS(sm_embed(inplace.data(), spot.nv(), 24, spot.idx.data(), spot.nt(), (const uint8_t*)kKey,
                          kKeyLen, payload.data(), payload.size(), &p, inplace.data(), nullptr),
                 SM_OK);
    CHECK(out == inplace);
    CHECK(out != spot.pos);
    std::vector<uint8_t> bits(p.bits);
    CHECK_STATUS(sm_detect(out.data(), spot.nv(), 24, spot.idx.data(), spot.nt(), (const uint8_t*)kKey,
                           kKeyLen, &p, bits.size(), bits.data(), nullptr, nullptr),
                 SM_OK);
    CHECK(bits == payload);
}

// "Is this my watermark?": sm_detect_verdict with an 8-bit check value (the CLI test's case:
// spot, 24 patches, payload a5 + 8 check bits, key "right").
void test_verdict() {
    const Buffers spot = buffers_of(load("spot.obj"));
    SmParams p = small_params();
    p.check_bits = 8;
    const char right[] = "right";
    const uint8_t* key = (const uint8_t*)right;
    const size_t key_len = sizeof right - 1;
    std::vector<uint8_t> payload = {1, 0, 1, 0, 0, 1, 0, 1};
    std::vector<double> out(spot.pos.size());
    CHECK_STATUS(sm_embed(spot.pos.data(), spot.nv(), 24, spot.idx.data(), spot.nt(), key,
                          key_len, payload.data(), payload.size(), &p, out.data(), nullptr),
                 SM_OK);
    std::vector<uint8_t> bits(p.bits, 0xFF);
    SmDetection d;
    CHECK_STATUS(sm_detect_verdict(out.data(), spot.nv(), 24, spot.idx.data(), spot.nt(), key,
                                   key_len, &p, bits.size(), bits.data(), nullptr, &d),
                 SM_OK);
    CHECK(d.verdict == SM_VERDICT_FOUND && d.check == 1 && d.payload_bits == 8);
    // Every payload length is a hypothesis: 2^-8 + 2^-9 + ... + 2^-15 < 2^-7.
    CHECK(d.p_false > std::ldexp(1.0, -8) && d.p_false < std::ldexp(1.0, -7));
    CHECK(d.p_score <= 1e-4 && d.min_margin > 1.0);
    CHECK(std::equal(payload.begin(), payload.end(), bits.begin()));
    std::printf("  own key: found, score %.3f, p_score %.3g, p_false %.3g\n", d.score, d.p_score, d.p_false);
    const char other[] = "another key";
    SmDetection w;
    CHECK_STATUS(sm_detect_verdict(out.data(), spot.nv(), 24, spot.idx.data(), spot.nt(), (const uint8_t*)other,
                                   sizeof other - 1, &p, bits.size(), bits.data(), nullptr, &w),
                 SM_OK);
    CHECK(w.verdict == SM_VERDICT_NOT_FOUND && w.check == 0 && w.p_false == 1.0);
    // The result is required; on error nothing is written.
    std::vector<uint8_t> sentinel(p.bits, 7);
    CHECK_STATUS(sm_detect_verdict(out.data(), spot.nv(), 24, spot.idx.data(), spot.nt(), key,
                                   key_len, &p, sentinel.size(), sentinel.data(), nullptr, nullptr),
                 SM_ERR_NULL_POINTER);
    CHECK(sentinel == std::vector<uint8_t>(p.bits, 7));
    // Check bits that leave no payload are refused.
    SmParams bad = p;
    bad.check_bits = p.bits;
    SmDetection untouched = w;
    CHECK_STATUS(sm_detect_verdict(out.data(), spot.nv(), 24, spot.idx.data(), spot.nt(), key,
                                   key_len, &bad, sentinel.size(), sentinel.data(), nullptr, &untouched),
                 SM_ERR_INVALID_PARAMETER);
    CHECK(std::memcmp(&untouched, &w, sizeof w) == 0 && sentinel == std::vector<uint8_t>(p.bits, 7));
}

// Progress callback and cancellation, sm_params_auto and sm_detect_auto (spot, 24 patches).
struct ProgressLog {
    std::vector<SmProgress> reports;
    size_t stop_after = SIZE_MAX;  // return 0 at this report
    std::thread::id caller;
    int concurrent = 0, max_concurrent = 0;
};

extern "C" int log_progress(void* user, const SmProgress* p) {
    ProgressLog* log = static_cast<ProgressLog*>(user);
    log->max_concurrent = std::max(log->max_concurrent, ++log->concurrent);
    log->reports.push_back(*p);
    const bool go_on = log->reports.size() <= log->stop_after;
    --log->concurrent;
    return go_on ? 1 : 0;
}

void test_progress() {
    const Buffers spot = buffers_of(load("spot.obj"));
    const char k[] = "progress";
    const uint8_t* key = (const uint8_t*)k;
    const size_t key_len = sizeof k - 1;
    SmParams p = small_params();
    std::vector<uint8_t> payload(p.bits);
    for (size_t i = 0; i < payload.size(); ++i) payload[i] = (i * 7 + 3) % 5 < 2;
    std::vector<double> plain(spot.pos.size()), heard(spot.pos.size());
    CHECK_STATUS(sm_embed(spot.pos.data(), spot.nv(), 24, spot.idx.data(), spot.nt(), key, key_len,
                          payload.data(), payload.size(), &p, plain.data(), nullptr),
                 SM_OK);
    ProgressLog log;
    SmParams q = p;
    q.progress = log_progress;
    q.progress_user_data = &log;
    CHECK_STATUS(sm_embed(spot.pos.data(), spot.nv(), 24, spot.idx.data(), spot.nt(), key, key_len,
                          payload.data(), payload.size(), &q, heard.data(), nullptr),
                 SM_OK);
    // Listening changes nothing; reports are serialised, ordered within a stage, complete.
    CHECK(heard == plain);
    CHECK(log.max_concurrent == 1);
    CHECK(!log.reports.empty() && log.reports.front().stage == SM_STAGE_SEGMENT);
    size_t patch_stages = 0;
    for (size_t i = 0; i < log.reports.size(); ++i) {
        const SmProgress& r = log.reports[i];
        CHECK(r.done <= r.total && r.level == 0);
        if (r.done == 0) {
            if (r.stage == SM_STAGE_PATCHES) ++patch_stages;
        } else {
            CHECK(i > 0 && log.reports[i - 1].stage == r.stage && log.reports[i - 1].done + 1 == r.done);
        }
    }
    CHECK(patch_stages >= 2);  // at least two rounds of the embedding loop
    CHECK(log.reports.back().stage == SM_STAGE_PATCHES && log.reports.back().done == log.reports.back().total);
    std::printf("  embed: %zu reports over %zu rounds\n", log.reports.size(), patch_stages);
    // Cancel at the 5th report: SM_ERR_CANCELLED, no report after it, output untouched.
    ProgressLog stop;
    stop.stop_after = 4;
    q.progress_user_data = &stop;
    std::vector<double> untouched(spot.pos.size(), 42.0);
    CHECK_STATUS(sm_embed(spot.pos.data(), spot.nv(), 24, spot.idx.data(), spot.nt(), key, key_len,
                          payload.data(), payload.size(), &q, untouched.data(), nullptr),
                 SM_ERR_CANCELLED);
    CHECK(stop.reports.size() == 5);
    CHECK(std::all_of(untouched.begin(), untouched.end(), [](double x) { return x == 42.0; }));
    std::vector<uint8_t> bits(p.bits, 9);
    ProgressLog stop_detect;
    stop_detect.stop_after = 0;
    q.progress_user_data = &stop_detect;
    CHECK_STATUS(sm_detect(plain.data(), spot.nv(), 24, spot.idx.data(), spot.nt(), key, key_len, &q,
                           bits.size(), bits.data(), nullptr, nullptr),
                 SM_ERR_CANCELLED);
    CHECK(bits == std::vector<uint8_t>(p.bits, 9));
    CHECK(std::strcmp(sm_status_message(SM_ERR_CANCELLED), "cancelled by the progress callback") == 0);

    // The automatic preset: the paper's below ~50,000 vertices, more patches per bit above.
    SmParams a;
    CHECK_STATUS(sm_params_auto(spot.nv(), 64, &a), SM_OK);
    CHECK(a.patches == 70 && a.layers == 2 && a.repeats == 1 && a.bits == 64);
    CHECK_STATUS(sm_params_auto(140000, 64, &a), SM_OK);
    CHECK(a.patches == 280 && a.layers == 8 && a.repeats == 4 && a.progress == nullptr);
    CHECK_STATUS(sm_params_auto(140000, 0, &a), SM_ERR_INVALID_PARAMETER);
    CHECK_STATUS(sm_params_auto(140000, 64, nullptr), SM_ERR_NULL_POINTER);
    // sm_detect_auto reads rocker-arm's own level (0: the paper's 70 patches, here 8 bits
    // with 8 patches each) with the base's bits and check bits, and reports the parameters it
    // used; the base's patches do not matter.
    const Buffers rocker = buffers_of(load("rocker-arm.obj"));
    SmParams base;
    CHECK_STATUS(sm_params_auto(rocker.nv(), 8, &base), SM_OK);
    CHECK(base.patches == 70 && base.repeats == 8);
    base.check_bits = 4;
    std::vector<uint8_t> pay4 = {1, 0, 0, 1};
    std::vector<double> marked(rocker.pos.size());
    CHECK_STATUS(sm_embed(rocker.pos.data(), rocker.nv(), 24, rocker.idx.data(), rocker.nt(), key, key_len,
                          pay4.data(), pay4.size(), &base, marked.data(), nullptr),
                 SM_OK);
    SmParams probe = base;
    probe.patches = 12345;
    ProgressLog levels;
    probe.progress = log_progress;
    probe.progress_user_data = &levels;
    std::vector<uint8_t> got(8, 9);
    SmDetection d;
    SmParams used;
    // An output SmParams is written to its own struct_size: that of this header, here.
    CHECK_STATUS(sm_params_default(&used), SM_OK);
    CHECK_STATUS(sm_detect_auto(marked.data(), rocker.nv(), 24, rocker.idx.data(), rocker.nt(), key, key_len,
                                &probe, got.size(), got.data(), nullptr, &d, &used),
                 SM_OK);
    CHECK(std::equal(pay4.begin(), pay4.end(), got.begin()));
    CHECK(d.check == 1 && d.payload_bits == 4 && d.verdict == SM_VERDICT_FOUND);
    CHECK(used.patches == 70 && used.layers == 2 && used.bits == 8 && used.check_bits == 4 && used.repeats == 8);
    CHECK(used.progress == log_progress && used.progress_user_data == &levels);
    CHECK(!levels.reports.empty());
    for (const SmProgress& r : levels.reports) CHECK(r.level <= 1);
    // Cho methods have no ladder.
    probe.method = SM_METHOD_CHO_MEAN;
    CHECK_STATUS(sm_detect_auto(marked.data(), rocker.nv(), 24, rocker.idx.data(), rocker.nt(), key, key_len,
                                &probe, got.size(), got.data(), nullptr, &d, nullptr),
                 SM_ERR_INVALID_PARAMETER);
}

// ---------------------------------------------------------------------------------------
// Bad inputs: the status, and output buffers untouched.

const double kCube[8][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0},
                            {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}};
const uint32_t kCubeFaces[12][3] = {{0, 2, 1}, {0, 3, 2}, {4, 5, 6}, {4, 6, 7}, {0, 1, 5}, {0, 5, 4},
                                    {1, 2, 6}, {1, 6, 5}, {2, 3, 7}, {2, 7, 6}, {3, 0, 4}, {3, 4, 7}};

Buffers cube() {
    Buffers b;
    b.pos.assign(&kCube[0][0], &kCube[0][0] + 24);
    b.idx.assign(&kCubeFaces[0][0], &kCubeFaces[0][0] + 36);
    return b;
}

// A flat n x n grid: plenty of vertices, no volume.
Buffers grid(int n) {
    Buffers b;
    for (int y = 0; y < n; ++y)
        for (int x = 0; x < n; ++x) b.pos.insert(b.pos.end(), {(double)x, (double)y, 0.0});
    for (int y = 0; y + 1 < n; ++y)
        for (int x = 0; x + 1 < n; ++x) {
            uint32_t a = y * n + x, c = a + n;
            b.idx.insert(b.idx.end(), {a, a + 1, c + 1, a, c + 1, c});
        }
    return b;
}

const uint8_t kSentinelByte = 0xA5;

template <class T>
struct Guarded {
    std::vector<T> buf;
    explicit Guarded(size_t n) : buf(n) { std::memset((void*)buf.data(), kSentinelByte, n * sizeof(T)); }
    T* data() { return buf.data(); }
    bool untouched() const {
        const unsigned char* p = (const unsigned char*)buf.data();
        for (size_t i = 0; i < buf.size() * sizeof(T); ++i)
            if (p[i] != kSentinelByte) return false;
        return true;
    }
};

// Calls sm_embed on `b` with overrides; checks the status and that nothing was written.
struct EmbedCall {
    const double* pos;
    size_t nv, stride;
    const uint32_t* idx;
    size_t nt;
    const uint8_t* key;
    size_t key_len;
    const uint8_t* payload;
    size_t bits;
    const SmParams* params;
    bool null_out = false;
};

EmbedCall embed_call(const Buffers& b, const std::vector<uint8_t>& payload, const SmParams* p) {
    return EmbedCall{b.pos.data(), b.nv(), 24, b.idx.data(), b.nt(), (const uint8_t*)kKey,
                     kKeyLen, payload.data(), payload.size(), p};
}

void expect_embed(const char* what, const EmbedCall& c, SmStatus expected) {
    size_t n = std::max<size_t>(c.nv, 1);
    if (n > (1u << 24)) n = 1u << 24;  // overflow cases: the call must not touch it anyway
    Guarded<double> out(3 * n);
    Guarded<SmEmbedReport> report(1);
    SmStatus s = sm_embed(c.pos, c.nv, c.stride, c.idx, c.nt, c.key, c.key_len, c.payload, c.bits,
                          c.params, c.null_out ? nullptr : out.data(), report.data());
    bool ok = s == expected && out.untouched() && report.untouched();
    std::printf("  %-44s -> %-2d %-52s %s\n", what, (int)s, sm_status_message(s), ok ? "ok" : "FAILED");
    if (!ok) ++g_failures;
}

void test_bad_inputs() {
    const Buffers c = cube(), flat = grid(40), spot = buffers_of(load("spot.obj"));
    const SmParams def = paper_params();
    SmParams small = small_params();
    std::vector<uint8_t> pay64 = random_bits(64, 1), pay16 = random_bits(16, 2);

    // Pointers.
    EmbedCall e = embed_call(spot, pay16, &small);
    e.pos = nullptr;
    expect_embed("positions NULL", e, SM_ERR_NULL_POINTER);
    e = embed_call(spot, pay16, &small);
    e.idx = nullptr;
    expect_embed("indices NULL", e, SM_ERR_NULL_POINTER);
    e = embed_call(spot, pay16, &small);
    e.null_out = true;
    expect_embed("output NULL", e, SM_ERR_NULL_POINTER);
    e = embed_call(spot, pay16, &small);
    e.key = nullptr;
    expect_embed("key NULL, length 25", e, SM_ERR_NULL_POINTER);
    e = embed_call(spot, pay16, &small);
    e.payload = nullptr;
    expect_embed("payload NULL, 16 bits", e, SM_ERR_NULL_POINTER);
    // Counts and strides.
    e = embed_call(spot, pay16, &small);
    e.nv = std::numeric_limits<size_t>::max() / 16;
    expect_embed("vertex_count * stride overflows", e, SM_ERR_BAD_COUNT);
    e = embed_call(spot, pay16, &small);
    e.nt = std::numeric_limits<size_t>::max() / 3 + 1;
    expect_embed("triangle_count * 3 overflows", e, SM_ERR_BAD_COUNT);
    e = embed_call(spot, pay16, &small);
    e.nt = std::numeric_limits<size_t>::max() / 8;
    expect_embed("triangle bytes overflow", e, SM_ERR_BAD_COUNT);
    e = embed_call(spot, pay16, &small);
    e.stride = 16;
    expect_embed("stride 16 < 3 doubles", e, SM_ERR_BAD_COUNT);
    e = embed_call(spot, pay16, &small);
    e.nv = 0;
    e.pos = nullptr;
    expect_embed("0 vertices", e, SM_ERR_EMPTY_MESH);
    e = embed_call(spot, pay16, &small);
    e.nt = 0;
    expect_embed("0 triangles", e, SM_ERR_EMPTY_MESH);
    // Mesh contents.
    Buffers bad = spot;
    bad.idx[3 * 100 + 1] = (uint32_t)bad.nv();
    expect_embed("index == vertex_count", embed_call(bad, pay16, &small), SM_ERR_INDEX_OUT_OF_RANGE);
    bad = spot;
    bad.pos[3 * 7 + 2] = NAN;
    expect_embed("NaN coordinate", embed_call(bad, pay16, &small), SM_ERR_NON_FINITE);
    bad = spot;
    bad.pos[3 * 9] = -INFINITY;
    expect_embed("-inf coordinate", embed_call(bad, pay16, &small), SM_ERR_NON_FINITE);
    bad = spot;
    for (size_t i = 0; i < bad.nv(); ++i) bad.pos[3 * i + 1] = bad.pos[3 * i + 2] = 0;  // all on a line
    expect_embed("all triangles degenerate", embed_call(bad, pay16, &small), SM_ERR_DEGENERATE);
    expect_embed("cube, 64 bits", embed_call(c, pay64, &def), SM_ERR_TOO_FEW_VERTICES);
    SmParams cap = small;
    cap.bits = 40;
    std::vector<uint8_t> pay40 = random_bits(40, 3);
    expect_embed("40 bits on 24 patches", embed_call(spot, pay40, &cap), SM_ERR_CAPACITY);
    expect_embed("payload 16 bits, params 64", embed_call(spot, pay16, &def), SM_ERR_PAYLOAD_LENGTH);
    // params NULL: the library's defaults, which take 1 to 64 (and longer) payload bits
    const std::vector<uint8_t> none;
    expect_embed("payload 0 bits, params NULL (the defaults)", embed_call(spot, none, nullptr),
                 SM_ERR_PAYLOAD_LENGTH);
    e = embed_call(spot, pay16, &small);
    e.key_len = 0;
    expect_embed("empty key", e, SM_ERR_EMPTY_KEY);
    e.key = nullptr;
    expect_embed("empty key, NULL", e, SM_ERR_EMPTY_KEY);
    SmParams inv = small;
    inv.strength = 0.5;
    expect_embed("strength 0.5", embed_call(spot, pay16, &inv), SM_ERR_INVALID_PARAMETER);
    inv = small;
    inv.alpha = 0.7;
    expect_embed("alpha 0.7", embed_call(spot, pay16, &inv), SM_ERR_INVALID_PARAMETER);
    inv = small;
    inv.layers = 0;
    expect_embed("layers 0", embed_call(spot, pay16, &inv), SM_ERR_INVALID_PARAMETER);
    inv = small;
    inv.threshold = NAN;
    expect_embed("threshold NaN", embed_call(spot, pay16, &inv), SM_ERR_INVALID_PARAMETER);
    std::vector<uint8_t> pay2 = pay16;
    pay2[3] = 2;
    expect_embed("payload byte 2", embed_call(spot, pay2, &small), SM_ERR_INVALID_PARAMETER);

    // f32 embedding.
    {
        std::vector<float> f(3 * spot.nv());
        for (size_t i = 0; i < f.size(); ++i) f[i] = (float)spot.pos[i];
        f[5] = INFINITY;
        Guarded<float> out(f.size());
        CHECK_STATUS(sm_embed_f32(f.data(), spot.nv(), 12, spot.idx.data(), spot.nt(), (const uint8_t*)kKey,
                                  kKeyLen, pay16.data(), 16, &small, out.data(), nullptr),
                     SM_ERR_NON_FINITE);
        CHECK(out.untouched());
        f[5] = 0;
        CHECK_STATUS(sm_embed_f32(f.data(), spot.nv(), 8, spot.idx.data(), spot.nt(), (const uint8_t*)kKey,
                                  kKeyLen, pay16.data(), 16, &small, out.data(), nullptr),
                     SM_ERR_BAD_COUNT);
        CHECK(out.untouched());
        std::printf("  f32 embed: +inf coordinate, stride 8 checked\n");
    }

    // Detection.
    {
        Guarded<uint8_t> bits(64);
        Guarded<double> ratios(64), margin(1);
        auto det = [&](const Buffers& b, const SmParams* p, size_t n, const uint8_t* key, size_t kl,
                       bool null_bits) {
            return sm_detect(b.pos.data(), b.nv(), 24, b.idx.data(), b.nt(), key, kl, p, n,
                             null_bits ? nullptr : bits.data(), ratios.data(), margin.data());
        };
        const uint8_t* k = (const uint8_t*)kKey;
        CHECK_STATUS(det(spot, &small, 10, k, kKeyLen, false), SM_ERR_BUFFER_TOO_SMALL);
        CHECK_STATUS(det(spot, &def, 63, k, kKeyLen, false), SM_ERR_BUFFER_TOO_SMALL);
        // sm_detect gives bits without a verdict: without parameters there is nothing to read
        // (the key alone is sm_detect_verdict's, with params NULL).
        CHECK_STATUS(det(spot, nullptr, 64, k, kKeyLen, false), SM_ERR_NULL_POINTER);
        CHECK(bits.untouched());
        SmDetection kd;
        CHECK_STATUS(sm_detect_verdict(spot.pos.data(), spot.nv(), 24, spot.idx.data(), spot.nt(), k,
                                       kKeyLen, nullptr, 63, bits.data(), ratios.data(), &kd),
                     SM_ERR_BUFFER_TOO_SMALL);
        CHECK(bits.untouched());
        CHECK_STATUS(det(spot, &small, 16, k, kKeyLen, true), SM_ERR_NULL_POINTER);
        CHECK_STATUS(det(spot, &small, 16, k, 0, false), SM_ERR_EMPTY_KEY);
        CHECK_STATUS(det(spot, &inv, 16, k, kKeyLen, false), SM_ERR_INVALID_PARAMETER);
        CHECK_STATUS(det(c, &def, 64, k, kKeyLen, false), SM_ERR_TOO_FEW_VERTICES);
        CHECK_STATUS(det(spot, &cap, 40, k, kKeyLen, false), SM_ERR_CAPACITY);
        Buffers oob = spot;
        oob.idx[0] = 1u << 31;
        CHECK_STATUS(det(oob, &small, 16, k, kKeyLen, false), SM_ERR_INDEX_OUT_OF_RANGE);
        CHECK_STATUS(sm_detect(spot.pos.data(), std::numeric_limits<size_t>::max(), 24, spot.idx.data(),
                               spot.nt(), k, kKeyLen, &small, 16, bits.data(), nullptr, nullptr),
                     SM_ERR_BAD_COUNT);
        CHECK_STATUS(sm_detect(nullptr, spot.nv(), 24, spot.idx.data(), spot.nt(), k, kKeyLen, &small, 16,
                               bits.data(), nullptr, nullptr),
                     SM_ERR_NULL_POINTER);
        CHECK(bits.untouched());
        CHECK(ratios.untouched());
        CHECK(margin.untouched());
        std::printf("  detection: 10 bad calls checked\n");
    }

    // Moments and small functions.
    {
        Guarded<SmMoments> m(1);
        CHECK_STATUS(sm_volume_moments(c.pos.data(), c.nv(), 24, c.idx.data(), c.nt(), nullptr),
                     SM_ERR_NULL_POINTER);
        CHECK_STATUS(sm_volume_moments(c.pos.data(), c.nv(), 23, c.idx.data(), c.nt(), m.data()),
                     SM_ERR_BAD_COUNT);
        CHECK_STATUS(sm_volume_moments(c.pos.data(), c.nv(), 24, nullptr, c.nt(), m.data()),
                     SM_ERR_NULL_POINTER);
        Buffers deg = c;
        for (size_t i = 0; i < deg.nv(); ++i) deg.pos[3 * i + 2] = deg.pos[3 * i + 1] = 0;
        CHECK_STATUS(sm_volume_moments(deg.pos.data(), deg.nv(), 24, deg.idx.data(), deg.nt(), m.data()),
                     SM_ERR_DEGENERATE);
        std::vector<float> f(3 * c.nv());
        for (size_t i = 0; i < f.size(); ++i) f[i] = (float)c.pos[i];
        f[0] = NAN;
        CHECK_STATUS(sm_volume_moments_f32(f.data(), c.nv(), 12, c.idx.data(), c.nt(), m.data()),
                     SM_ERR_NON_FINITE);
        CHECK_STATUS(sm_volume_moments_f32(f.data(), c.nv(), 11, c.idx.data(), c.nt(), m.data()),
                     SM_ERR_BAD_COUNT);
        CHECK(m.untouched());
        CHECK_STATUS(sm_params_default(nullptr), SM_ERR_NULL_POINTER);
        SmMoments good;
        CHECK_STATUS(sm_volume_moments(c.pos.data(), c.nv(), 24, c.idx.data(), c.nt(), &good), SM_OK);
        CHECK(std::fabs(good.volume - 1) < 1e-12 && std::fabs(good.second[0][0] - 1.0 / 12) < 1e-12);
        // Unaligned, strided storage is accepted (no alignment requirement).
        std::vector<unsigned char> raw(1 + 25 * c.nv());
        for (size_t i = 0; i < c.nv(); ++i) std::memcpy(&raw[1 + 25 * i], &c.pos[3 * i], 24);
        SmMoments un;
        CHECK_STATUS(sm_volume_moments((const double*)(const void*)&raw[1], c.nv(), 25, c.idx.data(), c.nt(), &un),
                     SM_OK);
        CHECK(same_moments(un, good));
        // A sheet has no volume: the frame comes from surface moments, and says so.
        SmMoments sheet;
        CHECK_STATUS(sm_volume_moments(flat.pos.data(), flat.nv(), 24, flat.idx.data(), flat.nt(), &sheet),
                     SM_OK);
        CHECK(sheet.basis == SM_BASIS_SURFACE && std::fabs(sheet.volume - 39.0 * 39.0) < 1e-9);
        CHECK(good.basis == SM_BASIS_VOLUME);
        std::printf("  moments: 7 bad calls, unaligned stride 25, flat sheet (surface basis) checked\n");
    }
    {
        // Every status has its own message; unknown values are safe.
        std::map<std::string, int> seen;
        for (int s = SM_OK; s <= SM_ERR_PARAMS_STRUCT; ++s) {
            const char* msg = sm_status_message(s);
            CHECK(msg != nullptr && std::strlen(msg) > 0);
            CHECK(seen.emplace(msg, s).second);
        }
        CHECK(std::strcmp(sm_status_message(-1), "unknown status") == 0);
        CHECK(std::strcmp(sm_status_message(1000), "unknown status") == 0);
        CHECK(std::strlen(sm_version()) > 0);
        SmParams d;
        CHECK_STATUS(sm_params_default(&d), SM_OK);
        CHECK(d.patches == 70 && d.layers == 2 && d.bits == 64 && d.strength == 15 && d.threshold == 2.25 &&
              d.high_band == 0.7 && std::isnan(d.alpha) && d.memory_budget == (size_t{8} << 30));
        // The struct's own size: set by sm_params_default, checked by every function.
        CHECK(d.struct_size == sizeof(SmParams) && d.reserved == 0);
        const Buffers c = cube();
        std::vector<uint8_t> bits(64, 9);
        auto detect_with = [&](const SmParams& q) {
            return sm_detect(c.pos.data(), c.nv(), 24, c.idx.data(), c.nt(), (const uint8_t*)kKey, kKeyLen, &q,
                             bits.size(), bits.data(), nullptr, nullptr);
        };
        SmParams bad = d;
        bad.struct_size = 0;  // never filled
        CHECK_STATUS(detect_with(bad), SM_ERR_PARAMS_STRUCT);
        bad.struct_size = sizeof(SmParams) + 8;  // a newer header's
        CHECK_STATUS(detect_with(bad), SM_ERR_PARAMS_STRUCT);
        bad.struct_size = sizeof(SmParams) - 8;  // no layout ever had this size
        CHECK_STATUS(detect_with(bad), SM_ERR_PARAMS_STRUCT);
        bad = d;
        bad.reserved = 1;
        CHECK_STATUS(detect_with(bad), SM_ERR_PARAMS_STRUCT);
        CHECK(bits == std::vector<uint8_t>(64, 9));
        SmEmbedReport er;
        std::vector<double> out(c.pos.size(), -7.0);
        std::vector<uint8_t> pay(64, 1);
        bad.reserved = 0;
        bad.struct_size = 3;
        CHECK_STATUS(sm_embed(c.pos.data(), c.nv(), 24, c.idx.data(), c.nt(), (const uint8_t*)kKey, kKeyLen,
                              pay.data(), pay.size(), &bad, out.data(), &er),
                     SM_ERR_PARAMS_STRUCT);
        CHECK(out == std::vector<double>(c.pos.size(), -7.0));
        // sm_params_default_sized writes no more than the size it is given, and refuses the
        // sizes of layouts it does not know.
        std::vector<unsigned char> raw(sizeof(SmParams) + 64, 0xA5);
        CHECK_STATUS(sm_params_default_sized((SmParams*)(void*)raw.data(), sizeof(SmParams)), SM_OK);
        CHECK(std::all_of(raw.begin() + sizeof(SmParams), raw.end(), [](unsigned char b) { return b == 0xA5; }));
        std::vector<unsigned char> raw2(sizeof(SmParams) + 64, 0xA5);
        CHECK_STATUS(sm_params_default_sized((SmParams*)(void*)raw2.data(), sizeof(SmParams) + 8),
                     SM_ERR_PARAMS_STRUCT);
        CHECK_STATUS(sm_params_auto_sized(1000, 64, (SmParams*)(void*)raw2.data(), 12), SM_ERR_PARAMS_STRUCT);
        CHECK(std::all_of(raw2.begin(), raw2.end(), [](unsigned char b) { return b == 0xA5; }));
        std::printf("  statuses, messages, version %s, defaults, struct_size %zu checked\n", sm_version(),
                    sizeof(SmParams));
    }
    {
        // The table of methods: every SM_METHOD_* value is listed, 3 (formerly decoupled) is not.
        std::map<int, std::string> methods;
        SmMethodInfo info;
        for (size_t i = 0; i < sm_method_count(); ++i) {
            CHECK_STATUS(sm_method_info(i, &info), SM_OK);
            CHECK(info.name != nullptr && info.description != nullptr && std::strlen(info.description) > 0);
            CHECK(methods.emplace(info.method, info.name).second);
        }
        CHECK(methods.size() == 5 && methods[SM_METHOD_SPECTRAL] == "spectral" &&
              methods[SM_METHOD_CHO_MEAN] == "cho-mean" && methods[SM_METHOD_CHO_VAR] == "cho-var" &&
              methods[SM_METHOD_SURFACE] == "surface" &&
              methods[SM_METHOD_SURFACE_SYNC] == "surface-sync" && methods.count(3) == 0);
        CHECK_STATUS(sm_method_info(sm_method_count(), &info), SM_ERR_BAD_COUNT);
        CHECK_STATUS(sm_method_info(0, nullptr), SM_ERR_NULL_POINTER);
        std::printf("  %zu methods listed\n", sm_method_count());
    }
}

// The library's defaults: sm_embed_recommended chooses the method (surface-sync on rocker-arm)
// and 80 carriers for a 48-bit payload; sm_detect_any reads it back with only the key.
void test_defaults() {
    const Buffers m = buffers_of(load("rocker-arm.obj"));
    const char k[] = "defaults";
    const uint8_t* key = (const uint8_t*)k;
    const size_t key_len = sizeof k - 1;
    const std::vector<uint8_t> payload = random_bits(48, 21);
    std::vector<double> out(m.pos.size());
    SmEmbedReport rep;
    int32_t method = -1;
    size_t carriers = 0;
    SmParams used;
    CHECK_STATUS(sm_params_default(&used), SM_OK);
    auto t0 = std::chrono::steady_clock::now();
    CHECK_STATUS(sm_embed_recommended(m.pos.data(), m.nv(), 24, m.idx.data(), m.nt(), key, key_len,
                                      payload.data(), payload.size(), out.data(), &rep, &method, &carriers,
                                      &used),
                 SM_OK);
    std::printf("  sm_embed_recommended: method %d, %zu carriers, %.2f s\n", (int)method, carriers,
                seconds_since(t0));
    CHECK(method == SM_METHOD_SURFACE_SYNC && carriers == 80 && rep.bits == 80);
    CHECK(used.method == SM_METHOD_SURFACE_SYNC && used.bits == 80 && used.check_bits == SM_DEFAULT_CHECK_BITS);
    CHECK(out != m.pos);

    std::vector<uint8_t> found(SM_DETECT_ANY_MAX_PAYLOAD_BITS, 0xEE);
    SmDetection d;
    int32_t read_method = -1;
    size_t readings = 0;
    t0 = std::chrono::steady_clock::now();
    CHECK_STATUS(sm_detect_any(out.data(), m.nv(), 24, m.idx.data(), m.nt(), key, key_len, found.size(),
                               found.data(), &d, &read_method, &readings),
                 SM_OK);
    std::printf("  sm_detect_any, right key: %s, method %d, %zu payload bits, p_false %.2g over %zu readings, %.2f s\n",
                d.verdict == SM_VERDICT_FOUND ? "found" : "not found", (int)read_method, d.payload_bits,
                d.p_false, readings, seconds_since(t0));
    CHECK(d.verdict == SM_VERDICT_FOUND && d.check == 1 && d.payload_bits == 48);
    CHECK(read_method == SM_METHOD_SURFACE_SYNC && readings >= 12);
    CHECK(d.p_false > 0 && d.p_false < 3e-5);
    CHECK(std::equal(payload.begin(), payload.end(), found.begin()));
    CHECK(std::all_of(found.begin() + 48, found.end(), [](uint8_t b) { return b == 0xEE; }));

    // The same mark read as a named method with the parameters used.
    std::vector<uint8_t> carried(80, 9);
    SmDetection named;
    CHECK_STATUS(sm_detect_verdict(out.data(), m.nv(), 24, m.idx.data(), m.nt(), key, key_len, &used,
                                   carried.size(), carried.data(), nullptr, &named),
                 SM_OK);
    CHECK(named.verdict == SM_VERDICT_FOUND && named.payload_bits == 48);
    CHECK(std::equal(payload.begin(), payload.end(), carried.begin()));
    // sm_embed takes a payload shorter than bits - check_bits (zero padding): with the
    // parameters used it gives exactly the recommended embedding.
    std::vector<double> again(m.pos.size());
    CHECK_STATUS(sm_embed(m.pos.data(), m.nv(), 24, m.idx.data(), m.nt(), key, key_len, payload.data(),
                          payload.size(), &used, again.data(), nullptr),
                 SM_OK);
    CHECK(again == out);

    // Single precision.
    std::vector<float> out32(out.begin(), out.end());
    std::vector<uint8_t> found32(SM_DETECT_ANY_MAX_PAYLOAD_BITS, 0xEE);
    SmDetection d32;
    CHECK_STATUS(sm_detect_any_f32(out32.data(), m.nv(), 12, m.idx.data(), m.nt(), key, key_len,
                                   found32.size(), found32.data(), &d32, nullptr, nullptr),
                 SM_OK);
    CHECK(d32.verdict == SM_VERDICT_FOUND && d32.payload_bits == 48);
    CHECK(std::equal(payload.begin(), payload.end(), found32.begin()));

    // Another key: not found, p_false 1; the best guess is written.
    const char other[] = "another key";
    SmDetection w;
    int32_t w_method = -1;
    CHECK_STATUS(sm_detect_any(out.data(), m.nv(), 24, m.idx.data(), m.nt(), (const uint8_t*)other,
                               sizeof other - 1, found.size(), found.data(), &w, &w_method, &readings),
                 SM_OK);
    std::printf("  sm_detect_any, another key: %s, best guess method %d, %zu bits\n",
                w.verdict == SM_VERDICT_FOUND ? "found" : "not found", (int)w_method, w.payload_bits);
    CHECK(w.verdict == SM_VERDICT_NOT_FOUND && w.check == 0 && w.p_false == 1.0);

    // Bad calls: the documented status, nothing written.
    {
        Guarded<uint8_t> g(SM_DETECT_ANY_MAX_PAYLOAD_BITS);
        Guarded<SmDetection> gd(1);
        Guarded<int32_t> gm(1);
        Guarded<size_t> gr(1);
        auto any = [&](size_t cap, uint8_t* b, SmDetection* det, const uint8_t* kk, size_t kl) {
            return sm_detect_any(out.data(), m.nv(), 24, m.idx.data(), m.nt(), kk, kl, cap, b, det, gm.data(),
                                 gr.data());
        };
        CHECK_STATUS(any(SM_DETECT_ANY_MAX_PAYLOAD_BITS - 1, g.data(), gd.data(), key, key_len),
                     SM_ERR_BUFFER_TOO_SMALL);
        CHECK_STATUS(any(0, g.data(), gd.data(), key, key_len), SM_ERR_BUFFER_TOO_SMALL);
        CHECK_STATUS(any(0, nullptr, gd.data(), key, key_len), SM_ERR_BUFFER_TOO_SMALL);
        CHECK_STATUS(any(SM_DETECT_ANY_MAX_PAYLOAD_BITS, nullptr, gd.data(), key, key_len), SM_ERR_NULL_POINTER);
        CHECK_STATUS(any(SM_DETECT_ANY_MAX_PAYLOAD_BITS, g.data(), nullptr, key, key_len), SM_ERR_NULL_POINTER);
        CHECK_STATUS(any(SM_DETECT_ANY_MAX_PAYLOAD_BITS, g.data(), gd.data(), nullptr, key_len),
                     SM_ERR_NULL_POINTER);
        CHECK_STATUS(any(SM_DETECT_ANY_MAX_PAYLOAD_BITS, g.data(), gd.data(), key, 0), SM_ERR_EMPTY_KEY);
        CHECK_STATUS(sm_detect_any(nullptr, m.nv(), 24, m.idx.data(), m.nt(), key, key_len,
                                   SM_DETECT_ANY_MAX_PAYLOAD_BITS, g.data(), gd.data(), gm.data(), gr.data()),
                     SM_ERR_NULL_POINTER);
        CHECK(g.untouched() && gd.untouched() && gm.untouched() && gr.untouched());

        Guarded<double> go(m.pos.size());
        Guarded<SmEmbedReport> grep(1);
        Guarded<size_t> gc(1);
        auto emb = [&](const uint8_t* pay, size_t n, double* o, SmParams* u) {
            return sm_embed_recommended(m.pos.data(), m.nv(), 24, m.idx.data(), m.nt(), key, key_len, pay, n, o,
                                        grep.data(), gm.data(), gc.data(), u);
        };
        CHECK_STATUS(emb(payload.data(), payload.size(), nullptr, nullptr), SM_ERR_NULL_POINTER);
        CHECK_STATUS(emb(nullptr, payload.size(), go.data(), nullptr), SM_ERR_NULL_POINTER);
        CHECK_STATUS(emb(payload.data(), 0, go.data(), nullptr), SM_ERR_PAYLOAD_LENGTH);
        CHECK_STATUS(emb(nullptr, 0, go.data(), nullptr), SM_ERR_PAYLOAD_LENGTH);
        std::vector<uint8_t> two(payload);
        two[5] = 2;
        CHECK_STATUS(emb(two.data(), two.size(), go.data(), nullptr), SM_ERR_INVALID_PARAMETER);
        SmParams junk;
        std::memset(&junk, 0, sizeof junk);  // struct_size 0: never filled
        CHECK_STATUS(emb(payload.data(), payload.size(), go.data(), &junk), SM_ERR_PARAMS_STRUCT);
        CHECK_STATUS(sm_embed_recommended(m.pos.data(), m.nv(), 24, m.idx.data(), m.nt(), key, 0, payload.data(),
                                          payload.size(), go.data(), grep.data(), gm.data(), gc.data(), nullptr),
                     SM_ERR_EMPTY_KEY);
        const Buffers c = cube();
        Guarded<double> gcube(c.pos.size());
        // A cube carries nothing: some status (every method passed over), never SM_OK.
        const SmStatus sc = sm_embed_recommended(c.pos.data(), c.nv(), 24, c.idx.data(), c.nt(), key, key_len,
                                                 payload.data(), payload.size(), gcube.data(), grep.data(),
                                                 gm.data(), gc.data(), nullptr);
        std::printf("  cube: %d (%s)\n", (int)sc, sm_status_message(sc));
        CHECK(sc != SM_OK);
        CHECK(go.untouched() && grep.untouched() && gm.untouched() && gc.untouched() && gcube.untouched());
        std::printf("  defaults: 8 bad detections and 8 bad embeddings checked, nothing written\n");
    }
}

}  // namespace

int main(int argc, char** argv) {
    if (argc != 2) {
        std::printf("usage: %s TEST\n", argv[0]);
        return 2;
    }
    const std::string t = argv[1];
    std::setvbuf(stdout, nullptr, _IOLBF, 0);
    std::printf("%s (spectralmark %s)\n", t.c_str(), sm_version());
    if (t == "bad_inputs") test_bad_inputs();
    else if (t == "threads") test_threads();
    else if (t == "inplace") test_inplace();
    else if (t == "verdict") test_verdict();
    else if (t == "defaults") test_defaults();
    else if (t == "progress") test_progress();
    else if (t.rfind("moments:", 0) == 0) test_moments(t.substr(8));
    else if (t.rfind("roundtrip_attacks:", 0) == 0) test_roundtrip(t.substr(18), true);
    else if (t.rfind("roundtrip:", 0) == 0) test_roundtrip(t.substr(10), false);
    else if (t.rfind("roundtrip_f32:", 0) == 0) test_roundtrip_f32(t.substr(14));
    else {
        std::printf("unknown test %s\n", t.c_str());
        return 2;
    }
    std::printf("%s: %s (%d failed checks)\n", t.c_str(), g_failures ? "FAILED" : "passed", g_failures);
    return g_failures ? 1 : 0;
}
