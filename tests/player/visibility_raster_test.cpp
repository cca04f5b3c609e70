// VisibilityRaster against Embree: the same triangle and the same hit for
// every camera sample, on the box and (where ../shared is present) on
// pandora's 60 694 triangles, from cameras inside, outside and against a
// wall (triangles clipped at the near plane).
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <vector>

#include <tbb/task_arena.h>

#include "relume/core/cpu.h"
#include "relume/core/simd.h"
#include "relume/player/visibility_raster.h"
#include "relume/scene/camera.h"
#include "relume/scene/gltf_writer.h"
#include "relume/scene/ray_tracer.h"
#include "relume/scene/sampling.h"
#include "relume/scene/scene.h"
#include "test_support.h"

using namespace relume;

namespace {

struct Agreement {
    size_t samples = 0, hits = 0;
    size_t otherTriangle = 0;  // both hit, different triangles
    size_t onlyOne = 0;        // one of the two hits nothing
    size_t apart = 0;          // different triangles whose points are not the same point
    double worstPoint = 0.0;   // the largest |point difference| / diagonal, same triangle
    double worstBary = 0.0;    // the largest barycentric difference, same triangle
    size_t flippedNormal = 0;  // same triangle, normals not the same
};

// `count` sample positions in their pixels, uniform in [0, 1)².
std::vector<glm::vec2> uniformOffsets(size_t count, uint64_t seed) {
    std::vector<glm::vec2> offsets(count);
    Rng rng(seed, 0);
    for (glm::vec2& o : offsets) o = glm::vec2(rng.uniform(), rng.uniform());
    return offsets;
}

// Every sample of `camera` at W × H × S (uniform jitter, seed 7) through the
// raster and through RayTracer::intersect.
Agreement compare(const Scene& scene, const RayTracer& tracer, const Camera& camera, int w, int h,
                  int spp, int threads = 2) {
    const std::vector<glm::vec2> offsets = uniformOffsets(static_cast<size_t>(w * h * spp), 7);
    std::vector<uint32_t> triangles(offsets.size());
    VisibilityRaster raster(scene);
    tbb::task_arena arena(threads);
    arena.execute([&] { raster.render(camera, w, h, spp, offsets.data(), triangles.data()); });
    const CameraRays rays(camera, w, h);
    const float diagonal = scene.bounds.diagonal();
    Agreement a;
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
            for (int k = 0; k < spp; ++k) {
                const size_t i = (static_cast<size_t>(y * w + x)) * static_cast<size_t>(spp) +
                                 static_cast<size_t>(k);
                const glm::vec3 dir = rays.direction(static_cast<float>(x) + offsets[i].x,
                                                     static_cast<float>(y) + offsets[i].y);
                const Hit embree = tracer.intersect(camera.eyeWorld, dir);
                Hit ours;
                if (triangles[i] != VisibilityRaster::kNone)
                    ours = raster.hitOn(triangles[i], camera.eyeWorld, dir);
                ++a.samples;
                if (embree.found != ours.found) {
                    ++a.onlyOne;
                    continue;
                }
                if (!embree.found) continue;
                ++a.hits;
                const glm::vec3 p = camera.eyeWorld + embree.t * dir;
                const glm::vec3 q = camera.eyeWorld + ours.t * dir;
                const double distance = glm::length(p - q) / diagonal;
                if (embree.triangle != ours.triangle) {
                    ++a.otherTriangle;
                    a.apart += distance > 1e-5;
                    continue;
                }
                a.worstPoint = std::max(a.worstPoint, distance);
                a.worstBary = std::max(
                    a.worstBary, static_cast<double>(std::max(std::fabs(embree.b1 - ours.b1),
                                                              std::fabs(embree.b2 - ours.b2))));
                a.flippedNormal += glm::dot(embree.geometricNormal, ours.geometricNormal) < 0.9999f;
            }
    return a;
}

void expectAgreement(const Agreement& a, const std::string& what) {
    std::printf(
        "%s: %zu samples, %zu hits; other triangle %zu (apart %zu), one side only %zu, "
        "worst point %.2g of the diagonal, worst barycentric %.2g\n",
        what.c_str(), a.samples, a.hits, a.otherTriangle, a.apart, a.onlyOne, a.worstPoint,
        a.worstBary);
    EXPECT_GT(a.hits, a.samples / 4) << what;
    // A sample within rounding of an edge may go to either triangle, or
    // (a silhouette) to either side: at most 1 in 10⁴ samples, and a triangle
    // taken for another lies at the same point (the shared edge) or behind
    // a coplanar twin.
    EXPECT_LE(a.onlyOne, a.samples / 10000) << what;
    EXPECT_LE(a.otherTriangle, a.samples / 10000 + 2) << what;
    EXPECT_LE(a.apart, a.samples / 100000 + 1) << what;
    EXPECT_LE(a.worstPoint, 1e-5) << what;
    EXPECT_LE(a.worstBary, 1e-3) << what;
    EXPECT_EQ(a.flippedNormal, 0u) << what;
}

class BoxRaster : public ::testing::Test {
  protected:
    void SetUp() override {
        defaultCornellScene(4).write(dir_.file("box.gltf"));
        scene_ = loadGltf(dir_.file("box.gltf"));
        tracer_ = std::make_unique<RayTracer>(scene_);
    }
    test::TempDir dir_;
    Scene scene_;
    std::unique_ptr<RayTracer> tracer_;
};

}  // namespace

TEST_F(BoxRaster, SeesWhatEmbreeSeesFromAnyCamera) {
    const char* specs[] = {
        // the box's own camera, one inside looking into a corner, one outside
        // looking at the box's back, one with its eye 1 mm from the left wall
        // looking along it (the wall's triangles clipped at the near plane),
        // and one looking straight down from under the ceiling.
        nullptr,
        "eye=0.5,0.5,0.5 target=1.9,1.9,1.9 fov=80",
        "eye=1,1,-4 target=1,1,1 fov=30",
        "eye=0.001,1,1 target=0.001,1,2 up=0,1,0 fov=90",
        "eye=1,1.9,1 target=1,0,1.01 fov=100",
    };
    for (const char* spec : specs) {
        const Camera camera = spec ? parseCameraSpec(spec) : scene_.camera();
        for (const int spp : {1, 4})
            expectAgreement(compare(scene_, *tracer_, camera, 96, 64, spp),
                            std::string(spec ? spec : "the scene's camera") + " at " +
                                std::to_string(spp) + " spp");
    }
}

TEST_F(BoxRaster, TheSameTrianglesWhateverTheThreadCount) {
    const Camera camera = parseCameraSpec("eye=0.4,0.6,0.3 target=1.5,1,1.8 fov=70");
    const std::vector<glm::vec2> offsets = uniformOffsets(80 * 60 * 2, 3);
    std::vector<uint32_t> one(offsets.size()), two(offsets.size());
    VisibilityRaster raster(scene_);
    tbb::task_arena a1(1), a2(2);
    a1.execute([&] { raster.render(camera, 80, 60, 2, offsets.data(), one.data()); });
    a2.execute([&] { raster.render(camera, 80, 60, 2, offsets.data(), two.data()); });
    // Inside the box every sample sees a wall.
    EXPECT_EQ(std::count(one.begin(), one.end(), VisibilityRaster::kNone), 0);
    EXPECT_EQ(one, two);
    // A second image reuses the raster's buffers and gives the same again.
    a2.execute([&] { raster.render(camera, 80, 60, 2, offsets.data(), two.data()); });
    EXPECT_EQ(one, two);
}

namespace {

// The triangles of `camera` at W × H × S with the depth test held to
// `limit` (core/simd.h).
// `offsetX` ≥ 0 puts every sample at that x in its pixel (y jittered).
std::vector<uint32_t> trianglesAt(
    const Scene& scene, const Camera& camera, int w, int h, int spp, SimdLimit limit,
    float offsetX = -1.0f,
    VisibilityRaster::HiddenTiles hiddenTiles = VisibilityRaster::HiddenTiles::Skip,
    uint64_t* skipped = nullptr) {
    std::vector<glm::vec2> offsets = uniformOffsets(static_cast<size_t>(w * h * spp), 11);
    if (offsetX >= 0.0f)
        for (glm::vec2& o : offsets) o.x = offsetX;
    std::vector<uint32_t> triangles(offsets.size());
    VisibilityRaster raster(scene);
    tbb::task_arena arena(2);
    arena.execute([&] {
        raster.render(camera, w, h, spp, offsets.data(), triangles.data(), limit, hiddenTiles);
    });
    if (skipped) *skipped = raster.skippedTileDraws();
    return triangles;
}

// Skipping hidden tiles against drawing every one, with both depth tests:
// the same triangles; `minSkipped`: the skipping must have skipped that many.
void expectSkippingChangesNothing(const Scene& scene, const Camera& camera, int w, int h, int spp,
                                  uint64_t minSkipped, const std::string& what) {
    for (const SimdLimit limit : {SimdLimit::Scalar, SimdLimit::Avx2}) {
        if (limit == SimdLimit::Avx2 && !cpu::hasAvx2Fma()) continue;
        uint64_t skipped = 0;
        const std::vector<uint32_t> skipping = trianglesAt(
            scene, camera, w, h, spp, limit, -1.0f, VisibilityRaster::HiddenTiles::Skip, &skipped);
        uint64_t none = 1;
        const std::vector<uint32_t> drawing = trianglesAt(
            scene, camera, w, h, spp, limit, -1.0f, VisibilityRaster::HiddenTiles::Draw, &none);
        EXPECT_EQ(skipping, drawing) << what << " at " << spp << " spp";
        EXPECT_GE(skipped, minSkipped) << what;
        std::printf("%s at %d spp: %llu (triangle, tile) pairs skipped\n", what.c_str(), spp,
                    static_cast<unsigned long long>(skipped));
        EXPECT_EQ(none, 0u) << what;
    }
}

}  // namespace

// The depth test's AVX2 kernel and its portable loop: the same triangle for
// every sample, bit for bit (the ties, which jittered samples rarely meet:
// Raster.BothDepthTestsBreakTiesAlike).
TEST_F(BoxRaster, TheAvx2AndPortableDepthTestsGiveTheSameTriangles) {
    if (!cpu::hasAvx2Fma()) GTEST_SKIP() << "this CPU has no AVX2 + FMA";
    for (const char* spec :
         {"eye=0.5,0.5,0.5 target=1.9,1.9,1.9 fov=80",
          "eye=0.001,1,1 target=0.001,1,2 up=0,1,0 fov=90", "eye=1,1,-4 target=1,1,1 fov=30"})
        for (const int spp : {1, 3}) {
            const Camera camera = parseCameraSpec(spec);
            const std::vector<uint32_t> portable =
                trianglesAt(scene_, camera, 97, 61, spp, SimdLimit::Scalar);
            EXPECT_EQ(portable, trianglesAt(scene_, camera, 97, 61, spp, SimdLimit::Avx2))
                << spec << " at " << spp << " spp";
            EXPECT_LT(std::count(portable.begin(), portable.end(), VisibilityRaster::kNone),
                      static_cast<std::ptrdiff_t>(portable.size()))
                << spec;
        }
}

// A tile that nearer triangles hide is skipped for a triangle behind them;
// the triangles are the same as when every tile is drawn: the box's blocks
// hide parts of its walls from in front and from inside, and from outside
// behind the back wall that wall hides the whole box.
TEST_F(BoxRaster, SkippingHiddenTilesChangesNoTriangle) {
    const std::pair<const char*, uint64_t> cameras[] = {
        {"eye=1,1,-4 target=1,1,1 fov=30", 0},
        {"eye=0.5,0.5,0.5 target=1.9,1.9,1.9 fov=80", 20},
        {"eye=1,1,4 target=1,1,1 fov=40", 20}};  // most of the box's tiles hidden
    for (const auto& [spec, minSkipped] : cameras)
        for (const int spp : {1, 3})
            expectSkippingChangesNothing(scene_, parseCameraSpec(spec), 97, 61, spp, minSkipped,
                                         spec);
}

// A small triangle 10⁻⁵ in front of a wall that is drawn before it (the
// wall's nearest corner, far outside the image, is nearer): the tiles it
// stands in are full of the wall, whose depth there lies within 10⁻⁴ of the
// triangle's, and still the triangle is not skipped (a margin below 1 −
// 2⁻¹³ would skip it).
TEST(Raster, ATriangleJustBeforeAWallIsNotSkipped) {
    Scene scene;
    // The wall: the plane z = −2 − 10⁻⁴ x; the triangle at z = −1.99995.
    const glm::vec3 wall[3] = {{-1000, -1000, -1.9f}, {-1000, 1000, -1.9f}, {1000, 0, -2.1f}};
    const glm::vec3 front[3] = {
        {-0.4f, -0.4f, -1.99995f}, {0.4f, -0.4f, -1.99995f}, {0, 0.4f, -1.99995f}};
    for (const glm::vec3* t : {wall, front})
        for (int k = 0; k < 3; ++k) {
            scene.positionsWorld.push_back(t[k]);
            scene.bounds.extend(t[k]);
        }
    scene.materialOfTriangle.assign(2, 0);
    const Camera camera = parseCameraSpec("eye=0,0,0 target=0,0,-1 fov=90");
    for (const SimdLimit limit : {SimdLimit::Scalar, SimdLimit::Avx2}) {
        if (limit == SimdLimit::Avx2 && !cpu::hasAvx2Fma()) continue;
        const std::vector<uint32_t> drawing = trianglesAt(scene, camera, 64, 48, 1, limit, -1.0f,
                                                          VisibilityRaster::HiddenTiles::Draw);
        EXPECT_GT(std::count(drawing.begin(), drawing.end(), 1u), 4);
        EXPECT_EQ(std::count(drawing.begin(), drawing.end(), VisibilityRaster::kNone), 0);
        EXPECT_EQ(drawing, trianglesAt(scene, camera, 64, 48, 1, limit));
    }
}

// The two ties, where the kernels could part: samples exactly on a shared
// edge (x = 0 projects to the image's middle column boundary, and every
// sample sits on its pixel's left edge), and a coplanar twin at exactly the
// same depth (the lower index wins).
TEST(Raster, BothDepthTestsBreakTiesAlike) {
    if (!cpu::hasAvx2Fma()) GTEST_SKIP() << "this CPU has no AVX2 + FMA";
    Scene scene;
    const glm::vec3 left[3] = {{-1, -1, -2}, {0, -1, -2}, {0, 1, -2}};
    const glm::vec3 right[3] = {{0, -1, -2}, {1, 0, -2}, {0, 1, -2}};
    for (const glm::vec3* t : {left, right, left})
        for (int k = 0; k < 3; ++k) {
            scene.positionsWorld.push_back(t[k]);
            scene.bounds.extend(t[k]);
        }
    scene.materialOfTriangle.assign(3, 0);
    const Camera camera = parseCameraSpec("eye=0,0,0 target=0,0,-1 fov=90");
    const std::vector<uint32_t> portable =
        trianglesAt(scene, camera, 64, 48, 1, SimdLimit::Scalar, 0.0f);
    EXPECT_EQ(portable, trianglesAt(scene, camera, 64, 48, 1, SimdLimit::Avx2, 0.0f));
    // The middle column's samples lie on the shared edge: one triangle takes
    // each; the twin never wins.
    size_t onEdge = 0;
    for (int y = 0; y < 48; ++y) onEdge += portable[static_cast<size_t>(y * 64 + 32)] <= 1u;
    EXPECT_GT(onEdge, 20u);
    EXPECT_EQ(std::count(portable.begin(), portable.end(), 2u), 0);
    EXPECT_GT(std::count(portable.begin(), portable.end(), 0u), 100);
}

TEST_F(BoxRaster, BadSizesAndSingularCamerasAreRefused) {
    VisibilityRaster raster(scene_);
    std::vector<glm::vec2> offsets(4);
    std::vector<uint32_t> triangles(4);
    Camera camera = scene_.camera();
    EXPECT_THROW(raster.render(camera, 0, 2, 1, offsets.data(), triangles.data()),
                 std::invalid_argument);
    EXPECT_THROW(raster.render(camera, 2, 2, 0, offsets.data(), triangles.data()),
                 std::invalid_argument);
    camera.worldFromCamera = glm::mat3(0.0f);
    EXPECT_THROW(raster.render(camera, 2, 2, 1, offsets.data(), triangles.data()),
                 std::invalid_argument);
}

// pandora: 60 694 triangles, slivers and many coplanar faces, seen from the
// walk of docs/benchmarks.md and from inside a block's face.
TEST(PandoraRaster, SeesWhatEmbreeSees) {
    const std::string path = test::sharedScene("pandora-sauerbraten/pandora.gltf");
    if (path.empty()) GTEST_SKIP() << "../shared/scenes is not present";
    const Scene scene = loadGltf(path);
    const RayTracer tracer(scene);
    for (const char* spec : {"eye=15.7,16,-9.5 target=12.7,15.5,-9.5 fov=75",
                             "eye=14,16,-12.5 target=14.5,15.5,0 fov=75",
                             "eye=13.2,16.4,-8.1 target=16,15,-11 fov=100"})
        expectAgreement(compare(scene, tracer, parseCameraSpec(spec), 160, 90, 1), spec);
    if (cpu::hasAvx2Fma()) {
        const Camera camera = parseCameraSpec("eye=15.7,16,-9.5 target=12.7,15.5,-9.5 fov=75");
        EXPECT_EQ(trianglesAt(scene, camera, 321, 181, 1, SimdLimit::Scalar),
                  trianglesAt(scene, camera, 321, 181, 1, SimdLimit::Avx2))
            << "the AVX2 and portable depth tests";
    }
    // Most of a walk's drawing is of hidden tiles: thousands skipped, the
    // same triangles.
    for (const char* spec : {"eye=15.7,16,-9.5 target=12.7,15.5,-9.5 fov=75",
                             "eye=13.2,16.4,-8.1 target=16,15,-11 fov=100"})
        expectSkippingChangesNothing(scene, parseCameraSpec(spec), 321, 181, 1, 1000, spec);
}
